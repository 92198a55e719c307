"""Benchmark of the MJX world: physics substeps/s and 30-s env-steps/s for scenes of 2 vehicles
(1 agent + 1 target) and 10 vehicles (5 + 5) at several batch sizes, compile time apart.

    python bench/bench_world.py --out results.json [--batches 1 128 1024 8192] [--layout fast scene]

An env-step advances every vehicle of one environment by 30 s of simulated time (the task step).
"""
from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp

from sim import atomic, scene
from sim.world import World

GAZEBO_ENV_STEPS = {2: 2.7, 10: 0.2}  # paper Table I, one vehicle pair / five pairs


def bench_one(world: World, n_vehicles: int, batch: int, step_s: float, repeats: int) -> dict:
    n_agents = n_vehicles // 2
    key = jax.random.PRNGKey(0)
    pos = jax.random.uniform(key, (batch, n_vehicles, 3), minval=-200.0, maxval=200.0).at[..., 2].set(-5.0)
    heading = jax.random.uniform(key, (batch, n_vehicles), minval=-3.14, maxval=3.14)
    speed = jnp.full((batch, n_vehicles), 1.0)
    rudder = jax.random.uniform(key, (batch, n_vehicles), minval=-0.24, maxval=0.24)
    prop = jnp.full((batch, n_vehicles), 30.0)
    data = jax.jit(jax.vmap(world.init))(pos, heading, speed)
    step = jax.jit(jax.vmap(lambda d, r, p: world.advance(d, r, p, step_s, n_agents=n_agents)))
    t0 = time.perf_counter()
    compiled = step.lower(data, rudder, prop).compile()
    compile_s = time.perf_counter() - t0
    out = compiled(data, rudder, prop)
    jax.block_until_ready(out)
    t0 = time.perf_counter()
    for _ in range(repeats):
        out = compiled(out[0], rudder, prop)
    jax.block_until_ready(out)
    run_s = (time.perf_counter() - t0) / repeats
    n_sub = int(round(step_s / world.dt))
    return {"vehicles": n_vehicles, "batch": batch, "layout": world.layout, "physics_dt": world.dt,
            "compile_s": compile_s, "s_per_env_step": run_s, "env_steps_per_s": batch / run_s,
            "substeps_per_s": batch * n_sub / run_s, "vehicle_substeps_per_s": batch * n_sub * n_vehicles / run_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="JSON file for the results")
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 128, 1024, 8192], help="environments per call")
    ap.add_argument("--vehicles", type=int, nargs="+", default=[2, 10], help="vehicles per environment")
    ap.add_argument("--layout", nargs="+", default=["fast"], choices=["fast", "scene"], help="world layouts")
    ap.add_argument("--dt", type=float, nargs="+", default=[None], help="physics steps to try (default: the model's)")
    ap.add_argument("--step-s", type=float, default=30.0, help="simulated seconds per env-step")
    ap.add_argument("--repeats", type=int, default=3, help="timed calls per point")
    args = ap.parse_args()
    rows = []
    for dt in args.dt:
        for layout in args.layout:
            for nv in args.vehicles:
                names = scene.vehicle_names(nv // 2, nv - nv // 2)
                world = World(timestep=dt, layout=layout, names=names if layout == "scene" else None)
                for b in args.batches:
                    reps = 1 if b == 1 else args.repeats
                    row = bench_one(world, nv, b, args.step_s, reps)
                    row["gazebo_env_steps_per_s"] = GAZEBO_ENV_STEPS.get(nv)
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    result = {"device": str(jax.devices()[0].device_kind), "jax": jax.__version__, "rows": rows}
    atomic.write_json(args.out, result)
    print("| vehicles | layout | dt | batch | env-steps/s | substeps/s | compile s | Gazebo |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['vehicles']} | {r['layout']} | {r['physics_dt']} | {r['batch']} | {r['env_steps_per_s']:,.1f} | "
              f"{r['substeps_per_s']:,.0f} | {r['compile_s']:.1f} | {r['gazebo_env_steps_per_s']} |")


if __name__ == "__main__":
    main()
