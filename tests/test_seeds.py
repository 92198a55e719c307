"""The whole training run is one pure function of the key: vmapped over seeds it gives, seed by
seed, what separate runs give."""
import jax
import numpy as np
import pytest

from fake_env import FakeEnv
from rl.learn.config import TrainConfig
from rl.learn.mappo import MAPPO

pytestmark = pytest.mark.slow  # the fast tier (-m 'not slow') leaves this file out


def test_vmapped_seeds_match_single_runs():
    config = TrainConfig(network="rnn", rnn_hidden_dim=16, rnn_mlp_features=(16,), num_envs=4,
                         num_steps=8, num_minibatches=2, update_epochs=2, total_steps=2 * 32,
                         task={"n_agents": 2})
    env = FakeEnv(2, 1, horizon=5)
    algo = MAPPO(config, env, env.default_params())
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    states, metrics = jax.jit(jax.vmap(algo.train))(keys)
    assert metrics["return"].shape == (2, config.num_updates)
    single = jax.jit(algo.train)
    for i in range(2):
        state, _ = single(keys[i])
        for a, b in zip(jax.tree.leaves(state.actor.params), jax.tree.leaves(states.actor.params)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b[i]), rtol=1e-4, atol=1e-5)
    differ = [not np.allclose(b[0], b[1]) for b in jax.tree.leaves(states.actor.params)]
    assert any(differ)
