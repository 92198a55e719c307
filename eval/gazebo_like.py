"""The sim-to-sim transfer study: the same policy, task and seeds on the fitted surrogate (JaxLrauv)
and on full MJX physics, side by side with the paper's Table II (JaxLrauv / Gazebo).

    python -m eval.gazebo_like --config 5v5 [--episodes N] [--seed S] [--policy PATH|circle|random]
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
import pathlib
import sys
import time

import jax
import numpy as np

from eval.baselines import BASELINES, HIDDEN_DIMS
from eval.configs import CONFIGS, PAPER, add_filter_args, filter_settings, get_config, with_filter_args
from eval.plot import trajectories_png
from eval.runner import Diverged, evaluate_world, make_env
from rl import atomic, cli, sharding

ROOT = pathlib.Path(__file__).resolve().parent.parent
WORLDS = ("surrogate", "mjx")
CPU_EPISODES, GPU_EPISODES = 2, 50  # CPU: the default run fits in 3 minutes on 2 cores
# Per-episode probabilities from fewer episodes are flagged in the table: with 19 episodes one event
# is already 5 points, the size of the paper's gaps between the worlds.
FEW_EPISODES = 20


def make_dynamics(world: str):
    if world not in WORLDS:
        raise ValueError(f"unknown world {world!r}; valid worlds: {', '.join(WORLDS)}")
    if world == "surrogate":
        from rl.task.worlds.surrogate import SurrogateDynamics
        return SurrogateDynamics()
    from rl.task.worlds.mjx import MjxDynamics
    return MjxDynamics()


def load_worlds(ap: cli.ArgumentParser, worlds) -> dict:
    """The dynamics of each of `worlds`, built before anything runs, with the coefficients file read:
    a coefficients file or vehicle model that cannot be used (a non-finite or impossible number, a
    malformed file) is then one line on stderr naming it, exit status 2, not a traceback minutes
    into the run."""
    from rl.task import heading_models
    from sim.scene import ModelError
    try:
        heading_models.load()
        return {world: make_dynamics(world) for world in worlds}
    except (heading_models.HeadingModelsError, ModelError) as e:
        ap.error(str(e))


def heading_gain() -> float:
    """The agents' turn per rad of rudder per 30 s step (prop 30), from the coefficients file."""
    from rl.task import heading_models
    return float(heading_models.load()["heading"]["dt_30"]["prop_30"]["coef"])


def agent_speed() -> float:
    """The agents' speed (m/s) at their propeller speed, from the coefficients file's speed law."""
    from rl.task import heading_models
    from rl.task import TaskConfig
    law = heading_models.load()["speed"]
    return float(law["coef"] * TaskConfig.agent_prop + law["intercept"])


def checkpoint_path(spec: str | None, config_name: str) -> str | None:
    """The checkpoint a --policy value names: None for a baseline name, and for no value where the
    config has no shipped policy (the circle baseline runs then); else the given or shipped path."""
    if spec in BASELINES:
        return None
    path = spec or str(ROOT / get_config(config_name).policy)
    return None if spec is None and not os.path.exists(path) else path


def load_policy(spec: str | None, config_name: str, shield: bool = False):
    """(act_fn, hidden_dim, description) for a checkpoint path or a baseline name; with `shield`
    a checkpoint runs behind the keep-clear shield (eval/shield.py)."""
    if spec in BASELINES:
        if shield:
            raise SystemExit(f"error: the shield wraps a checkpoint; the {spec} baseline runs as it is "
                             "(the circle keeps clear by itself)")
        return BASELINES[spec](heading_gain(), agent_speed()), HIDDEN_DIMS[spec], spec
    from rl.checkpoint import CheckpointError
    from rl.evaluate import policy_act
    from rl.policy import Policy

    path = checkpoint_path(spec, config_name)
    if path is None:
        shipped = os.path.relpath(ROOT / get_config(config_name).policy, ROOT)
        print(f"note: no shipped policy for {config_name} at {shipped}; using the circle baseline",
              file=sys.stderr)
        return BASELINES["circle"](heading_gain(), agent_speed()), HIDDEN_DIMS["circle"], "circle"
    if not os.path.exists(path):
        raise SystemExit(f"error: policy file not found: {path} (give a checkpoint path or one of "
                         f"{', '.join(BASELINES)})")
    try:
        policy = Policy.load(path)
    except CheckpointError as e:
        raise SystemExit(f"error: {e}")
    name = os.path.relpath(path, ROOT) if path.startswith(str(ROOT)) else path
    if shield:
        from eval.shield import shielded
        act_fn, hidden_dim = shielded(policy, heading_gain(), agent_speed())
        return act_fn, hidden_dim, f"{name} + shield"
    return policy_act(policy), policy.hidden_dim, name


def with_policy_view(cfg, spec: str | None, config_name: str):
    """`cfg` with the target view (rl.task.TaskConfig.target_view) the policy was trained with:
    a checkpoint's own, 'all' for the baselines (and where the circle stands in for a policy)."""
    path = checkpoint_path(spec, config_name)
    if path is None:
        return cfg
    from rl.checkpoint import CheckpointError, load
    try:
        view = load(path).config.task.get("target_view", "all")
    except CheckpointError as e:
        raise SystemExit(f"error: {e}")
    return dataclasses.replace(cfg, target_view=view)


