"""Robustness sweeps (the paper's "Multi-Robot Tracking Evaluation" figure): how tracking degrades
as one quantity moves away from what the policy was trained on, in both worlds, with the circle
baseline for reference.

    python -m eval.sweep --vary {target_speed,dirchange_interval,current,n_agents}
                         [--policy PATH|circle] [--config 1v1fast] [--world mjx|surrogate|both]
                         [--episodes N] [--steps 256] [--grid v1 v2 ...] [--preset tiny] --out DIR

Varied quantities (the rest of the scenario is `--config`'s, with `--steps` steps per episode):
- target_speed: the targets' speed as a fraction of the agents';
- dirchange_interval: k, the fixed number of steps between target direction changes (training
  draws k from 5..15); smaller is less predictable;
- current: the mean speed (m/s) of an ocean current (`sim.current.CurrentField.random`: a seeded
  random direction per episode, slowly varying in space and time); in the MJX world it is the water
  the hydrodynamics sees, in the surrogate a drift of position and heading by the same field;
- n_agents: agents against the config's targets (one compile per value).

Every grid value uses the same episode seeds (same spawns, target manoeuvres, noise, current
directions), so the curves differ only by the varied quantity. Episodes are batched: for a traced
quantity the (value, episode) pairs of the whole grid share one compiled rollout per world and
policy, in batches of at most --batch vehicles (CPU default 1024: vmapped MJX batches of 2048 and
more hung on a 2-core CPU). Writes DIR/sweep.json and DIR/sweep.png.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import time

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from eval import policies
from eval.configs import add_filter_args, filter_settings, get_config, with_filter_args
from eval.runner import WORLD_ERRORS, load_worlds, make_env, probability_mark, summarise
from rl.learn.episodes import scan_episodes
from rl.task.scenarios import SCENARIOS, WORLDS
from sim import atomic, cli

VARIES = {
    "target_speed": dict(grid=[0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0],
                         label="target speed (fraction of the agents' speed)"),
    "dirchange_interval": dict(grid=[1, 2, 3, 5, 8, 12, 16, 24],
                               label="steps between target direction changes"),
    "current": dict(grid=[0.0, 0.1, 0.2, 0.3, 0.4, 0.5], label="ocean current speed (m/s)"),
    "n_agents": dict(grid=[1, 2, 3, 4, 5], label="agents"),
}
PRESETS = {  # sizes; any of them may be overridden on the command line
    "tiny": dict(episodes=2, steps=3, particles=32, grid_points=2),  # tests: seconds per world
    "cpu": dict(episodes=8, steps=256, particles=None, grid_points=None),
    "gpu": dict(episodes=1000, steps=256, particles=None, grid_points=None),  # the paper's figure
}
CPU_BATCH, GPU_BATCH = 1024, 32768  # vehicles per vmapped batch
METRICS = ("tracking_error_mean", "tracking_error_std", "p_collision", "p_lose_target",
           "distance_nearest_mean", "follow_rate")


@dataclasses.dataclass(frozen=True)
class CurrentSettings:
    """The shape of the swept current field (its mean speed is the grid value)."""

    variation: float = 0.3  # relative speed modulation
    swing: float = 0.3  # rad of direction modulation
    wavelength: float = 1000.0  # m
    period: float = 3600.0  # s


def with_value(vary: str, params, value, key, world: str, current: CurrentSettings):
    """`params` (one env's TaskParams) with the varied quantity set to `value` (traced). `key`
    seeds the episode's current field."""
    if vary == "target_speed":
        return params.replace(target_speed=jnp.asarray(value, jnp.float32))
    if vary == "dirchange_interval":
        k = jnp.round(value).astype(jnp.int32)  # the turns' (TaskConfig.target_motion "turns")
        return params.replace(motion=params.motion.replace(interval_min=k, interval_max=k))
    if vary == "current":
        from sim.current import CurrentField
        field = CurrentField.random(key, value, current.variation, current.swing, current.wavelength,
                                    current.period)
        return params.replace(dyn=params.dyn.replace(current=field))  # either world's params carry one
    return params  # n_agents: a static shape, one env per value


def make_runner(env, base_params, actor, vary: str, world: str, n_steps: int,
                seed: int, current: CurrentSettings):
    """A jitted `run(values [B], episode [B]) -> infos [S, B, ...]`: episode i of grid value v has
    the same keys whatever batch it is in, so batching and padding never change a result."""
    base = jax.random.PRNGKey(seed)
    k_reset, k_run, k_act, k_current = jax.random.split(base, 4)

    @jax.jit
    def run(values, episode):
        fold = jax.vmap(jax.random.fold_in, in_axes=(None, 0))
        params = jax.vmap(lambda v, k: with_value(vary, base_params, v, k, world, current))(
            values, fold(k_current, episode))
        run_keys = fold(k_run, episode)

        def keys_of(s):
            return jax.random.fold_in(k_act, s), jax.vmap(jax.random.fold_in, in_axes=(0, None))(run_keys, s)

        infos, _, _ = scan_episodes(env, params, actor, fold(k_reset, episode),
                                    jnp.arange(n_steps), keys_of, params_axis=0)
        return infos

    return run


def run_world(cfg, world: str, dynamics, actor, vary: str, grid, episodes: int, seed: int,
              particles, batch_vehicles: int, current: CurrentSettings, bar, label: str) -> tuple[list, float]:
    """Metrics for every grid value in one world (named `world`, its `dynamics`) with one acting
    actor, and the wall time."""
    t0 = time.perf_counter()
    groups = ([(cfg, list(range(len(grid))))] if vary != "n_agents" else
              [(dataclasses.replace(cfg, n_agents=int(v)), [i]) for i, v in enumerate(grid)])
    results: list = [None] * len(grid)
    for group_cfg, indices in groups:
        env, params = make_env(group_cfg, dynamics, particles)
        run = make_runner(env, params, actor, vary, world, group_cfg.steps, seed, current)
        items = [(i, e) for i in indices for e in range(episodes)]
        size = max(1, min(len(items), batch_vehicles // (group_cfg.n_agents + group_cfg.n_targets)))
        collected: dict[int, list] = {i: [] for i in indices}
        for start in range(0, len(items), size):
            chunk = items[start:start + size]
            padded = chunk + [chunk[-1]] * (size - len(chunk))  # same shape, no recompilation
            bar.set_postfix_str(f"{os.path.basename(label)} {world} {vary}={grid[chunk[0][0]]:g}")
            values = jnp.asarray([grid[i] for i, _ in padded], jnp.float32)
            infos = jax.device_get(run(values, jnp.asarray([e for _, e in padded], jnp.int32)))
            rows = np.asarray([i for i, _ in chunk])
            for i in set(rows.tolist()):
                sel = np.nonzero(rows == i)[0]
                collected[i].append({k: np.asarray(v)[:, sel] for k, v in infos.items()})
            bar.update(len(chunk) / episodes)
        for i in indices:
            infos = {k: np.concatenate([part[k] for part in collected[i]], axis=1) for k in collected[i][0]}
            if not np.isfinite(infos["tracking_error"]).all():
                raise FloatingPointError(f"{world}: NaN or inf tracking errors at {vary}={grid[i]}")
            results[i] = summarise(infos)
    return results, time.perf_counter() - t0


def training_range(vary: str, policy_spec: str | None, policy_name: str, cfg) -> tuple[float, float, str]:
    """(low, high, what) of the varied quantity in the policy's training, from its checkpoint's
    config and the curriculum stages it descends from; for a baseline, the eval config's value."""
    from rl.task import PARAM_DEFAULTS, targets

    dir_lo, dir_hi = targets.TURNS.interval
    if policy_name in policies.BASELINES:
        values = {"target_speed": [cfg.target_speed], "dirchange_interval": [dir_lo, dir_hi],
                  "current": [0.0], "n_agents": [cfg.n_agents]}[vary]
        return float(min(values)), float(max(values)), "eval config"
    from rl.learn import checkpoint, presets

    path = policy_spec or str(policies.ROOT / cfg.policy)
    config = checkpoint.load(path).config
    def parent(name):
        return presets.STAGES[name].parent if name in presets.STAGES else None

    chain, name = [config], parent(config.preset)
    while name and name != presets.IMITATION:  # the curriculum stages this policy was trained through
        chain.append(presets.get_preset(name))
        name = parent(name)
    values = {
        "target_speed": [float(c.task_params.get("target_speed", PARAM_DEFAULTS["target_speed"][0])) for c in chain],
        "dirchange_interval": [v for c in chain for v in (c.task_params.get("interval_min", dir_lo),
                                                          c.task_params.get("interval_max", dir_hi))],
        "current": [0.0],
        "n_agents": [c.n_agents for c in chain],
    }[vary]
    return float(min(values)), float(max(values)), "training"


def _spans_decades(data: dict, key: str) -> bool:
    """Whether the curves of `key` span more than a factor of 20 (then a log axis reads better)."""
    values = [world[key] for e in data["entries"] for group in ("worlds", "baseline")
              for world in e.get(group, {}).values()]
    values = [v for v in values if v > 0]
    return bool(values) and max(values) > 20 * min(values)


def plot(path: str, data: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.asarray(data["grid"], float)
    lo, hi = data["training_range"]
    panels = (("tracking_error_mean", "tracking error (m)"), ("p_collision", "P(collision) %"),
              ("p_lose_target", "P(lose target) %"))
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    pad = 0.01 * max(x.max() - x.min(), 1e-6)
    colours = {w: f"C{i}" for i, w in enumerate(WORLDS)}
    for ax, (key, title) in zip(axes, panels):
        ax.axvspan(lo - pad, hi + pad, color="0.85", label=f"{data['training_range_source']} range")
        for group, style in (("worlds", "-"), ("baseline", "--")):
            for world in data["world_names"]:
                if not data["entries"][0].get(group):
                    continue
                y = np.asarray([e[group][world][key] for e in data["entries"]])
                name = os.path.basename(data["policy"]) if group == "worlds" else "circle"
                ax.plot(x, y, style, marker="o", ms=3, color=colours[world], label=f"{world}, {name}")
                if key == "tracking_error_mean":
                    s = np.asarray([e[group][world]["tracking_error_std"] for e in data["entries"]])
                    ax.fill_between(x, np.maximum(y - s, 0.0), y + s, color=colours[world],
                                    alpha=0.15 if style == "-" else 0.07)
        if key.startswith("p_"):
            ax.set_ylim(-2.0, max(5.0, ax.get_ylim()[1]))
        elif _spans_decades(data, key):
            ax.set_yscale("log")  # a lost target's km errors would flatten the tracked points
            title += ", log scale"
        else:
            ax.set_ylim(bottom=0.0)
        ax.set_xlabel(VARIES[data["vary"]]["label"])
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{data['config']}: {cli.count(data['episodes'], 'episode')} x "
                 f"{cli.count(data['steps'], 'step')} per point (mean, band = std over episodes)")
    fig.tight_layout()
    atomic.save_figure(path, fig, dpi=80)
    plt.close(fig)


def main(argv=None) -> dict:
    ap = cli.ArgumentParser(prog="python -m eval.sweep", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vary", required=True, choices=tuple(VARIES))
    ap.add_argument("--policy", help="checkpoint path or 'circle' (default: the config's shipped policy, "
                                     "else circle)")
    ap.add_argument("--config", default="1v1fast", help=f"base scenario: one of {', '.join(SCENARIOS)}")
    ap.add_argument("--world", default="both", choices=("mjx", "surrogate", "both"))
    ap.add_argument("--preset", choices=tuple(PRESETS), help="sizes (default: gpu on a GPU, else cpu)")
    ap.add_argument("--episodes", type=cli.positive_int, help="episodes per grid value and world")
    ap.add_argument("--steps", type=cli.positive_int, help="steps per episode (default 256)")
    ap.add_argument("--grid", type=float, nargs="+", help="values of the varied quantity")
    ap.add_argument("--particles", type=cli.positive_int, help="particles per filter (default: the task's)")
    ap.add_argument("--seed", type=int, default=0)
    add_filter_args(ap)
    ap.add_argument("--batch", type=cli.positive_int,
                    help=f"vehicles per vmapped batch (default {CPU_BATCH} on CPU, {GPU_BATCH} on GPU)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the circle baseline curves")
    ap.add_argument("--train-range", type=float, nargs=2, metavar=("LO", "HI"),
                    help="shaded range (default: from the policy's training)")
    ap.add_argument("--current-variation", type=cli.nonnegative_float, default=CurrentSettings.variation)
    ap.add_argument("--current-swing", type=cli.nonnegative_float, default=CurrentSettings.swing)
    ap.add_argument("--current-wavelength", type=cli.positive_float, default=CurrentSettings.wavelength)
    ap.add_argument("--current-period", type=cli.positive_float, default=CurrentSettings.period)
    ap.add_argument("--out", type=cli.folder, required=True, help="output folder")
    args = ap.parse_args(argv)

    on_gpu = jax.default_backend() == "gpu"
    preset = PRESETS[args.preset or ("gpu" if on_gpu else "cpu")]
    episodes = args.episodes or preset["episodes"]
    steps = args.steps or preset["steps"]
    particles = args.particles or preset["particles"]
    grid = list(args.grid) if args.grid else VARIES[args.vary]["grid"][: preset["grid_points"]]
    if args.vary in ("n_agents", "dirchange_interval"):
        if any(v != round(v) or v < 1 for v in grid):
            ap.error(f"--grid values of {args.vary} must be whole numbers >= 1")
        grid = [int(v) for v in grid]
    if args.vary == "current" and any(v < 0 for v in grid):
        ap.error("--grid values of current are speeds (m/s) >= 0")
    if args.train_range and args.train_range[0] > args.train_range[1]:
        ap.error("--train-range LO HI: LO must not exceed HI, got {:g} {:g}".format(*args.train_range))
    try:
        cfg = get_config(args.config)
        cfg = with_filter_args(dataclasses.replace(cfg, steps=steps), args)
    except ValueError as e:
        ap.error(str(e))
    current = CurrentSettings(args.current_variation, args.current_swing, args.current_wavelength,
                              args.current_period)
    batch = args.batch or (GPU_BATCH if on_gpu else CPU_BATCH)
    worlds = WORLDS if args.world == "both" else (args.world,)
    os.makedirs(args.out, exist_ok=True)
    try:
        dynamics = load_worlds(worlds)
    except WORLD_ERRORS as e:
        ap.error(str(e))

    try:
        actor = policies.load(args.policy, args.config)
        policy_cfg = actor.on(cfg)
        if actor.name not in policies.BASELINES:  # a baseline reads any layout
            policies.check_layout(actor, policy_cfg)
    except policies.PolicyError as e:
        ap.error(str(e))
    policy_name = actor.name
    runs = [("worlds", actor, policy_cfg)]
    if policy_name != "circle" and not args.no_baseline:
        runs.append(("baseline", policies.scripted("circle"), cfg))
    lo, hi, source = training_range(args.vary, args.policy, policy_name, cfg)
    if args.train_range:
        lo, hi, source = *args.train_range, "given"

    print(f"sweep {args.vary} over {grid} on {args.config}: policy {policy_name}, {cli.count(episodes, 'episode')} "
          f"x {cli.count(steps, 'step')} per value, worlds {', '.join(worlds)}, on {jax.default_backend()}", flush=True)
    data = {"vary": args.vary, "grid": grid, "config": args.config, "episodes": episodes, "steps": steps,
            "seed": args.seed, "policy": policy_name, "device": jax.devices()[0].device_kind,
            "world_names": list(worlds), "training_range": [lo, hi], "training_range_source": source,
            "particles": particles, "batch_vehicles": batch, **filter_settings(cfg),
            "current": dataclasses.asdict(current) if args.vary == "current" else None,
            "wall_s": {}, "entries": [{"value": v, "worlds": {}, "baseline": {}} for v in grid]}
    t0 = time.perf_counter()
    with tqdm(total=len(grid) * len(worlds) * len(runs), unit="value", dynamic_ncols=True,
              bar_format="{l_bar}{bar}| {n:.1f}/{total} [{elapsed}<{remaining}{postfix}]") as bar:
        for group, run_actor, run_cfg in runs:
            for world in worlds:
                metrics, wall = run_world(run_cfg, world, dynamics[world], run_actor, args.vary, grid, episodes,
                                          args.seed, particles, batch, current, bar, run_actor.name)
                data["wall_s"][f"{group}/{world}"] = wall
                for entry, m in zip(data["entries"], metrics):
                    entry[group][world] = m
    data["wall_s"]["total"] = time.perf_counter() - t0
    atomic.write_json(os.path.join(args.out, "sweep.json"), data)
    plot(os.path.join(args.out, "sweep.png"), data)

    mark, note = probability_mark(episodes)
    print(f"\n{args.vary:>18s} " + " ".join(f"{w + ' err':>14s} {'coll%':>6s} {'lose%':>6s}" for w in worlds))
    for entry in data["entries"]:
        row = " ".join(f"{m['tracking_error_mean']:7.2f}±{m['tracking_error_std']:6.2f} "
                       f"{m['p_collision']:5.1f}{mark} {m['p_lose_target']:5.1f}{mark}"
                       for m in (entry["worlds"][w] for w in worlds))
        print(f"{entry['value']:18g} {row}")
    if note:
        print(note)
    print(f"wrote {os.path.join(args.out, 'sweep.json')} and sweep.png "
          f"({data['wall_s']['total']:.1f} s)")
    return data


if __name__ == "__main__":
    main()
