"""Batched MJX collection of one-step heading changes, from states as they occur in episodes.

One sample is one task step of `dt` seconds for one vehicle, which starts cruising straight at its
propeller speed's steady speed (thrust balancing the hull's surge damping; fins at zero angle add no
drag) with a random heading and a depth drawn from [0, 20] m. Two protocols say what comes before
the step and which rudder it holds:

- "pylrauv" (how the paper's Gazebo data was made, PyLrauv's scripts/get_data.py with its random
  `LinearController`): episodes of `episode_steps` steps, the rudder 0 but for one step every 2-4
  steps at a random +-U(0.10, 0.26) rad; every step of every episode is a sample. A sample runs
  from one state read to the next, and PyLrauv reads the state `read_lag` seconds before each step
  ends (READ_LAG, 2.36 s derived from its code), so a sample holds that much of the previous step's
  rudder and misses as much of its own;
- "mask" (the task's own actions): the vehicle holds a *previous* rudder for one step, then the
  *commanded* one for the measured step. The command is one of the five discrete actions or
  uniform in [-0.24, 0.24]; the previous rudder is a discrete action within one action-mask move
  (0.12 rad) of it, so every (previous, command) pair is one the action mask allows.

Each step records two heading changes, summed over physics steps of wrapped differences (exact even
for turns beyond pi): the yaw's (`dpsi`, where the bow points) and the course's (`dcourse`, the
direction of the horizontal velocity, which is what PyLrauv fitted and what the surrogate moves its
vehicle along). They differ by the change of the sideslip angle (`slip_end` at the step's end).

`Collector` / `EpisodeCollector` are jitted `jax.vmap`s over samples / episodes of a fixed batch
size, one compile per step length (and episode length); props, headings, depths and rudders are
inputs, so one program serves every propeller speed.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from rl.task.heading_models import PROTOCOLS
from sim.world import World, heading_of

DISCRETE_RUDDER = (-0.24, -0.12, 0.0, 0.12, 0.24)  # the task's five actions, rad
RUDDER_RANGE = 0.24  # random commands are uniform in [-RUDDER_RANGE, RUDDER_RANGE]
PREV_REACH = 0.12  # the action mask: from action i only i-1, i, i+1 (0.12 rad apart)
DEPTH_RANGE = (0.0, 20.0)  # m
CPU_MAX_BATCH = 1024  # vmapped MJX hung on a 2-core CPU at batch >= 2048
# PyLrauv's LinearController (controllers/action.py): a turn of +-U(0.10, 0.26) rad for one step,
# the next one numpy randint(2, 5) steps later, i.e. 2, 3 or 4 (the upper bound is excluded).
TURN_RANGE = (0.10, 0.26)  # rad
TURN_GAP = (2, 5)  # steps, [low, high) as numpy's integers()
EPISODE_STEPS = 20  # default steps per pylrauv episode (the start, cruising straight, is steady)
# When PyLrauv reads the state (docs/fidelity.md, "PyLrauv's timing, from its code"). Its env.py
# `step` sends the commands with the world paused (they reach the fin and the thruster before the
# first physics step), runs the world for step_time - comm_time (28 s of 30; gz-sim pauses it after
# exactly that many steps), then one comm_time / 2 run for range requests, the state read, and
# another for the acoustic messages. The state topic carries one message per Gazebo physics step
# (max_step_size 0.04 s in its world), and the subscription keeps the newest 10 (KEEP_LAST, depth 10),
# of which a spin takes the oldest: 9 steps before the run's end. Up to its 2024-10 code (the code
# that runs its scripts/get_data.py as committed, and of the 2023 file that holds the paper's prop 30
# models) `get_state` returns the message that the spin in `send_range_requests` took right after
# the long run: the read comes comm_time + 9 x 0.04 s = 2.36 s before its step ends. (From 2025-02
# `get_state` spins for a fresh message after the first 1 s run: 1.36 s.) A sample, read to read,
# starts that long before its own rudder command.
PYLRAUV_COMM_TIME = 2.0  # s, env.py step(comm_time=2)
PYLRAUV_STATE_DEPTH = 10  # messages the state subscription keeps (QoS KEEP_LAST depth)
GAZEBO_STEP = 0.04  # s, max_step_size of PyLrauv's world: one state message per step
PYLRAUV_READ_LAG = PYLRAUV_COMM_TIME + (PYLRAUV_STATE_DEPTH - 1) * GAZEBO_STEP  # 2.36 s
READ_LAG = 2.4  # s: PYLRAUV_READ_LAG in whole physics steps of our 0.1 s (2.36 itself at a 0.04 s step)

# Fields of a sample record (all float32 arrays of one length). `episode` and `step` say where a
# sample sat (mask: every sample its own episode, at step 1 after the previous rudder's step 0);
# `heading0` is the yaw at the measured step's start.
FIELDS = ("prop", "dt", "cmd", "prev", "heading0", "depth", "dpsi", "dcourse", "slip_end", "path", "chord",
          "speed_start", "speed_end", "yaw_rate_start", "fin_start", "dz", "episode", "step")
STEP_FIELDS = ("heading0", "dpsi", "dcourse", "slip_end", "path", "chord", "speed_start", "speed_end",
               "yaw_rate_start", "fin_start", "dz")  # what one measured step returns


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


def course_of(vel: jnp.ndarray) -> jnp.ndarray:
    """Course (rad, CCW from +x): the direction of the horizontal velocity vel [..., >= 2]."""
    return jnp.arctan2(vel[..., 1], vel[..., 0])


def sideslip(heading: jnp.ndarray, vel: jnp.ndarray) -> jnp.ndarray:
    """Course minus yaw (rad), from the horizontal velocity turned into the yaw frame."""
    c, s = jnp.cos(heading), jnp.sin(heading)
    return jnp.arctan2(-s * vel[..., 0] + c * vel[..., 1], c * vel[..., 0] + s * vel[..., 1])


def _whole_steps(world: World, seconds: float) -> int | None:
    """Physics steps in `seconds`, or None where it is not a whole number of them."""
    n = int(round(seconds / world.dt))
    return None if abs(n * world.dt - seconds) > 1e-6 * max(seconds, 1.0) else n


def _substeps(world: World, dt: float) -> int:
    n_sub = _whole_steps(world, dt)
    if not n_sub:
        raise ValueError(f"step length {dt} s is not a whole number of physics steps of {world.dt} s")
    return n_sub


def _measured_step(world: World, data, rudders, prop):
    """Hold rudders[i] over physics step i from `data` (one vehicle): (data, STEP_FIELDS)."""
    no_current = jnp.zeros((1, 3))
    start = world.state_summary(data)

    def body(carry, rudder):
        d, h, c, xy, dpsi, dcourse, path = carry
        d = world.substep(d, rudder[None], prop[None], no_current)
        q, v = d.qpos[0], d.qvel[0]
        h_new, c_new = heading_of(q[3:7]), course_of(v)
        return (d, h_new, c_new, q[:2], dpsi + _wrap(h_new - h), dcourse + _wrap(c_new - c),
                path + jnp.linalg.norm(q[:2] - xy)), None

    h0, xy0 = start["heading"][0], start["pos"][0, :2]
    zero = jnp.float32(0.0)
    (data, _, _, xy1, dpsi, dcourse, path), _ = jax.lax.scan(
        body, (data, h0, course_of(start["vel"][0]), xy0, zero, zero, zero), rudders)
    end = world.state_summary(data)
    return data, {"heading0": h0, "dpsi": dpsi, "dcourse": dcourse,
                  "slip_end": sideslip(end["heading"][0], end["vel"][0]),
                  "path": path, "chord": jnp.linalg.norm(xy1 - xy0),
                  "speed_start": jnp.linalg.norm(start["vel"][0, :2]),
                  "speed_end": jnp.linalg.norm(end["vel"][0, :2]),
                  "yaw_rate_start": start["yaw_rate"][0], "fin_start": start["fins"][0, 0],
                  "dz": end["pos"][0, 2] - start["pos"][0, 2]}


def _start(world: World, heading, depth, v0):
    pos = jnp.stack([jnp.zeros_like(depth), jnp.zeros_like(depth), -depth])[None]
    return world.init(pos, heading[None], v0[None])


def make_sample_fn(world: World, dt: float) -> Callable:
    """Mask protocol, per sample: (prop, heading, depth, prev, cmd, v0) -> STEP_FIELDS scalars."""
    n_sub = _substeps(world, dt)

    def one(prop, heading, depth, prev, cmd, v0):
        data, _ = world.advance(_start(world, heading, depth, v0), prev[None], prop[None], dt)
        return _measured_step(world, data, jnp.full(n_sub, cmd), prop)[1]

    return one


def lag_substeps(world: World, dt: float, read_lag: float) -> int:
    """Physics steps in `read_lag` seconds (0 <= read_lag < dt, a whole number of them)."""
    if not 0.0 <= read_lag < dt:
        raise ValueError(f"read lag {read_lag:g} s must be >= 0 and shorter than the step ({dt:g} s)")
    n_lag = _whole_steps(world, read_lag)
    if n_lag is None:
        raise ValueError(f"read lag {read_lag:g} s is not a whole number of physics steps of {world.dt:g} s")
    return n_lag


def make_episode_fn(world: World, dt: float, read_lag: float = 0.0) -> Callable:
    """PyLrauv protocol, per episode: (prop, heading, depth, rudders [K], v0) -> STEP_FIELDS [K]; each
    step is measured from `read_lag` s before its command (the previous rudder held) to as long
    before the next."""
    n_sub, n_lag = _substeps(world, dt), lag_substeps(world, dt, read_lag)
    held_before = jnp.arange(n_sub) < n_lag

    def one(prop, heading, depth, rudders, v0):
        def step(carry, cmd):
            d, prev = carry
            d, out = _measured_step(world, d, jnp.where(held_before, prev, cmd), prop)
            return (d, cmd), out
        start = (_start(world, heading, depth, v0), jnp.zeros_like(rudders[0]))  # cruising straight before
        return jax.lax.scan(step, start, rudders)[1]

    return one


def _padded(x, batch: int) -> jnp.ndarray:
    x = np.asarray(x)
    return jnp.asarray(np.concatenate([x, np.repeat(x[-1:], batch - len(x), axis=0)]).astype(np.float32))


@dataclasses.dataclass
class Collector:
    """A jitted, vmapped mask-protocol collector for one step length and one batch size."""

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
        v0 = steady_speed(self.world, prop)
        out = self._fn(*(_padded(x, self.batch) for x in (prop, heading, depth, prev, cmd, v0)))
        return {k: np.asarray(v)[:m] for k, v in out.items()}


@dataclasses.dataclass
class EpisodeCollector:
    """A jitted, vmapped pylrauv-protocol collector for one step length and one batch of episodes;
    the episode length is the rudders' second axis (one compile per length)."""

    world: World
    dt: float
    batch: int
    read_lag: float = 0.0

    def __post_init__(self):
        self._fn = jax.jit(jax.vmap(make_episode_fn(self.world, self.dt, self.read_lag)))

    def __call__(self, prop, heading, depth, rudders) -> dict[str, np.ndarray]:
        """Run one batch of episodes (prop, heading, depth [m], rudders [m, K]): STEP_FIELDS [m, K]."""
        m = len(prop)
        if m > self.batch:
            raise ValueError(f"{m} episodes exceed the batch size {self.batch}")
        v0 = steady_speed(self.world, prop)
        out = self._fn(*(_padded(x, self.batch) for x in (prop, heading, depth, rudders, v0)))
        return {k: np.asarray(v)[:m] for k, v in out.items()}


