"""Evaluate an acting function on the task for one episode of every env: mean return, tracking
error (system error, every step and target), collision and lost rates.

`act_fn(obs [N, A, ...], hidden, key) -> (action [N, A], hidden)`; `Policy.act` has this form
(greedy when given `key=None`, see `policy_act`), `rl.baselines.random_act` is the uniform valid-action baseline.
"""
from __future__ import annotations

import jax

from rl.learn.episodes import scan_episodes
from rl.learn.policy import Policy


def policy_act(policy: Policy, greedy: bool = True):
    """`policy` as an `act_fn` (argmax when `greedy`, else sampled)."""
    return lambda obs, hidden, key: policy.act(obs, hidden, None if greedy else key)


def evaluate(env, env_params, act_fn, n_envs: int, n_steps: int, key, hidden_dim: int = 1) -> dict:
    """Run `n_steps` steps (one episode: pass the horizon) of `n_envs` fresh envs, on the one
    episode loop (rl.learn.episodes)."""
    k_reset, k_run = jax.random.split(key)

    def keys_of(key):
        k_act, k_env = jax.random.split(key)
        return k_act, jax.random.split(k_env, n_envs)

    info, _, reward = scan_episodes(env, env_params, act_fn, hidden_dim, jax.random.split(k_reset, n_envs),
                                    jax.random.split(k_run, n_steps), keys_of)
    return {"return": float(reward.mean(-1).sum(0).mean()), "tracking_error": float(info["tracking_error"].mean()),
            "collision_rate": float(info["collision"].mean()), "lost_rate": float(info["lost"].mean())}
