"""Batched MJX collection of one-step heading changes, from states as they occur in episodes.

One sample is one task step of `dt` seconds for one vehicle:
1. the vehicle starts cruising straight at its propeller speed's steady speed (thrust balancing the
   hull's surge damping; fins at zero angle add no drag), with a random heading and a depth drawn
   from [0, 20] m;
2. it holds the *previous* rudder for one step of the same length (so yaw rate, fin angle and the
   speed lost in a turn are those an episode would bring into the step);
3. it holds the *commanded* rudder for one step, during which the heading change (per physics step,
   wrapped, then summed: exact even for turns beyond pi) and the horizontal path length are tracked.

The commanded rudder is one of the five discrete actions or uniform in [-0.24, 0.24]; the previous
rudder is a discrete action within one action-mask move (0.12 rad) of the command, so every
(previous, command) pair is one the action mask allows (in-between commands get the discrete
values bracketing them).

`Collector` is a jitted `jax.vmap` over samples of a fixed batch size, one compile per step length;
props, headings, depths and rudders are inputs, so one program serves every propeller speed.
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from sim.world import World, heading_of

DISCRETE_RUDDER = (-0.24, -0.12, 0.0, 0.12, 0.24)  # the task's five actions, rad
RUDDER_RANGE = 0.24  # random commands are uniform in [-RUDDER_RANGE, RUDDER_RANGE]
PREV_REACH = 0.12  # the action mask: from action i only i-1, i, i+1 (0.12 rad apart)
DEPTH_RANGE = (0.0, 20.0)  # m
CPU_MAX_BATCH = 1024  # vmapped MJX hangs on this 2-core CPU at batch >= 2048 (MJX-NOTES.md)

# Fields of a sample record (all float32 arrays of one length).
FIELDS = ("prop", "dt", "cmd", "prev", "heading0", "depth", "dpsi", "path", "chord",
          "speed_start", "speed_end", "yaw_rate_start", "fin_start", "dz")


def steady_speed(world: World, prop: np.ndarray) -> np.ndarray:
    """Straight-line steady speed (m/s) at propeller speed `prop` (rad/s): thrust = surge damping."""
    p = world.params
    omega = np.clip(np.asarray(prop, np.float64), -float(p.max_prop), float(p.max_prop))
    thrust = float(p.thrust_gain) * np.abs(omega) * omega
    quad, lin = -float(p.damping_quadratic[0]), -float(p.damping_linear[0])  # >= 0
    if quad <= 0.0:
        return thrust / lin
    return np.sign(thrust) * (-lin + np.sqrt(lin * lin + 4.0 * quad * np.abs(thrust))) / (2.0 * quad)


def _wrap(a: jnp.ndarray) -> jnp.ndarray:
    return jnp.arctan2(jnp.sin(a), jnp.cos(a))


def make_sample_fn(world: World, dt: float) -> Callable:
    """Per-sample function (prop, heading, depth, prev, cmd, v0) -> dict of scalars (see FIELDS)."""
    n_sub = int(round(dt / world.dt))
    if n_sub < 1 or abs(n_sub * world.dt - dt) > 1e-6 * max(dt, 1.0):
        raise ValueError(f"step length {dt} s is not a whole number of physics steps of {world.dt} s")
    no_current = jnp.zeros((1, 3))

    def one(prop, heading, depth, prev, cmd, v0):
        pos = jnp.stack([jnp.zeros_like(depth), jnp.zeros_like(depth), -depth])[None]
        data = world.init(pos, heading[None], v0[None])
        data, _ = world.advance(data, prev[None], prop[None], dt)
        start = world.state_summary(data)

        def body(carry, _):
            d, h, xy, dpsi, path = carry
            d = world.substep(d, cmd[None], prop[None], no_current)
            q = d.qpos[0]
            h_new = heading_of(q[3:7])
            return (d, h_new, q[:2], dpsi + _wrap(h_new - h), path + jnp.linalg.norm(q[:2] - xy)), None

        h0, xy0 = start["heading"][0], start["pos"][0, :2]
        (data, _, xy1, dpsi, path), _ = jax.lax.scan(
            body, (data, h0, xy0, jnp.float32(0.0), jnp.float32(0.0)), None, length=n_sub)
        end = world.state_summary(data)
        return {"dpsi": dpsi, "path": path, "chord": jnp.linalg.norm(xy1 - xy0),
                "speed_start": jnp.linalg.norm(start["vel"][0, :2]),
                "speed_end": jnp.linalg.norm(end["vel"][0, :2]),
                "yaw_rate_start": start["yaw_rate"][0], "fin_start": start["fins"][0, 0],
                "dz": end["pos"][0, 2] - start["pos"][0, 2]}

    return one


@dataclasses.dataclass
class Collector:
    """A jitted, vmapped collector for one step length and one batch size."""

    world: World
    dt: float
    batch: int

    def __post_init__(self):
        self._fn = jax.jit(jax.vmap(make_sample_fn(self.world, self.dt)))

    def __call__(self, prop, heading, depth, prev, cmd) -> dict[str, np.ndarray]:
        """Run one batch (inputs [m], m <= batch; padded to the batch size so nothing recompiles)."""
        m = len(prop)
        if m > self.batch:
            raise ValueError(f"{m} samples exceed the batch size {self.batch}")
        pad = lambda x: np.concatenate([x, np.repeat(x[-1:], self.batch - m)]).astype(np.float32)  # noqa: E731
        v0 = steady_speed(self.world, prop)
        out = self._fn(*(jnp.asarray(pad(np.asarray(x))) for x in (prop, heading, depth, prev, cmd, v0)))
        return {k: np.asarray(v)[:m] for k, v in out.items()}


def draw_inputs(rng: np.random.Generator, prop: float, n: int, discrete_fraction: float = 0.5):
    """n sample inputs at one propeller speed: commands (discrete ones cycled evenly, the rest
    uniform), previous rudders allowed by the action mask, random headings and depths."""
    n_disc = int(round(discrete_fraction * n))
    cmd = np.concatenate([np.resize(np.asarray(DISCRETE_RUDDER), n_disc),
                          rng.uniform(-RUDDER_RANGE, RUDDER_RANGE, n - n_disc)])
    choices = np.asarray(DISCRETE_RUDDER)
    allowed = np.abs(choices[None, :] - cmd[:, None]) <= PREV_REACH + 1e-6
    prev = choices[np.argmax(np.where(allowed, rng.random(allowed.shape), -1.0), axis=1)]
    return {"prop": np.full(n, float(prop)), "heading": rng.uniform(-np.pi, np.pi, n),
            "depth": rng.uniform(*DEPTH_RANGE, n), "prev": prev, "cmd": cmd}


def default_batch(requested: int | None) -> int:
    """The batch size: as requested (capped at CPU_MAX_BATCH on CPU), else 1024 on CPU, 8192 on GPU."""
    on_cpu = jax.default_backend() == "cpu"
    if requested is None:
        return CPU_MAX_BATCH if on_cpu else 8192
    return min(requested, CPU_MAX_BATCH) if on_cpu else requested


def collect(world: World, props: Sequence[float], dts: Sequence[float], n_per_model: int,
            batch: int, seed: int = 0, progress: Callable[[int], None] | None = None,
            collectors: dict | None = None) -> dict[str, np.ndarray]:
    """Samples for every (prop, dt): a dict of FIELDS -> float32 arrays. Within a step length,
    batches mix propeller speeds, so every batch is full but the last. `progress(k)` is called with
    the number of samples done after each batch; `collectors` caches Collector per dt for reuse."""
    rng = np.random.default_rng(seed)
    collectors = {} if collectors is None else collectors
    parts = []
    for dt in dts:
        inputs = [draw_inputs(rng, p, n_per_model) for p in props]
        inputs = {k: np.concatenate([d[k] for d in inputs]) for k in inputs[0]}
        key = (float(dt), batch)
        if key not in collectors:
            collectors[key] = Collector(world, float(dt), batch)
        run = collectors[key]
        total = len(inputs["prop"])
        for i in range(0, total, batch):
            sl = slice(i, min(i + batch, total))
            out = run(inputs["prop"][sl], inputs["heading"][sl], inputs["depth"][sl],
                      inputs["prev"][sl], inputs["cmd"][sl])
            out.update({k: inputs[k][sl] for k in ("prop", "prev", "cmd", "depth")},
                       heading0=inputs["heading"][sl], dt=np.full(sl.stop - sl.start, float(dt)))
            parts.append(out)
            if progress is not None:
                progress(sl.stop - sl.start)
    return {k: np.concatenate([p[k] for p in parts]).astype(np.float32) for k in FIELDS}
