"""Alignment of every per-(env, agent) quantity through rollout, GAE and minibatch replay.

A probe env gives each (env, agent) row values that identify it: its actor and critic inputs
carry its id, its reward is a function of the id and of the step, its episodes have an
env-specific length and its observation echoes its own last action. Probe networks turn their
inputs into outputs that expose any mix-up (values = the critic input, log-probs that stay at
log(1/5) only if the hidden reset happened on this row's episode start). Any env-major /
agent-major confusion, a done broadcast to the wrong rows or a reset at the wrong time fails.
"""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

from fake_env import FakeEnv
from rl.learn.config import TrainConfig
from rl.learn.mappo import MAPPO, gae
from rl.learn.rollout import EnvCarry, flatten_agents, per_agent, replay, rollout, unflatten_agents
from rl.task.spaces import N_ACTIONS, TOKEN_DIM, WORLD_TOKEN_DIM, Observation
from test_gae_loss import python_gae

N_ENVS, N_AGENTS, N_TARGETS, T = 5, 3, 2, 23


@struct.dataclass
class ProbeState:
    env_id: jax.Array  # [] integer-valued float, random per episode
    t: jax.Array  # [] steps since the episode start
    last_action: jax.Array  # [A]


class ProbeEnv:
    def default_params(self):
        return jnp.zeros(())

    def ident(self, s):
        return s.env_id * 10.0 + jnp.arange(N_AGENTS)  # [A] row id

    def period(self, s):
        return 2 + s.env_id.astype(jnp.int32) % 4

    def obs(self, s):
        e = N_AGENTS + N_TARGETS
        tokens = jnp.zeros((N_AGENTS, e, TOKEN_DIM))
        tokens = tokens.at[:, 0, 0].set(self.ident(s))
        tokens = tokens.at[:, 0, 1].set(s.last_action.astype(jnp.float32))
        tokens = tokens.at[:, 0, 2].set(s.t.astype(jnp.float32))
        world = jnp.zeros((N_AGENTS, e, WORLD_TOKEN_DIM)).at[:, 0, 0].set(self.ident(s) + 0.5)
        return Observation(tokens, jnp.ones((N_AGENTS, e), bool),
                           jnp.ones((N_AGENTS, N_ACTIONS), bool), world)

    def fresh(self, key):
        env_id = jax.random.randint(key, (), 0, 1000).astype(jnp.float32)
        return ProbeState(env_id, jnp.int32(0), jnp.full((N_AGENTS,), -1, jnp.int32))

    def reset(self, key, params):
        s = self.fresh(key)
        return self.obs(s), s

    def step(self, key, s, actions, params):
        reward = self.ident(s) + s.t / 1000.0
        done = s.t + 1 >= self.period(s)
        nxt = ProbeState(s.env_id, s.t + 1, actions)
        nxt = jax.tree.map(lambda f, x: jnp.where(done, f, x), self.fresh(key), nxt)
        info = dict(tracking_error=jnp.zeros(N_TARGETS), collision=jnp.bool_(False))
        return self.obs(nxt), nxt, reward, done, info


def probe_actor(h, tokens, token_mask, action_mask, reset):
    """h[:, 0] counts steps since the hidden reset; logits are uniform only if it equals t."""
    count = jnp.where(reset, 0.0, h[:, 0])
    mismatch = count - tokens[:, 0, 2]
    logits = jnp.zeros((h.shape[0], N_ACTIONS)).at[:, 0].set(10.0 * mismatch)
    return h.at[:, 0].set(count + 1.0), logits


def probe_critic(h, world_tokens, reset):
    count = jnp.where(reset, 0.0, h[:, 0])
    return h.at[:, 0].set(count + 1.0), world_tokens[:, 0, 0] + 100.0 * count


def probe_rollout():
    env = ProbeEnv()
    keys = jax.random.split(jax.random.PRNGKey(3), N_ENVS)
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(keys, env.default_params())
    b = N_ENVS * N_AGENTS
    h = jnp.zeros((b, 2))
    carry = EnvCarry(state, obs, jnp.ones((b,), bool), h, h, jnp.zeros((N_ENVS,)))
    return rollout(env, env.default_params(), probe_actor, probe_critic, carry,
                   jax.random.PRNGKey(4), T)


def test_flatten_round_trip_is_env_major():
    x = jnp.arange(N_ENVS * N_AGENTS * 2).reshape(N_ENVS, N_AGENTS, 2)
    flat = flatten_agents(x)
    for e in range(N_ENVS):
        for a in range(N_AGENTS):
            np.testing.assert_array_equal(flat[e * N_AGENTS + a], x[e, a])
    np.testing.assert_array_equal(unflatten_agents(flat, N_AGENTS), x)
    done = jnp.array([True, False, True, False, False])
    np.testing.assert_array_equal(per_agent(done, N_AGENTS).reshape(N_ENVS, N_AGENTS),
                                  np.repeat(np.asarray(done)[:, None], N_AGENTS, 1))


