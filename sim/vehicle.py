"""The vehicle's physical parameters, read from the <custom><numeric> entries of models/lrauv.xml.

The model file is the single source of truth: every hydrodynamic coefficient is read from it, and a
model that lacks one, gives it the wrong number of values, or a value that is not finite or cannot
be physical (an area, density, volume or diameter <= 0; a positive added-mass or damping
derivative, which Gazebo's sign convention makes <= 0) is refused with a `sim.scene.ModelError`
naming the file, the coefficient, the value and its valid range. Rigid-body mass and inertia are
read from the compiled model itself (sim.scene has checked them positive).
"""
from __future__ import annotations

import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

from sim.scene import ModelError, first_out_of_range, range_error

# name -> (number of values, what it is, the values it may take: "> 0", ">= 0", "<= 0", or None for
# any finite number): every entry sim/hydro.py needs. Gazebo writes the added mass and the damping
# as derivatives of the hydrodynamic force with respect to the motion (force = coefficient * motion,
# e.g. X_udot * du/dt), and that force opposes the motion, so a physical hull's are <= 0: a positive
# one would be a negative added mass, or damping that pushes the vehicle.
REQUIRED_NUMERICS = {
    "fluid_density": (1, "sea-water density, kg/m^3", "> 0"),
    "gravity_acceleration": (1, "gravitational acceleration, m/s^2 (MuJoCo's own gravity is off)", ">= 0"),
    "displaced_volume": (1, "displaced volume, m^3", "> 0"),
    "center_of_buoyancy": (3, "centre of buoyancy in the body frame, m", None),
    "added_mass": (6, "added mass X_udot Y_vdot Z_wdot K_pdot M_qdot N_rdot, Gazebo's sign", "<= 0"),
    "damping_quadratic": (6, "quadratic damping X_uu Y_vv Z_ww K_pp M_qq N_rr, Gazebo's sign", "<= 0"),
    "damping_linear": (6, "linear damping X_u Y_v Z_w K_p M_q N_r, Gazebo's sign", "<= 0"),
    "fin_area": (1, "fin pair area, m^2", "> 0"),
    "fin_lift_slope": (1, "fin lift slope, /rad", ">= 0"),
    "fin_drag_slope": (1, "fin drag slope, /rad", ">= 0"),
    "fin_stall_angle": (1, "fin stall angle, rad", "> 0"),
    "fin_lift_slope_stall": (1, "post-stall lift slope, /rad (negative: lift falls past the stall)", None),
    "fin_drag_slope_stall": (1, "post-stall drag slope, /rad", None),
    "thrust_coefficient": (1, "thruster coefficient (Gazebo Thruster; > 0: a positive propeller speed "
                              "pushes forward)", "> 0"),
    "propeller_diameter": (1, "propeller diameter, m", "> 0"),
    "max_propeller_speed": (1, "propeller speed limit, rad/s", "> 0"),
}


@struct.dataclass
class VehicleParams:
    """Everything the hydrodynamics needs, as arrays (so it can be vmapped, e.g. for randomisation)."""

    density: jnp.ndarray
    volume: jnp.ndarray
    cob: jnp.ndarray  # [3]
    added_mass: jnp.ndarray  # [6], Gazebo sign convention (negative)
    damping_quadratic: jnp.ndarray  # [6]
    damping_linear: jnp.ndarray  # [6]
    fin_area: jnp.ndarray
    fin_lift_slope: jnp.ndarray
    fin_drag_slope: jnp.ndarray
    fin_stall: jnp.ndarray
    fin_lift_slope_stall: jnp.ndarray
    fin_drag_slope_stall: jnp.ndarray
    thrust_gain: jnp.ndarray  # N per (rad/s)^2: coef * density * diameter^4
    max_prop: jnp.ndarray
    rudder_cp: jnp.ndarray  # [3] body frame, m
    elevator_cp: jnp.ndarray  # [3]
    mass: jnp.ndarray  # whole vehicle, kg
    inertia: jnp.ndarray  # [3] whole vehicle principal inertia about the centre of mass
    gravity: jnp.ndarray  # [3] world frame, m/s^2 (applied by sim/hydro.py, not by MuJoCo)


def read_numerics(model: mujoco.MjModel, prefix: str = "", source: str = "model") -> dict[str, np.ndarray]:
    """The required numerics of the vehicle named by `prefix` ("" alone, "agent0/" in a scene)."""
    present = {model.numeric(i).name: np.array(model.numeric(i).data) for i in range(model.nnumeric)}
    values = {}
    for name, (size, meaning, rule) in REQUIRED_NUMERICS.items():
        full = prefix + name
        if full not in present:
            raise ModelError(f"{source} lacks <custom><numeric name=\"{name}\"> ({meaning}, {size} value"
                             f"{'s' if size > 1 else ''}); every hydrodynamic coefficient must be in the model file")
        if present[full].size != size:
            raise ModelError(f"{source}: numeric \"{name}\" ({meaning}) needs {size} values, got {present[full].size}")
        i = first_out_of_range(present[full], rule)
        if i is not None:
            raise range_error(source, f"numeric \"{name}\" ({meaning})", present[full], i, rule)
        values[name] = present[full]
    return values


def _site_pos_in_vehicle(model: mujoco.MjModel, site: str, root_body: int, source: str) -> np.ndarray:
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if sid < 0:
        raise ModelError(f"{source} lacks site \"{site}\" (the fin's centre of pressure)")
    rot = data.xmat[root_body].reshape(3, 3)
    return rot.T @ (data.site_xpos[sid] - data.xpos[root_body])


def vehicle_params(model: mujoco.MjModel, prefix: str = "", source: str = "model") -> VehicleParams:
    """VehicleParams for the vehicle under `prefix` in a compiled scene (see sim.scene)."""
    num = read_numerics(model, prefix, source)
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, prefix)
    if root < 0:
        raise ModelError(f"{source}: no vehicle body named \"{prefix}\"")
    # Mass and rotational inertia of the whole vehicle, from the free joint's block of the mass
    # matrix at the reference pose (body origin = centre of mass, principal axes = body axes).
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    dof = model.jnt_dofadr[model.body_jntadr[root]]
    block = full[dof:dof + 6, dof:dof + 6]
    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    return VehicleParams(
        density=f32(num["fluid_density"][0]), volume=f32(num["displaced_volume"][0]),
        cob=f32(num["center_of_buoyancy"]), added_mass=f32(num["added_mass"]),
        damping_quadratic=f32(num["damping_quadratic"]), damping_linear=f32(num["damping_linear"]),
        fin_area=f32(num["fin_area"][0]), fin_lift_slope=f32(num["fin_lift_slope"][0]),
        fin_drag_slope=f32(num["fin_drag_slope"][0]), fin_stall=f32(num["fin_stall_angle"][0]),
        fin_lift_slope_stall=f32(num["fin_lift_slope_stall"][0]),
        fin_drag_slope_stall=f32(num["fin_drag_slope_stall"][0]),
        thrust_gain=f32(num["thrust_coefficient"][0] * num["fluid_density"][0] * num["propeller_diameter"][0] ** 4),
        max_prop=f32(num["max_propeller_speed"][0]),
        rudder_cp=f32(_site_pos_in_vehicle(model, prefix + "rudder_cp", root, source)),
        elevator_cp=f32(_site_pos_in_vehicle(model, prefix + "elevator_cp", root, source)),
        mass=f32(block[0, 0]), inertia=f32(np.diag(block)[3:6]), gravity=f32([0.0, 0.0, -num["gravity_acceleration"][0]]),
    )
