"""Target motion: straight at a fraction of the agents' speed, with a random turn every k steps.

Presets (paper): slow 0.3x, moderate 0.5x, fast 0.6x, very fast 0.8x of the agents' speed. The
rudder is 0 except on a direction-change step, where a random angle of magnitude in
[rudder_min, rudder_max] and random sign is held for that one step; the gap k to the next change is
drawn uniformly from [k_min, k_max] steps. Targets are moved by the same `Dynamics` as the agents.

`TurnSchedule` is the task's target-motion seam (as `Dynamics` is the world's): the task asks it
for each step's target rudders, and the particle filter's manoeuvre model is built from the same
object (rl.task.trackers.particle_filter.CLOCKED), so the schedule is written once. Its
`interval` and `rudder` are the defaults of TaskParams' dirchange_min/max and
target_rudder_min/max, which a sweep may vary per episode.
"""
from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

SPEED_PRESETS = {"slow": 0.3, "moderate": 0.5, "fast": 0.6, "very_fast": 0.8}


def draw_interval(key: jax.Array, shape, k_min: jax.Array, k_max: jax.Array) -> jax.Array:
    """Steps until the next direction change, uniform on [k_min, k_max] (int32)."""
    return jax.random.randint(key, shape, k_min, k_max + 1, dtype=jnp.int32)


def rudder_step(key: jax.Array, countdown: jax.Array, k_min, k_max, rudder_min, rudder_max):
    """One step of every target's motion model. countdown [T] (steps left before a change).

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
    U(rudder) rad; the bounds of an episode are its TaskParams' (these are their defaults)."""

    interval: tuple = (5, 15)  # (k_min, k_max) steps between direction changes
    rudder: tuple = (0.10, 0.25)  # rad, magnitude of the rudder on a direction-change step

    def start(self, key: jax.Array, n_targets: int, params) -> jax.Array:
        """Every target's countdown to its first direction change."""
        return draw_interval(key, (n_targets,), params.dirchange_min, params.dirchange_max)

    def step(self, key: jax.Array, countdown: jax.Array, params):
        """(rudder [T] rad for this step, countdown for the next step)."""
        return rudder_step(key, countdown, params.dirchange_min, params.dirchange_max,
                           params.target_rudder_min, params.target_rudder_max)


TURNS = TurnSchedule()  # the task's targets
