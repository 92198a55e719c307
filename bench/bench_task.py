"""Table I benchmark: UTracking env-steps/s under a random valid policy, on the JaxLrauv surrogate
(default) or on the MJX world (`--world mjx`, compared with Gazebo's column).

    python bench/bench_task.py --out results.json [--configs 1,2,3,4,5] [--envs 1,128,1024,4096]
                                    [--particles 2000,5000] [--tracker pf] [--steps 100] [--repeats 3]

Config n means nAnT. Each (config, n_envs) compiles a jitted lax.scan of `--steps` vmapped env steps
(auto-reset included, horizon 256) and times `--repeats` calls after the first (compile time is
reported apart). Prints a markdown table with the paper's numbers (one H100) beside ours, and the
filter floor: particle updates per env step (agents x targets x particles) and the rate achieved.
With --filter-only the same loop runs only the trackers' update on the env's measurements (ms per
batch step for both, so the env's overhead over its filter is the difference).
"""
from __future__ import annotations

import argparse
import platform
import time

import jax

from rl.baselines import scripted
from rl.learn.episodes import start_episodes, step_episodes
from rl.learn.presets import TRAIN_PARTICLES
from rl.task import TaskConfig, UTracking, acoustics
from rl.task.scenarios import make
from rl.task.trackers.particle_filter import FILTERS
from rl.task.worlds.surrogate import SurrogateDynamics
from sim import atomic

# Paper Table I (env steps/s, one H100): config -> {n_envs: value}.
PAPER = {1: {1: 1289, 128: 68508, 1024: 81686}, 2: {1: 1068, 128: 19712, 1024: 21534},
         3: {1: 1053, 128: 9128, 1024: 9786}, 4: {1: 1020, 128: 5180, 1024: 5450},
         5: {1: 936, 128: 3469, 1024: 3574}}
# Gazebo's column of Table I (one env; the paper ran Gazebo one environment at a time).
GAZEBO = {1: 2.7, 2: 1.0, 3: 0.4, 4: 0.3, 5: 0.2}


def make_rollout(env: UTracking, params, actor, n_envs: int, n_steps: int):
    """A jitted `rollout(key, carry) -> (carry, mean reward, mean tracking error)`: `n_steps` steps of
    `n_envs` envs under `actor` (the random valid policy), on the one episode loop (rl.learn.episodes)."""
    def keys_of(key):
        k_act, k_env = jax.random.split(key)
        return k_act, jax.random.split(k_env, n_envs)

    def rollout(key, carry):
        carry, (info, _, reward) = step_episodes(env, params, actor, carry, jax.random.split(key, n_steps), keys_of)
        return carry, reward.mean(), info["tracking_error"].mean()

    return jax.jit(rollout)


def make_filter_rollout(env: UTracking, params, n_envs: int, n_steps: int):
    """Only the trackers' update, fed like in the env (ranges from spawn-like positions, links)."""
    cfg = env.config
    turn_gain, schedule = env.target_turn_gain(params), env.target_motion.schedule(params.motion)

    def one_step(tracker_state, key, pos, target_z):
        k_r, k_c, k_t = jax.random.split(key, 3)
        agents, tgts = pos[:cfg.n_agents], pos[cfg.n_agents:]
        ranges, ok = acoustics.ranges(k_r, agents, tgts, params.range_sigma, params.range_loss, params.range_max)
        received = acoustics.links(k_c, agents, params.comm_loss, params.comm_max)
        mask, missed = acoustics.heard(received, ok)
        # as the env does
        silence = (missed, params.range_loss, params.range_max) if env.filter.weigh_lost_pings else None
        tracker_state, est, *_ = env.tracker.update(k_t, tracker_state, agents, ranges, mask, target_z, cfg.step_s,
                                                   silence, params.range_sigma, turn_gain, schedule)
        return tracker_state, est.mean()

    def rollout(key, tracker_state, pos, target_z):
        step = jax.vmap(one_step)

        def body(s, k):
            s, e = step(s, jax.random.split(k, n_envs), pos, target_z)
            return s, e.mean()

        return jax.lax.scan(body, tracker_state, jax.random.split(key, n_steps))

    return jax.jit(rollout)


def timed(fn, first_args, next_args, repeats):
    """(compile-and-first-call seconds, best call seconds)."""
    t0 = time.perf_counter()
    out = fn(*first_args)
    jax.block_until_ready(out)
    first = time.perf_counter() - t0
    times = []
    for i in range(repeats):
        t0 = time.perf_counter()
        out = fn(*next_args(i, out))
        jax.block_until_ready(out)
        times.append(time.perf_counter() - t0)
    return first, min(times)


def filter_settings(args) -> dict:
    """The particle filter of the command line (default: the task's)."""
    return dict(pf_filter=args.filter)


