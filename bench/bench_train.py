"""Training throughput: env steps/s of whole MAPPO updates (rollout + GAE + PPO epochs), for both
network families at 1v1 and 5v5, compile time reported apart.

    python -m bench.bench_train --out bench_train.json [--networks transformer,rnn]
        [--presets 1v1,5v5] [--num-envs 1024,4096] [--num-steps 16,64] [--cpu]
        [--updates 5] [--repeats 3] [--set KEY=JSON ...]

Each case (every env count with every rollout length) builds the preset's config (CPU-sized with
--cpu, as `rl.learn.train --cpu`; overridden by --num-envs, --num-steps and --set), compiles
`MAPPO.run` for `--updates` updates ahead of time (timed apart) and runs it once to warm up; then
every case is called `--repeats` times, the cases in turn (a drifting load weighs on each alike);
env steps/s = repeats * updates * num_envs * num_steps / time. Writes a JSON list of records (with
the device name) to --out and prints a markdown table.
"""
from __future__ import annotations

import argparse
import json
import time

import jax

from rl.learn.mappo import MAPPO
from rl.learn.presets import get_preset, make_env
from rl.learn.train import device_name, parse_set
from sim import atomic


def prepare_case(network: str, preset: str, num_envs: int | None, updates: int, extra: dict,
                 cpu: bool = False, num_steps: int | None = None) -> dict:
    """One case compiled (timed apart) and run once to warm up."""
    sized = {k: v for k, v in (("num_envs", num_envs), ("num_steps", num_steps)) if v is not None}
    config = get_preset(preset, cpu=cpu, network=network, **sized, **extra)
    env, env_params = make_env(config)
    algo = MAPPO(config, env, env_params)
    state = jax.block_until_ready(jax.jit(algo.init)(jax.random.PRNGKey(0)))
    t0 = time.perf_counter()
    run = jax.jit(algo.run, static_argnums=1, donate_argnums=0).lower(state, updates).compile()
    compile_s = time.perf_counter() - t0
    state, metrics = jax.block_until_ready(run(state))
    record = {"network": network, "preset": preset, "cpu_sized": cpu, "num_envs": config.num_envs,
              "num_minibatches": config.num_minibatches, "update_epochs": config.update_epochs,
              "num_steps": config.num_steps, "n_agents": config.n_agents,
              "n_particles": env.config.n_particles, "tracker": env.config.tracker,
              "updates_per_call": updates, "compile_s": round(compile_s, 2), "device": device_name()}
    return {"run": run, "state": state, "steps": updates * config.steps_per_update, "record": record}


def time_cases(cases: list, repeats: int) -> list:
    """Each case's env steps/s over `repeats` calls, the cases timed in turn (one call of each per
    round), so that a load that drifts during the benchmark weighs on every case alike."""
    seconds = [0.0] * len(cases)
    for _ in range(repeats):
        for i, case in enumerate(cases):
            t0 = time.perf_counter()
            case["state"], metrics = case["run"](case["state"])
            jax.block_until_ready(metrics)
            seconds[i] += time.perf_counter() - t0
    records = []
    for case, elapsed in zip(cases, seconds):
        steps = repeats * case["steps"]
        records.append({**case["record"], "seconds": round(elapsed, 3), "env_steps_per_s": steps / elapsed,
                        "agent_steps_per_s": steps * case["record"]["n_agents"] / elapsed})
    return records


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True)
    p.add_argument("--networks", default="transformer,rnn")
    p.add_argument("--presets", default="1v1,5v5")
    p.add_argument("--num-envs", default=None,
                   help="comma-separated env counts (default 1024,4096; with --cpu the sizing's)")
    p.add_argument("--num-steps", default=None,
                   help="comma-separated rollout lengths, each with every env count (default: the preset's)")
    p.add_argument("--cpu", action="store_true",
                   help="the presets' CPU sizing (rl.learn.presets: CPU_OVERRIDES and a stage's own, as "
                        "rl.learn.train --cpu); --num-envs still overrides (default: the preset's sizes)")
    p.add_argument("--updates", type=int, default=5)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="TrainConfig overrides for every case, value as JSON")
    args = p.parse_args(argv)
    extra = parse_set(args.set)
    counts = args.num_envs or ("" if args.cpu else "1024,4096")
    env_counts = [int(n) if n else None for n in counts.split(",")]  # None: the sizing's own
    lengths = [int(n) for n in args.num_steps.split(",")] if args.num_steps else [None]
    cases = [prepare_case(network, preset, num_envs, args.updates, extra, args.cpu, num_steps)
             for network in args.networks.split(",") for preset in args.presets.split(",")
             for num_envs in env_counts for num_steps in lengths]
    records = time_cases(cases, args.repeats)
    for r in records:
        print(json.dumps(r), flush=True)
    atomic.write_json(args.out, records)
    print(f"\n| network | scenario | envs x steps | minibatches x epochs | particles | env steps/s | compile s "
          f"|  ({records[0]['device']})")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in records:
        print(f"| {r['network']} | {r['preset']} | {r['num_envs']} x {r['num_steps']} | {r['num_minibatches']} x "
              f"{r['update_epochs']} | {r['n_particles']} | {r['env_steps_per_s']:,.0f} | {r['compile_s']:.1f} |")


if __name__ == "__main__":
    main()
