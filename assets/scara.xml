<!-- Horizontal two-link SCARA of Lee & Chang section IV (docs/theory.md §7).
     Every number and where it comes from: assets/README.md. -->
<mujoco model="scara">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0001" integrator="RK4" gravity="0 0 -9.81"/>
  <custom>
    <text name="tdo_mj.kind" data="scara"/>
    <!-- harmonic-drive ratios, also the actuator gears below -->
    <numeric name="tdo_mj.gear" data="100 80"/>
    <!-- nominal motor-torque range (N m, motor side) for random-torque checks -->
    <numeric name="tdo_mj.u_max" data="3 2"/>
  </custom>
  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" density="0" group="1"/>
    </default>
    <!-- frictionloss/damping stay 0 here: scenarios switch unmodelled friction on. -->
    <default class="joint">
      <joint type="hinge" axis="0 0 1" frictionloss="0" damping="0"/>
    </default>
  </default>
  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" class="visual" type="plane" size="1 1 0.05" pos="0 0 -0.4" rgba="0.85 0.85 0.85 1"/>
    <geom name="base" class="visual" type="cylinder" size="0.08 0.2" pos="0 0 -0.2" rgba="0.4 0.4 0.45 1"/>
    <body name="link1" pos="0 0 0">
      <!-- armature = N1^2 * J_rotor1 = 100^2 * 3.0e-5 kg m^2 -->
      <joint name="joint1" class="joint" armature="0.3"/>
      <inertial pos="0.30 0 0" mass="11.17" diaginertia="0.10 1.00 1.03"/>
      <geom name="link1_geom" class="visual" type="box" size="0.175 0.04 0.03" pos="0.175 0 0" rgba="0.3 0.5 0.8 1"/>
      <body name="link2" pos="0.35 0 0.07">
        <!-- armature = N2^2 * J_rotor2 = 80^2 * 1.0e-5 kg m^2 -->
        <joint name="joint2" class="joint" armature="0.064"/>
        <inertial pos="0.28 0 0" mass="6.82" diaginertia="0.02 0.21 0.224"/>
        <geom name="link2_geom" class="visual" type="box" size="0.14 0.03 0.025" pos="0.14 0 0" rgba="0.3 0.7 0.4 1"/>
        <geom name="link2_tip" class="visual" type="cylinder" size="0.02 0.06" pos="0.28 0 -0.03" rgba="0.9 0.7 0.2 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor1" joint="joint1" gear="100"/>
    <motor name="motor2" joint="joint2" gear="80"/>
  </actuator>
</mujoco>
