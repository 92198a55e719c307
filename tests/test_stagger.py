"""Staggered episode starts (TrainConfig.stagger_episodes): the learner's envs begin at spread-out
steps of their first episode, that episode ends early by exactly that many steps, and the critic's
time-left input says so; with staggering off every env starts at step 0."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rl.learn.config import TrainConfig
from rl.learn.mappo import MAPPO
from rl.learn.rollout import rollout
from rl.task import TaskConfig, UTracking
from rl.task.worlds.surrogate import SurrogateDynamics

pytestmark = pytest.mark.slow  # the fast tier (-m 'not slow') leaves this file out

HORIZON, N_ENVS, STEPS = 24, 32, 24


def make_algo(stagger: bool):
    env = UTracking(TaskConfig(n_agents=2, n_targets=1, n_particles=32), SurrogateDynamics())
    params = env.default_params(horizon=HORIZON)
    config = TrainConfig(task={"n_agents": 2, "n_targets": 1, "n_particles": 32},
                         num_envs=N_ENVS, num_steps=STEPS, num_minibatches=2, embed_dim=16,
                         n_heads=2, ff_dim=32, stagger_episodes=stagger)
    return MAPPO(config, env, params)


def test_first_episodes_end_at_staggered_steps():
    algo = make_algo(stagger=True)
    state = jax.jit(algo.init)(jax.random.PRNGKey(0))
    t0 = np.asarray(state.env.env_state.t)
    assert t0.min() >= 0 and t0.max() < HORIZON
    assert len(np.unique(t0)) >= HORIZON // 2  # spread over the horizon, not all at 0
    # the critic's time-left token (index 12) matches the moved counter
    time_left = np.asarray(state.env.obs.world_tokens[:, 0, 0, 12])
    np.testing.assert_allclose(time_left, 1.0 - t0 / HORIZON, rtol=1e-6)

    actor = lambda *a: algo.actor.apply(state.actor.params, *a)  # noqa: E731
    critic = lambda *a: algo.critic.apply(state.critic.params, *a)  # noqa: E731
    _, tr, _, _ = jax.jit(lambda c, k: rollout(algo.env, algo.env_params, actor, critic, c, k,
                                               STEPS))(state.env, jax.random.PRNGKey(1))
    done = np.asarray(tr.done).reshape(STEPS, N_ENVS, 2)[:, :, 0]  # [T, env] (agent 0)
    first_done = done.argmax(axis=0)  # index of the step that ended the first episode
    np.testing.assert_array_equal(first_done, HORIZON - 1 - t0)


def test_unstaggered_envs_all_start_at_zero():
    state = jax.jit(make_algo(stagger=False).init)(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(np.asarray(state.env.env_state.t), 0)
    assert bool(jnp.all(state.env.obs.world_tokens[..., 12] == 1.0))


def test_an_env_without_stagger_is_refused_by_name():
    class NoStagger:
        pass
    config = TrainConfig(task={"n_agents": 1}, num_envs=4, num_minibatches=1)
    with pytest.raises(ValueError, match="stagger_episodes"):
        MAPPO(config, NoStagger(), None)
    MAPPO(config.replace(stagger_episodes=False), NoStagger(), None)  # fine when off
