<!--
  hydro3dof: the 3-DOF electro-hydraulic manipulator of Truong & Ahn et al.,
  Applied Sciences 2019, 9(6), 1265 (Appendix A and B, Table 1).

  Joint conventions (Appendix A): joint1 turns about the vertical axis, joint2 is
  measured from the upward vertical, joint3 relative to link 2. Links 2 and 3 are
  5 kg point masses at their tips (l2 = 0.5 m, l3 = 0.2 m), link 1 is 0.1 m tall.

  Joint 3 is driven by a cylinder through the d0/d1/d2 linkage of Appendix B: the
  barrel is hinged on link 2 at d1 = 0.2471 m from joint 3, the piston slides in it,
  and the rod end is pinned to link 3 at d2 = 0.036 m from joint 3 by an
  equality/connect. The slide coordinate is x3a = d0 - L(theta3) of eq A5 (the
  slide axis points back toward the barrel hinge). The cylinder sits 6 cm to the
  side of the links along the hinge axes, which does not change the planar geometry.

  Actuator forces are written every physics step by the hydraulics callback
  (hydromj.physics.plant); the chamber pressures live in userdata.
-->
<mujoco model="hydro3dof">
  <compiler angle="radian" autolimits="true"/>

  <!-- Euler: MuJoCo calls mjcb_control once per step (RK4 would call it four times
       and the stateful pressure integration would advance four times per step). -->
  <option timestep="1e-4" integrator="Euler">
    <flag contact="disable"/>
  </option>

  <!-- 0..2 head-chamber pressures, 3..5 rod-chamber pressures (Pa), 6..8 held valve
       commands (V), 9 time of the last pressure update (s), 10..12 valve spool openings (V). -->
  <size nuserdata="28"/>

  <default>
    <default class="hydro3dof">
      <geom contype="0" conaffinity="0" group="2"/>
      <joint limited="true"/>
      <default class="link">
        <geom type="capsule" size="0.022" material="link"/>
      </default>
      <default class="point_mass">
        <geom type="sphere" size="0.04" material="mass"/>
      </default>
      <default class="housing">
        <geom type="cylinder" size="0.05 0.045" material="actuator"/>
      </default>
      <default class="bracket">
        <geom type="capsule" size="0.008" material="steel"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="link" rgba="0.85 0.55 0.15 1"/>
    <material name="mass" rgba="0.25 0.25 0.28 1"/>
    <material name="actuator" rgba="0.15 0.3 0.6 1"/>
    <material name="barrel" rgba="0.2 0.35 0.7 1"/>
    <material name="steel" rgba="0.75 0.75 0.78 1"/>
    <material name="payload" rgba="0.75 0.15 0.15 1"/>
    <material name="base" rgba="0.35 0.35 0.38 1"/>
  </asset>

  <worldbody>
    <body name="base" pos="0 0 0.5" childclass="hydro3dof">
      <geom name="pedestal" type="cylinder" size="0.09 0.25" pos="0 0 -0.25" material="base"/>
      <body name="link1">
        <joint name="joint1" axis="0 0 1" range="-1.5 1.5"/>
        <!-- m1 sits on the vertical axis: it adds nothing to M0 (Appendix A). -->
        <inertial pos="0 0 0.1" mass="5" diaginertia="1e-8 1e-8 1e-8"/>
        <geom name="joint1_housing" class="housing" pos="0 0 0.02"/>
        <geom name="link1" class="link" fromto="0 0 0 0 0 0.1"/>
        <body name="link2" pos="0 0 0.1">
          <joint name="joint2" axis="0 1 0" range="-1.5 1.5"/>
          <inertial pos="0 0 0.5" mass="5" diaginertia="1e-8 1e-8 1e-8"/>
          <geom name="joint2_housing" class="housing" euler="1.5708 0 0"/>
          <geom name="link2" class="link" fromto="0 0 0 0 0 0.5"/>
          <geom name="link2_mass" class="point_mass" pos="0 0 0.5"/>
          <geom name="barrel_bracket" class="bracket" fromto="0 0 0.2529 0 0.06 0.2529"/>
          <body name="link3" pos="0 0 0.5">
            <joint name="joint3" axis="0 1 0" range="0.03 3.1"/>
            <inertial pos="0 0 0.2" mass="5" diaginertia="1e-8 1e-8 1e-8"/>
            <geom name="link3" class="link" fromto="0 0 0 0 0 0.2"/>
            <geom name="link3_mass" class="point_mass" pos="0 0 0.2" size="0.035"/>
            <geom name="rod_bracket" class="bracket" fromto="0 0 0.036 0 0.06 0.036"/>
            <site name="rod_anchor" pos="0 0.06 0.036" size="0.006" group="4"/>
            <site name="tool" pos="0 0 0.2" size="0.01" group="4"/>
            <body name="payload" pos="0 0 0.2">
              <!-- The payload's mass is set at run time from newtons (hydromj.physics.plant). -->
              <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-10 1e-10 1e-10"/>
              <geom name="payload" type="box" size="0.04 0.04 0.03" pos="0 0 0.06" material="payload"/>
            </body>
          </body>
          <body name="barrel" pos="0 0.06 0.2529">
            <joint name="barrel_hinge" axis="0 1 0" range="-1.5 1.5"/>
            <inertial pos="0 0 0.095" mass="0.3" diaginertia="1e-3 1e-3 5e-5"/>
            <geom name="barrel" type="cylinder" size="0.018 0.095" pos="0 0 0.095" material="barrel"/>
            <body name="piston" pos="0 0 0.2453">
              <!-- the stroke: x3a over the joint-3 range [0.03, 3.1] rad is [-0.03779, 0.03418] m -->
              <joint name="cylinder" type="slide" axis="0 0 -1" range="-0.0379 0.0343"/>
              <inertial pos="0 0 -0.06" mass="0.1" diaginertia="1e-4 1e-4 1e-6"/>
              <geom name="rod" class="link" fromto="0 0 0 0 0 -0.12" size="0.009" material="steel"/>
              <site name="rod_end" pos="0 0 0" size="0.006" group="4"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- Stiff enough that the pin's gap stays in micrometres under load, and nearly workless.
         A positive solref (timeconst, dampratio) always puts a damping of 2/timeconst on the
         pin's reference acceleration; with the hydraulic modes at 50-900 Hz that soaked up the
         arm's free oscillation within 0.1 s (the energy test in tests/test_plant.py) and let the
         gap reach 20 um in the sweep of tests/test_model.py. Direct form instead: stiffness
         2.5e7 s^-2 (the stiffness of timeconst 2e-4 = 2*timestep, omega*dt = 0.5) with a
         damping of 100 s^-1 (1 % of critical), and impedance 0.9999 (the most MuJoCo allows). -->
    <connect name="rod_pin" site1="rod_end" site2="rod_anchor" solref="-2.5e7 -100" solimp="0.9999 0.9999 0.001"/>
  </equality>

  <actuator>
    <!-- Forces come from the chamber pressures, never from a controller directly. -->
    <motor name="joint1" joint="joint1"/>
    <motor name="joint2" joint="joint2"/>
    <motor name="cylinder" joint="cylinder"/>
  </actuator>
</mujoco>
