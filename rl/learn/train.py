"""Training CLI: `python -m rl.learn.train --preset NAME [options]`.

    python -m rl.learn.train --preset 1v1slow --out runs/1v1slow --minutes 9
    python -m rl.learn.train --preset 2v2 --init runs/1v1_h1024/checkpoint.msgpack --reset-critic
    python -m rl.learn.train --preset 1v1slow --cpu --steps 200000          # laptop-sized (the CPU default)

A run lives in its --out folder: `checkpoint.msgpack` is written every `checkpoint_every_s` and at
the end (also when the --minutes budget runs out, and after the chunk in flight on SIGTERM or
SIGINT); running the same command again resumes from it
exactly, so a long run can be split across time-limited jobs (--minutes bounds the training of one
invocation; compiling counts, the final evaluation does not). Each invocation appends one JSON line
(preset, seed, steps, wall time, device, final training metrics, whether the run is complete, and a
greedy evaluation over one episode of --eval-envs envs) to --results. A run stopped by SIGTERM or
SIGINT skips that evaluation and exits with status 128 + the signal's number (143, 130).

The env batch is split over every device JAX sees (`rl.learn.sharding`: one GPU, N local GPUs, or the
devices of several hosts after `--distributed`); --num-envs must be a multiple of the device count.
On several hosts, process 0 prints and writes the checkpoint and the results.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time

import jax
import numpy as np

from rl.learn import checkpoint, sharding, sizes
from rl.learn.config import TrainConfig
from rl.learn.curves import plot_curves
from rl.learn.evaluate import evaluate
from rl.learn.mappo import MAPPO
from rl.learn.networks import NETWORKS
from rl.learn.policy import Policy
from rl.learn.presets import CPU_EVAL_ENVS, STAGES, get_preset, make_env
from rl.task import heading_models
from sim import atomic, cli

CHECKPOINT = "checkpoint.msgpack"
HISTORY = "history.jsonl"  # one line per chunk of updates: the learning curves' data
PANELS = (("return", "episode return"), ("tracking_error", "tracking error (m)"),
          ("collision_rate", "collision rate per step"), ("entropy", "policy entropy"))
# Fields that may change between a run and its resumption without changing its result.
RESUMABLE_CHANGES = ("log_every", "checkpoint_every_s")
# Fields that must agree between an --init checkpoint and the new stage (weights must fit).
NETWORK_FIELDS = ("network", "embed_dim", "n_heads", "n_blocks", "ff_dim", "rnn_hidden_dim",
                  "rnn_mlp_features")


def device_name() -> str:
    d, n = jax.devices()[0], jax.device_count()
    return f"{d.platform}:{getattr(d, 'device_kind', '')}" + (f" x{n}" if n > 1 else "")


def initial_state(algo: MAPPO, config: TrainConfig, ckpt_path: str, init: str | None,
                  reset_critic: bool):
    """(state, meta): resumed from `ckpt_path` if it exists, else fresh (optionally with weights
    from the `init` checkpoint of another stage). Checks run before anything is compiled."""
    key = jax.random.PRNGKey(config.seed)
    if os.path.exists(ckpt_path):
        ckpt = checkpoint.load(ckpt_path)
        diff = checkpoint.config_differences(ckpt.config, config, ignore=RESUMABLE_CHANGES)
        if diff:
            raise checkpoint.CheckpointError(
                f"checkpoint {ckpt_path} was written with a different config (fields {diff}); "
                f"use another --out or the same options")
        template = jax.eval_shape(algo.init, key) if ckpt.has_env else jax.jit(algo.init)(key)
        return checkpoint.restore(ckpt, template), ckpt.meta
    if init:
        ckpt = checkpoint.load(init)
        diff = [k for k in checkpoint.config_differences(ckpt.config, config) if k in NETWORK_FIELDS]
        if diff:
            raise checkpoint.CheckpointError(f"--init {init}: network differs in {diff}")
        fresh = jax.jit(algo.init)(key)
        actor = fresh.actor.replace(params=checkpoint.restore_params(ckpt, "actor", fresh.actor.params))
        critic = fresh.critic
        if not reset_critic:
            critic = critic.replace(params=checkpoint.restore_params(ckpt, "critic", critic.params))
        return fresh.replace(actor=actor, critic=critic), {"init": init, "reset_critic": reset_critic}
    return jax.jit(algo.init)(key), {}


def progress_line(update, n_updates, env_steps, rate, m, first: bool) -> str:
    return (f"update {update}/{n_updates}  env-steps {env_steps:.3e}  {rate:,.0f} steps/s"
            f"{' (incl. compile)' if first else ''}  "
            f"return {m['return']:.2f}  tracking-error {m['tracking_error']:.1f} m  "
            f"collision {m['collision_rate']:.4f}  entropy {m['entropy']:.3f}  "
            f"value-loss {m['value_loss']:.4f}")


def greedy_eval(config: TrainConfig, state, env, env_params, n_envs: int) -> dict:
    """The argmax policy of `state` over one episode (the task's horizon) of `n_envs` envs."""
    policy = Policy(config, jax.tree.map(jax.numpy.asarray, sharding.to_host(state.actor.params)))
    horizon = int(env_params.horizon)
    key = jax.random.PRNGKey(config.seed + 1_000_003)
    return evaluate(env, env_params, policy.as_actor(config.preset, config.task.get("target_view", "all")), n_envs,
                    horizon, key)


def read_history(path: str, before_update: int) -> list[dict]:
    """The history lines of a run up to its checkpoint's update (a resumed run rewrites the rest)."""
    if not os.path.exists(path):
        return []
    with open(path) as f:
        rows = [json.loads(line) for line in f if line.strip()]
    return [r for r in rows if r["update"] <= before_update]


def train(config: TrainConfig, out: str, minutes: float | None = None, init: str | None = None,
          reset_critic: bool = False, results: str | None = None, env=None, env_params=None,
          quiet: bool = False, eval_envs: int = 0, plot: str | None = None):
    """Run (or resume) the training in folder `out`. Returns (state, last training metrics); a run
    ended by SIGTERM / SIGINT raises SystemExit(128 + the signal) once its checkpoint and record are
    written, without the greedy evaluation.
    Each chunk's metrics go to out/history.jsonl; the learning curves to `plot` (default
    out/learning.png) at the end of every invocation.

    `env`/`env_params` default to the task of `config` (`rl.learn.presets.make_env`). With `eval_envs`,
    the greedy policy is evaluated at the end over one episode of that many envs (in the record).
    The envs are split over all devices (`rl.learn.sharding.env_mesh`), the networks replicated."""
    start = time.time()
    mesh = sharding.env_mesh()
    sharding.check_divisible(config.num_envs, mesh)
    if env is None:
        env, env_params = make_env(config)
    algo = MAPPO(config, env, env_params, mesh=mesh)
    ckpt_path = os.path.join(out, CHECKPOINT)
    state, meta = initial_state(algo, config, ckpt_path, init, reset_critic)
    starts = sharding.each_process(int(state.update))
    if len(set(starts)) > 1:  # a checkpoint one process sees and another does not
        raise checkpoint.CheckpointError(
            f"the processes would start at updates {starts}: --out {out} must be one folder that "
            f"every process sees (a shared file system)")
    shardings = sharding.runner_shardings(state, mesh)
    state = sharding.put(state, shardings)
    run = jax.jit(algo.run, static_argnums=1, donate_argnums=0,
                  out_shardings=(shardings, sharding.replicated(mesh)))
    main = sharding.is_main_process()
    say = (lambda s: None) if quiet or not main else (lambda s: print(s, flush=True))

    def save():
        host = sharding.to_host(state)  # every process takes part in gathering the envs
        if main:
            checkpoint.save(ckpt_path, host, config, meta)
            atomic.write_bytes(history_path, "".join(json.dumps(h) + "\n" for h in history).encode())

    history_path = os.path.join(out, HISTORY)
    history = read_history(history_path, int(state.update))
    wall0 = meta.get("wall_s", 0.0)
    say(f"{config.preset}: {config.num_updates} updates of {config.steps_per_update} env steps, "
        f"{config.network}, {config.num_envs} envs, on {device_name()}; starting at update "
        f"{int(state.update)}")
    metrics, last_save, chunk_s, stopped_by = {}, time.time(), 0.0, 0
    budget = None if minutes is None else start + 60.0 * minutes
    with cli.stop_on_signal() as signalled:  # SIGTERM / SIGINT: finish the chunk, checkpoint, return
        while int(state.update) < config.num_updates:
            # wall-time decisions are process 0's, so that every process runs the same programs
            late = budget is not None and time.time() + 1.5 * chunk_s > budget
            late, stopped_by = (int(v) for v in sharding.agree(np.asarray([late, signalled.signal or 0])))
            if late or stopped_by:
                break
            n = min(config.log_every, config.num_updates - int(state.update))
            t0 = time.time()
            state, stacked = run(state, n)
            stacked = jax.device_get(stacked)
            elapsed = time.time() - t0
            first = not metrics
            # the first chunk's time is mostly compilation: it must not end a --minutes run early
            chunk_s = 0.0 if first else elapsed
            metrics = {k: float(np.mean(v)) for k, v in stacked.items()}
            update = int(state.update)
            bad = sorted(k for k, v in metrics.items() if not np.isfinite(v))
            if bad:  # stop before a NaN state can overwrite the last good checkpoint
                raise FloatingPointError(
                    f"{config.preset}: non-finite {', '.join(bad)} by update {update}; the last "
                    f"checkpoint ({ckpt_path}, if any) is kept. Lower the learning rates or check the env")
            say(progress_line(update, config.num_updates, update * config.steps_per_update,
                              n * config.steps_per_update / elapsed, metrics, first))
            history.append({"update": update, "env_steps": update * config.steps_per_update,
                            "wall_s": round(wall0 + time.time() - start, 2), **metrics})
            if bool(sharding.agree(np.asarray(time.time() - last_save > config.checkpoint_every_s))):
                save()
                last_save = time.time()
    wall = time.time() - start
    meta = {**meta, "wall_s": meta.get("wall_s", 0.0) + wall}
    save()
    update = int(state.update)
    complete = update >= config.num_updates
    if main and history:
        plot_curves(plot or os.path.join(out, "learning.png"), history, PANELS,
                    f"{config.preset}: {update} updates of {config.num_envs} envs x {config.num_steps} steps "
                    f"({meta.get('init') or 'from scratch'})")
    # a stop request (a job's time limit, Ctrl-C) wants the process gone soon: the evaluation of
    # a policy that is not finished would take that time, and a resumed run does it at its end
    evaluation = greedy_eval(config, state, env, env_params, eval_envs) if eval_envs and not stopped_by else {}
    record = {"preset": config.preset, "seed": config.seed, "network": config.network,
              "steps": update * config.steps_per_update, "updates": update,
              "complete": complete, "stopped_by": signal.Signals(stopped_by).name if stopped_by else None,
              "wall_s": round(wall, 2),
              "total_wall_s": round(meta["wall_s"], 2), "device": device_name(),
              "out": out, "metrics": metrics, "greedy_eval": evaluation}
    if results and main:
        os.makedirs(os.path.dirname(os.path.abspath(results)), exist_ok=True)
        with open(results, "a") as f:
            f.write(json.dumps(record) + "\n")
    say(json.dumps(record))
    if stopped_by:  # after the checkpoint and the record: the exit status a shell gives a signalled process
        if main:
            print(f"{config.preset}: stopped by {signal.Signals(stopped_by).name} at update {update}/"
                  f"{config.num_updates}; the checkpoint is written, the same command resumes",
                  file=sys.stderr, flush=True)
        raise SystemExit(128 + stopped_by)
    return state, metrics


def run_size(args) -> tuple[bool, int]:
    """(CPU-sized?, greedy evaluation envs) of a trainer's flags (`sizes.add_size_args`, --eval-envs)
    on this machine's JAX backend; says so when the CPU sizes were chosen for the user."""
    cpu, note = sizes.cpu_sized(args, jax.default_backend())
    if note:
        print(note, flush=True)
    return cpu, args.eval_envs if args.eval_envs is not None else (CPU_EVAL_ENVS if cpu else 256)


def parse_set(items) -> dict:
    """--set key=JSON pairs as a dict (strings may be given bare)."""
    values = {}
    for item in items:
        key, _, raw = item.partition("=")
        try:
            values[key] = json.loads(raw)
        except json.JSONDecodeError:
            values[key] = raw
    return values


def set_item(text: str) -> tuple[str, object]:
    """One --set KEY=VALUE, checked against TrainConfig's fields now (not after compiling)."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    ((key, value),) = parse_set([text]).items()
    try:
        TrainConfig.check_field(key, value)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return key, value


def main(argv=None):
    curriculum = "; ".join(
        f"{name} <- {stage.parent}{' (--reset-critic)' if stage.reset_critic else ''}"
        for name, stage in STAGES.items() if stage.parent)
    p = cli.ArgumentParser(
        prog="python -m rl.learn.train", description=__doc__.split("\n")[0],
        epilog="Running the same command again resumes the run from its --out folder's checkpoint, exactly. "
               "SIGTERM or SIGINT (a job's time limit, Ctrl-C) ends the run after the chunk in flight, "
               "with its checkpoint and results line, no evaluation, and exit status 128 + the signal "
               f"(143 for SIGTERM, 130 for SIGINT). Curriculum (stage <- --init from): {curriculum}")
    p.add_argument("--preset", required=True, choices=tuple(STAGES), metavar="NAME",
                   help=f"curriculum stage (rl/learn/presets.py), required: {', '.join(STAGES)}")
    p.add_argument("--steps", type=cli.positive_int,
                   help="total env steps (TrainConfig.total_steps; default: the preset's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the weights, envs and sampling (default 0)")
    p.add_argument("--out", type=cli.folder,
                   help="run folder, resumed if it holds a checkpoint (default runs/<preset>_s<seed>)")
    p.add_argument("--init", help="start from this checkpoint's weights (another stage; default: fresh weights)")
    p.add_argument("--reset-critic", action="store_true", help="with --init: fresh critic (default: --init's)")
    p.add_argument("--minutes", type=cli.positive_float,
                   help="stop (with a checkpoint) after this wall time (default: no limit)")
    p.add_argument("--network", choices=NETWORKS, help=f"{' or '.join(NETWORKS)} (default: the preset's)")
    p.add_argument("--num-envs", type=cli.positive_int,
                   help="envs per update (default: the preset's, rl.learn.presets.CPU_OVERRIDES's when CPU-sized)")
    sizes.add_size_args(p)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", type=set_item,
                   help="any other TrainConfig field (rl/learn/config.py), value as JSON (default: none)")
    p.add_argument("--results", default="runs/results.jsonl", type=cli.output_file,
                   help="append the run's record to this file, JSON lines (default %(default)s, under the "
                        "current folder)")
    p.add_argument("--eval-envs", type=cli.nonnegative_int,
                   help="at the end, evaluate the greedy policy on this many envs (0: skip; default "
                        f"256, {CPU_EVAL_ENVS} CPU-sized)")
    p.add_argument("--distributed", action="store_true",
                   help="join a multi-host run through jax.distributed.initialize() (also: "
                        f"{sharding.DISTRIBUTED_ENV}=1; see rl.learn.sharding; default: one process)")
    p.add_argument("--compile-cache", metavar="DIR",
                   help="keep compiled programs in DIR, so resuming the run skips compiling (default: none)")
    p.add_argument("--plot", metavar="PNG", help="learning curves (default <out>/learning.png)")
    args = p.parse_args(argv)
    sharding.join_distributed(p, args.distributed)  # before any JAX computation
    cli.enable_compile_cache(args.compile_cache)
    cpu, eval_envs = run_size(args)
    overrides = {"seed": args.seed, **dict(args.set)}
    for key, value in (("total_steps", args.steps), ("network", args.network),
                       ("num_envs", args.num_envs)):
        if value is not None:
            overrides[key] = value
    try:  # what the fields cannot tell alone, e.g. envs that do not split into minibatches or devices
        config = get_preset(args.preset, cpu=cpu, **overrides)
        sharding.check_divisible(config.num_envs, sharding.env_mesh())
    except ValueError as e:
        p.error(str(e))
    out = args.out or os.path.join("runs", f"{args.preset}_s{args.seed}")
    try:
        train(config, out, args.minutes, args.init, args.reset_critic, args.results,
              eval_envs=eval_envs, plot=args.plot)
    except (checkpoint.CheckpointError, heading_models.HeadingModelsError) as e:
        # a missing or corrupt --init, a resume of other settings, a coefficients file that cannot be used
        p.error(str(e))


if __name__ == "__main__":
    main()
