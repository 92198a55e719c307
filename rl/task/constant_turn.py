"""Target motion "constant_turn": every target holds one rudder for the whole episode, so it circles.

The rudder's magnitude is the motion's parameter, its side (port or starboard) drawn per target at
the episode's start. A held rudder turns a vehicle at a constant rate (the fitted heading models'
whole turn at its speed, per step), on a circle of radius speed * step / rate. The particle filter
is told of a one-step manoeuvre of that rudder every step (`Schedule` with k = 1): its particles
turn either way each step, and the ranges keep those that turn the target's way.
"""
from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
from flax import struct

from rl.task.targets import Schedule


@struct.dataclass
class ConstantTurnParams:
    rudder: jax.Array  # rad, magnitude of the held rudder


@dataclass(frozen=True)
class ConstantTurn:
    """A `rl.task.targets.TargetMotion`; its state is every target's signed rudder [T] (rad)."""

    rudder: float = 0.05  # rad: at the fast preset's speed a circle of about 32 steps

    def default_params(self) -> ConstantTurnParams:
        return ConstantTurnParams(rudder=jnp.float32(self.rudder))

    def start(self, key: jax.Array, n_targets: int, params: ConstantTurnParams) -> jax.Array:
        side = jnp.where(jax.random.bernoulli(key, 0.5, (n_targets,)), 1.0, -1.0)
        return side * params.rudder

    def step(self, key: jax.Array, rudder: jax.Array, params: ConstantTurnParams):
        del key, params
        return rudder, rudder

    def schedule(self, params: ConstantTurnParams) -> Schedule:
        one = jnp.int32(1)
        return Schedule(interval_min=one, interval_max=one, rudder_min=params.rudder, rudder_max=params.rudder)


CONSTANT_TURN = ConstantTurn()
