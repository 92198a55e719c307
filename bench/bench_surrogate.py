"""Table I benchmark: UTracking env-steps/s on the JaxLrauv surrogate under a random valid policy.

    python bench/bench_surrogate.py --out results.json [--configs 1,2,3,4,5] [--envs 1,128,1024,4096]
                                    [--particles 2000,5000] [--tracker pf] [--steps 100] [--repeats 3]

Config n means nAnT. Each (config, n_envs) compiles a jitted lax.scan of `--steps` vmapped env steps
(auto-reset included, horizon 256) and times `--repeats` calls after the first (compile time is
reported apart). Prints a markdown table with the paper's numbers (one H100) beside ours, and the
filter floor: particle updates per env step (agents x targets x particles) and the rate achieved.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from rl.surrogate import SurrogateDynamics  # noqa: E402
from rl.task import TaskConfig, UTracking  # noqa: E402

# Paper Table I (env steps/s, one H100): config -> {n_envs: value}.
PAPER = {1: {1: 1289, 128: 68508, 1024: 81686}, 2: {1: 1068, 128: 19712, 1024: 21534},
         3: {1: 1053, 128: 9128, 1024: 9786}, 4: {1: 1020, 128: 5180, 1024: 5450},
         5: {1: 936, 128: 3469, 1024: 3574}}


def make_rollout(env: UTracking, params, n_envs: int, n_steps: int):
    def random_valid(key, action_mask):
        # Uniform over the allowed actions of each agent.
        logits = jnp.where(action_mask, 0.0, -jnp.inf)
        return jax.random.categorical(key, logits).astype(jnp.int32)

    def one_step(carry, key):
        obs, state = carry
        k_act, k_env = jax.random.split(key)
        actions = random_valid(k_act, obs.action_mask)
        obs, state, reward, done, info = env.step(k_env, state, actions, params)
        return (obs, state), (reward.mean(), info["tracking_error"].mean())

    def rollout(key, obs, state):
        keys = jax.random.split(key, (n_steps, n_envs))
        (obs, state), (r, e) = jax.lax.scan(jax.vmap(one_step), (obs, state), keys)
        return obs, state, r.mean(), e.mean()

    return jax.jit(rollout)


def bench_one(n: int, n_envs: int, particles: int, args) -> dict:
    cfg = TaskConfig(n_agents=n, n_targets=n, n_particles=particles, tracker=args.tracker)
    env = UTracking(cfg, SurrogateDynamics())
    params = env.default_params(horizon=256)
    key = jax.random.PRNGKey(0)
    obs, state = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(jax.random.split(key, n_envs), params)
    rollout = make_rollout(env, params, n_envs, args.steps)
    t0 = time.perf_counter()
    out = rollout(key, obs, state)
    jax.block_until_ready(out)
    first = time.perf_counter() - t0
    times = []
    for i in range(args.repeats):
        t0 = time.perf_counter()
        out = rollout(jax.random.PRNGKey(i + 1), out[0], out[1])
        jax.block_until_ready(out)
        times.append(time.perf_counter() - t0)
    best = min(times)
    sps = n_envs * args.steps / best
    per_step = n * n * particles if args.tracker == "pf" else 0
    return dict(config=f"{n}A{n}T", particles=particles, n_agents=n, n_targets=n, n_envs=n_envs,
                steps=args.steps, compile_s=first - best, run_s=best, env_steps_per_s=sps,
                particle_updates_per_env_step=per_step,
                particle_updates_per_s=sps * per_step, paper=PAPER[n].get(n_envs))


def markdown(rows: list[dict], envs: list[int]) -> str:
    head = "| config | " + " | ".join(f"{e} envs (ours / paper)" for e in envs) + \
           " | compile s (largest) | particle updates / env step |"
    lines = [head, "|" + " --- |" * (len(envs) + 3)]
    for cfg in dict.fromkeys(r["config"] for r in rows):
        cells, last = [], None
        for e in envs:
            r = next((r for r in rows if r["config"] == cfg and r["n_envs"] == e), None)
            if r is None:
                cells.append("-")
                continue
            last = r
            paper = f"{r['paper']:,}" if r["paper"] else "-"
            ratio = f" ({r['env_steps_per_s'] / r['paper']:.1f}x)" if r["paper"] else ""
            cells.append(f"{r['env_steps_per_s']:,.0f} / {paper}{ratio}")
        lines.append(f"| {cfg} | " + " | ".join(cells) +
                     f" | {last['compile_s']:.1f} | {last['particle_updates_per_env_step']:,} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="JSON file to write")
    ap.add_argument("--configs", default="1,2,3,4,5", help="n for each nAnT config")
    ap.add_argument("--envs", default="1,128,1024,4096", help="numbers of parallel environments")
    ap.add_argument("--particles", default=f"{TaskConfig.n_particles},5000",
                    help="particle counts (the default is TaskConfig's, shown accurate as 5000)")
    ap.add_argument("--tracker", default="pf", choices=("pf", "ls"))
    ap.add_argument("--steps", type=int, default=100, help="env steps per timed call")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    configs = [int(c) for c in args.configs.split(",")]
    envs = [int(e) for e in args.envs.split(",")]
    particle_counts = [int(p) for p in args.particles.split(",")] if args.tracker == "pf" else [0]
    meta = dict(device=str(jax.devices()[0]), backend=jax.default_backend(), jax=jax.__version__,
                python=platform.python_version(), tracker=args.tracker, steps=args.steps,
                repeats=args.repeats)
    rows = []
    for particles in particle_counts:
        for n in configs:
            for e in envs:
                r = bench_one(n, e, particles, args)
                rows.append(r)
                print(f"{r['config']} {e:>5} envs, {particles} particles: "
                      f"{r['env_steps_per_s']:>12,.0f} env-steps/s  compile {r['compile_s']:.1f} s  "
                      f"{r['particle_updates_per_s'] / 1e6:,.1f} M particle-updates/s", flush=True)
                with open(args.out, "w") as f:  # rewritten after each row: a partial run still counts
                    json.dump(dict(meta=meta, rows=rows), f, indent=1)
    for particles in particle_counts:
        print(f"\n{meta['device']} ({meta['backend']}), jax {meta['jax']}, {args.tracker}, "
              f"{particles} particles, best of {args.repeats} x {args.steps} steps\n")
        print(markdown([r for r in rows if r["particles"] == particles], envs))


if __name__ == "__main__":
    main()
