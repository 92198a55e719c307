"""Scenes of N LRAUVs composed with dm_control's PyMJCF by attaching the one vehicle model.

Each vehicle is attached under its own name prefix ("agent0/", "target1/", ...) and given a free
joint on its attachment frame (a free joint cannot live inside an attached model). The vehicle's
<option> (timestep, integrator, disabled constraint solver) is merged into the scene by PyMJCF.
"""
from __future__ import annotations

import os
import pathlib
from typing import Sequence

os.environ.setdefault("MUJOCO_GL", "disable")  # no display: silence PyMJCF's GLFW warning

import mujoco  # noqa: E402
from dm_control import mjcf  # noqa: E402

MODEL_PATH = pathlib.Path(__file__).resolve().parent.parent / "models" / "lrauv.xml"
# Per-vehicle layout of every scene (the vehicle model has two hinge joints and three actuators).
QPOS_PER_VEHICLE = 9  # free joint (3 + 4) + rudder + elevator
QVEL_PER_VEHICLE = 8
BODIES_PER_VEHICLE = 5  # attachment frame (free body), hull, rudder, elevator, propeller
CTRL_PER_VEHICLE = 3  # rudder servo, elevator servo, thruster


def vehicle_names(n_agents: int, n_targets: int) -> list[str]:
    return [f"agent{i}" for i in range(n_agents)] + [f"target{i}" for i in range(n_targets)]


def build_scene_mjcf(names: Sequence[str], model_path: str | os.PathLike = MODEL_PATH,
                     timestep: float | None = None) -> mjcf.RootElement:
    """An MJCF scene holding one attached copy of the vehicle model per name."""
    if len(set(names)) != len(names) or not names:
        raise ValueError(f"vehicle names must be unique and non-empty, got {list(names)}")
    root = mjcf.RootElement(model="lrauv_scene")
    for name in names:
        vehicle = mjcf.from_path(str(model_path))
        vehicle.model = name
        frame = root.attach(vehicle)
        frame.add("freejoint", name="root")
    if timestep is not None:
        root.option.timestep = timestep
    root.worldbody.add("light", pos="0 0 30", dir="0 0 -1", directional="true")
    return root


def build_scene(names: Sequence[str], model_path: str | os.PathLike = MODEL_PATH,
                timestep: float | None = None) -> mujoco.MjModel:
    """Compiled MjModel of the scene; vehicles appear in `names` order in qpos, qvel, ctrl and bodies."""
    root = build_scene_mjcf(names, model_path, timestep)
    model = mujoco.MjModel.from_xml_string(root.to_xml_string(), assets=root.get_assets())
    expected = (QPOS_PER_VEHICLE * len(names), QVEL_PER_VEHICLE * len(names), CTRL_PER_VEHICLE * len(names))
    if (model.nq, model.nv, model.nu) != expected:
        raise ValueError(f"{model_path}: expected {QPOS_PER_VEHICLE} qpos, {QVEL_PER_VEHICLE} qvel and "
                         f"{CTRL_PER_VEHICLE} actuators per vehicle, got nq={model.nq} nv={model.nv} nu={model.nu}"
                         f" for {len(names)} vehicles")
    return model
