"""Run one acting function for whole episodes of the UTracking task in a given world, batched over
episodes, and reduce the per-step metrics to the Table II numbers.

The same seed gives the same spawns, target manoeuvres and sensor noise in every world (the task
draws them from the same keys), so the worlds differ only in how the vehicles move.

The episodes are split over every device (`rl.sharding`); their count is padded up to a multiple of
the device count with copies of the last episode's keys, which are dropped from the results, so any
count gives the same numbers on 1 or N devices.
"""
from __future__ import annotations

import sys
import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from eval.configs import EvalConfig
from rl import cli, sharding
from rl.episodes import scan_episodes, start_episodes, step_episodes
from rl.task import heading_models
from rl.task.scenarios import build, make_dynamics
from sim.scene import ModelError

# Per-episode probabilities from fewer episodes are flagged in the tables: with 19 episodes one
# event is already 5 points, the size of the paper's gaps between the worlds.
FEW_EPISODES = 20
# What a coefficients file or vehicle model that cannot be used raises (a non-finite or impossible
# number, a malformed file): the commands make it one line naming the file, exit status 2.
WORLD_ERRORS = (heading_models.HeadingModelsError, ModelError)


def make_env(cfg: EvalConfig, dynamics, n_particles: int | None = None):
    """(env, params) of an eval config in the world of `dynamics` (rl.task.scenarios.build)."""
    return build(cfg, dynamics, **cfg.task_fields(), **({} if n_particles is None else {"n_particles": n_particles}))


def load_worlds(worlds) -> dict:
    """The dynamics of each of `worlds`, built before anything runs, with the coefficients file
    read, so that a file that cannot be used fails now (WORLD_ERRORS), not minutes into a run."""
    heading_models.load()
    return {world: make_dynamics(world) for world in worlds}


def probability_mark(episodes: int) -> tuple[str, str | None]:
    """The mark of a table's per-episode probabilities and its footnote: '*' and why, below
    FEW_EPISODES episodes; else a blank and None."""
    if episodes >= FEW_EPISODES:
        return " ", None
    return "*", (f"* from {cli.count(episodes, 'episode')}, fewer than {FEW_EPISODES}: one episode can move it by "
                 f"{100 / episodes:.0f} points;\n  --episodes {FEW_EPISODES} or more for a probability to compare")


def seed_keys(seed: int):
    """(spawn key, run key) of an eval seed: episode i of `rollout` resets with
    `jax.random.split(spawn key, n_episodes)[i]` (also how bench/collision_floor.py finds its spawns)."""
    return jax.random.split(jax.random.PRNGKey(seed))


PROGRESS_CHUNKS = 20  # a progress bar's updates per episode (the episode runs in this many programs' calls)


def chunk_length(n_steps: int, chunks: int = PROGRESS_CHUNKS) -> int:
    """Steps per call of a rollout shown in about `chunks` parts: the largest divisor of n_steps
    up to n_steps / chunks (so one program serves every call), else n_steps / chunks rounded up
    (the remainder is one more, shorter program)."""
    target = max(1, -(-n_steps // chunks))
    best = max(d for d in range(1, target + 1) if n_steps % d == 0)
    return best if best * 2 > target else target


def rollout(env, params, act_fn, hidden_dim: int, n_episodes: int, n_steps: int, seed: int,
            mesh=None, progress: str | None = None, show_progress: bool = False):
    """(per-step infos [S, N, ...], the vehicles' positions at each step's start [S, N, V, 3],
    rewards [S, N, A]) as numpy arrays; the episodes run split over the devices of `mesh`
    (default `rl.sharding.env_mesh()`: all of them). With `progress` (its label), a progress bar
    of steps x episodes on stderr where it is a terminal (or `show_progress`): the steps then run
    in chunks (`chunk_length`) of the same keys, and the numbers are those of one whole scan."""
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

    batch = sharding.batch_sharding(mesh, 1)
    step_keys = jax.random.split(k_run, n_steps)
    if progress is None or not (show_progress or sys.stderr.isatty()):  # no one to show a bar to
        @partial(jax.jit, out_shardings=batch)
        def run(k_reset, xs):
            return scan_episodes(env, params, act_fn, hidden_dim, episode_keys(k_reset), xs, keys_of,
                                 mesh=mesh)

        out = sharding.to_host(run(k_reset, step_keys))
        return jax.tree.map(lambda x: x[:, :n_episodes], out)

    from tqdm import tqdm

    start = jax.jit(lambda k: start_episodes(env, params, hidden_dim, episode_keys(k), mesh=mesh))
    chunk = jax.jit(lambda carry, xs: step_episodes(env, params, act_fn, carry, xs, keys_of, mesh=mesh),
                    donate_argnums=0)
    length = chunk_length(n_steps)
    carry, parts = start(k_reset), []
    with tqdm(total=n_steps * n_episodes, desc=progress, unit=" env-steps", unit_scale=True,
              leave=False) as bar:
        for s in range(0, n_steps, length):
            xs = step_keys[s:s + length]
            carry, out = chunk(carry, xs)
            parts.append(jax.tree.map(lambda x: x[:, :n_episodes], sharding.to_host(out)))
            bar.update(len(xs) * n_episodes)
    return jax.tree.map(lambda *xs: np.concatenate(xs), *parts)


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


class Diverged(FloatingPointError):
    """A rollout went non-finite: where it first did (0-based episode and step) and in what."""

    def __init__(self, episode: int, step: int, what: str):
        self.episode, self.step, self.what = episode, step, what
        super().__init__(f"non-finite {what} in episode {episode} at step {step}; no metrics reported")


def check_finite(infos: dict, pos) -> None:
    """Raise `Diverged` at the first step (then episode) where the vehicles' positions or a float
    metric is NaN or inf. The agent-agent distance is +inf by design with one agent: not counted."""
    arrays = {"positions": np.asarray(pos)}
    arrays.update((k, np.asarray(v)) for k, v in infos.items()
                  if np.issubdtype(np.asarray(v).dtype, np.floating) and k != "min_agent_distance")
    first = None
    for name, a in arrays.items():
        bad = ~np.isfinite(a.reshape(a.shape[0], a.shape[1], -1)).all(axis=-1)  # [S, N]
        if bad.any():
            step = int(np.argmax(bad.any(axis=1)))
            here = (step, int(np.argmax(bad[step])), name)
            first = here if first is None or here[:2] < first[:2] else first
    if first is not None:
        raise Diverged(first[1], first[0], first[2])


def _finite_or_none(x) -> float | None:
    """JSON has no infinity: a single agent has no agent-agent distance."""
    return float(x) if np.isfinite(x) else None


def evaluate_world(cfg: EvalConfig, dynamics, act_fn, hidden_dim: int, n_episodes: int, seed: int,
                   n_particles: int | None = None, progress: str | None = None) -> tuple[dict, np.ndarray]:
    """(metrics with wall_s, positions [S, N, V, 3]) of `n_episodes` episodes in one world (with a
    progress bar labelled `progress`, see `rollout`)."""
    env, params = make_env(cfg, dynamics, n_particles)
    t0 = time.perf_counter()
    infos, pos, _ = rollout(env, params, act_fn, hidden_dim, n_episodes, cfg.steps, seed,
                            progress=progress)
    check_finite(infos, pos)
    metrics = summarise(infos)
    metrics["wall_s"] = time.perf_counter() - t0
    return metrics, np.asarray(pos)
