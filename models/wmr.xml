<!--
  Differential-drive WMR of Table 1 (paper, section 2), Menagerie style.
  Frame of body "base": origin at the axle midpoint M, x forward, y left, z up.
  Platform mass mG = 10 kg at G, a = 0.2 m ahead of M; yaw inertia IG = 4 kg m^2.
  Roll/pitch inertias are not in Table 1: 1.6 and 2.4 kg m^2 (0.4 IG and 0.6 IG) are those of a
  uniform plate with the same yaw inertia (Ixx + Iyy = Izz) and a 1 x 0.8 m footprint ratio;
  wmr_mj.plants.mujoco keeps these ratios when IG is overridden.
  Wheels: mW = 2 kg, IW = 0.1 kg m^2 about the spin axis, ID = 0.05 kg m^2 about diameters,
  at y = -b (right) and +b (left), b = 0.3 m, radius r = 0.15 m.
  Collision wheels are spheres (cylinders bounce on a plane: shared/notes/mujoco.md);
  cylinders are kept for the visuals. The caster is frictionless (condim 1) and massless, 0.45 m
  ahead of M: the centre of mass (0.143 m ahead of M) is inside the support triangle; static
  loads 46.9 N per wheel and 43.6 N on the caster.
  Robot collision geoms have contype 2 / conaffinity 1: they touch the floor (contype 1) but never
  each other, whatever b and r are set to.
  Contact parameters (why: docs/mujoco_plant.md):
    the wheels touch the floor only through the explicit pairs of scene.xml (a tyre-like normal
      spring-damper, 15 Hz, damping ratio 0.5, static sag 0.50 mm, with friction rows of their own);
    the caster: solref 0.004 1 (time constant 4 ms, >= 2 timesteps at 1 ms, critically damped),
      solimp 0 0.99 0.0003 0.5 3 (impedance rising from 0 at first touch to 0.99 at 0.3 mm, a cubic
      about the midpoint 0.15 mm).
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
        <geom group="3" density="0" mass="0" contype="2" conaffinity="1"
              solref="0.004 1" solimp="0 0.99 0.0003 0.5 3"/>
        <default class="wheel">
          <!-- contype/conaffinity 0: no dynamic collision; scene.xml's explicit wheel-floor pairs
               define the wheel's contact (friction, solref, solreffriction, solimp); the plant sets
               the pairs' sliding friction to min(wheel, surface under the wheel) (wmr_mj/terrain.py) -->
          <geom type="sphere" size="0.15" condim="3" priority="1" friction="1 0.005 0.0001" contype="0" conaffinity="0"/>
        </default>
        <default class="caster">
          <!-- priority 2: its condim 1 and zero friction win against the floor -->
          <geom type="sphere" size="0.03" condim="1" priority="2" friction="0 0 0"/>
        </default>
      </default>
      <default class="drive">
        <!-- +-10 N m: wmr_mj.plants.base.DEFAULT_TORQUE_LIMIT; the plant sets its own limit here -->
        <motor gear="1" ctrlrange="-5 5"/>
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
    <!-- The two wheel contact sensors come first and adjacent: the plant reads them as one block.
         Each gives found (number of contacts, 0 or 1) and the force (normal, tangent 1, tangent 2)
         of the wheel's contact, in the contact frame. -->
    <contact name="wheel_right_contact" geom1="wheel_right" num="1" data="found force" reduce="mindist"/>
    <contact name="wheel_left_contact" geom1="wheel_left" num="1" data="found force" reduce="mindist"/>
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
