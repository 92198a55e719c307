"""How often the circle baseline's agents collide, over many fresh spawns, at a given keep-clear margin.

Many of the circle's collisions began in the first steps (BENCHMARKS.md), when an
agent knew its mates' positions from the spawn but not their headings (they are broadcast now).
The eval's 50 episodes hold a few such spawns at most, so a change to the keep-clear planner is
judged here on many more: `--episodes` fresh spawns of `--seed` (not the eval's seed 0, to keep the
eval's episodes out of the tuning), each run for the first `--steps` steps (the config's whole
episode with `--steps 0`), in one world, once per `--margins` value (the circle's keep-clear
margin, m; default its own).

    python bench/spawn_collisions.py [--config 5v5] [--world surrogate] [--episodes 1000]
                                     [--steps 6] [--seed 7] [--particles 500] [--margins M ...]
                                     [--out F]

Prints, per margin, P(collision) with its standard error, the first contacts (episode, step, the
pair that met) and, for whole episodes, the tracking error and P(lose) (a wider margin must not
push agents off their targets). The filter's particle count only moves the orbit preference (the
target estimates) and is kept small.
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from eval.configs import get_config, get_team_config
from eval.runner import make_env, rollout, summarise
from rl.baselines import CIRCLE, HIDDEN_DIM, agent_speed, circle_act, heading_gain
from rl.task.actor import Actor
from rl.task.scenarios import WORLDS, make_dynamics
from sim import atomic


def spawn_collisions(config: str, world: str, episodes: int, steps: int, seed: int, particles: int,
                     margin: float = CIRCLE.margin) -> dict:
    """P(collision) (%) over the first `steps` steps of `episodes` fresh spawns, the first
    contacts, and the tracking metrics of those steps, with the circle keeping `margin` m clear."""
    cfg = get_config(config)
    env, params = make_env(cfg, make_dynamics(world), n_particles=particles)
    rule = dataclasses.replace(CIRCLE, margin=margin)
    actor = Actor(circle_act(heading_gain(), agent_speed(), rule), HIDDEN_DIM, f"circle, {margin:g} m clear", "all")
    t0 = time.perf_counter()
    infos, pos, _ = rollout(env, params, actor, episodes, steps, seed)
    tracking = summarise(infos)
    collided = np.asarray(infos["collision"])  # [S, N]
    hit = collided.any(axis=0)
    p = float(hit.mean())
    first = collided[:, hit].argmax(axis=0)
    agent_pos = np.asarray(pos)[:, :, :cfg.n_agents]  # [S, N, A, 3]
    return dict(config=config, world=world, episodes=episodes, steps=steps, seed=seed, particles=particles,
                margin=margin,
                tracking_error_mean=tracking["tracking_error_mean"],
                tracking_error_std=tracking["tracking_error_std"], p_lose_target=tracking["p_lose_target"],
                p_lose_step=tracking["p_lose_step"], p_collision=100 * p,
                p_collision_se=100 * np.sqrt(p * (1 - p) / episodes),
                first_contact_steps=np.bincount(first, minlength=steps).tolist(),
                colliding_episodes=[int(e) for e in np.flatnonzero(hit)],
                contacts=[dict(episode=int(e), step=int(s), pair=contact_pair(agent_pos[:, e], s))
                          for e, s in zip(np.flatnonzero(hit), first)],
                wall_s=time.perf_counter() - t0)


def contact_pair(agent_pos, step):
    """The pair of agents (i, j) closest at either end of `step` (positions at each step's start,
    [S, A, 3]): which pair met, where the trace only says that some pair did."""
    ends = agent_pos[step:step + 2, :, None, :2] - agent_pos[step:step + 2, None, :, :2]
    gap = np.linalg.norm(ends, axis=-1).min(axis=0) + np.diag(np.full(agent_pos.shape[1], np.inf))
    i, j = np.unravel_index(np.argmin(gap), gap.shape)
    return [int(min(i, j)), int(max(i, j))]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="5v5", help="an eval config with teammates")
    ap.add_argument("--world", default="surrogate", choices=WORLDS, help="which world")
    ap.add_argument("--episodes", type=int, default=1000, help="fresh spawns")
    ap.add_argument("--steps", type=int, default=6, help="steps run from each spawn (0: the config's whole episode)")
    ap.add_argument("--seed", type=int, default=7, help="seed of the spawns (the eval's is 0)")
    ap.add_argument("--particles", type=int, default=500, help="particles per filter")
    ap.add_argument("--margins", type=float, nargs="+", default=[CIRCLE.margin],
                    help="the circle's keep-clear margins to run, m (one row each)")
    ap.add_argument("--out", help="write the rows as JSON here")
    args = ap.parse_args(argv)
    try:
        cfg = get_team_config(args.config)
    except ValueError as err:
        raise SystemExit(f"error: {err}") from None
    if min(args.margins) <= 0:
        raise SystemExit(f"error: a keep-clear margin must be positive, got {min(args.margins)}")
    steps = args.steps or cfg.steps
    rows = []
    for margin in args.margins:
        row = spawn_collisions(args.config, args.world, args.episodes, steps, args.seed, args.particles, margin)
        rows.append(row)
        print(f"{row['config']} {row['world']}, margin {margin:g} m: "
              f"P(collision) {row['p_collision']:.2f} +- "
              f"{row['p_collision_se']:.2f} % ({len(row['colliding_episodes'])} of {row['episodes']} spawns, "
              f"{row['steps']} steps, seed {row['seed']}); tracking error {row['tracking_error_mean']:.2f} +- "
              f"{row['tracking_error_std']:.2f} m, P(lose) {row['p_lose_target']:.2f} %, lost/step "
              f"{row['p_lose_step']:.2f} %; {row['wall_s']:.0f} s")
        print("  first contacts (episode: step, pair):",
              ", ".join(f"{c['episode']}: {c['step']} {tuple(c['pair'])}" for c in row["contacts"]))
        if args.out:
            atomic.write_json(args.out, rows)


if __name__ == "__main__":
    main()
