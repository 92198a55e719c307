<!--
  MBARI Long-Range AUV ("Tethys"), as modelled by osrf/lrauv for Gazebo, for MuJoCo/MJX.

  Body frame: x forward (nose), y to port, z up; the body origin is the vehicle's centre of mass.
  World frame: ENU, z up (depth = -z). Positive rudder angle turns the vehicle counter-clockwise
  seen from above (to port); positive elevator angle pitches the nose up.

  MuJoCo's own fluid model is off (density 0): the hydrodynamic forces (added mass, quadratic
  damping, fin lift/drag, buoyancy) are computed by sim/hydro.py from the <custom> numerics below
  and applied through xfrc_applied each physics step. This file is their single source of truth.
  There is no root free joint here so the vehicle can be attached into scenes (sim/scene.py adds one).
-->
<mujoco model="lrauv">
  <compiler angle="radian" autolimits="true" meshdir="meshes"/>
  <!-- The servos never drive the fins past their limits and vehicles never touch (no contacts), so
       the constraint solver has nothing to do; disabling it is MJX's largest saving. -->
  <!-- MuJoCo's gravity is off: sim/hydro.py applies weight and buoyancy together as one net wrench
       (gravity_acceleration below). Applied separately they are two opposing 1.4 kN forces, and in
       float32 far from the origin their torques lose more precision than the fins' moments. -->
  <option timestep="0.1" gravity="0 0 0" density="0" viscosity="0" integrator="Euler">
    <flag constraint="disable" contact="disable"/>
  </option>

  <custom>
    <!-- Sea water and buoyancy -->
    <numeric name="fluid_density" data="1025"/>
    <!-- m/s^2, acting along world -z -->
    <numeric name="gravity_acceleration" data="9.81"/>
    <!-- m^3; mass / density: neutrally buoyant -->
    <numeric name="displaced_volume" data="0.14397073"/>
    <!-- body frame, m: 7 mm above the centre of mass -->
    <numeric name="center_of_buoyancy" data="0 0 0.007"/>
    <!-- Added mass, body frame (Gazebo Hydrodynamics xDotU yDotV zDotW kDotP mDotQ nDotR), kg and kg m^2 -->
    <numeric name="added_mass" data="-4.876161 -126.324739 -126.324739 0 -33.46 -33.46"/>
    <!-- Quadratic damping F = c |v| v (xUU yVV zWW kPP mQQ nRR), kg/m and kg m^2 -->
    <numeric name="damping_quadratic" data="-6.2282 -601.27 -601.27 -0.1916 -632.698957 -632.698957"/>
    <!-- Linear damping (xU yV zW kP mQ nR): zero for the LRAUV -->
    <numeric name="damping_linear" data="0 0 0 0 0 0"/>
    <!-- Fin lift-drag (Gazebo LiftDrag, one pair per plugin): area m^2, lift slope /rad, drag slope /rad,
         stall angle rad, post-stall lift slope, post-stall drag slope -->
    <numeric name="fin_area" data="0.0244"/>
    <numeric name="fin_lift_slope" data="4.13"/>
    <numeric name="fin_drag_slope" data="0.2"/>
    <numeric name="fin_stall_angle" data="0.17"/>
    <numeric name="fin_lift_slope_stall" data="-1.1"/>
    <numeric name="fin_drag_slope_stall" data="0.03"/>
    <!-- Thruster: thrust = coef * density * diameter^4 * |omega| * omega (Gazebo Thruster) -->
    <numeric name="thrust_coefficient" data="0.004312328425753156"/>
    <numeric name="propeller_diameter" data="0.2"/>
    <!-- Propeller speed limit, rad/s (the thruster actuator's ctrlrange follows from it) -->
    <numeric name="max_propeller_speed" data="60"/>
  </custom>

  <asset>
    <mesh name="hull" file="lrauv_hull.stl"/>
    <material name="hull_yellow" rgba="0.95 0.75 0.1 1"/>
    <material name="fin_black" rgba="0.1 0.1 0.1 1"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0" density="0"/>
    <!-- Fin servo: armature is the fin's rotational inertia about its hinge; kp and damping make a
         slightly over-damped servo (natural frequency 6.3 rad/s, damping ratio 1.19) that reaches a
         9 degree command in about 0.8 s like the Gazebo joint controller, and does not overshoot by
         more than 0.1% at the default physics step (so the disabled limit constraint is never needed). -->
    <joint armature="0.02" damping="0.3" limited="true" range="-0.2618 0.2618"/>
    <position kp="0.8" ctrlrange="-0.2618 0.2618"/>
  </default>

  <worldbody>
    <body name="hull">
      <!-- Whole vehicle: 147.57 kg, Ixx 3.2, Iyy = Izz 56.5 kg m^2. The fins carry 0.2 kg at 1.05 m aft;
           the hull's own centre of mass sits 1.425 mm forward so the vehicle's is at the origin. -->
      <inertial pos="0.001424968 0 0" mass="147.37" diaginertia="3.2 56.28 56.28"/>
      <geom name="hull" type="mesh" mesh="hull" material="hull_yellow"/>
      <site name="center_of_buoyancy" pos="0 0 0.007" size="0.01"/>
      <site name="thruster" pos="-1.20 0 0" size="0.02"/>
      <body name="rudder" pos="-1.05 0 0">
        <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
        <!-- Axis -z: a positive angle swings the leading edge to starboard, so the lift pushes the tail
             to starboard and the nose to port. -->
        <joint name="rudder" type="hinge" axis="0 0 -1"/>
        <geom name="rudder_fin" type="box" size="0.06 0.004 0.20" pos="-0.03 0 0" material="fin_black"/>
        <!-- Centre of pressure at the hinge (Gazebo cp 0 0 0); fin frame: forward +x, normal +y -->
        <site name="rudder_cp" pos="0 0 0" size="0.01"/>
      </body>
      <body name="elevator" pos="-1.05 0 0">
        <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
        <joint name="elevator" type="hinge" axis="0 1 0"/>
        <geom name="elevator_fin" type="box" size="0.06 0.20 0.004" pos="-0.03 0 0" material="fin_black"/>
        <!-- fin frame: forward +x, normal +z -->
        <site name="elevator_cp" pos="0 0 0" size="0.01"/>
      </body>
      <body name="propeller" pos="-1.22 0 0">
        <geom name="propeller" type="cylinder" size="0.1 0.01" euler="0 1.5708 0" material="fin_black"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="rudder" joint="rudder"/>
    <position name="elevator" joint="elevator"/>
    <!-- Thrust in newtons along +x at the propeller; sim/ sets it from the commanded propeller speed
         with the quadratic law. ctrlrange: coef * density * diameter^4 * 60^2. -->
    <motor name="thruster" site="thruster" gear="1 0 0 0 0 0" ctrlrange="-25.46 25.46"/>
  </actuator>
</mujoco>
