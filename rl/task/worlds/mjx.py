"""The MJX world as the UTracking task's `rl.task.dynamics.Dynamics`: the task (spawn, targets, acoustics,
trackers, observations, rewards, metrics) is `rl.task.UTracking` unchanged; only the vehicles'
motion comes from full physics here instead of the fitted surrogate.

Discrete rudder actions arrive as rudder angles and become fin-servo commands held for the step;
agents and targets run at their propeller speeds through the thruster. The agents' closest
approach is the minimum over every physics substep, so a crossing between step ends is a collision.
"""
from __future__ import annotations

import os

import jax.numpy as jnp
from flax import struct

from rl.task.dynamics import Kinematics, StepTrace
from sim import scene
from sim.current import CurrentField
from sim.vehicle import VehicleParams
from sim.world import World, heading_of


@struct.dataclass
class MjxParams:
    """Traced parameters of the MJX world (vmappable: e.g. randomised hydrodynamics, currents)."""

    vehicle: VehicleParams
    # The water's velocity, a `sim.current.CurrentField` (evaluated per vehicle from its position and
    # the simulated time at every physics substep); still water is the zero field, the default.
    current: CurrentField


class MjxDynamics:
    """`Dynamics` on the MJX world; the state is the world's `mjx.Data` (one-vehicle models, [V])."""

    def __init__(self, model_path: str | os.PathLike = scene.MODEL_PATH, timestep: float | None = None):
        self.world = World(model_path=model_path, timestep=timestep)

    def default_params(self) -> MjxParams:
        return MjxParams(vehicle=self.world.params, current=CurrentField.uniform(jnp.zeros(3, jnp.float32)))

    def init(self, key, pos, heading, speed, params):
        """Vehicles cruise relative to the water: a current adds its velocity at each start position."""
        del key
        pos = jnp.asarray(pos, jnp.float32)
        return self.world.init(pos, jnp.asarray(heading, jnp.float32), jnp.asarray(speed, jnp.float32),
                               params.current.at(pos, 0.0))

    def kinematics(self, state) -> Kinematics:
        return Kinematics(pos=state.qpos[:, :3], heading=heading_of(state.qpos[:, 3:7]), vel=state.qvel[:, :3])

    def step(self, key, state, rudder, prop, step_s, n_agents, params: MjxParams):
        del key
        data, gap = self.world.advance(state, rudder, prop, step_s, n_agents=n_agents,
                                       current=params.current, params=params.vehicle)
        gap = gap if n_agents > 1 else jnp.full((n_agents,), jnp.inf)
        return data, StepTrace(end=self.kinematics(data), min_agent_distance=jnp.min(gap),
                               min_agent_distance_per_agent=gap)
