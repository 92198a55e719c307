"""Drive one LRAUV through a straight leg and a 9-degree turn on MJX and print what Gazebo's system
tests expect beside what this world gives.  python -m sim.demo [--prop 31.4] [--rudder-deg 9]"""
from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp

from sim import cli
from sim.scene import ModelError
from sim.world import World


def main(argv=None) -> None:
    ap = cli.ArgumentParser(prog="python -m sim.demo", description=__doc__)
    ap.add_argument("--prop", type=float, default=31.4, help="propeller speed, rad/s (Gazebo test: 300 rpm)")
    ap.add_argument("--rudder-deg", type=float, default=9.0, help="rudder angle in the turn, degrees")
    ap.add_argument("--seconds", type=float, default=200.0, help="length of each leg, s (multiple of 10)")
    args = ap.parse_args(argv)
    try:
        world = World()
    except ModelError as e:  # models/lrauv.xml edited into a model that cannot be used
        ap.error(str(e))
    advance = jax.jit(lambda d, r: world.advance(d, r, jnp.full(1, args.prop), 10.0))
    data = world.init(jnp.zeros((1, 3)), jnp.zeros(1), jnp.zeros(1))
    t0 = time.perf_counter()
    for leg, rudder in (("straight, from rest", 0.0), (f"turn, rudder {args.rudder_deg:g} deg", math.radians(args.rudder_deg))):
        for _ in range(int(round(args.seconds / 10.0))):
            data, _ = advance(data, jnp.full(1, rudder, jnp.float32))
        s = world.state_summary(data)
        speed = float(jnp.linalg.norm(s["vel"][0]))
        yaw_rate = float(s["yaw_rate"][0])
        radius = speed / abs(yaw_rate) if abs(yaw_rate) > 1e-6 else math.inf
        print(f"{leg:28s} speed {speed:.3f} m/s  yaw rate {yaw_rate:+.4f} rad/s  turning radius {radius:8.1f} m  "
              f"depth {-float(s['pos'][0, 2]):.3f} m")
    print(f"Gazebo LRAUV system tests: straight at 300 rpm 1.0 +- 0.06 m/s; at 1 m/s, rudder 9 deg: yaw rate "
          f"0.037 +- 0.0023 rad/s (radius about 27 m).  [{2 * args.seconds:.0f} s simulated in "
          f"{time.perf_counter() - t0:.1f} s wall, compile included, physics step {world.dt} s]")


if __name__ == "__main__":
    main()