def draw_inputs(rng: np.random.Generator, prop: float, n: int, discrete_fraction: float = 0.5):
    """n mask-protocol sample inputs at one propeller speed: commands (discrete ones cycled evenly,
    the rest uniform), previous rudders allowed by the action mask, random headings and depths."""
    n_disc = int(round(discrete_fraction * n))
    cmd = np.concatenate([np.resize(np.asarray(DISCRETE_RUDDER), n_disc),
                          rng.uniform(-RUDDER_RANGE, RUDDER_RANGE, n - n_disc)])
    choices = np.asarray(DISCRETE_RUDDER)
    allowed = np.abs(choices[None, :] - cmd[:, None]) <= PREV_REACH + 1e-6
    prev = choices[np.argmax(np.where(allowed, rng.random(allowed.shape), -1.0), axis=1)]
    return {"prop": np.full(n, float(prop)), "heading": rng.uniform(-np.pi, np.pi, n),
            "depth": rng.uniform(*DEPTH_RANGE, n), "prev": prev, "cmd": cmd}


def linear_controller_rudders(rng: np.random.Generator, n: int, steps: int) -> np.ndarray:
    """[n, steps] rudders of n PyLrauv LinearController episodes: 0, but a turn of +-U(TURN_RANGE)
    at step TURN_GAP-drawn (2-4) and then every 2-4 steps, each for one step."""
    out = np.zeros((n, steps))
    next_turn = rng.integers(*TURN_GAP, n)
    for k in range(steps):
        turn = np.flatnonzero(next_turn == k)
        out[turn, k] = rng.uniform(*TURN_RANGE, turn.size) * rng.choice([-1.0, 1.0], turn.size)
        next_turn[turn] += rng.integers(*TURN_GAP, turn.size)
    return out


