"""Where a policy's tracking error comes from: the approach and first fixes (steps before
`SCORED_FROM`, where bench/tracking_floor.py does not score) against the steady orbit, and the steady
error by the distance of each target's nearest agent (the floors' geometry), beside the floor.

    python bench/error_phases.py --config 3v3 --policies circle,info [--episodes 100] [--seed 0]
        [--world surrogate|mjx] [--out phases.json]

Every policy runs the same episodes (paired seeds). Prints one table per config: mean error over
the whole episode, the approach, the steady phase, the steady phase's median episode, the mean
nearest distance, and the steady error in bins of that distance; then a second: the steady error by
steps since the target's last turn began (read off its path): the straight legs, where a policy's
geometry helps most, against the steps after a turn (bench/tracking_floor.py splits its floors alike).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from bench.tracking_floor import SCORED_FROM, SINCE_TURN, count_since
from eval import policies
from eval.configs import get_config
from eval.runner import load_worlds, make_env, rollout
from sim import atomic, cli

BINS = (0.0, 40.0, 60.0, 80.0, 100.0, 140.0, np.inf)  # m: the nearest agent's distance
TURNING = 0.05  # rad: a heading change over a step above this is a turn (the smallest is ~0.2)


def steps_since_turn(paths: np.ndarray) -> np.ndarray:
    """Steps since each target's last turn began [S, N, T] from its positions at each step's start
    [S, N, T, 2]: 0 in a step whose heading differs from the step before's by more than `TURNING`
    and the one before did not (a one-step rudder turns the vehicle over its step and the next), and
    a large count before the first turn; the last step, whose end is not known, continues the count."""
    d = np.diff(paths, axis=0)  # [S-1, N, T, 2]: over each step
    heading = np.arctan2(d[..., 1], d[..., 0])
    change = np.abs(np.angle(np.exp(1j * np.diff(heading, axis=0))))  # [S-2]: step k+1 against step k
    turning = np.zeros(paths.shape[:-1], bool)
    turning[1:-1] = change > TURNING
    return count_since(turning)


def phases(infos, positions) -> dict:
    """The split of one rollout's per-step infos [S, N, T], given the vehicles' positions at each
    step's start [S, N, A + T, 3] (the targets last)."""
    err, near = np.asarray(infos["tracking_error"]), np.asarray(infos["nearest_distance"])
    steady, d = err[SCORED_FROM:].ravel(), near[SCORED_FROM:].ravel()
    since = np.minimum(steps_since_turn(np.asarray(positions)[:, :, -err.shape[-1]:, :2]), SINCE_TURN)
    since = since[SCORED_FROM:].ravel()
    by_turn = [{"steps": s, "share": float((since == s).mean()),
                "error_m": float(steady[since == s].mean()) if (since == s).any() else None}
               for s in range(SINCE_TURN + 1)]
    by_distance = []
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        inside = (d >= lo) & (d < hi)
        by_distance.append({"from_m": lo, "to_m": None if np.isinf(hi) else hi, "share": float(inside.mean()),
                            "error_m": float(steady[inside].mean()) if inside.any() else None})
    return {"error_m": float(err.mean()), "approach_m": float(err[:SCORED_FROM].mean()),
            "steady_m": float(steady.mean()),
            "steady_episode_median_m": float(np.median(err[SCORED_FROM:].mean(axis=(0, 2)))),
            "nearest_m": float(near[SCORED_FROM:].mean()), "by_distance": by_distance, "by_turn": by_turn,
            "p_collision": float(100.0 * np.asarray(infos["collision"]).any(axis=0).mean()),
            "p_lose_target": float(100.0 * np.asarray(infos["lost"])[-1].mean())}


def main(argv=None) -> list:
    ap = cli.ArgumentParser(prog="python bench/error_phases.py", description=__doc__.split("\n")[0])
    ap.add_argument("--config", default="3v3", help="scenario (default 3v3)")
    ap.add_argument("--policies", default="circle,info", help="comma-separated --policy values (default circle,info)")
    ap.add_argument("--episodes", type=cli.positive_int, default=100, help="episodes per policy (default 100)")
    ap.add_argument("--seed", type=int, default=0, help="eval seed (default 0)")
    ap.add_argument("--world", default="surrogate", choices=("surrogate", "mjx"), help="world (default surrogate)")
    ap.add_argument("--out", help="also write the records as JSON here")
    args = ap.parse_args(argv)
    try:
        cfg = get_config(args.config)
        dynamics = load_worlds((args.world,))[args.world]
        actors = [policies.load(p, args.config) for p in args.policies.split(",")]
    except (ValueError, policies.PolicyError) as e:
        ap.error(str(e))
    records = []
    for actor in actors:
        env, params = make_env(actor.on(cfg), dynamics)
        t0 = time.perf_counter()
        infos, positions, _ = rollout(env, params, actor, args.episodes, cfg.steps, args.seed)
        records.append({"config": args.config, "policy": actor.name, "world": args.world, "episodes": args.episodes,
                        "seed": args.seed, "wall_s": round(time.perf_counter() - t0, 1),
                        **phases(infos, positions)})
    print(f"\n{args.config}, {args.world}, {args.episodes} episodes, seed {args.seed} (steady: steps {SCORED_FROM}+)")
    print("| policy | error m | approach | steady | steady, median episode | nearest m | "
          + " | ".join(f"{b['from_m']:.0f}-{b['to_m']:.0f} m" if b["to_m"] else f">{b['from_m']:.0f} m"
                       for b in records[0]["by_distance"]) + " |")
    print("|" + " --- |" * (6 + len(BINS) - 1))
    for r in records:
        cells = [f"{b['error_m']:.2f} ({100 * b['share']:.0f} %)" if b["error_m"] is not None else "-"
                 for b in r["by_distance"]]
        print(f"| {r['policy']} | {r['error_m']:.2f} | {r['approach_m']:.2f} | {r['steady_m']:.2f} | "
              f"{r['steady_episode_median_m']:.2f} | {r['nearest_m']:.1f} | " + " | ".join(cells) + " |")
    print("\nsteady error m by steps since the target's last turn began (share of steps)")
    print("| policy | " + " | ".join(f"{b['steps']}" + ("+" if b["steps"] == SINCE_TURN else "")
                                     for b in records[0]["by_turn"]) + " |")
    print("|" + " --- |" * (1 + SINCE_TURN + 1))
    for r in records:
        print(f"| {r['policy']} | " + " | ".join(f"{b['error_m']:.2f} ({100 * b['share']:.0f} %)"
                                                 if b["error_m"] is not None else "-" for b in r["by_turn"]) + " |")
    if args.out:
        atomic.write_json(args.out, records)
    return records


if __name__ == "__main__":
    main()
