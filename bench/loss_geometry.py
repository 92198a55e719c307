"""Where a 1v1 policy loses its target: the eval's episodes, the error by distance and bearing.

    python bench/loss_geometry.py [--config 1v1fast] [--policy PATH] [--world surrogate|mjx]
                                  [--episodes 50] [--seed 0] [--out FILE.json]

Runs the eval's own rollout (eval.runner, the same episodes as `python -m eval.gazebo_like` with
the same seed) and prints the Table II numbers, the share of steps whose target is lost (the task's
metric: error over 50 m) and how long those excursions last, then the error (steps 20+) by the agent's
distance to the target and by its bearing from the target's course (0: ahead, 180: behind).
BENCHMARKS.md, "Learned policies and curriculum" (its 1v1fast part) and "Tracker" have the 1v1fast results.
"""
from __future__ import annotations

import argparse

import numpy as np

from bench.tracking_floor import SCORED_FROM  # the filter's convergence is left out, as there
from eval import policies, runner
from eval.configs import add_filter_args, filter_settings, get_config, with_filter_args
from rl.task.scenarios import make_dynamics
from sim import atomic

DISTANCE_BINS = (0, 80, 120, 160, 200, 500)  # m
BEARING_BINS = (0, 60, 120, 180)  # degrees either side of the target's course


def excursions(lost: np.ndarray) -> list[int]:
    """Lengths of the runs of lost steps, per episode column of lost [S, N]."""
    runs = []
    for column in lost.T:
        length = 0
        for flag in column:
            if flag:
                length += 1
            elif length:
                runs.append(length)
                length = 0
        if length:
            runs.append(length)
    return runs


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", default="1v1fast", help="a one-agent, one-target eval config")
    ap.add_argument("--policy", help="checkpoint path or baseline (default: the config's shipped policy)")
    ap.add_argument("--world", default="surrogate", choices=("surrogate", "mjx"), help="which world")
    ap.add_argument("--episodes", type=int, default=50, help="episodes")
    ap.add_argument("--seed", type=int, default=0, help="eval seed")
    ap.add_argument("--out", help="also write the numbers here (JSON)")
    add_filter_args(ap)
    args = ap.parse_args(argv)

    actor = policies.load(args.policy, args.config)
    cfg = with_filter_args(actor.on(get_config(args.config)), args)
    if (cfg.n_agents, cfg.n_targets) != (1, 1):
        raise ValueError(f"{args.config} has {cfg.n_agents} agents and {cfg.n_targets} targets; "
                         "this benchmark reads one agent's geometry to one target (1v1slow, 1v1fast)")
    name = actor.name
    env, params = runner.make_env(cfg, make_dynamics(args.world))
    infos, pos, _ = runner.rollout(env, params, actor, args.episodes, cfg.steps, args.seed)
    err = np.asarray(infos["tracking_error"])[:, :, 0]  # [S, N]
    lost = np.asarray(infos["lost"])[:, :, 0]  # the task's own lost-target metric
    summary = runner.summarise(infos)

    agent, target = np.asarray(pos)[:, :, 0, :2], np.asarray(pos)[:, :, 1, :2]
    course = np.diff(target, axis=0)  # the target's motion over each step
    rel = (agent - target)[:-1]
    bearing = np.degrees(np.abs(np.angle(np.exp(1j * (np.arctan2(rel[..., 1], rel[..., 0])
                                                     - np.arctan2(course[..., 1], course[..., 0]))))))
    distance = np.linalg.norm(rel, axis=-1)[SCORED_FROM:]
    bearing, scored = bearing[SCORED_FROM:], err[:-1][SCORED_FROM:]
    scored_lost = lost[:-1][SCORED_FROM:]

    def table(values, bins):
        rows = []
        for lo, hi in zip(bins[:-1], bins[1:]):
            sel = (values >= lo) & (values < hi)
            if sel.any():
                rows.append({"from": lo, "to": hi, "share": float(sel.mean()),
                             "error_m": float(scored[sel].mean()), "lost": float(scored_lost[sel].mean()),
                             "distance_m": float(distance[sel].mean())})
        return rows

    runs = excursions(lost[SCORED_FROM:])
    result = {"config": args.config, "policy": name, "world": args.world, "episodes": args.episodes,
              "seed": args.seed, **filter_settings(cfg), "summary": summary,
              "lost_steps_scored": float(lost[SCORED_FROM:].mean()),
              "excursions": len(runs), "excursion_mean_steps": float(np.mean(runs)) if runs else 0.0,
              "by_distance": table(distance, DISTANCE_BINS), "by_bearing": table(bearing, BEARING_BINS)}

    print(f"{args.config}, {name}, {args.world}, {args.episodes} episodes (seed {args.seed}): "
          f"error {summary['tracking_error_mean']:.2f} ± {summary['tracking_error_std']:.2f} m, "
          f"P(lose) {summary['p_lose_target']:.1f} %, lost/step {summary['p_lose_step']:.1f} %, "
          f"distance {summary['distance_nearest_mean']:.1f} m")
    print(f"steps {SCORED_FROM}+: {100 * result['lost_steps_scored']:.1f} % lost, in {len(runs)} excursions "
          f"of {result['excursion_mean_steps']:.1f} steps on average")
    for key, unit in (("by_distance", "m"), ("by_bearing", "deg")):
        print(f"{key.replace('_', ' ')} ({unit}) | share | error m | lost | mean distance m")
        for row in result[key]:
            print(f"  {row['from']:>4}-{row['to']:<4} | {100 * row['share']:5.1f} % | {row['error_m']:6.2f} "
                  f"| {100 * row['lost']:5.1f} % | {row['distance_m']:6.1f}")
    if args.out:
        atomic.write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
