"""How often the circle baseline's agents collide just after the spawn, over many fresh spawns.

Many of the circle's collisions begin in the first steps (BENCHMARKS.md "Session 9"): an agent
knows its mates' positions from the spawn but not their headings until a second fix. The eval's 50
episodes hold a few such spawns at most, so a change to the keep-clear planner is judged here on
many more: `--episodes` fresh spawns of `--seed` (not the eval's seed 0, to keep the eval's
episodes out of the tuning), each run for the first `--steps` steps, in one world.

    python bench/spawn_collisions.py [--config 5v5] [--world surrogate] [--episodes 1000]
                                     [--steps 6] [--seed 7] [--particles 500] [--out F]

Prints P(collision) with its standard error and the step of each first contact. The filter's
particle count only moves the orbit preference (the target estimates) and is kept small.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from eval.baselines import HIDDEN_DIM, circle_act  # noqa: E402
from eval.configs import CONFIGS, get_team_config  # noqa: E402
from eval.gazebo_like import WORLDS, agent_speed, heading_gain, make_dynamics  # noqa: E402
from eval.runner import make_env, rollout  # noqa: E402
from rl import atomic  # noqa: E402


def spawn_collisions(config: str, world: str, episodes: int, steps: int, seed: int, particles: int) -> dict:
    """P(collision) (%) over the first `steps` steps of `episodes` fresh spawns, and the first
    contact steps."""
    cfg = CONFIGS[config]
    env, params = make_env(cfg, make_dynamics(world), n_particles=particles)
    t0 = time.perf_counter()
    infos, _, _ = rollout(env, params, circle_act(heading_gain(), agent_speed()), HIDDEN_DIM, episodes, steps, seed)
    collided = np.asarray(infos["collision"])  # [S, N]
    hit = collided.any(axis=0)
    p = float(hit.mean())
    return dict(config=config, world=world, episodes=episodes, steps=steps, seed=seed, particles=particles,
                p_collision=100 * p, p_collision_se=100 * np.sqrt(p * (1 - p) / episodes),
                first_contact_steps=np.bincount(collided[:, hit].argmax(axis=0), minlength=steps).tolist(),
                colliding_episodes=[int(e) for e in np.flatnonzero(hit)], wall_s=time.perf_counter() - t0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="5v5", help="an eval config with teammates")
    ap.add_argument("--world", default="surrogate", choices=WORLDS, help="which world")
    ap.add_argument("--episodes", type=int, default=1000, help="fresh spawns")
    ap.add_argument("--steps", type=int, default=6, help="steps run from each spawn")
    ap.add_argument("--seed", type=int, default=7, help="seed of the spawns (the eval's is 0)")
    ap.add_argument("--particles", type=int, default=500, help="particles per filter")
    ap.add_argument("--out", help="write the row as JSON here")
    args = ap.parse_args(argv)
    try:
        get_team_config(args.config)
    except ValueError as err:
        raise SystemExit(f"error: {err}") from None
    row = spawn_collisions(args.config, args.world, args.episodes, args.steps, args.seed, args.particles)
    print(f"{row['config']} {row['world']}: P(collision) {row['p_collision']:.2f} +- {row['p_collision_se']:.2f} % "
          f"({len(row['colliding_episodes'])} of {row['episodes']} spawns, {row['steps']} steps, seed {row['seed']}); "
          f"first contact by step {row['first_contact_steps']}; {row['wall_s']:.0f} s")
    if args.out:
        atomic.write_json(args.out, row)


if __name__ == "__main__":
    main()
