"""The one episode loop: an actor (`rl.task.actor.Actor`: `act(obs, hidden, key) -> (action,
hidden)` and the width of its hidden state) steps a batch of envs of the task for a sequence of
steps, in one `lax.scan`, and returns every step's infos, the vehicles' start positions and the
rewards. The eval, the sweeps, the training-time evaluation and the benches (bench_task's random
policy included) all run it; the learners' rollout (rl.learn.rollout: PPO and imitation) keeps its
own because it steps the critic too and records what the update needs. Call these inside jit.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from rl.learn import sharding


def start_episodes(env, params, actor, reset_keys, params_axis=None, mesh=None):
    """The episode loop's carry (call it inside jit): len(reset_keys) envs reset, zero hidden states.
    `params_axis=0` gives every env its own TaskParams (a batched pytree), None shares one. With a
    `mesh` (`rl.learn.sharding.env_mesh`), the envs are kept split over its devices."""
    obs, state = jax.vmap(env.reset, in_axes=(0, params_axis))(
        sharding.constrain_batch(reset_keys, mesh), params)
    hidden = jnp.zeros(obs.tokens.shape[:2] + (actor.hidden_dim,))
    return sharding.constrain_batch((obs, state, hidden), mesh)


def episode_step(env, params, actor, keys_of, params_axis=None, mesh=None):
    """The loop's body, `step(carry, x) -> (carry, (infos, start positions, rewards))`: one step of
    every env, with `keys_of(x) -> (act key, env keys [N])`; for a loop other than `step_episodes`'
    scan (eval.runner.rollout's)."""
    def shard(tree, axis=0):
        return sharding.constrain_batch(tree, mesh, axis)

    step_env = jax.vmap(env.step, in_axes=(0, 0, 0, params_axis))

    def step(carry, x):
        obs, state, hidden = shard(carry)
        k_act, k_env = keys_of(x)
        pos = jax.vmap(env.dynamics.kinematics)(state.dyn).pos
        action, hidden = actor.act(obs, hidden, k_act)
        obs, state, reward, done, info = step_env(shard(k_env), state, action, params)
        return shard((obs, state, hidden)), (info, pos, reward)

    return step


def step_episodes(env, params, actor, carry, xs, keys_of, params_axis=None, mesh=None):
    """One step of every env per entry of `xs`, from `carry` (`start_episodes`), with
    `keys_of(x) -> (act key, env keys [N])`. Returns (carry, (infos, start positions, rewards)
    [S, N, ...])."""
    step = episode_step(env, params, actor, keys_of, params_axis, mesh)
    carry, out = jax.lax.scan(step, sharding.constrain_batch(carry, mesh), xs)
    return carry, sharding.constrain_batch(out, mesh, 1)


def scan_episodes(env, params, actor, reset_keys, xs, keys_of, params_axis=None, mesh=None):
    """The whole episode loop in one program (call it inside jit): `start_episodes`, then
    `step_episodes` over `xs`. Returns (infos, start positions, rewards), [S, N, ...]."""
    carry = start_episodes(env, params, actor, reset_keys, params_axis, mesh)
    return step_episodes(env, params, actor, carry, xs, keys_of, params_axis, mesh)[1]
