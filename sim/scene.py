"""Scenes of N LRAUVs composed with dm_control's PyMJCF by attaching the one vehicle model.

Each vehicle is attached under its own name prefix ("agent0/", "target1/", ...) and given a free
joint on its attachment frame (a free joint cannot live inside an attached model). The vehicle's
<option> (timestep, integrator, disabled constraint solver) is merged into the scene by PyMJCF.

The vehicle file is checked as it is read (`load_vehicle`), so a bad file is refused with one line
naming the file and what is wrong (`ModelError`) instead of a parser traceback or a silent NaN:
unreadable or malformed XML; any number that is not finite (MuJoCo itself takes "nan" and "inf");
a non-positive mass, inertia or physics step, a negative geom density or mass, or joint armature,
damping or stiffness (MAGNITUDES). MuJoCo rejects some of these too, but naming the composed
scene's line, not the file's.
"""
from __future__ import annotations

import math
import operator
import os
import pathlib
import re
from typing import Sequence

os.environ.setdefault("MUJOCO_GL", "disable")  # no display: silence PyMJCF's GLFW warning

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from dm_control import mjcf  # noqa: E402
from lxml import etree  # noqa: E402

# The models folder of the checkout: the vehicle here, the fitted heading models beside it.
MODELS_DIR = pathlib.Path(__file__).resolve().parent.parent / "models"
MODEL_PATH = MODELS_DIR / "lrauv.xml"
# Per-vehicle layout of every scene (the vehicle model has two hinge joints and three actuators).
QPOS_PER_VEHICLE = 9  # free joint (3 + 4) + rudder + elevator
QVEL_PER_VEHICLE = 8
BODIES_PER_VEHICLE = 5  # attachment frame (free body), hull, rudder, elevator, propeller
CTRL_PER_VEHICLE = 3  # rudder servo, elevator servo, thruster


class ModelError(ValueError):
    """A vehicle model file that cannot be used; the message is one line naming the file, the entry,
    the bad value and the valid range (or the parser's complaint)."""


_COMPARE = {">": operator.gt, ">=": operator.ge, "<=": operator.le}


def first_out_of_range(values, rule: str | None) -> int | None:
    """Index of the first of `values` that is not finite or breaks `rule` ("> 0", ">= 0", "<= 0";
    None: any finite number), else None."""
    op, bound = (None, None) if rule is None else (_COMPARE[rule.split()[0]], float(rule.split()[1]))
    for i, v in enumerate(np.ravel(np.asarray(values, dtype=float))):
        if not math.isfinite(v) or (op is not None and not op(v, bound)):
            return i
    return None


# Attributes that are physical magnitudes, and the values they may take (every number of the file,
# these included, must also be finite).
MAGNITUDES = {
    ("option", "timestep"): "> 0",
    ("inertial", "mass"): "> 0",
    ("inertial", "diaginertia"): "> 0",
    ("geom", "mass"): ">= 0",
    ("geom", "density"): ">= 0",
    ("joint", "armature"): ">= 0",
    ("joint", "damping"): ">= 0",
    ("joint", "stiffness"): ">= 0",
}


def _one_line(text: str) -> str:
    return "; ".join(line.strip() for line in str(text).splitlines() if line.strip())


def _describe(element) -> str:
    """'<geom name="hull">', '<inertial> of <body name="hull">' or '<default><joint>'."""
    name = element.get_attributes().get("name")
    if name:
        return f'<{element.tag} name="{name}">'
    parent = element.parent
    if parent is None:
        return f"<{element.tag}>"
    parent_name = parent.get_attributes().get("name")
    if parent_name:
        return f'<{element.tag}> of <{parent.tag} name="{parent_name}">'
    return f"<{parent.tag}><{element.tag}>"


def range_error(source: str, what: str, values, i: int, rule: str | None) -> ModelError:
    """The error of value `i` of `values`, the entry `what` of file `source`, breaking `rule`."""
    flat = np.ravel(np.asarray(values, dtype=float))
    which = f"value {i + 1} of {flat.size}" if flat.size > 1 else "value"
    return ModelError(f"{source}: {what}: {which} is {flat[i]:g}; valid: a finite number{' ' + rule if rule else ''}")


