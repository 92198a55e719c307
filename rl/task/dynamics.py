"""The one swappable part of the UTracking task: how vehicles move during a step.

The task (spawn, target motion, acoustics, trackers, observations, rewards, metrics) is written once
in `rl.task` and asks a `Dynamics` to advance every vehicle by one task step. Two implementations:

- `rl.task.worlds.surrogate.SurrogateDynamics`: the fitted linear heading models (JaxLrauv), fast.
- `rl.task.worlds.mjx.MjxDynamics`: the full MJX physics world (fin servos, thruster, hydrodynamics).

Vehicles are on a leading axis: agents first (indices 0..n_agents-1), then targets.
Headings are yaw angles in the world ENU frame (radians, counter-clockwise from +x, seen from
above); a positive rudder command turns a vehicle counter-clockwise (to port).
"""
from __future__ import annotations

from typing import Any, Protocol

import jax
from flax import struct


@struct.dataclass
class Kinematics:
    """What the task may know of every vehicle at a step boundary (true state, world frame)."""

    pos: jax.Array  # [V, 3] metres; z is up, so depth is -z
    heading: jax.Array  # [V] radians
    vel: jax.Array  # [V, 3] m/s


@struct.dataclass
class StepTrace:
    """What happened inside a step that the task needs besides the end state."""

    end: Kinematics
    # Smallest distance between any two agents at any instant of the step (closest approach along
    # the step in the surrogate; the minimum over physics substeps in MJX), metres. [] scalar.
    min_agent_distance: jax.Array
    # Per-agent smallest distance to any other agent during the step, metres. [n_agents]
    min_agent_distance_per_agent: jax.Array


class Dynamics(Protocol):
    """Advances all vehicles of one environment by one task step. Pure and jittable.

    `state` is the world-specific pytree (a few arrays for the surrogate, `mjx.Data` for MJX).
    `params` is the world-specific parameter pytree (e.g. heading-model coefficients), passed in so
    it can be vmapped without recompiling.
    """

    def default_params(self) -> Any:
        """The world's parameter pytree for `init`/`step` (what `UTracking.default_params` uses)."""
        ...

    def init(self, key: jax.Array, pos: jax.Array, heading: jax.Array, speed: jax.Array,
             params: Any) -> Any:
        """World state for vehicles placed at `pos` [V,3] with `heading` [V], cruising at `speed` [V]."""
        ...

    def kinematics(self, state: Any) -> Kinematics:
        """The vehicles' true kinematics in `state`."""
        ...

    def step(self, key: jax.Array, state: Any, rudder: jax.Array, prop: jax.Array, step_s: float,
             n_agents: int, params: Any) -> tuple[Any, StepTrace]:
        """Advance by `step_s` seconds holding rudder angles [V] (rad) and propeller speeds [V] (rad/s)."""
        ...
