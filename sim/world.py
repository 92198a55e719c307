"""The high-fidelity world: LRAUVs on MJX with Gazebo-equivalent hydrodynamics.

`World` advances a set of vehicles by a duration (e.g. one 30 s task step) under held rudder angles
and propeller speeds, as a `lax.scan` over physics substeps. It is pure, jittable and vmappable
over environments. Two layouts run the same per-substep code (`substep_scene`):

- fast (default): one single-vehicle MJX model, vmapped over the vehicles. Vehicles never touch
  (no contacts), so nothing couples them and one 8-DoF model per vehicle is the cheapest layout;
- scene: one MJX model holding all vehicles, composed with PyMJCF (sim.scene), for rendering and for
  the test that shows both layouts evolve identically.
"""
from __future__ import annotations

import os
from typing import Sequence

import jax
import jax.numpy as jnp

from sim import hydro, scene
from sim.mjx_import import mjx
from sim.vehicle import VehicleParams, vehicle_params

RUDDER_LIMIT = 0.2618  # rad, the fin joints' range


def _split(x: jnp.ndarray, n: int, per: int) -> jnp.ndarray:
    return x[: n * per].reshape(n, per)


def substep_scene(model: mjx.Model, params: VehicleParams, data: mjx.Data, rudder: jnp.ndarray,
                  elevator: jnp.ndarray, prop: jnp.ndarray, current: jnp.ndarray) -> mjx.Data:
    """One physics step of a model holding n vehicles (sim.scene layout); inputs are [n] / [n,3]."""
    n = rudder.shape[0]
    qpos = _split(data.qpos, n, scene.QPOS_PER_VEHICLE)
    qvel = _split(data.qvel, n, scene.QVEL_PER_VEHICLE)
    thrust = hydro.thrust(params, prop)
    force, torque = jax.vmap(hydro.hydro_wrench, in_axes=(None, 0, 0, 0, 0, 0, 0, 0))(
        params, qpos[:, 3:7], qvel[:, 0:3], qvel[:, 3:6], qpos[:, 7], qpos[:, 8], thrust, current)
    roots = 1 + scene.BODIES_PER_VEHICLE * jnp.arange(n)
    xfrc = data.xfrc_applied.at[roots].set(jnp.concatenate([force, torque], axis=-1))
    ctrl = jnp.stack([jnp.clip(rudder, -RUDDER_LIMIT, RUDDER_LIMIT),
                      jnp.clip(elevator, -RUDDER_LIMIT, RUDDER_LIMIT), thrust], axis=-1).reshape(-1)
    return mjx.step(model, data.replace(xfrc_applied=xfrc, ctrl=ctrl))


def initial_qpos_qvel(pos: jnp.ndarray, heading: jnp.ndarray, speed: jnp.ndarray):
    """Per-vehicle qpos [n,9] and qvel [n,8]: level, fins centred, moving forward at `speed`."""
    half = 0.5 * heading
    zeros = jnp.zeros_like(heading)
    quat = jnp.stack([jnp.cos(half), zeros, zeros, jnp.sin(half)], axis=-1)
    qpos = jnp.concatenate([pos, quat, jnp.zeros((heading.shape[0], 2))], axis=-1)
    vel = jnp.stack([speed * jnp.cos(heading), speed * jnp.sin(heading), zeros], axis=-1)
    qvel = jnp.concatenate([vel, jnp.zeros((heading.shape[0], 5))], axis=-1)
    return qpos, qvel


