"""Run one acting function for whole episodes of the UTracking task in a given world, batched over
episodes, and reduce the per-step metrics to the Table II numbers.

The same seed gives the same spawns, target manoeuvres and sensor noise in every world (the task
draws them from the same keys), so the worlds differ only in how the vehicles move.
"""
from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from rl.task import TaskConfig, UTracking

from eval.configs import EvalConfig


def make_env(cfg: EvalConfig, dynamics, n_particles: int | None = None):
    task = TaskConfig(n_agents=cfg.n_agents, n_targets=cfg.n_targets,
                      **({} if n_particles is None else {"n_particles": n_particles}))
    env = UTracking(task, dynamics=dynamics)
    params = env.default_params(dyn_params=dynamics.default_params(), target_speed=cfg.target_speed,
                                horizon=cfg.steps, reward_kind=cfg.reward, follow_radius=cfg.follow_radius)
    return env, params


def scan_episodes(env, params, act_fn, hidden_dim: int, reset_keys, xs, keys_of, params_axis=None):
    """The episode loop (call it inside jit): reset len(reset_keys) envs, then one step per entry
    of `xs`, with `keys_of(x) -> (act key, env keys [N])`. `params_axis=0` gives every env its own
    TaskParams (a batched pytree), None shares one. Returns (infos, start positions, rewards), [S, N, ...]."""
    obs, state = jax.vmap(env.reset, in_axes=(0, params_axis))(reset_keys, params)
    hidden = jnp.zeros(obs.tokens.shape[:2] + (hidden_dim,))
    step_env = jax.vmap(env.step, in_axes=(0, 0, 0, params_axis))

    def step(carry, x):
        obs, state, hidden = carry
        k_act, k_env = keys_of(x)
        pos = jax.vmap(env.dynamics.kinematics)(state.dyn).pos
        action, hidden = act_fn(obs, hidden, k_act)
        obs, state, reward, done, info = step_env(k_env, state, action, params)
        return (obs, state, hidden), (info, pos, reward)

    _, out = jax.lax.scan(step, (obs, state, hidden), xs)
    return out


def rollout(env, params, act_fn, hidden_dim: int, n_episodes: int, n_steps: int, seed: int):
    """Per-step infos [S, N, ...] and the vehicles' positions at each step's start [S, N, V, 3]."""
    key = jax.random.PRNGKey(seed)
    k_reset, k_run = jax.random.split(key)

    def keys_of(key):
        k_act, k_env = jax.random.split(key)
        return k_act, jax.random.split(k_env, n_episodes)

    @jax.jit
    def run(k_reset, k_run):
        return scan_episodes(env, params, act_fn, hidden_dim, jax.random.split(k_reset, n_episodes),
                             jax.random.split(k_run, n_steps), keys_of)

    return run(k_reset, k_run)


def summarise(infos) -> dict:
    """Table II numbers from per-step infos [S, N, ...] (distances m, probabilities %)."""
    err = np.asarray(infos["tracking_error"])  # [S, N, T]
    per_episode = err.mean(axis=(0, 2))
    return {
        "tracking_error_mean": float(err.mean()),
        "tracking_error_std": float(per_episode.std()),
        "distance_nearest_mean": float(np.asarray(infos["nearest_distance"]).mean()),
        "distance_all_pairs_mean": float(np.asarray(infos["all_pairs_distance"]).mean()),
        "p_collision": float(100.0 * np.asarray(infos["collision"]).any(axis=0).mean()),
        "p_lose_target": float(100.0 * np.asarray(infos["lost"])[-1].mean()),
        "follow_rate": float(100.0 * np.asarray(infos["follow"]).mean()),
        "min_agent_distance": _finite_or_none(np.asarray(infos["min_agent_distance"]).min()),
    }


def _finite_or_none(x) -> float | None:
    """JSON has no infinity: a single agent has no agent-agent distance."""
    return float(x) if np.isfinite(x) else None


def evaluate_world(cfg: EvalConfig, dynamics, act_fn, hidden_dim: int, n_episodes: int, seed: int,
                   n_particles: int | None = None) -> tuple[dict, np.ndarray]:
    """(metrics with wall_s, positions [S, N, V, 3]) of `n_episodes` episodes in one world."""
    env, params = make_env(cfg, dynamics, n_particles)
    t0 = time.perf_counter()
    infos, pos, _ = rollout(env, params, act_fn, hidden_dim, n_episodes, cfg.steps, seed)
    jax.block_until_ready(infos)
    metrics = summarise(infos)
    if not np.isfinite(np.asarray(pos)).all():
        raise FloatingPointError("the world produced NaN or inf positions; refusing to report metrics")
    metrics["wall_s"] = time.perf_counter() - t0
    return metrics, np.asarray(pos)
