<!--
  Differential-drive WMR of Table 1 (paper, section 2), Menagerie style.
  Frame of body "base": origin at the axle midpoint M, x forward, y left, z up.
  Platform mass mG = 10 kg at G, a = 0.2 m ahead of M; yaw inertia IG = 4 kg m^2.
  Roll/pitch inertias are not in Table 1: 1.6 and 2.4 kg m^2 are those of a uniform
  plate with the same yaw inertia (Ixx + Iyy = Izz) and a 1 x 0.8 m footprint ratio.
  Wheels: mW = 2 kg, IW = 0.1 kg m^2 about the spin axis, ID = 0.05 kg m^2 about diameters,
  at y = -b (right) and +b (left), b = 0.3 m, radius r = 0.15 m.
  Collision wheels are spheres (cylinders bounce on a plane: shared/notes/mujoco.md);
  cylinders are kept for the visuals. The caster is frictionless (condim 1) and massless.
-->
<mujoco model="wmr">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="wmr">
      <joint damping="0" armature="0" frictionloss="0"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0" mass="0"/>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.15 0.025" quat="0.7071068 0.7071068 0 0" rgba="0.15 0.15 0.15 1"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" density="0" mass="0" solref="0.004 1" solimp="0.95 0.99 0.001 0.5 2"/>
        <default class="wheel">
          <!-- priority 1 beats the floor (priority 0): the plant sets this friction each step
               to min(wheel, surface under the wheel), see wmr_mj/terrain.py -->
          <geom type="sphere" size="0.15" condim="3" priority="1" friction="1 0.005 0.0001"/>
        </default>
        <default class="caster">
          <!-- priority 2: its condim 1 and zero friction win against the floor -->
          <geom type="sphere" size="0.03" condim="1" priority="2" friction="0 0 0"/>
        </default>
      </default>
      <default class="drive">
        <motor gear="1" ctrlrange="-10 10"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.15" childclass="wmr">
      <freejoint name="root"/>
      <inertial pos="0.2 0 0" mass="10" diaginertia="1.6 2.4 4"/>
      <site name="M" pos="0 0 0" size="0.01"/>
      <site name="G" pos="0.2 0 0" size="0.01"/>
      <geom name="chassis_visual" class="visual" type="box" size="0.35 0.24 0.03" pos="0.15 0 0.02" rgba="0.2 0.45 0.8 1"/>
      <geom name="caster_visual" class="visual" type="sphere" size="0.03" pos="0.45 0 -0.12" rgba="0.6 0.6 0.6 1"/>
      <geom name="caster" class="caster" pos="0.45 0 -0.12"/>
      <body name="wheel_right" pos="0 -0.3 0">
        <joint name="wheel_right" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="2" diaginertia="0.05 0.1 0.05"/>
        <geom name="wheel_right" class="wheel"/>
        <geom name="wheel_right_visual" class="wheel_visual"/>
      </body>
      <body name="wheel_left" pos="0 0.3 0">
        <joint name="wheel_left" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="2" diaginertia="0.05 0.1 0.05"/>
        <geom name="wheel_left" class="wheel"/>
        <geom name="wheel_left_visual" class="wheel_visual"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="right" class="drive" joint="wheel_right"/>
    <motor name="left" class="drive" joint="wheel_left"/>
  </actuator>

  <sensor>
    <jointpos name="wheel_right_angle" joint="wheel_right"/>
    <jointpos name="wheel_left_angle" joint="wheel_left"/>
    <jointvel name="wheel_right_rate" joint="wheel_right"/>
    <jointvel name="wheel_left_rate" joint="wheel_left"/>
    <framepos name="M_position" objtype="site" objname="M"/>
    <framequat name="M_orientation" objtype="site" objname="M"/>
    <velocimeter name="M_velocity" site="M"/>
    <gyro name="M_angular_velocity" site="M"/>
  </sensor>
</mujoco>
