"""Gazebo-equivalent hydrodynamics of the LRAUV, in JAX, as a wrench on each vehicle's free body.

What Gazebo's LRAUV (osrf/lrauv) applies, and what this computes, in the body frame:
- quadratic (and linear) damping on the velocity relative to the water (Gazebo Hydrodynamics);
- added mass, -M_a * d(v_body)/dt with Coriolis terms off (the LRAUV sets enable_coriolis false).
  Gazebo takes d(v_body)/dt from a filtered finite difference of past velocities, one step late.
  Here it is implicit: the body-frame acceleration is solved from (M_rb + M_a) dv/dt = F - w x M_rb v
  with this step's forces, and -M_a dv/dt is applied. Same equations, no lag, stable at any step;
- fin lift and drag (Gazebo LiftDrag) at each fin pair's centre of pressure from the local flow
  (vehicle velocity plus w x r, so sideslip and yaw rate change the angle of attack), with the
  sweep-angle correction, stall, and no force when the flow comes from behind the fin;
- weight and buoyancy as one net wrench: (rho V - m) g at the centre of mass plus the righting
  moment of rho V g acting at the centre of buoyancy (MuJoCo's gravity is off, see models/lrauv.xml);
- thrust, kT |omega| omega (Gazebo Thruster), is not part of the wrench: it is the thruster
  actuator's control (see `thrust`), applied by MuJoCo along the propeller axis.
"""
from __future__ import annotations

import jax.numpy as jnp

from sim.vehicle import VehicleParams

_MIN_FLOW = 0.01  # m/s: below this a fin makes no force (Gazebo LiftDrag does the same)