def test_rollout_rows_stay_aligned():
    carry, tr, last_value, _ = jax.device_get(probe_rollout())
    row_id = tr.obs.tokens[:, :, 0, 0]  # [T, B]
    t_in_episode = tr.obs.tokens[:, :, 0, 2]
    # each row is one agent: its id is env_id * 10 + agent with agent = b % A
    agent = np.broadcast_to(np.arange(N_ENVS * N_AGENTS) % N_AGENTS, row_id.shape)
    np.testing.assert_array_equal(np.round(row_id) % 10, agent)
    # and rows e*A .. e*A+A-1 share one env
    env_of_row = (np.round(row_id) // 10).reshape(T, N_ENVS, N_AGENTS)
    np.testing.assert_array_equal(env_of_row, np.repeat(env_of_row[:, :, :1], N_AGENTS, 2))
    # critic input belongs to the same row, and its hidden resets with the actor's
    np.testing.assert_allclose(tr.value, row_id + 0.5 + 100.0 * t_in_episode)
    # actor hidden reset exactly at this row's episode starts: logits stayed uniform
    np.testing.assert_allclose(tr.logp, -math.log(N_ACTIONS), rtol=1e-6)
    # rewards of this row
    np.testing.assert_allclose(tr.reward, row_id + t_in_episode / 1000.0, rtol=1e-6)
    # done of this row's env, and reset flags are the previous step's dones
    period = 2 + (np.round(row_id) // 10).astype(int) % 4
    np.testing.assert_array_equal(tr.done, t_in_episode + 1 >= period)
    np.testing.assert_array_equal(tr.reset[1:], tr.done[:-1])
    # each row's action comes back in its own next observation
    cont = ~tr.done[:-1]
    np.testing.assert_array_equal(tr.obs.tokens[1:, :, 0, 1][cont], tr.action[:-1][cont])
    np.testing.assert_allclose(last_value, carry.obs.world_tokens.reshape(-1, *carry.obs.world_tokens.shape[2:])[:, 0, 0]
                               + 100.0 * (~carry.reset) * carry.critic_h[:, 0])


def test_gae_per_row_equals_loop_on_that_row():
    _, tr, last_value, _ = jax.device_get(probe_rollout())
    adv, _ = gae(jnp.asarray(tr.reward), jnp.asarray(tr.value), jnp.asarray(tr.done),
                 jnp.asarray(last_value), 0.9, 0.8)
    for b in range(N_ENVS * N_AGENTS):
        expected = python_gae(tr.reward[:, b], tr.value[:, b], tr.done[:, b], last_value[b], 0.9, 0.8)
        np.testing.assert_allclose(np.asarray(adv[:, b]), expected, rtol=1e-4, atol=1e-3)


@pytest.mark.slow
def test_replay_of_permuted_minibatch_matches_rollout():
    """The loss-side replay, on a shuffled subset of rows, reproduces the real network's rollout."""
    env = FakeEnv(N_AGENTS, N_TARGETS, horizon=7)
    config = TrainConfig(task={"n_agents": N_AGENTS}, num_envs=N_ENVS, num_steps=T,
                         num_minibatches=3, embed_dim=16, n_heads=2, ff_dim=32)
    algo = MAPPO(config, env, env.default_params())
    state = jax.jit(algo.init)(jax.random.PRNGKey(0))
    actor_fn = lambda *a: algo.actor.apply(state.actor.params, *a)  # noqa: E731
    critic_fn = lambda *a: algo.critic.apply(state.critic.params, *a)  # noqa: E731
    collect = jax.jit(lambda carry, key: rollout(env, algo.env_params, actor_fn, critic_fn, carry,
                                                 key, T))
    start, _, _, _ = collect(state.env, jax.random.PRNGKey(5))  # mid-episode, non-zero hidden
    _, tr, _, _ = collect(start, jax.random.PRNGKey(1))
    assert bool(tr.done.any()) and bool((~start.reset).any())
    idx = jax.random.permutation(jax.random.PRNGKey(2), N_ENVS * N_AGENTS)[:6]
    mb = jax.tree.map(lambda x: x[:, idx], tr)
    logits = jax.jit(replay, static_argnums=0)(
        actor_fn, start.actor_h[idx], (mb.obs.tokens, mb.obs.token_mask, mb.obs.action_mask), mb.reset)
    values = jax.jit(replay, static_argnums=0)(critic_fn, start.critic_h[idx],
                                               (mb.obs.world_tokens,), mb.reset)
    logp = jnp.take_along_axis(jax.nn.log_softmax(logits), mb.action[..., None], -1)[..., 0]
    np.testing.assert_allclose(np.asarray(logp), np.asarray(mb.logp), atol=2e-5)
    np.testing.assert_allclose(np.asarray(values), np.asarray(mb.value), atol=2e-5)
