"""Reward values against hand-computed cases (SPEC §2)."""
import jax.numpy as jnp
import numpy as np

from rl import rewards


def test_tracking_score_values():
    err = jnp.array([0.0, 9.99, 10.0, 20.0, 30.0, 50.0, 50.01, 500.0])
    # t = (e-10)/40: 0 -> 1; 0.25 -> exp(-0.5/0.75); 0.5 -> exp(-2); 1 -> 0.
    expect = [1.0, 1.0, 1.0, np.exp(-2 / 3), np.exp(-2.0), 0.0, 0.0, 0.0]
    np.testing.assert_allclose(rewards.tracking_score(err), expect, rtol=1e-6, atol=1e-7)


def test_team_reward_tracking_mean_over_targets_and_crash():
    err = jnp.array([5.0, 30.0, 80.0])
    nearest = jnp.array([10.0, 10.0, 10.0])
    min_dist = jnp.array([120.0, 9.5, 9.5, 40.0])
    r = rewards.team_reward(rewards.TRACKING, err, nearest, 50.0, min_dist, 10.0)
    team = (1.0 + np.exp(-2.0) + 0.0) / 3
    np.testing.assert_allclose(r, [team, -1.0, -1.0, team], rtol=1e-6)
    assert r.dtype == jnp.float32


def test_team_reward_follow():
    err = jnp.array([500.0, 500.0])  # ignored by follow
    nearest = jnp.array([49.0, 51.0])
    r = rewards.team_reward(rewards.FOLLOW, err, nearest, 50.0, jnp.array([100.0]), 10.0)
    np.testing.assert_allclose(r, [0.5])
    r = rewards.team_reward(rewards.FOLLOW, err, nearest, 100.0, jnp.array([100.0]), 10.0)
    np.testing.assert_allclose(r, [1.0])