def quat_to_mat(q: jnp.ndarray) -> jnp.ndarray:
    """Rotation matrix (body to world) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def thrust(p: VehicleParams, prop_speed: jnp.ndarray) -> jnp.ndarray:
    """Propeller thrust in newtons for a propeller speed in rad/s (quadratic law, sign kept)."""
    omega = jnp.clip(prop_speed, -p.max_prop, p.max_prop)
    return p.thrust_gain * jnp.abs(omega) * omega


def _coefficient(alpha, slope, slope_stall, stall):
    """Piecewise-linear lift or drag coefficient of Gazebo LiftDrag (before the sweep factor)."""
    above = slope * stall + slope_stall * (alpha - stall)
    below = -slope * stall + slope_stall * (alpha + stall)
    return jnp.where(alpha > stall, above, jnp.where(alpha < -stall, below, slope * alpha))


def fin_force(p: VehicleParams, flow_vel: jnp.ndarray, forward: jnp.ndarray, normal: jnp.ndarray) -> jnp.ndarray:
    """Lift + drag on one fin pair, body frame.

    flow_vel: the fin's velocity relative to the water at its centre of pressure (body frame);
    forward: unit vector toward the fin's leading edge; normal: unit normal of the fin surface.
    """
    span = jnp.cross(forward, normal)
    speed = jnp.linalg.norm(flow_vel)
    safe_speed = jnp.maximum(speed, _MIN_FLOW)
    sin_sweep = jnp.clip(jnp.dot(span, flow_vel) / safe_speed, -1.0, 1.0)
    sweep_factor = 1.0 - sin_sweep**2  # Gazebo's "cosSweepAngle" (it is cos^2)
    vel_plane = flow_vel - jnp.dot(flow_vel, span) * span
    v_fwd, v_norm = jnp.dot(vel_plane, forward), jnp.dot(vel_plane, normal)
    speed_plane = jnp.maximum(jnp.linalg.norm(vel_plane), 1e-6)
    # Moving along +normal means water flowing onto the fin from the normal side: negative angle.
    alpha = jnp.arctan2(-v_norm, jnp.maximum(v_fwd, 1e-6))
    lift_dir = jnp.cross(span, vel_plane) / speed_plane
    drag_dir = -vel_plane / speed_plane
    cl = _coefficient(alpha, p.fin_lift_slope, p.fin_lift_slope_stall, p.fin_stall) * sweep_factor
    # Past the stall the lift coefficient may shrink to zero but never flips sign.
    cl = jnp.where(alpha > p.fin_stall, jnp.maximum(cl, 0.0), jnp.where(alpha < -p.fin_stall, jnp.minimum(cl, 0.0), cl))
    cd = jnp.abs(_coefficient(alpha, p.fin_drag_slope, p.fin_drag_slope_stall, p.fin_stall) * sweep_factor)
    q_area = 0.5 * p.density * speed_plane**2 * p.fin_area
    force = q_area * (cl * lift_dir + cd * drag_dir)
    # No force below the minimum flow speed or when the flow comes from behind the fin.
    active = (speed > _MIN_FLOW) & (v_fwd > 0.0)
    return jnp.where(active, force, 0.0)


def fin_axes(rudder: jnp.ndarray, elevator: jnp.ndarray):
    """(forward, normal) of the rudder and the elevator in the body frame for their joint angles.

    Rudder hinge axis -z: positive angle turns the leading edge to starboard. Elevator hinge axis +y:
    positive angle turns the leading edge down.
    """
    cr, sr = jnp.cos(rudder), jnp.sin(rudder)
    ce, se = jnp.cos(elevator), jnp.sin(elevator)
    rudder_axes = (jnp.array([cr, -sr, 0.0]), jnp.array([sr, cr, 0.0]))
    elevator_axes = (jnp.array([ce, 0.0, -se]), jnp.array([se, 0.0, ce]))
    return rudder_axes, elevator_axes


def hydro_wrench(p: VehicleParams, quat: jnp.ndarray, vel_world: jnp.ndarray, omega_body: jnp.ndarray,
                 rudder: jnp.ndarray, elevator: jnp.ndarray, thrust_n: jnp.ndarray,
                 current_world: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(force, torque) in the world frame to apply at the vehicle's centre of mass for one step.

    quat: body orientation (w,x,y,z); vel_world: velocity of the centre of mass, world frame;
    omega_body: angular velocity, body frame; rudder, elevator: fin joint angles (rad);
    thrust_n: the thrust MuJoCo applies this step along body +x (needed for the added-mass solve);
    current_world: water velocity at the vehicle, world frame.
    """
    rot = quat_to_mat(quat)
    vel_body = rot.T @ vel_world
    current_body = rot.T @ current_world
    rel = vel_body - current_body
    w = omega_body
    dq, dl = p.damping_quadratic, p.damping_linear
    force = dq[:3] * jnp.abs(rel) * rel + dl[:3] * rel
    torque = dq[3:] * jnp.abs(w) * w + dl[3:] * w

    (r_fwd, r_nrm), (e_fwd, e_nrm) = fin_axes(rudder, elevator)
    for cp, fwd, nrm in ((p.rudder_cp, r_fwd, r_nrm), (p.elevator_cp, e_fwd, e_nrm)):
        f = fin_force(p, rel + jnp.cross(w, cp), fwd, nrm)
        force = force + f
        torque = torque + jnp.cross(cp, f)

    buoyancy = rot.T @ (-p.density * p.volume * p.gravity)
    force = force + buoyancy + rot.T @ (p.mass * p.gravity)
    torque = torque + jnp.cross(p.cob, buoyancy)

    # Implicit added mass: the body-frame accelerations this step's forces produce on the rigid
    # body plus its added mass, then the added-mass reaction -M_a * d(rel)/dt at those accelerations.
    # Like Gazebo, added mass acts on the velocity relative to the water, whose body-frame rate is
    # dv/dt + w x current_body for a steady current (the water's own acceleration is neglected):
    # (M_rb + M_a) dv/dt = F - w x M_rb v - M_a (w x current_body). Still water: the w x c terms vanish.
    added_lin, added_rot = -p.added_mass[:3], -p.added_mass[3:]
    total = force + jnp.array([thrust_n, 0.0, 0.0])
    turning_water = jnp.cross(w, current_body)
    dv = (total - p.mass * jnp.cross(w, vel_body) - added_lin * turning_water) / (p.mass + added_lin)
    dw = (torque - jnp.cross(w, p.inertia * w)) / (p.inertia + added_rot)
    force = force - added_lin * (dv + turning_water)
    torque = torque - added_rot * dw
    return rot @ force, rot @ torque