def draw_episodes(rng: np.random.Generator, prop: float, n: int, steps: int):
    """n pylrauv-protocol episode inputs at one propeller speed: headings, depths, rudders [n, steps]."""
    return {"prop": np.full(n, float(prop)), "heading": rng.uniform(-np.pi, np.pi, n),
            "depth": rng.uniform(*DEPTH_RANGE, n), "rudders": linear_controller_rudders(rng, n, steps)}


def episodes_per_model(n_per_model: int, episode_steps: int) -> int:
    """Episodes that give at least n_per_model steps (the last one's tail is left out)."""
    return math.ceil(n_per_model / episode_steps)


def default_batch(requested: int | None) -> int:
    """The batch size: as requested (capped at CPU_MAX_BATCH on CPU), else 1024 on CPU, 8192 on GPU."""
    on_cpu = jax.default_backend() == "cpu"
    if requested is None:
        return CPU_MAX_BATCH if on_cpu else 8192
    return min(requested, CPU_MAX_BATCH) if on_cpu else requested


def collect(world: World, props: Sequence[float], dts: Sequence[float], n_per_model: int,
            batch: int, seed: int = 0, progress: Callable[[int], None] | None = None,
            collectors: dict | None = None, protocol: str = "mask",
            episode_steps: int = EPISODE_STEPS, read_lag: float = 0.0) -> dict[str, np.ndarray]:
    """Samples for every (prop, dt): a dict of FIELDS -> float32 arrays, n_per_model per model.
    `batch` counts samples (mask) or episodes (pylrauv). Within a step length, batches mix
    propeller speeds, so every batch is full but the last. `progress(k)` is called with the number
    of samples done after each batch; `collectors` caches the collectors per dt for reuse.
    `read_lag` (pylrauv only) is how long before each step's end its state is read."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; choose one of {', '.join(PROTOCOLS)}")
    rng = np.random.default_rng(seed)
    collectors = {} if collectors is None else collectors
    if protocol == "mask" and read_lag:
        raise ValueError("a read lag is part of the pylrauv protocol only")
    parts = []
    for dt in dts:
        if protocol == "mask":
            parts += _collect_mask(world, rng, props, float(dt), n_per_model, batch, progress, collectors)
        else:
            parts += _collect_pylrauv(world, rng, props, float(dt), n_per_model, batch, progress, collectors,
                                      episode_steps, read_lag)
    return {k: np.concatenate([p[k] for p in parts]).astype(np.float32) for k in FIELDS}


def _cached(collectors: dict, key, make):
    """The compiled collector of `key` (protocol, dt, batch), built by `make()` the first time."""
    if key not in collectors:
        collectors[key] = make()
    return collectors[key]


def _slices(total: int, batch: int):
    """Consecutive slices of at most `batch` items covering range(total)."""
    return (slice(i, min(i + batch, total)) for i in range(0, total, batch))


def _concat(drawn: list[dict]) -> dict:
    return {k: np.concatenate([d[k] for d in drawn]) for k in drawn[0]}


def _collect_mask(world, rng, props, dt, n_per_model, batch, progress, collectors):
    inputs = _concat([draw_inputs(rng, p, n_per_model) for p in props])
    run = _cached(collectors, ("mask", dt, batch), lambda: Collector(world, dt, batch))
    parts = []
    for sl in _slices(len(inputs["prop"]), batch):
        m = sl.stop - sl.start
        out = run(inputs["prop"][sl], inputs["heading"][sl], inputs["depth"][sl],
                  inputs["prev"][sl], inputs["cmd"][sl])
        out.update({k: inputs[k][sl] for k in ("prop", "prev", "cmd", "depth")},
                   dt=np.full(m, dt), episode=np.arange(sl.start, sl.stop), step=np.ones(m))
        parts.append(out)
        if progress is not None:
            progress(m)
    return parts


def episode_samples(records: dict, inputs: dict, dt: float, episode: np.ndarray, n_ep: int,
                    n_per_model: int) -> dict[str, np.ndarray]:
    """Episodes' step records (STEP_FIELDS [m, K]) as samples, one per step, episode by episode.

    `inputs` are the episodes' prop, depth [m] and rudders [m, K]; `episode` [m] their numbers, the
    n_ep episodes of a propeller speed consecutive: each model keeps its first n_per_model steps."""
    m, steps = inputs["rudders"].shape
    rudders = inputs["rudders"]
    out = dict(records)
    per_episode = {"prop": inputs["prop"], "depth": inputs["depth"], "dt": np.full(m, dt), "episode": episode}
    out.update({k: np.repeat(np.asarray(v)[:, None], steps, axis=1) for k, v in per_episode.items()},
               cmd=rudders, prev=np.concatenate([np.zeros((m, 1)), rudders[:, :-1]], axis=1),  # cruising before
               step=np.broadcast_to(np.arange(steps), (m, steps)))
    keep = (out["episode"] % n_ep) * steps + out["step"] < n_per_model
    return {k: np.asarray(v)[keep] for k, v in out.items()}


def _collect_pylrauv(world, rng, props, dt, n_per_model, batch, progress, collectors, steps, read_lag):
    n_ep = episodes_per_model(n_per_model, steps)
    inputs = _concat([draw_episodes(rng, p, n_ep, steps) for p in props])
    run = _cached(collectors, ("pylrauv", dt, batch, read_lag), lambda: EpisodeCollector(world, dt, batch, read_lag))
    parts = []
    for sl in _slices(len(inputs["prop"]), batch):
        out = run(inputs["prop"][sl], inputs["heading"][sl], inputs["depth"][sl], inputs["rudders"][sl])
        part = episode_samples(out, {k: v[sl] for k, v in inputs.items()}, dt, np.arange(sl.start, sl.stop),
                               n_ep, n_per_model)
        parts.append(part)
        if progress is not None:
            progress(len(part["cmd"]))
    return parts
