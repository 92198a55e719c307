"""`python -m surrogate_fit`: collect one-step trajectories from the MJX world, fit the JaxLrauv
heading models (dpsi = a*rudder + a'*previous rudder + b, surrogate_fit.fit) and speed law, print
the table (and, where it has their models, beside the Gazebo fit the paper's models came from:
surrogate_fit.gazebo), write the coefficients file atomically.

--protocol says how the samples are collected (pylrauv: PyLrauv's random LinearController episodes,
how the paper's Gazebo data was made; mask: the task's action-mask pairs of steps) and --measure
which heading change is fitted (course: the velocity's direction, what the surrogate moves along;
yaw: the bow's); the file records both (surrogate_fit.collect has the protocols).

The file goes to the run folder, runs/surrogate_fit_<preset>/heading_models.json under the current
folder, unless --out names another: the shipped models/heading_models.json, which the task and the
eval read, is replaced only when --out names it, so a trial fit never changes them. A vehicle
model that cannot be used (sim.scene.ModelError) is one line on stderr, exit status 2."""
from __future__ import annotations

import math
import os
import shlex
import sys
import time

import numpy as np

from sim import cli
from surrogate_fit import presets

# rl.task.heading_models.PROTOCOLS / MEASURES and surrogate_fit.collect.EPISODE_STEPS / READ_LAG (a
# test checks they agree), written here so that --help and a bad flag answer without importing JAX.
PROTOCOLS = ("pylrauv", "mask")
MEASURES = ("course", "yaw")
EPISODE_STEPS = 20
READ_LAG = 2.4


def default_out(preset: str) -> str:
    """Where a run of `preset` writes its coefficients file without --out: its run folder."""
    return os.path.join("runs", f"surrogate_fit_{preset}", "heading_models.json")


