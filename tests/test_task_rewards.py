"""Reward values against hand-computed cases (docs/task.md)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rl.task import TaskConfig, UTracking, rewards
from rl.task.worlds.surrogate import SurrogateDynamics


def test_tracking_score_values():
    err = jnp.array([0.0, 9.99, 10.0, 20.0, 30.0, 50.0, 50.01, 500.0])
    # t = (e-10)/40: 0 -> 1; 0.25 -> exp(-0.5/0.75); 0.5 -> exp(-2); 1 -> 0.
    expect = [1.0, 1.0, 1.0, np.exp(-2 / 3), np.exp(-2.0), 0.0, 0.0, 0.0]
    np.testing.assert_allclose(rewards.tracking_score(err), expect, rtol=1e-6, atol=1e-7)


def test_team_reward_tracking_mean_over_targets_and_crash():
    err = jnp.array([5.0, 30.0, 80.0])
    nearest = jnp.array([10.0, 10.0, 10.0])
    min_dist = jnp.array([120.0, 9.5, 9.5, 40.0])
    r = rewards.team_reward(rewards.TRACKING, err, nearest, 50.0, min_dist, 10.0, 1.0)
    team = (1.0 + np.exp(-2.0) + 0.0) / 3
    np.testing.assert_allclose(r, [team, -1.0, -1.0, team], rtol=1e-6)
    assert r.dtype == jnp.float32


def test_team_reward_follow():
    err = jnp.array([500.0, 500.0])  # ignored by follow
    nearest = jnp.array([49.0, 51.0])
    r = rewards.team_reward(rewards.FOLLOW, err, nearest, 50.0, jnp.array([100.0]), 10.0, 1.0)
    np.testing.assert_allclose(r, [0.5])
    r = rewards.team_reward(rewards.FOLLOW, err, nearest, 100.0, jnp.array([100.0]), 10.0, 1.0)
    np.testing.assert_allclose(r, [1.0])


def test_team_reward_keep_clear_margin_and_penalty():
    # training margin: 15 m counts at keep_clear = 25 m, with the harder penalty; 30 m does not
    err = jnp.array([5.0])
    r = rewards.team_reward(rewards.TRACKING, err, jnp.array([10.0]), 50.0,
                            jnp.array([15.0, 30.0]), 25.0, 5.0)
    np.testing.assert_allclose(r, [-5.0, 1.0])


@pytest.mark.slow
def test_task_rewards_margin_while_metric_stays_at_d_safe():
    """keep_clear changes the reward only; the collision metric stays at d_safe (what eval counts)."""
    env = UTracking(TaskConfig(n_agents=2, n_targets=1, n_particles=32), SurrogateDynamics())
    key = jax.random.PRNGKey(0)
    spec = env.default_params(d_safe=10.0)
    wide = env.default_params(d_safe=10.0, keep_clear=1e5, collision_penalty=3.0)
    reset, step = jax.jit(env.reset), jax.jit(env.step)  # op by op they cost a CPU 20 s
    _, state = reset(key, spec)
    actions = jnp.zeros(2, jnp.int32)
    _, _, r_spec, _, info_spec = step(key, state, actions, spec)
    _, _, r_wide, _, info_wide = step(key, state, actions, wide)
    # every pair is within 1e5 m: every agent gets -3; the metric is the same in both
    np.testing.assert_allclose(r_wide, [-3.0, -3.0])
    assert float(info_wide["min_agent_distance"]) > 10.0  # spawned apart: no collision either way
    assert not bool(info_spec["collision"]) and not bool(info_wide["collision"])
    assert np.all(np.asarray(r_spec) >= 0.0)


def test_proximity_term_ramps_between_near_and_far():
    # weight 0.3 from 50 m (whole) to 150 m (none): 100 m is half; off by default (the paper's rewards)
    err = jnp.array([5.0, 5.0, 5.0, 5.0])
    nearest = jnp.array([20.0, 50.0, 100.0, 200.0])
    r = rewards.team_reward(rewards.TRACKING, err, nearest, 50.0, jnp.array([100.0]), 10.0, 1.0,
                            (0.3, 50.0, 150.0))
    np.testing.assert_allclose(r, [1.0 + 0.3 * (1 + 1 + 0.5 + 0) / 4], rtol=1e-6)
    np.testing.assert_allclose(
        rewards.team_reward(rewards.TRACKING, err, nearest, 50.0, jnp.array([100.0]), 10.0, 1.0), [1.0])
    # a collision still overrides it
    r = rewards.team_reward(rewards.TRACKING, err, nearest, 50.0, jnp.array([5.0]), 10.0, 1.0,
                            (0.3, 50.0, 150.0))
    np.testing.assert_allclose(r, [-1.0])


@pytest.mark.slow
def test_task_proximity_weight_adds_the_ramp_to_the_reward():
    env = UTracking(TaskConfig(n_agents=1, n_targets=1, n_particles=32), SurrogateDynamics())
    key = jax.random.PRNGKey(1)
    base = env.default_params()
    shaped = env.default_params(proximity_weight=0.5, proximity_near=1e5, proximity_far=2e5)
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    _, state = reset(key, base)
    actions = jnp.zeros(1, jnp.int32)
    _, _, r_base, _, _ = step(key, state, actions, base)
    _, _, r_shaped, _, _ = step(key, state, actions, shaped)
    np.testing.assert_allclose(r_shaped, r_base + 0.5, rtol=1e-6)  # within 1e5 m: the whole weight