def check_mjcf(root: mjcf.RootElement, source: str) -> None:
    """Raise ModelError if a number of the parsed vehicle `root` is not finite, or a physical
    magnitude (MAGNITUDES) is out of its range; `source` names the file."""
    stack = [root]
    while stack:
        element = stack.pop()
        for attr, value in element.get_attributes().items():
            if isinstance(value, float) or (isinstance(value, np.ndarray) and value.dtype.kind == "f"):
                rule = MAGNITUDES.get((element.tag, attr))
                i = first_out_of_range(value, rule)
                if i is not None:
                    raise range_error(source, f"{_describe(element)} {attr}", value, i, rule)
        stack.extend(reversed(element.all_children()))


def load_vehicle(model_path: str | os.PathLike = MODEL_PATH) -> mjcf.RootElement:
    """The vehicle model file parsed by PyMJCF and checked (check_mjcf); ModelError if it cannot be
    read, is not valid MJCF, or holds an impossible number."""
    try:
        root = mjcf.from_path(str(model_path))
    except etree.XMLSyntaxError as e:
        raise ModelError(f"{model_path}: malformed XML: {_one_line(e.msg)}") from None
    except KeyError as e:  # PyMJCF's unknown element: the message is the key
        raise ModelError(f"{model_path}: not a valid MJCF model: {_one_line(e.args[0])}") from None
    except (ValueError, AttributeError) as e:  # a bad attribute value, an unknown attribute
        raise ModelError(f"{model_path}: not a valid MJCF model: {_one_line(e)}") from None
    except OSError as e:  # the file, or an asset it names (a mesh), cannot be read
        raise ModelError(f"{model_path}: cannot read the model: {_one_line(e)}") from None
    check_mjcf(root, str(model_path))
    return root


def vehicle_names(n_agents: int, n_targets: int) -> list[str]:
    return [f"agent{i}" for i in range(n_agents)] + [f"target{i}" for i in range(n_targets)]


def build_scene_mjcf(names: Sequence[str], model_path: str | os.PathLike = MODEL_PATH,
                     timestep: float | None = None) -> mjcf.RootElement:
    """An MJCF scene holding one attached copy of the vehicle model per name."""
    if len(set(names)) != len(names) or not names:
        raise ValueError(f"vehicle names must be unique and non-empty, got {list(names)}")
    root = mjcf.RootElement(model="lrauv_scene")
    for name in names:
        vehicle = load_vehicle(model_path)
        vehicle.model = name
        frame = root.attach(vehicle)
        frame.add("freejoint", name="root")
    if timestep is not None:
        if first_out_of_range(timestep, "> 0") is not None:
            raise ValueError(f"timestep must be a finite number > 0 (seconds), got {timestep}")
        root.option.timestep = timestep
    root.worldbody.add("light", pos="0 0 30", dir="0 0 -1", directional="true")
    return root


def build_scene(names: Sequence[str], model_path: str | os.PathLike = MODEL_PATH,
                timestep: float | None = None) -> mujoco.MjModel:
    """Compiled MjModel of the scene; vehicles appear in `names` order in qpos, qvel, ctrl and bodies."""
    root = build_scene_mjcf(names, model_path, timestep)
    try:
        model = mujoco.MjModel.from_xml_string(root.to_xml_string(), assets=root.get_assets())
    except ValueError as e:  # what the compiler refuses beyond check_mjcf (e.g. an inertia no body can have)
        # Its line numbers are the composed scene's, not the file's: left out.
        raise ModelError(f"{model_path}: MuJoCo cannot compile the model: "
                         f"{re.sub(r',? line [0-9]+', '', _one_line(e))}") from None
    expected = (QPOS_PER_VEHICLE * len(names), QVEL_PER_VEHICLE * len(names), CTRL_PER_VEHICLE * len(names))
    if (model.nq, model.nv, model.nu) != expected:
        raise ModelError(f"{model_path}: expected {QPOS_PER_VEHICLE} qpos, {QVEL_PER_VEHICLE} qvel and "
                         f"{CTRL_PER_VEHICLE} actuators per vehicle, got nq={model.nq} nv={model.nv} nu={model.nu}"
                         f" for {len(names)} vehicles")
    return model
