<!-- Two-link flexible-joint arm of Lee & Chang eq. 25 (docs/theory.md §2).
     Every number and where it comes from: assets/README.md. -->
<mujoco model="flexarm">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0001" integrator="RK4" gravity="0 0 -9.81"/>
  <custom>
    <text name="tdo_mj.kind" data="flexarm"/>
    <!-- nominal motor-torque range (N m) for random-torque checks: ~1.7x the gravity torque h6 -->
    <numeric name="tdo_mj.u_max" data="500 500"/>
  </custom>
  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" density="0" group="1"/>
    </default>
  </default>
  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" class="visual" type="plane" size="1.5 1.5 0.05" pos="0 0 -0.6" rgba="0.85 0.85 0.85 1"/>
    <geom name="column" class="visual" type="cylinder" size="0.05 0.25" pos="0 0 -0.35" rgba="0.4 0.4 0.45 1"/>
    <!-- Rotor 1: world-attached, vertical hinge. Its inertia h3 is all armature. -->
    <body name="rotor1" pos="0 0 -0.15">
      <joint name="motor1" type="hinge" axis="0 0 1" armature="23.295999"/>
      <inertial pos="0 0 0" mass="0.001" diaginertia="1e-6 1e-6 1e-6"/>
      <geom name="rotor1_geom" class="visual" type="cylinder" size="0.06 0.03" rgba="0.8 0.3 0.2 1"/>
    </body>
    <!-- Link 1: turns about the vertical axis (x1). -->
    <body name="link1" pos="0 0 0">
      <joint name="link1" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="2.0" diaginertia="0.037 0.037 0.073999"/>
      <geom name="link1_geom" class="visual" type="cylinder" size="0.045 0.08" rgba="0.3 0.5 0.8 1"/>
      <!-- Rotor 2: rides on link 1, hinge parallel to link 2's; spherical inertia on the
           link-1 axis so it couples to nothing. -->
      <body name="rotor2" pos="0 0 0.12">
        <joint name="motor2" type="hinge" axis="0 -1 0" armature="70.655999"/>
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-6 1e-6 1e-6"/>
        <geom name="rotor2_geom" class="visual" type="cylinder" size="0.05 0.02" euler="1.5707963 0 0" pos="0 0.09 0" rgba="0.8 0.3 0.2 1"/>
      </body>
      <!-- Link 2: pitches about a horizontal axis (x2 = elevation, up positive). -->
      <body name="link2" pos="0 0 0.12">
        <joint name="link2" type="hinge" axis="0 -1 0"/>
        <inertial pos="0.25 0 0" mass="118.697655453619" diaginertia="0.01 3.10771232362251 3.1177123236225"/>
        <geom name="link2_geom" class="visual" type="box" size="0.25 0.03 0.015" pos="0.25 0 0" rgba="0.3 0.7 0.4 1"/>
        <geom name="link2_tip" class="visual" type="sphere" size="0.035" pos="0.5 0 0" rgba="0.9 0.7 0.2 1"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="spring1" stiffness="29800" springlength="0">
      <joint joint="link1" coef="1"/>
      <joint joint="motor1" coef="-1"/>
    </fixed>
    <fixed name="spring2" stiffness="14210" springlength="0">
      <joint joint="link2" coef="1"/>
      <joint joint="motor2" coef="-1"/>
    </fixed>
  </tendon>
  <actuator>
    <motor name="u1" joint="motor1"/>
    <motor name="u2" joint="motor2"/>
  </actuator>
</mujoco>