def make_parser() -> cli.ArgumentParser:
    p = cli.ArgumentParser(
        prog="python -m surrogate_fit",
        description="Fit the JaxLrauv linear heading models dpsi = a*rudder + a'*previous rudder + b (one per "
                    "propeller speed and step length) and the speed law v = c*prop + d from batched MJX trajectories.")
    p.add_argument("--preset", choices=sorted(presets.PRESETS), default="full",
                   help="props, step lengths and samples per model (full: GPU; reduced: complete file on "
                        "CPU in minutes; gazebo: the props and step lengths of Gazebo's fit, minutes on one CPU "
                        "core; small: CPU tests). Default: full")
    p.add_argument("--props", type=float, nargs="+", help="override the preset's propeller speeds, rad/s")
    p.add_argument("--dts", type=cli.positive_float, nargs="+", help="override the preset's step lengths, s")
    p.add_argument("--n", type=cli.int_at_least(2),
                   help="override the preset's samples per (prop, dt) model (at least 2: each model is a line fit)")
    p.add_argument("--protocol", choices=PROTOCOLS, default="pylrauv",
                   help="pylrauv: episodes of PyLrauv's LinearController (rudder 0, every 2-4 steps one step "
                        "at +-U(0.10, 0.26) rad), every step a sample; mask: a previous step then the measured "
                        "one, the pair allowed by the action mask. Default: pylrauv")
    p.add_argument("--measure", choices=MEASURES, default="course",
                   help="heading change to fit: course (direction of the horizontal velocity) or yaw. Default: course")
    p.add_argument("--episode-steps", type=cli.int_at_least(5), default=None,
                   help=f"steps per pylrauv episode, at least 5 so that every episode turns (the first "
                        f"turn comes at its step 3, 4 or 5; default {EPISODE_STEPS})")
    p.add_argument("--read-lag", type=cli.nonnegative_float, default=None,
                   help=f"pylrauv: seconds before each step's end that its state is read, so that a sample "
                        f"runs from one read to the next (PyLrauv's code reads it 2 s + 9 x 0.04 s = 2.36 s before, "
                        f"docs/fidelity.md; 0: the step's exact ends; a whole number of physics steps, shorter "
                        f"than the step). Default {READ_LAG:g} (2.36 in whole 0.1 s steps)")
    p.add_argument("--batch", type=cli.positive_int,
                   help="samples (mask) or episodes (pylrauv) per vmapped batch (default 1024 on CPU, the "
                        "most it allows; 8192 on GPU)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--model", default=None, help="vehicle MJCF (default models/lrauv.xml)")
    p.add_argument("--timestep", type=cli.positive_float, default=None, help="physics step, s (default: the model's)")
    p.add_argument("--out", default=None,
                   help=f"coefficients file to write (default {default_out('<preset>')}); "
                        "--out models/heading_models.json replaces the shipped file")
    p.add_argument("--samples", default=None, help="also save the raw samples here (.npz, for surrogate_fit.report)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def parse_args(argv, p: cli.ArgumentParser | None = None):
    """The arguments, checked; `args.out` is the file to write (the run folder's by default)."""
    p = p or make_parser()
    args = p.parse_args(argv)
    if args.props and len(set(args.props)) < 2:
        p.error("argument --props: give at least two distinct speeds (the speed law is a line over them)")
    if args.episode_steps is not None and args.protocol != "pylrauv":
        p.error("argument --episode-steps: only with --protocol pylrauv")
    if args.read_lag is not None and args.protocol != "pylrauv":
        p.error("argument --read-lag: only with --protocol pylrauv")
    args.episode_steps = args.episode_steps or EPISODE_STEPS
    args.read_lag = READ_LAG if args.read_lag is None else args.read_lag
    dts = args.dts or presets.PRESETS[args.preset]["dts"]
    if args.protocol == "pylrauv" and args.read_lag >= min(dts):
        p.error(f"argument --read-lag: {args.read_lag:g} s must be shorter than every step ({min(dts):g} s)")
    args.out = args.out or default_out(args.preset)
    if os.path.isdir(args.out):
        p.error(f"argument --out: {args.out} is a folder; give the coefficients file's name")
    return args


def format_table(heading: dict, speed: dict, g_r2: float) -> str:
    lines = [f"{'model':<16}{'a (rad/rad)':>12}{'a_prev':>9}{'b (rad)':>10}{'MAE (rad)':>11}{'R2':>9}{'n':>7}"]
    for dt_k in sorted(heading, key=lambda k: float(k[3:])):
        for prop_k in sorted(heading[dt_k], key=lambda k: float(k[5:])):
            m = heading[dt_k][prop_k]
            lines.append(f"{dt_k + '/' + prop_k:<16}{m['coef']:>12.4f}{m.get('coef_prev', 0.0):>9.4f}"
                         f"{m['intercept']:>10.4f}{m['mae']:>11.4f}{m['r2']:>9.4f}{m['n']:>7d}")
    lines.append(f"speed law: v = {speed['coef']:.5f}*prop + {speed['intercept']:.5f} m/s "
                 f"(MAE {speed['mae']:.4f} m/s, R2 {speed['r2']:.4f}, n {speed['n']})")
    lines.append(f"global R2 (all models pooled): {g_r2:.5f}")
    return "\n".join(lines)


def goal_lines(heading: dict, mae_max: float = 0.015, r2_min: float = 0.99) -> str:
    """Which dt_30 models meet the paper's goal (MAE < 0.015 rad and R2 >= 0.99)."""
    table = heading.get("dt_30")
    if not table:
        return "goal (dt_30): no dt_30 models collected"
    ok = {k: m["mae"] < mae_max and m["r2"] >= r2_min for k, m in table.items()}
    fails = [k for k, v in ok.items() if not v]
    return (f"goal (dt_30: MAE < {mae_max} rad, R2 >= {r2_min}): {sum(ok.values())}/{len(ok)} pass"
            + (f"; failing: {', '.join(sorted(fails, key=lambda k: float(k[5:])))}" if fails else ""))


def main(argv=None) -> dict:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = make_parser()
    args = parse_args(argv, parser)
    import jax
    from tqdm import tqdm

    from rl.task import heading_models
    from sim import scene
    from sim.world import World
    from surrogate_fit import collect, fit, gazebo, write

    cfg = dict(presets.PRESETS[args.preset])
    props = tuple(args.props or cfg["props"])
    dts = tuple(args.dts or cfg["dts"])
    n = args.n or cfg["n"]
    model_path = args.model or str(scene.MODEL_PATH)
    out = args.out
    try:
        world = World(model_path=model_path, timestep=args.timestep)
    except scene.ModelError as e:
        parser.error(str(e))
    batch = collect.default_batch(args.batch)
    if args.batch and batch < args.batch:
        print(f"batch {args.batch} capped at {batch} on CPU (vmapped MJX hangs at >= 2048 here)", file=sys.stderr)
    pylrauv = args.protocol == "pylrauv"
    if pylrauv:
        try:
            collect.lag_substeps(world, min(dts), args.read_lag)
        except ValueError as e:
            parser.error(f"argument --read-lag: {e}")
    # One step length's samples (mask) or episodes (pylrauv), split into equal batches (little padding).
    per_dt = (collect.episodes_per_model(n, args.episode_steps) if pylrauv else n) * len(props)
    batch = math.ceil(per_dt / math.ceil(per_dt / batch))
    total = n * len(props) * len(dts)
    how = (f"{args.protocol} protocol: episodes of {args.episode_steps} steps, the state read "
           f"{args.read_lag:g} s before each step's end, batch {batch} episodes"
           if pylrauv else f"{args.protocol} protocol, batch {batch}")
    print(f"collecting {total} samples ({n} per model, {len(props)} props x {len(dts)} step lengths) "
          f"from {model_path}, physics step {world.dt} s, {how}", flush=True)
    t0 = time.time()
    with tqdm(total=total, unit="sample", disable=args.no_progress, file=sys.stderr) as bar:
        samples = collect.collect(world, props, dts, n, batch, seed=args.seed, progress=bar.update,
                                  protocol=args.protocol, episode_steps=args.episode_steps,
                                  read_lag=args.read_lag if pylrauv else 0.0)
    elapsed = time.time() - t0
    try:  # e.g. a pylrauv model cut to its first straight steps: no rudder to fit on
        heading = fit.fit_heading(samples, args.measure)
    except ValueError as e:
        parser.error(f"cannot fit the heading models: {e}; collect more samples per model (--n)")
    speed = fit.fit_speed(samples)
    g_r2 = fit.global_r2(heading, samples, args.measure)
    source = {"model_sha256": write.sha256_of(model_path), "physics_dt": world.dt,
              "command": "python -m surrogate_fit " + shlex.join(argv), "preset": args.preset,
              "protocol": args.protocol, "measure": args.measure,
              **({"episode_steps": args.episode_steps, "read_lag": args.read_lag} if pylrauv else {}),
              "n_per_model": n, "seed": args.seed, "global_r2": g_r2,
              "model": os.path.relpath(model_path, os.path.dirname(os.path.abspath(out))),
              "collected_on": jax.default_backend(), "collect_seconds": round(elapsed, 1)}
    obj = write.build(heading, speed, source)
    write.write_atomic(obj, out)
    if args.samples:
        np.savez_compressed(args.samples, **samples)
    print(f"heading change fitted: {args.measure}")
    print(format_table(heading, speed, g_r2))
    print(goal_lines(heading))
    against = gazebo.markdown(samples, args.protocol)
    if against:  # some of Gazebo's (dt, prop) models were collected
        print("against Gazebo's fit (PyLrauv; its rudder sign flipped to ours), both heading measures:")
        print("\n".join(against))
    shipped = os.path.relpath(heading_models.DEFAULT_PATH)
    print(f"wrote {out} ({elapsed:.0f} s collecting)" + (
        "" if os.path.abspath(out) == os.path.abspath(shipped)
        else f"; the shipped {shipped} is unchanged (--out {shipped} replaces it)"))
    return obj


if __name__ == "__main__":
    main()
