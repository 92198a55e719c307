"""The whole curriculum (docs/task.md, "How the agents learn") as one resumable job: `python -m rl.learn.curriculum --out DIR`.

    python -m rl.learn.curriculum --out runs/curriculum --minutes 9     # one device call; run it again to go on
    python -m rl.learn.curriculum --out runs/curriculum --export policies   # ship the finished stages
    python -m rl.learn.curriculum --out runs/c --cpu --only 1v1 1v1_h256 --steps 1v1=2048 1v1_h256=2048

Every stage of `ORDER` trains in DIR/<stage>/ (an `rl.learn.train` run folder) from its parent's final
checkpoint (the stage table `rl.learn.presets.STAGES`: parent, critic reset, env steps, export name). A finished stage is skipped and an unfinished one resumes, so a sequence of
time-limited jobs (--minutes bounds each one over all its stages) runs the curriculum once.
Each stage appends its record to DIR/results.jsonl (see rl.learn.train); DIR/curriculum.json keeps the
latest record of every stage. `--export DEST` copies the checkpoint of the stage behind each eval
config (`EXPORT`) to DEST/<config>.msgpack, actor only (rl.learn.export), and prints its row for
policies/README.md.
"""
from __future__ import annotations

import dataclasses
import json
import os
import time

from rl.learn import checkpoint, sizes
from rl.learn.export import export as export_actor
from rl.learn.presets import CPU_EVAL_ENVS, STAGES, get_preset
from rl.learn.train import CHECKPOINT, device_name, run_size, set_item, train
from rl.task import TaskConfig, heading_models
from sim import atomic, cli

# Both branches of the paper's curriculum in an order where every stage comes after its parent,
# each for its env steps (rl.learn.presets.STAGES, the one table of stages).
ORDER = tuple(name for name, stage in STAGES.items() if stage.curriculum_steps)
STEPS = {name: STAGES[name].curriculum_steps for name in ORDER}

# The stage whose policy each eval scenario ships.
EXPORT = {stage.ships: name for name, stage in STAGES.items() if stage.ships}


class CurriculumError(RuntimeError):
    """A stage cannot run or be exported yet (its parent, or itself, is unfinished)."""


# A stage is not started with less wall time than this left (its compilation alone is ~30 s).
MIN_STAGE_MINUTES = 1.0


def stage_config(stage: str, steps: dict, cpu: bool, overrides: dict):
    # Checkpoints without the env batch: small enough to carry between machines; a resumed stage
    # restarts its episodes (the weights, optimiser, RNG and update count are exact).
    values = {"checkpoint_env_state": False, **overrides, "total_steps": steps[stage]}
    return get_preset(stage, cpu=cpu, **values)


def _scenario(config) -> dict:
    """Every TaskConfig field of a TrainConfig's task, defaults filled in (older checkpoints omit some)."""
    return dataclasses.asdict(TaskConfig(**config.task))


def stage_done(out: str, stage: str, config) -> bool:
    """Whether the stage's checkpoint has all its updates; one trained for another scenario (e.g.
    before the n-vs-n presets took the assigned target view) is refused rather than reused."""
    path = os.path.join(out, stage, CHECKPOINT)
    if not os.path.exists(path):
        return False
    ckpt = checkpoint.load(path)
    if _scenario(ckpt.config) != _scenario(config):
        raise CurriculumError(f"{path} was trained for task {ckpt.config.task}, stage {stage} is now "
                              f"{config.task}; move that folder away to train the stage again")
    return ckpt.update >= config.num_updates


def latest_records(out: str) -> dict:
    """The last results.jsonl record of every stage, by stage name."""
    path = os.path.join(out, "results.jsonl")
    records = {}
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                if line.strip():
                    record = json.loads(line)
                    records[record["preset"]] = record
    return records


def run(out: str, stages=ORDER, steps: dict | None = None, minutes: float | None = None,
        cpu: bool = False, overrides: dict | None = None, eval_envs: int = 256,
        quiet: bool = False) -> dict:
    """Train `stages` in order (each after its parent); returns {stage: status} where status is
    'done' (finished before this call), 'trained' (finished now), 'partial' or 'not started'."""
    steps = {**STEPS, **(steps or {})}
    unknown = [s for s in stages if s not in STEPS]
    if unknown:
        raise ValueError(f"unknown curriculum stages {unknown}; stages: {list(ORDER)}")
    say = (lambda s: None) if quiet else (lambda s: print(s, flush=True))
    deadline = None if minutes is None else time.time() + 60.0 * minutes
    status = {}
    for stage in stages:
        config = stage_config(stage, steps, cpu, overrides or {})
        if stage_done(out, stage, config):
            status[stage] = "done"
            continue
        parent, reset_critic = STAGES[stage].parent, STAGES[stage].reset_critic
        init = None
        if parent is not None:
            parent_config = stage_config(parent, steps, cpu, overrides or {})
            if not stage_done(out, parent, parent_config):
                raise CurriculumError(f"stage {stage} needs its parent {parent} finished first "
                                      f"(in {os.path.join(out, parent)}); run it in the same job")
            init = os.path.join(out, parent, CHECKPOINT)
        left = None if deadline is None else (deadline - time.time()) / 60.0
        if left is not None and left < MIN_STAGE_MINUTES:
            status[stage] = "not started"
            say(f"curriculum: {left:.1f} min left, stopping before {stage}")
            break
        say(f"curriculum: {stage} <- {parent or 'scratch'}"
            f"{' (critic reset)' if reset_critic else ''}, {config.total_steps:,} env steps")
        try:
            train(config, os.path.join(out, stage), left, init, reset_critic,
                  os.path.join(out, "results.jsonl"), eval_envs=eval_envs, quiet=quiet)
        except SystemExit:  # stopped by a signal, its checkpoint written: the job ends with train's status
            status[stage] = "partial"
            write_status(out, status)
            raise
        status[stage] = "trained" if stage_done(out, stage, config) else "partial"
        if status[stage] == "partial":
            break
    write_status(out, status)
    return status


