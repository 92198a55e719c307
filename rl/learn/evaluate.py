"""Evaluate an actor (rl.task.actor.Actor) on the task for one episode of every env: mean return,
tracking error (system error, every step and target), collision and lost rates.
"""
from __future__ import annotations

import jax

from rl.learn.episodes import scan_episodes


def evaluate(env, env_params, actor, n_envs: int, n_steps: int, key) -> dict:
    """Run `n_steps` steps (one episode: pass the horizon) of `n_envs` fresh envs, on the one
    episode loop (rl.learn.episodes)."""
    k_reset, k_run = jax.random.split(key)

    def keys_of(key):
        k_act, k_env = jax.random.split(key)
        return k_act, jax.random.split(k_env, n_envs)

    info, _, reward = scan_episodes(env, env_params, actor, jax.random.split(k_reset, n_envs),
                                    jax.random.split(k_run, n_steps), keys_of)
    return {"return": float(reward.mean(-1).sum(0).mean()), "tracking_error": float(info["tracking_error"].mean()),
            "collision_rate": float(info["collision"].mean()), "lost_rate": float(info["lost"].mean())}
