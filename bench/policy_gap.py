"""A policy beside the circle baseline on the same episodes: the tracking error's ratio and the
collision and lost-target rates' differences, per eval config and world.

    python bench/policy_gap.py --policy runs/imitate/checkpoint.msgpack [--configs 3v1,3v3,5v5]
        [--world surrogate] [--episodes 100] [--seeds 0] [--particles N] [--shield] [--out F.json]

Both run `eval.gazebo_like`'s episodes (`eval.runner.evaluate_world`: the same spawns, target
manoeuvres and sensor noise for the same seed), the policy greedy with the target view of its
checkpoint, the circle as the eval runs it (every target shown; the view changes only what the
agents see, not the episodes). The goals these rows are read against: rl.imitate's warm start within 10 %
of the circle's tracking error and 1 point of its P(collision); a fleet policy at 0.9 x and <= 2 %.
"""
from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from eval.configs import CONFIGS, get_config  # noqa: E402
from eval.gazebo_like import WORLDS, load_policy, make_dynamics, with_policy_view  # noqa: E402
from eval.runner import evaluate_world  # noqa: E402
from rl import atomic  # noqa: E402

METRICS = ("tracking_error_mean", "p_collision", "p_lose_target", "p_lose_step", "distance_nearest_mean")


def gap_row(config: str, world: str, policy: str, episodes: int, seed: int, particles: int | None,
            shield: bool) -> dict:
    """One config, world and seed: the policy's and the circle's metrics on the same episodes."""
    cfg = with_policy_view(get_config(config), policy, config)
    row = dict(config=config, world=world, episodes=episodes, seed=seed, particles=particles,
               policy=policy, shield=shield, target_view=cfg.target_view)
    for who, spec, view in (("policy", policy, cfg), ("circle", "circle", get_config(config))):
        act, hidden, _ = load_policy(spec, config, shield if who == "policy" else None)
        metrics, _ = evaluate_world(view, make_dynamics(world), act, hidden, episodes, seed, particles)
        row[who] = {k: metrics[k] for k in (*METRICS, "wall_s")}
    row["tracking_ratio"] = row["policy"]["tracking_error_mean"] / row["circle"]["tracking_error_mean"]
    row["collision_points"] = row["policy"]["p_collision"] - row["circle"]["p_collision"]
    row["lose_points"] = row["policy"]["p_lose_target"] - row["circle"]["p_lose_target"]
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", required=True, help="checkpoint of the policy")
    ap.add_argument("--configs", default="3v1,3v3,5v5", help=f"comma-separated, of {', '.join(CONFIGS)}")
    ap.add_argument("--world", default="surrogate", choices=WORLDS)
    ap.add_argument("--episodes", type=int, default=100, help="episodes per config and seed")
    ap.add_argument("--seeds", default="0", help="comma-separated eval seeds")
    ap.add_argument("--particles", type=int, help="particles per filter (default: the task's 5000)")
    ap.add_argument("--shield", action="store_true", help="the policy behind the keep-clear shield")
    ap.add_argument("--out", help="write the rows as JSON here")
    args = ap.parse_args(argv)
    configs = [c for c in args.configs.split(",") if c]
    bad = [c for c in configs if c not in CONFIGS]
    if bad:
        ap.error(f"unknown configs {bad}; valid: {', '.join(CONFIGS)}")
    if args.episodes < 1 or (args.particles is not None and args.particles < 1):
        ap.error("--episodes and --particles must be at least 1")
    if not os.path.isfile(args.policy):
        ap.error(f"policy file not found: {args.policy}")
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s]
    except ValueError:
        ap.error(f"--seeds takes comma-separated integers, got {args.seeds!r}")
    rows = []
    for config in configs:
        for seed in seeds:
            row = gap_row(config, args.world, args.policy, args.episodes, seed, args.particles, args.shield)
            rows.append(row)
            p, c = row["policy"], row["circle"]
            print(f"{config} {args.world} seed {seed}, {args.episodes} episodes: tracking {p['tracking_error_mean']:.2f} m "
                  f"against the circle's {c['tracking_error_mean']:.2f} ({row['tracking_ratio']:.3f} x); "
                  f"P(coll) {p['p_collision']:.1f} / {c['p_collision']:.1f} %; P(lose) {p['p_lose_target']:.1f} / "
                  f"{c['p_lose_target']:.1f} %; lost/step {p['p_lose_step']:.2f} / {c['p_lose_step']:.2f} %; "
                  f"{p['wall_s']:.0f} + {c['wall_s']:.0f} s", flush=True)
            if args.out:
                atomic.write_json(args.out, rows)


if __name__ == "__main__":
    main()