def write_status(out: str, status: dict) -> None:
    atomic.write_json(os.path.join(out, "curriculum.json"),
                      {"stages": latest_records(out), "status": status, "device": device_name()})


def export(out: str, dest: str, mapping: dict = EXPORT) -> list[str]:
    """Copy each eval config's finished stage to dest/<config>.msgpack; returns README rows."""
    records = latest_records(out)
    rows = []
    for config_name, stage in mapping.items():
        path = os.path.join(out, stage, CHECKPOINT)
        ckpt = checkpoint.load(path)  # a missing or corrupt stage is named here
        if ckpt.update < ckpt.config.num_updates:
            raise CurriculumError(f"stage {stage} ({path}) is not finished: update {ckpt.update} "
                                  f"of {ckpt.config.num_updates}; run the curriculum on first")
        export_actor(path, os.path.join(dest, f"{config_name}.msgpack"), f"rl.learn.curriculum stage {stage}")
        record = records.get(stage, {})
        greedy = record.get("greedy_eval") or {}
        evaluation = (f"greedy tracking error {greedy['tracking_error']:.2f} m, collisions "
                      f"{100 * greedy['collision_rate']:.2f} %" if greedy else "not evaluated in training")
        rows.append(f"| {config_name}.msgpack | {stage} | {STAGES[stage].parent or 'none'} | "
                    f"{ckpt.update * ckpt.config.steps_per_update:,} | "
                    f"{ckpt.meta.get('wall_s', float('nan')):.0f} s | {record.get('device', '?')} | "
                    f"{evaluation} |")
    return rows


def main(argv=None):
    p = cli.ArgumentParser(prog="python -m rl.learn.curriculum", description=__doc__.split("\n")[0])
    p.add_argument("--out", type=cli.folder, required=True, help="curriculum folder (one rl.learn.train run per stage)")
    p.add_argument("--only", nargs="+", choices=ORDER, metavar="STAGE",
                   help=f"train only these stages, in curriculum order (default all: {' '.join(ORDER)})")
    p.add_argument("--steps", nargs="+", default=[], metavar="STAGE=N",
                   help="env steps of a stage instead of rl.learn.curriculum.STEPS")
    p.add_argument("--minutes", type=cli.positive_float, help="wall-time budget of this job over all its stages")
    sizes.add_size_args(p)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", type=set_item,
                   help="TrainConfig fields for every stage, value as JSON")
    p.add_argument("--eval-envs", type=cli.nonnegative_int,
                   help="greedy evaluation envs at the end of each stage (0: skip; one horizon-long "
                        f"episode each, so on a GPU tens of seconds per stage; default 256, "
                        f"{CPU_EVAL_ENVS} CPU-sized)")
    p.add_argument("--compile-cache", metavar="DIR",
                   help="keep compiled programs in DIR (on a machine that keeps its files, a "
                        "resumed stage then skips compiling)")
    p.add_argument("--export", metavar="DEST",
                   help="copy the finished stages behind each eval config to DEST and stop")
    args = p.parse_args(argv)
    if args.export:
        try:
            rows = export(args.out, args.export)
        except (CurriculumError, checkpoint.CheckpointError) as e:
            raise SystemExit(f"rl.learn.curriculum --export: {e}") from None
        print("\n".join(rows))
        return
    cli.enable_compile_cache(args.compile_cache)
    cpu, eval_envs = run_size(args)
    steps = {}
    for item in args.steps:
        stage, _, n = item.partition("=")
        if stage not in STEPS or not n.isdigit() or int(n) < 1:
            p.error(f"--steps takes STAGE=N with STAGE one of {list(ORDER)} and N >= 1, got {item!r}")
        steps[stage] = int(n)
    stages = [s for s in ORDER if args.only is None or s in args.only]
    try:
        status = run(args.out, stages, steps, args.minutes, cpu, dict(args.set), eval_envs)
    except (CurriculumError, checkpoint.CheckpointError) as e:  # an unfinished parent, a bad file
        raise SystemExit(f"rl.learn.curriculum: {e}") from None
    except heading_models.HeadingModelsError as e:  # a coefficients file that cannot be used
        p.error(str(e))
    print("curriculum:", ", ".join(f"{s} {v}" for s, v in status.items()))


if __name__ == "__main__":
    main()
