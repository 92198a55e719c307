"""Evaluate an acting function on the task for one episode of every env: mean return, tracking
error (system error, every step and target), collision and lost rates.

`act_fn(obs [N, A, ...], hidden, key) -> (action [N, A], hidden)`; `Policy.act` has this form
(greedy when given `key=None`, see `policy_act`), `random_act` is the uniform valid-action baseline.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from rl.policy import Policy


def random_act(obs, hidden, key):
    """A uniformly random allowed action for every agent."""
    logits = jnp.where(obs.action_mask, 0.0, -jnp.inf)
    return jax.random.categorical(key, logits).astype(jnp.int32), hidden


def policy_act(policy: Policy, greedy: bool = True):
    """`policy` as an `act_fn` (argmax when `greedy`, else sampled)."""
    return lambda obs, hidden, key: policy.act(obs, hidden, None if greedy else key)


def evaluate(env, env_params, act_fn, n_envs: int, n_steps: int, key, hidden_dim: int = 1) -> dict:
    """Run `n_steps` steps (one episode: pass the horizon) of `n_envs` fresh envs."""
    k_reset, k_run = jax.random.split(key)
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_reset, n_envs), env_params)
    hidden = jnp.zeros(obs.tokens.shape[:2] + (hidden_dim,))
    step_env = jax.vmap(env.step, in_axes=(0, 0, 0, None))

    def step(carry, key):
        obs, state, hidden = carry
        k_act, k_env = jax.random.split(key)
        action, hidden = act_fn(obs, hidden, k_act)
        obs, state, reward, done, info = step_env(jax.random.split(k_env, n_envs), state, action,
                                                  env_params)
        out = (reward.mean(1), info["tracking_error"].mean(), info["collision"].mean(),
               info["lost"].mean())
        return (obs, state, hidden), out

    _, (reward, error, collision, lost) = jax.lax.scan(step, (obs, state, hidden),
                                                       jax.random.split(k_run, n_steps))
    return {"return": float(reward.sum(0).mean()), "tracking_error": float(error.mean()),
            "collision_rate": float(collision.mean()), "lost_rate": float(lost.mean())}