def heading_of(quat: jnp.ndarray) -> jnp.ndarray:
    """Yaw (rad, CCW from +x) of quaternions (w, x, y, z) [..., 4]."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return jnp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


class World:
    """A batch-free world of n vehicles; `jax.vmap` it over environments.

    layout="fast": the state is an mjx.Data of the one-vehicle model with a leading [n] axis.
    layout="scene": the state is one mjx.Data of an n-vehicle PyMJCF scene (needs `names`).
    """

    def __init__(self, model_path: str | os.PathLike = scene.MODEL_PATH, timestep: float | None = None,
                 layout: str = "fast", names: Sequence[str] | None = None):
        if layout not in ("fast", "scene"):
            raise ValueError(f"unknown layout {layout!r}; choose 'fast' or 'scene'")
        if layout == "scene" and not names:
            raise ValueError("layout='scene' needs the vehicle names")
        self.layout = layout
        self.names = list(names) if names else ["v"]
        self.mj_model = scene.build_scene(self.names if layout == "scene" else ["v"], model_path, timestep)
        prefix = f"{self.names[0]}/" if layout == "scene" else "v/"
        self.params = vehicle_params(self.mj_model, prefix, source=str(model_path))
        # this process's device: MJX's default, jax.devices()[0], is process 0's in a multi-process
        # run (rl.sharding), which no other process can read
        self.device = jax.local_devices()[0]
        self.model = mjx.put_model(self.mj_model, device=self.device)
        self.dt = float(self.mj_model.opt.timestep)
        # Jitted: called eagerly, mjx.forward dispatches its few hundred operations one by one, each
        # compiled on first use (about 40 s on 2 CPU cores, per process); as one program it compiles
        # in about 10 s, once per machine with the persistent compile cache. Inside a jitted caller
        # it is inlined as before.
        self._init = jax.jit(self._initial_data)

    def init(self, pos: jnp.ndarray, heading: jnp.ndarray, speed: jnp.ndarray,
             water: jnp.ndarray | None = None) -> mjx.Data:
        """State for vehicles at pos [n,3] with heading [n], cruising forward at speed [n] m/s
        through the water, which moves at `water` [n,3] (world, m/s; None: still)."""
        return self._init(pos, heading, speed, water)

    def _initial_data(self, pos, heading, speed, water):
        qpos, qvel = initial_qpos_qvel(pos, heading, speed)
        if water is not None:
            qvel = qvel.at[:, :3].add(jnp.broadcast_to(water, pos.shape))
        if self.layout == "fast":
            base = mjx.make_data(self.model, device=self.device)
            return jax.vmap(lambda qp, qv: mjx.forward(self.model, base.replace(qpos=qp, qvel=qv)))(qpos, qvel)
        data = mjx.make_data(self.model, device=self.device)
        return mjx.forward(self.model, data.replace(qpos=qpos.reshape(-1), qvel=qvel.reshape(-1)))

    def vehicle_qpos_qvel(self, data: mjx.Data):
        """Per-vehicle qpos [n,9] and qvel [n,8] in either layout."""
        if self.layout == "fast":
            return data.qpos, data.qvel
        n = len(self.names)
        return _split(data.qpos, n, scene.QPOS_PER_VEHICLE), _split(data.qvel, n, scene.QVEL_PER_VEHICLE)

    def substep(self, data: mjx.Data, rudder: jnp.ndarray, prop: jnp.ndarray, current: jnp.ndarray,
                elevator: jnp.ndarray | None = None, params: VehicleParams | None = None) -> mjx.Data:
        """One physics step for all vehicles: rudder, prop [n]; current [n,3] (water velocity, world).
        `params` overrides the model file's vehicle parameters (e.g. for domain randomisation)."""
        elevator = jnp.zeros_like(rudder) if elevator is None else elevator
        params = self.params if params is None else params
        if self.layout == "fast":
            one = lambda d, r, e, p, c: substep_scene(self.model, params, d, r[None], e[None], p[None], c[None])  # noqa: E731
            return jax.vmap(one)(data, rudder, elevator, prop, current)
        return substep_scene(self.model, params, data, rudder, elevator, prop, current)

    def advance(self, data: mjx.Data, rudder: jnp.ndarray, prop: jnp.ndarray, duration: float,
                n_agents: int = 0, current=None, params: VehicleParams | None = None):
        """Hold rudder [n] (rad) and prop [n] (rad/s) for `duration` seconds.

        `current` is the water's velocity field (world frame, m/s), anything with `at(pos [n,3], t)
        -> [n,3]` (`sim.current.CurrentField`; a steady uniform current is `CurrentField.uniform`),
        evaluated at every vehicle's position and the simulated time (`data.time`) each substep;
        None is still water.

        Returns the new state and, for the first `n_agents` vehicles, each one's smallest distance to
        another agent over every physics substep of the interval [n_agents] (inf when n_agents < 2).
        """
        n_sub = int(round(duration / self.dt))
        if n_sub < 1 or abs(n_sub * self.dt - duration) > 1e-6 * max(duration, 1.0):
            raise ValueError(f"duration {duration} s is not a whole number of physics steps of {self.dt} s")
        n = rudder.shape[0]

        def water(d):
            if current is None:
                return jnp.zeros((n, 3))
            return current.at(self.vehicle_qpos_qvel(d)[0][:, :3], d.time)

        def min_agent_gap(d):
            if n_agents < 2:
                return jnp.full((n_agents,), jnp.inf)
            pos = self.vehicle_qpos_qvel(d)[0][:n_agents, :3]
            gap = jnp.linalg.norm(pos[:, None] - pos[None], axis=-1) + jnp.where(jnp.eye(n_agents, dtype=bool), jnp.inf, 0.0)
            return gap.min(axis=1)

        def body(carry, _):
            d, gap = carry
            d = self.substep(d, rudder, prop, water(d), params=params)
            return (d, jnp.minimum(gap, min_agent_gap(d))), None

        (data, gap), _ = jax.lax.scan(body, (data, min_agent_gap(data)), None, length=n_sub)
        return data, gap

    def state_summary(self, data: mjx.Data) -> dict[str, jnp.ndarray]:
        """Position [n,3], heading [n], world velocity [n,3], body yaw rate [n], fin angles [n,2]."""
        qpos, qvel = self.vehicle_qpos_qvel(data)
        return {"pos": qpos[:, :3], "heading": heading_of(qpos[:, 3:7]), "vel": qvel[:, :3],
                "yaw_rate": qvel[:, 5], "fins": qpos[:, 7:9]}

