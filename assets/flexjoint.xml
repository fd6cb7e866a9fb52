<!-- Single-link flexible-joint arm (Spong 1987), the benchmark of the flexible-joint
     literature:  I q1'' + m g l sin q1 + k (q1 - q2) = 0,  J q2'' - k (q1 - q2) = u.
     Every number and where it comes from: assets/README.md. -->
<mujoco model="flexjoint">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0001" integrator="RK4" gravity="0 0 -9.81"/>
  <custom>
    <text name="tdo_mj.kind" data="flexjoint"/>
    <!-- nominal motor-torque range (N m) for random-torque checks: ~2x the gravity torque m g l -->
    <numeric name="tdo_mj.u_max" data="1.5"/>
  </custom>
  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" density="0" group="1"/>
    </default>
  </default>
  <worldbody>
    <light name="top" pos="0 -1 1.5" dir="0 1 -1"/>
    <geom name="floor" class="visual" type="plane" size="0.8 0.8 0.05" pos="0 0 -0.5" rgba="0.85 0.85 0.85 1"/>
    <geom name="post" class="visual" type="box" size="0.02 0.02 0.25" pos="0 0.1 -0.25" rgba="0.4 0.4 0.45 1"/>
    <geom name="bearing" class="visual" type="cylinder" size="0.02 0.02" pos="0 0.1 0" zaxis="0 1 0" rgba="0.4 0.4 0.45 1"/>
    <!-- Rotor: world-attached, horizontal hinge coaxial with the link's (axis y through the
         origin). Its inertia J is all armature; the 1 g body sits on the axis (no gravity
         torque) with a spherical 1e-6 kg m² inertia. -->
    <body name="rotor" pos="0 0.06 0">
      <joint name="motor" type="hinge" axis="0 -1 0" armature="0.009999"/>
      <inertial pos="0 0 0" mass="0.001" diaginertia="1e-6 1e-6 1e-6"/>
      <geom name="rotor_geom" class="visual" type="cylinder" size="0.035 0.012" zaxis="0 1 0" rgba="0.8 0.3 0.2 1"/>
      <geom name="rotor_mark" class="visual" type="box" size="0.004 0.013 0.03" pos="0 0 -0.012" rgba="0.2 0.2 0.2 1"/>
    </body>
    <!-- Link: a thin uniform rod, 0.5 kg, 0.3 m, hanging down at q1 = 0 (centre of mass at
         l = 0.15 m below the axis). Axis 0 -1 0: positive q1 swings the tip towards +x.
         Iyy = m L²/12 = 0.00375 about the centre of mass, so I = Iyy + m l² = 0.015. -->
    <body name="link" pos="0 0 0">
      <joint name="link" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 -0.15" mass="0.5" diaginertia="0.00375 0.00375 5e-05"/>
      <geom name="link_geom" class="visual" type="box" size="0.0125 0.0125 0.15" pos="0 0 -0.15" rgba="0.3 0.5 0.8 1"/>
      <geom name="link_hub" class="visual" type="cylinder" size="0.02 0.015" zaxis="0 1 0" rgba="0.3 0.5 0.8 1"/>
      <geom name="link_tip" class="visual" type="sphere" size="0.02" pos="0 0 -0.3" rgba="0.9 0.7 0.2 1"/>
    </body>
  </worldbody>
  <tendon>
    <!-- the joint's torsional spring: force -k (q1 - q2) on the link, +k (q1 - q2) on the motor -->
    <fixed name="spring" stiffness="1500" springlength="0">
      <joint joint="link" coef="1"/>
      <joint joint="motor" coef="-1"/>
    </fixed>
  </tendon>
  <actuator>
    <motor name="u" joint="motor"/>
  </actuator>
</mujoco>
