"""Run one actor (rl.task.actor.Actor) for whole episodes of the UTracking task in a given world, batched over
episodes, and reduce the per-step metrics to the Table II numbers.

The same seed gives the same spawns, target manoeuvres and sensor noise in every world (the task
draws them from the same keys), so the worlds differ only in how the vehicles move.

The episodes are split over every device (`rl.learn.sharding`); their count is padded up to a multiple of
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
from rl.learn import sharding
from rl.learn.episodes import episode_step, start_episodes
from rl.task import heading_models
from rl.task.scenarios import make, make_dynamics
from sim import cli
from sim.scene import ModelError

# Per-episode probabilities from fewer episodes are flagged in the tables: with 19 episodes one
# event is already 5 points, the size of the paper's gaps between the worlds.
FEW_EPISODES = 20
# What a coefficients file or vehicle model that cannot be used raises (a non-finite or impossible
# number, a malformed file): the commands make it one line naming the file, exit status 2.
WORLD_ERRORS = (heading_models.HeadingModelsError, ModelError)


def make_env(cfg: EvalConfig, dynamics, n_particles: int | None = None):
    """(env, params) of an eval config in the world of `dynamics` (rl.task.scenarios.make)."""
    return make(cfg, dynamics, **cfg.task_fields(), **({} if n_particles is None else {"n_particles": n_particles}))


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
    up to n_steps / chunks (equal parts), else n_steps / chunks rounded up (a shorter last part)."""
    target = max(1, -(-n_steps // chunks))
    best = max(d for d in range(1, target + 1) if n_steps % d == 0)
    return best if best * 2 > target else target


def live_leaves(step, carry, x) -> list[bool]:
    """Which leaves of the carry of a loop of `step(carry, x) -> (carry, outputs)` its outputs depend
    on, after any number of steps (the rest is written by the loop and never read: MJX keeps much
    of its data so); all of them where JAX's dead-code pass cannot be reached."""
    try:
        from jax._src.interpreters.partial_eval import dce_jaxpr
    except ImportError:
        return [True] * len(jax.tree.leaves(carry))
    jaxpr = jax.make_jaxpr(step)(carry, x).jaxpr
    n = len(jax.tree.leaves(carry))
    live = [False] * n
    while True:  # outputs, then what the carry they read was made of, to a fixed point
        _, used = dce_jaxpr(jaxpr, live + [True] * (len(jaxpr.outvars) - n))
        grown = [a or b for a, b in zip(live, used[:n])]
        if grown == live:
            return live
        live = grown


def rollout(env, params, actor, n_episodes: int, n_steps: int, seed: int,
            mesh=None, progress: str | None = None, show_progress: bool = False):
    """(per-step infos [S, N, ...], the vehicles' positions at each step's start [S, N, V, 3],
    rewards [S, N, A]) as numpy arrays; the episodes run split over the devices of `mesh`
    (default `rl.learn.sharding.env_mesh()`: all of them). With `progress` (its label), a progress bar
    of steps x episodes on stderr where it is a terminal (or `show_progress`): the same program then
    runs the steps in parts (`chunk_length`), so the numbers are the same with a bar or without."""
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

    step_keys = jax.random.split(k_run, n_steps)
    start = partial(start_episodes, env, params, actor, mesh=mesh)
    step = episode_step(env, params, actor, keys_of, mesh=mesh)

    # One program for the whole rollout and for each part of it behind a progress bar: steps lo..hi-1
    # into the loop's state (the envs, reset where lo is 0, and every step's outputs [S, N, ...]).
    # A whole scan and a scan that hands its envs on to the next call compile to different loops
    # (the first drops the state its outputs do not need, and XLA fuses the rest otherwise), whose
    # last bits differ; MJX physics and the filter grow them into metres of tracking error (5v5:
    # 17.0 / 15.0 m with a bar, 16.1 / 15.1 m without). A bound of the loop given at run time
    # keeps it one compiled program, and one entry of the persistent cache.
    def hand_on(carry):
        """`carry` with the leaves no later step reads made zeros: XLA then drops them from the loop
        and from the reset, as it does from a scan whose envs are not an output (on 5v5 MJX, an
        eighth of the compiled program, and its run time back to the old whole scan's)."""
        leaves, tree = jax.tree.flatten(carry)
        return tree.unflatten([x if keep else jnp.zeros_like(x) for x, keep in zip(leaves, live)])

    def run(state, k_reset, xs, lo, hi):
        carry, out = state
        carry = jax.lax.cond(lo == 0, lambda _: hand_on(start(episode_keys(k_reset))), lambda c: c, carry)

        def body(i, state):
            carry, out = state
            carry, outputs = step(carry, xs[i])
            return carry, jax.tree.map(lambda o, x: jax.lax.dynamic_update_index_in_dim(o, x, i, 0), out, outputs)

        carry, out = jax.lax.fori_loop(lo, hi, body, (carry, sharding.constrain_batch(out, mesh, 1)))
        return hand_on(carry), out

    carry_shape = jax.eval_shape(lambda k: start(episode_keys(k)), k_reset)
    out_shape = jax.eval_shape(step, carry_shape, step_keys[0])[1]
    live = live_leaves(step, carry_shape, step_keys[0])
    shardings = (sharding.batch_sharding(mesh, 0), sharding.batch_sharding(mesh, 1))
    empty = jax.jit(lambda: (jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), carry_shape),
                             jax.tree.map(lambda x: jnp.zeros((n_steps,) + x.shape, x.dtype), out_shape)),
                    out_shardings=shardings)
    run = jax.jit(run, donate_argnums=0, out_shardings=shardings)
    state = empty()
    if progress is None or not (show_progress or sys.stderr.isatty()):  # no one to show a bar to
        state = run(state, k_reset, step_keys, np.int32(0), np.int32(n_steps))
    else:
        from tqdm import tqdm

        length = chunk_length(n_steps)
        with tqdm(total=n_steps * n_episodes, desc=progress, unit=" env-steps", unit_scale=True,
                  leave=False) as bar:
            for lo in range(0, n_steps, length):
                hi = min(lo + length, n_steps)
                state = jax.block_until_ready(run(state, k_reset, step_keys, np.int32(lo), np.int32(hi)))
                bar.update((hi - lo) * n_episodes)
    return jax.tree.map(lambda x: x[:, :n_episodes], sharding.to_host(state[1]))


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


def evaluate_world(cfg: EvalConfig, dynamics, actor, n_episodes: int, seed: int,
                   n_particles: int | None = None, progress: str | None = None) -> tuple[dict, np.ndarray]:
    """(metrics with wall_s, positions [S, N, V, 3]) of `n_episodes` episodes in one world (with a
    progress bar labelled `progress`, see `rollout`)."""
    env, params = make_env(cfg, dynamics, n_particles)
    t0 = time.perf_counter()
    infos, pos, _ = rollout(env, params, actor, n_episodes, cfg.steps, seed,
                            progress=progress)
    check_finite(infos, pos)
    metrics = summarise(infos)
    metrics["wall_s"] = time.perf_counter() - t0
    return metrics, np.asarray(pos)
