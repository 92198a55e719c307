"""The sim-to-sim transfer study: the same policy, task and seeds on the fitted surrogate (JaxLrauv)
and on full MJX physics, side by side with the paper's Table II (JaxLrauv / Gazebo).

    python -m eval.gazebo_like --config 5v5 [--episodes N] [--seed S] [--policy PATH|circle|info|random]
                               [--shield | --no-shield]
                               [--world mjx|surrogate|both] [--out DIR] [--steps N]
                               [--video PATH.gif|PATH.mp4 [--video-frames N] [--video-fps F]]

Writes DIR/results.json (the interface for scripts: see README) and DIR/trajectories.png, DIR being
out/<config> under the current folder unless --out names it; with --video, also a headless MuJoCo
rendering of episode 0 (the MJX world's, or the surrogate's when it is the only world run;
eval/video.py).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import jax

from eval import policies
from eval.configs import add_filter_args, filter_settings, get_config, with_filter_args
from eval.gap import closed_loop_gap, describe
from eval.plot import trajectories_png
from eval.runner import WORLD_ERRORS, Diverged, evaluate_world, load_worlds, probability_mark
from rl.learn import sharding
from rl.task.scenarios import SCENARIOS, WORLDS
from sim import atomic, cli

CPU_EPISODES, GPU_EPISODES = 2, 50  # CPU: the default run fits in 3 minutes on 2 cores
def print_table(config_name: str, results: dict, episodes: int) -> None:
    paper = get_config(config_name).paper
    steps = results["steps"]
    head = (f"{'world':10s} {'dist nearest':>12s} {'dist all':>9s} {'track err (m)':>15s} "
            f"{'P(coll) %':>9s} {'P(lose) %':>9s} {'lost/step %':>11s} {'follow %':>8s} {'wall s':>7s}")
    mark, note = probability_mark(episodes)
    print(f"\n{config_name}: {cli.count(episodes, 'episode')} of {cli.count(steps, 'step')}")
    print(head)
    for world, m in results["worlds"].items():
        print(f"{world:10s} {m['distance_nearest_mean']:12.1f} {m['distance_all_pairs_mean']:9.1f} "
              f"{m['tracking_error_mean']:7.2f} ± {m['tracking_error_std']:5.2f} {m['p_collision']:8.1f}{mark} "
              f"{m['p_lose_target']:8.1f}{mark} {m['p_lose_step']:11.1f} {m['follow_rate']:8.1f} {m['wall_s']:7.1f}")
    for i, name in enumerate(("paper Jax", "paper Gz") if paper else ()):
        print(f"{name:10s} {paper['distance'][i]:12.1f} {'':9s} {paper['tracking_error'][i]:7.2f} {'':7s} "
              f"{paper['p_collision'][i]:9.1f} {paper['p_lose_target'][i]:9.1f}")
    print("(dist nearest: each target's distance to its nearest agent; dist all: the mean over every\n"
          " agent-target pair; P(lose): targets over 50 m of error at the last step; lost/step: the same\n"
          " at every step)")
    if "gap" in results:
        print(describe(results["gap"]))
    if note:
        print(note)


def write_video(path: str, positions: dict, cfg, label: str, frames: int, fps: float) -> None:
    """Episode 0 of the MJX world (else the surrogate's) as a video, the trajectory of the PNG."""
    from eval import video
    from rl.task import TaskConfig

    world = "mjx" if "mjx" in positions else "surrogate"
    t0 = time.perf_counter()
    try:
        backend = video.render_episode(path, positions[world], cfg.n_agents, frames=frames, fps=fps,
                                       step_s=TaskConfig.step_s, title=f"{label} {world}")
    except video.VideoError as e:
        raise SystemExit(f"error: {e}")
    print(f"wrote {path} ({world} world, episode 0, {frames} frames, {backend} GL, "
          f"{time.perf_counter() - t0:.1f} s)")


def main(argv=None) -> dict:
    ap = cli.ArgumentParser(prog="python -m eval.gazebo_like", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="5v5",
                    help=f"evaluation scenario (rl/task/scenarios.py): one of {', '.join(SCENARIOS)} (default 5v5)")
    ap.add_argument("--episodes", type=cli.positive_int,
                    help=f"episodes per world (default {CPU_EPISODES} on CPU, {GPU_EPISODES} on GPU)")
    ap.add_argument("--seed", type=int, default=0, help="seed of spawns, target motion and sensor noise (default 0)")
    ap.add_argument("--policy", help="checkpoint path, or a baseline: " + ", ".join(policies.BASELINES)
                    + " (default: the shipped policy of the config)")
    ap.add_argument("--shield", action=argparse.BooleanOptionalAction, default=False,
                    help="run the checkpoint behind the keep-clear shield (eval/shield.py); default: without")
    ap.add_argument("--world", default="both", choices=("mjx", "surrogate", "both"),
                    help="which world(s) (default both)")
    ap.add_argument("--out", type=cli.folder, help="output folder (default out/<config> in the current folder)")
    ap.add_argument("--particles", type=cli.positive_int, help="particles per filter (default: the task's)")
    add_filter_args(ap)
    ap.add_argument("--steps", type=cli.positive_int,
                    help="override the config's episode length (quick checks; default: the config's)")
    ap.add_argument("--video", metavar="PATH",
                    help="also render episode 0 to PATH (.gif or .mp4), headless (EGL or OSMesa; default: no video)")
    ap.add_argument("--video-frames", type=cli.positive_int, default=200, help="frames of the video (default 200)")
    ap.add_argument("--video-fps", type=cli.positive_float, default=20.0, help="frames per second (default 20)")
    ap.add_argument("--distributed", action="store_true",
                    help="join a multi-host run through jax.distributed.initialize() (also: "
                         "LRAUV_DISTRIBUTED=1; see rl.learn.sharding); process 0 writes the outputs (default: one process)")
    ap.add_argument("--compile-cache", metavar="DIR", default=cli.default_compile_cache(),
                    help="keep compiled programs in DIR, so the next run skips compiling them "
                         "(default %(default)s)")
    ap.add_argument("--no-cache", action="store_true",
                    help="compile everything afresh, keep nothing (default: use --compile-cache)")
    args = ap.parse_args(argv)
    sharding.join_distributed(ap, args.distributed)  # before any JAX computation
    cli.enable_compile_cache(None if args.no_cache else args.compile_cache)
    if args.video:
        from eval import video
        try:
            video.check_path(args.video)
        except video.VideoError as e:
            ap.error(str(e))
    try:
        cfg = get_config(args.config)
    except ValueError as e:
        ap.error(str(e))
    if args.steps is not None:
        cfg = dataclasses.replace(cfg, steps=args.steps)
    cfg = with_filter_args(cfg, args)
    on_gpu = jax.default_backend() == "gpu"
    episodes = args.episodes or (GPU_EPISODES if on_gpu else CPU_EPISODES)
    out = args.out or os.path.join("out", args.config)
    os.makedirs(out, exist_ok=True)
    worlds = WORLDS if args.world == "both" else (args.world,)
    try:
        dynamics = load_worlds(worlds)
    except WORLD_ERRORS as e:
        ap.error(str(e))
    try:
        actor = policies.load(args.policy, args.config, args.shield)
        cfg = actor.on(cfg)
        policies.check_layout(actor, cfg)
    except policies.PolicyError as e:
        ap.error(str(e))
    policy_name = actor.name
    print(f"{args.config}: policy {policy_name} (target view {cfg.target_view}), {cli.count(episodes, 'episode')} "
          f"x {cli.count(cfg.steps, 'step')} per world on {jax.default_backend()} (seed {args.seed})", flush=True)
    results = {"config": args.config, "episodes": episodes, "steps": cfg.steps, "seed": args.seed,
               "policy": policy_name, "target_view": cfg.target_view, **filter_settings(cfg),
               "device": jax.devices()[0].device_kind, "worlds": {}}
    positions, failed = {}, {}
    t0 = time.perf_counter()
    for world in worlds:
        try:
            metrics, pos = evaluate_world(cfg, dynamics[world], actor, episodes,
                                          args.seed, args.particles, progress=world)
        except Diverged as e:  # the other world's results still count, and are written
            failed[world] = f"the {world} world diverged: {e}"
            print(f"error: {failed[world]}", file=sys.stderr, flush=True)
            continue
        results["worlds"][world] = metrics
        positions[world] = pos[:, 0]
        print(f"  {world}: done in {metrics['wall_s']:.1f} s (compile included)", flush=True)
    if failed:
        results["failed"] = failed
    per_episode = {w: m["tracking_error_per_episode"] for w, m in results["worlds"].items()}
    if set(WORLDS) <= set(per_episode):
        results["gap"] = closed_loop_gap(per_episode["surrogate"], per_episode["mjx"])
    results["wall_s_total"] = time.perf_counter() - t0
    results["paper"] = cfg.paper  # None: the paper has no such row
    if not sharding.is_main_process():
        return results
    atomic.write_json(os.path.join(out, "results.json"), results)
    if not positions:  # every world diverged: the errors above, and results.json saying so
        raise SystemExit(1)
    trajectories_png(os.path.join(out, "trajectories.png"), positions, cfg.n_agents,
                     f"{args.config}, episode 0, policy {policy_name}")
    print_table(args.config, results, episodes)
    print(f"\nwrote {os.path.join(out, 'results.json')} and trajectories.png")
    if args.video:
        write_video(args.video, positions, cfg, args.config, args.video_frames, args.video_fps)
    if failed:
        raise SystemExit(1)
    return results


if __name__ == "__main__":
    main()