def bench_filter(n: int, n_envs: int, particles: int, args) -> dict:
    env, params = make(None, SurrogateDynamics(), n_agents=n, n_targets=n, n_particles=particles,
                       **filter_settings(args))
    obs, state = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(
        jax.random.split(jax.random.PRNGKey(0), n_envs), params)
    pos = jax.vmap(env.dynamics.kinematics)(state.dyn).pos
    rollout = make_filter_rollout(env, params, n_envs, args.steps)
    first, best = timed(rollout, (jax.random.PRNGKey(0), state.tracker, pos, state.target_z),
                        lambda i, out: (jax.random.PRNGKey(i + 1), out[0], pos, state.target_z),
                        args.repeats)
    return dict(config=f"{n}A{n}T", particles=particles, n_envs=n_envs, steps=args.steps,
                compile_s=first - best, filter_ms_per_batch_step=1e3 * best / args.steps,
                particle_updates_per_s=n * n * particles * n_envs * args.steps / best)


def bench_one(n: int, n_envs: int, particles: int, args) -> dict:
    env, params = make(None, args.world, {"horizon": 256}, n_agents=n, n_targets=n, n_particles=particles,
                       tracker=args.tracker, **filter_settings(args))
    key = jax.random.PRNGKey(0)
    actor = scripted("random")
    carry = jax.jit(lambda k: start_episodes(env, params, actor, jax.random.split(k, n_envs)))(key)
    rollout = make_rollout(env, params, actor, n_envs, args.steps)
    first, best = timed(rollout, (key, carry), lambda i, out: (jax.random.PRNGKey(i + 1), out[0]), args.repeats)
    sps = n_envs * args.steps / best
    per_step = n * n * particles if args.tracker == "pf" else 0
    return dict(config=f"{n}A{n}T", particles=particles, n_agents=n, n_targets=n, n_envs=n_envs,
                steps=args.steps, compile_s=first - best, run_s=best, env_steps_per_s=sps,
                env_ms_per_batch_step=1e3 * best / args.steps,
                particle_updates_per_env_step=per_step,
                particle_updates_per_s=sps * per_step, world=args.world,
                paper=(PAPER[n].get(n_envs) if args.world == "surrogate" else GAZEBO[n]))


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


def row_line(r: dict, n_envs: int, particles: int) -> str:
    if "filter_ms_per_batch_step" in r:
        return (f"filter {r['config']} {n_envs:>5} envs, {particles} particles: "
                f"{r['filter_ms_per_batch_step']:.3f} ms per batch step, "
                f"{r['particle_updates_per_s'] / 1e6:,.1f} M particle-updates/s")
    return (f"{r['config']} {n_envs:>5} envs, {particles} particles: {r['env_steps_per_s']:>12,.0f} env-steps/s  "
            f"({r['env_ms_per_batch_step']:.3f} ms per batch step)  compile {r['compile_s']:.1f} s  "
            f"{r['particle_updates_per_s'] / 1e6:,.1f} M particle-updates/s")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="JSON file to write")
    ap.add_argument("--configs", default="1,2,3,4,5", help="n for each nAnT config")
    ap.add_argument("--envs", default="1,128,1024,4096", help="numbers of parallel environments")
    ap.add_argument("--particles", default=f"{TRAIN_PARTICLES},{TaskConfig.n_particles}",
                    help="particle counts (default: training's 2000 and the task's 5000, the paper's)")
    ap.add_argument("--tracker", default="pf", choices=("pf", "ls"))
    ap.add_argument("--filter", default=TaskConfig.pf_filter, choices=tuple(FILTERS),
                    help="the particle filter (rl.task.TaskConfig.pf_filter)")
    ap.add_argument("--world", default="surrogate", choices=("surrogate", "mjx"),
                    help="vehicle dynamics: the fitted surrogate (paper: JaxLrauv columns) or the MJX "
                         "world (paper: Gazebo, one env)")
    ap.add_argument("--steps", type=int, default=100, help="env steps per timed call")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--filter-only", action="store_true",
                    help="time only the particle filters' update (ms per batch step)")
    args = ap.parse_args(argv)
    configs = [int(c) for c in args.configs.split(",")]
    envs = [int(e) for e in args.envs.split(",")]
    particle_counts = [int(p) for p in args.particles.split(",")] if args.tracker == "pf" else [0]
    meta = dict(device=str(jax.devices()[0]), backend=jax.default_backend(), jax=jax.__version__,
                python=platform.python_version(), tracker=args.tracker, steps=args.steps,
                filter=args.filter,
                repeats=args.repeats)
    rows = []
    bench, meta = (bench_filter, dict(meta, filter_only=True)) if args.filter_only else (bench_one, meta)
    for particles in particle_counts:
        for n in configs:
            for e in envs:
                r = bench(n, e, particles, args)
                rows.append(r)
                print(row_line(r, e, particles), flush=True)
                atomic.write_json(args.out, dict(meta=meta, rows=rows))  # after each row: a partial run counts
    if args.filter_only:
        return
    for particles in particle_counts:
        print(f"\n{meta['device']} ({meta['backend']}), jax {meta['jax']}, {args.tracker}, "
              f"{particles} particles, best of {args.repeats} x {args.steps} steps\n")
        print(markdown([r for r in rows if r["particles"] == particles], envs))


if __name__ == "__main__":
    main()
