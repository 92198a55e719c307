"""Target motion: the `TargetMotion` seam, and the task's default motion (straight, with a random
turn every k steps).

Targets cruise at a fraction of the agents' speed (presets, the paper's: slow 0.3x, moderate 0.5x,
fast 0.6x, very fast 0.8x) and are moved by the same `Dynamics` as the agents; a `TargetMotion`
gives their rudder each step. It owns its state (`TaskState.motion`) and its traced parameters
(`TaskParams.motion`, built by its `default_params`, varied per episode by a sweep), and tells the
particle filter what it needs of the targets' manoeuvres (`schedule`), so a filter predicting them
always predicts the motion the task runs. `rl.task.env.TARGET_MOTIONS` names the motions
(`TaskConfig.target_motion`); a new one is a file with its class and a line there.

`TURNS` ("turns", the paper's): the rudder is 0 except on a direction-change step, where a random
angle of magnitude in [rudder_min, rudder_max] and random sign is held for that one step; the gap k
to the next change is drawn uniformly from [interval_min, interval_max] steps.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import jax
import jax.numpy as jnp
from flax import struct

SPEED_PRESETS = {"slow": 0.3, "moderate": 0.5, "fast": 0.6, "very_fast": 0.8}


@struct.dataclass
class Schedule:
    """The targets' manoeuvres as the particle filter predicts them (traced): every k ~
    U{interval_min..interval_max} steps, a rudder of random side and magnitude U(rudder_min,
    rudder_max) rad held for one step."""

    interval_min: jax.Array  # int32 steps
    interval_max: jax.Array
    rudder_min: jax.Array  # rad
    rudder_max: jax.Array


class TargetMotion(Protocol):
    """Every target's rudder, step by step. Pure and jittable; `params` is the motion's own pytree."""

    def default_params(self) -> Any:
        """The motion's parameter pytree (what `UTracking.default_params` puts in TaskParams.motion)."""
        ...

    def start(self, key: jax.Array, n_targets: int, params: Any) -> Any:
        """The motion's state at an episode's start."""
        ...

    def step(self, key: jax.Array, state: Any, params: Any) -> tuple[jax.Array, Any]:
        """(rudder [T] rad for this step, the state for the next step)."""
        ...

    def schedule(self, params: Any) -> Schedule:
        """What the particle filter should predict of these targets' manoeuvres."""
        ...


def draw_interval(key: jax.Array, shape, k_min: jax.Array, k_max: jax.Array) -> jax.Array:
    """Steps until the next direction change, uniform on [k_min, k_max] (int32)."""
    return jax.random.randint(key, shape, k_min, k_max + 1, dtype=jnp.int32)


def rudder_step(key: jax.Array, countdown: jax.Array, k_min, k_max, rudder_min, rudder_max):
    """One step of every target's turns. countdown [T] (steps left before a change).

    Returns (rudder [T] rad for this step, countdown for the next step)."""
    k_int, k_mag, k_sign = jax.random.split(key, 3)
    change = countdown <= 1
    shape = countdown.shape
    magnitude = jax.random.uniform(k_mag, shape, minval=rudder_min, maxval=rudder_max)
    sign = jnp.where(jax.random.bernoulli(k_sign, 0.5, shape), 1.0, -1.0)
    rudder = jnp.where(change, sign * magnitude, 0.0)
    countdown = jnp.where(change, draw_interval(k_int, shape, k_min, k_max), countdown - 1)
    return rudder, countdown


@dataclass(frozen=True)
class TurnSchedule:
    """Straight, and every k ~ U{interval} steps one step at a rudder of random sign and magnitude
    U(rudder) rad. Its parameters are the `Schedule` itself (these bounds are their defaults); its
    state is every target's countdown [T] (int32 steps to its next direction change)."""

    interval: tuple = (5, 15)  # (k_min, k_max) steps between direction changes
    rudder: tuple = (0.10, 0.25)  # rad, magnitude of the rudder on a direction-change step

    def default_params(self) -> Schedule:
        return Schedule(interval_min=jnp.int32(self.interval[0]), interval_max=jnp.int32(self.interval[1]),
                        rudder_min=jnp.float32(self.rudder[0]), rudder_max=jnp.float32(self.rudder[1]))

    def start(self, key: jax.Array, n_targets: int, params: Schedule) -> jax.Array:
        return draw_interval(key, (n_targets,), params.interval_min, params.interval_max)

    def step(self, key: jax.Array, countdown: jax.Array, params: Schedule):
        return rudder_step(key, countdown, params.interval_min, params.interval_max,
                           params.rudder_min, params.rudder_max)

    def schedule(self, params: Schedule) -> Schedule:
        return params


TURNS = TurnSchedule()  # the task's targets by default
