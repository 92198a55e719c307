"""One episode flown by several policies on the same spawn, seen from above, side by side (the
picture of docs/planners_<config>.png):

    python scripts/plot_planners.py [--config 3v3] [--policies circle,info,policies/fleet.msgpack]
        [--world surrogate] [--seed 0] [--steps 120] [--out docs/planners_3v3.png]

Each panel is one policy on episode 0 of the eval seed (same spawn, target motion and noise), its
title the policy's mean tracking error over the shown steps.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np

from eval import policies
from eval.configs import get_config
from eval.plot import trajectories_png
from eval.runner import load_worlds, make_env, rollout
from sim import cli


def main(argv=None) -> None:
    ap = cli.ArgumentParser(prog="python scripts/plot_planners.py", description=__doc__.split("\n")[0])
    ap.add_argument("--config", default="3v3", help="scenario (default 3v3)")
    ap.add_argument("--policies", default="circle,info,policies/fleet.msgpack",
                    help="comma-separated --policy values (default circle,info,policies/fleet.msgpack)")
    ap.add_argument("--world", default="surrogate", choices=("surrogate", "mjx"), help="world (default surrogate)")
    ap.add_argument("--seed", type=int, default=0, help="eval seed (default 0)")
    ap.add_argument("--steps", type=cli.positive_int, default=120, help="steps shown (default 120)")
    ap.add_argument("--out", help="PNG path (default docs/planners_<config>.png)")
    args = ap.parse_args(argv)
    try:
        cfg = dataclasses.replace(get_config(args.config), steps=args.steps)
        dynamics = load_worlds((args.world,))[args.world]
        actors = [policies.load(p, args.config) for p in args.policies.split(",")]
    except (ValueError, policies.PolicyError) as e:
        ap.error(str(e))
    panels = {}
    for actor in actors:
        env, params = make_env(actor.on(cfg), dynamics)
        infos, pos, _ = rollout(env, params, actor, 1, cfg.steps, args.seed)
        err = float(np.asarray(infos["tracking_error"]).mean())
        panels[f"{actor.name}: {err:.1f} m"] = np.asarray(pos)[:, 0]
        print(f"{actor.name}: tracking error {err:.2f} m over {cfg.steps} steps", file=sys.stderr)
    out = args.out or f"docs/planners_{args.config}.png"
    trajectories_png(out, panels, cfg.n_agents,
                     f"{args.config}, {args.world}, seed {args.seed}, episode 0, {cfg.steps} steps (targets dashed)")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
