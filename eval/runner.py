"""Run one acting function for whole episodes of the UTracking task in a given world, batched over
episodes, and reduce the per-step metrics to the Table II numbers.

The same seed gives the same spawns, target manoeuvres and sensor noise in every world (the task
draws them from the same keys), so the worlds differ only in how the vehicles move.

The episodes are split over every device (`rl.sharding`); their count is padded up to a multiple of
the device count with copies of the last episode's keys, which are dropped from the results, so any
count gives the same numbers on 1 or N devices.
"""
from __future__ import annotations

import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from eval.configs import EvalConfig
from rl import sharding
from rl.task import TaskConfig, UTracking


def make_env(cfg: EvalConfig, dynamics, n_particles: int | None = None):
    task = TaskConfig(n_agents=cfg.n_agents, n_targets=cfg.n_targets, target_view=cfg.target_view,
                      pf_lost_pings=cfg.lost_pings, pf_estimate=cfg.estimate, pf_motion=cfg.motion,
                      **({} if n_particles is None else {"n_particles": n_particles}))
    env = UTracking(task, dynamics=dynamics)
    params = env.default_params(dyn_params=dynamics.default_params(), target_speed=cfg.target_speed,
                                horizon=cfg.steps, reward_kind=cfg.reward, follow_radius=cfg.follow_radius)
    return env, params


def scan_episodes(env, params, act_fn, hidden_dim: int, reset_keys, xs, keys_of, params_axis=None,
                  mesh=None):
    """The episode loop (call it inside jit): reset len(reset_keys) envs, then one step per entry
    of `xs`, with `keys_of(x) -> (act key, env keys [N])`. `params_axis=0` gives every env its own
    TaskParams (a batched pytree), None shares one. With a `mesh` (`rl.sharding.env_mesh`), the
    envs are kept split over its devices. Returns (infos, start positions, rewards), [S, N, ...]."""
    def shard(tree, axis=0):
        return sharding.constrain_batch(tree, mesh, axis)

    obs, state = jax.vmap(env.reset, in_axes=(0, params_axis))(shard(reset_keys), params)
    hidden = jnp.zeros(obs.tokens.shape[:2] + (hidden_dim,))
    step_env = jax.vmap(env.step, in_axes=(0, 0, 0, params_axis))

    def step(carry, x):
        obs, state, hidden = shard(carry)
        k_act, k_env = keys_of(x)
        pos = jax.vmap(env.dynamics.kinematics)(state.dyn).pos
        action, hidden = act_fn(obs, hidden, k_act)
        obs, state, reward, done, info = step_env(shard(k_env), state, action, params)
        return shard((obs, state, hidden)), (info, pos, reward)

    _, out = jax.lax.scan(step, shard((obs, state, hidden)), xs)
    return shard(out, axis=1)


def seed_keys(seed: int):
    """(spawn key, run key) of an eval seed: episode i of `rollout` resets with
    `jax.random.split(spawn key, n_episodes)[i]` (also how bench/collision_floor.py finds its spawns)."""
    return jax.random.split(jax.random.PRNGKey(seed))


def rollout(env, params, act_fn, hidden_dim: int, n_episodes: int, n_steps: int, seed: int,
            mesh=None):
    """(per-step infos [S, N, ...], the vehicles' positions at each step's start [S, N, V, 3],
    rewards [S, N, A]) as numpy arrays; the episodes run split over the devices of `mesh`
    (default `rl.sharding.env_mesh()`: all of them)."""
    mesh = sharding.env_mesh() if mesh is None else mesh
    n_run = sharding.padded_size(n_episodes, mesh)
    k_reset, k_run = seed_keys(seed)

    def episode_keys(key):
        """n_episodes keys, then copies of the last up to n_run: the same keys for every device count."""
        keys = jax.random.split(key, n_episodes)
        return jnp.concatenate([keys, jnp.repeat(keys[-1:], n_run - n_episodes, axis=0)])

    def keys_of(key):
        k_act, k_env = jax.random.split(key)
        return k_act, episode_keys(k_env)

    @partial(jax.jit, out_shardings=sharding.batch_sharding(mesh, 1))
    def run(k_reset, k_run):
        return scan_episodes(env, params, act_fn, hidden_dim, episode_keys(k_reset),
                             jax.random.split(k_run, n_steps), keys_of, mesh=mesh)

    out = sharding.to_host(run(k_reset, k_run))
    return jax.tree.map(lambda x: x[:, :n_episodes], out)


def summarise(infos) -> dict:
    """Table II numbers from per-step infos [S, N, ...] (distances m, probabilities %)."""
    err = np.asarray(infos["tracking_error"])  # [S, N, T]
    per_episode = err.mean(axis=(0, 2))
    return {
        "tracking_error_mean": float(err.mean()),
        "tracking_error_std": float(per_episode.std()),
        # one diverged episode moves the mean by metres: the list lets a reader see it
        "tracking_error_per_episode": [round(float(e), 3) for e in per_episode],
        "distance_nearest_mean": float(np.asarray(infos["nearest_distance"]).mean()),
        "distance_all_pairs_mean": float(np.asarray(infos["all_pairs_distance"]).mean()),
        "p_collision": float(100.0 * np.asarray(infos["collision"]).any(axis=0).mean()),
        "p_lose_target": float(100.0 * np.asarray(infos["lost"])[-1].mean()),
        # the same event at every step, not only the last: one sample per episode and target leaves
        # P(lose) a few points of binomial noise at 50 episodes; this is its low-variance companion
        # (the first steps, the filter's convergence from the spawn, included)
        "p_lose_step": float(100.0 * np.asarray(infos["lost"]).mean()),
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
    metrics = summarise(infos)
    if not np.isfinite(np.asarray(pos)).all():
        raise FloatingPointError("the world produced NaN or inf positions; refusing to report metrics")
    metrics["wall_s"] = time.perf_counter() - t0
    return metrics, np.asarray(pos)