def check_layout(act_fn, hidden_dim: int, cfg, policy_name: str) -> None:
    """Fail clearly if the policy cannot read this task's observations (another token layout)."""
    from rl.task.worlds.surrogate import SurrogateDynamics
    env, params = make_env(cfg, SurrogateDynamics(), n_particles=16)
    obs, _ = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.PRNGKey(0), 1), params)
    hidden = np.zeros(obs.tokens.shape[:2] + (hidden_dim,), np.float32)
    try:
        action, _ = act_fn(obs, hidden, jax.random.PRNGKey(0))
    except Exception as e:  # noqa: BLE001 - any failure to act on these observations is a layout mismatch
        raise SystemExit(f"error: policy {policy_name} was built for another observation layout than this "
                         f"task's (tokens of {obs.tokens.shape[-1]} features, {obs.tokens.shape[-2]} entities): {e}")
    if action.shape != obs.action_mask.shape[:-1]:
        raise SystemExit(f"error: policy {policy_name} returned actions of shape {action.shape}, "
                         f"expected {obs.action_mask.shape[:-1]}")


def probability_mark(episodes: int) -> tuple[str, str | None]:
    """The mark of a table's per-episode probabilities and its footnote: '*' and why, below
    FEW_EPISODES episodes; else a blank and None."""
    if episodes >= FEW_EPISODES:
        return " ", None
    return "*", (f"* from {cli.count(episodes, 'episode')}, fewer than {FEW_EPISODES}: one episode can move it by "
                 f"{100 / episodes:.0f} points;\n  --episodes {FEW_EPISODES} or more for a probability to compare")


def print_table(config_name: str, results: dict, episodes: int) -> None:
    paper = PAPER[config_name]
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
    for i, name in enumerate(("paper Jax", "paper Gz")):
        print(f"{name:10s} {paper['distance'][i]:12.1f} {'':9s} {paper['tracking_error'][i]:7.2f} {'':7s} "
              f"{paper['p_collision'][i]:9.1f} {paper['p_lose_target'][i]:9.1f}")
    print("(dist nearest: each target's distance to its nearest agent; dist all: the mean over every\n"
          " agent-target pair; P(lose): targets over 50 m of error at the last step; lost/step: the same\n"
          " at every step)")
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
    ap.add_argument("--config", default="5v5", help=f"evaluation scenario: one of {', '.join(CONFIGS)}")
    ap.add_argument("--episodes", type=cli.positive_int,
                    help=f"episodes per world (default {CPU_EPISODES} on CPU, {GPU_EPISODES} on GPU)")
    ap.add_argument("--seed", type=int, default=0, help="seed of spawns, target motion and sensor noise")
    ap.add_argument("--policy", help="checkpoint path, or a baseline: " + ", ".join(BASELINES)
                    + " (default: the shipped policy of the config)")
    ap.add_argument("--shield", action=argparse.BooleanOptionalAction, default=False,
                    help="run the checkpoint behind the keep-clear shield (eval/shield.py); default: without")
    ap.add_argument("--world", default="both", choices=("mjx", "surrogate", "both"), help="which world(s)")
    ap.add_argument("--out", type=cli.folder, help="output folder (default out/<config> in the current folder)")
    ap.add_argument("--particles", type=cli.positive_int, help="particles per filter (default: the task's)")
    add_filter_args(ap)
    ap.add_argument("--steps", type=cli.positive_int, help="override the config's episode length (quick checks)")
    ap.add_argument("--video", metavar="PATH",
                    help="also render episode 0 to PATH (.gif or .mp4), headless (EGL or OSMesa)")
    ap.add_argument("--video-frames", type=cli.positive_int, default=200, help="frames of the video (default 200)")
    ap.add_argument("--video-fps", type=cli.positive_float, default=20.0, help="frames per second (default 20)")
    ap.add_argument("--distributed", action="store_true",
                    help="join a multi-host run through jax.distributed.initialize() (also: "
                         "LRAUV_DISTRIBUTED=1; see rl.sharding); process 0 writes the outputs")
    ap.add_argument("--compile-cache", metavar="DIR", default=cli.default_compile_cache(),
                    help="keep compiled programs in DIR, so the next run skips compiling them "
                         "(default %(default)s)")
    ap.add_argument("--no-cache", action="store_true", help="compile everything afresh, keep nothing")
    args = ap.parse_args(argv)
    sharding.initialize_distributed(args.distributed or None)  # before any JAX computation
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
    dynamics = load_worlds(ap, worlds)
    act_fn, hidden_dim, policy_name = load_policy(args.policy, args.config, args.shield)
    cfg = with_policy_view(cfg, args.policy, args.config)
    check_layout(act_fn, hidden_dim, cfg, policy_name)
    print(f"{args.config}: policy {policy_name} (target view {cfg.target_view}), {cli.count(episodes, 'episode')} "
          f"x {cli.count(cfg.steps, 'step')} per world on {jax.default_backend()} (seed {args.seed})", flush=True)
    results = {"config": args.config, "episodes": episodes, "steps": cfg.steps, "seed": args.seed,
               "policy": policy_name, "target_view": cfg.target_view, **filter_settings(cfg),
               "device": jax.devices()[0].device_kind, "worlds": {}}
    positions, failed = {}, {}
    t0 = time.perf_counter()
    for world in worlds:
        try:
            metrics, pos = evaluate_world(cfg, dynamics[world], act_fn, hidden_dim, episodes,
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
    results["wall_s_total"] = time.perf_counter() - t0
    results["paper"] = PAPER[args.config]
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
