<!--
  Level floor, light and the WMR (wmr.xml). wmr_mj.plants.mujoco sets the timestep, the gravity
  (tilted for a slope) and the per-wheel friction at run time; this file is the default scene.
  Options:
    timestep 1 ms: the 4 ms contact time constant of wmr.xml must be >= 2 steps (MuJoCo clamps it).
    implicitfast: implicit in the velocity-dependent forces, the MuJoCo recommendation.
    cone elliptic: the Coulomb cone itself; a sliding wheel then has friction / normal = mu exactly
      (pyramidal: 0.94 +- 0.10 at mu = 0.2, and twice the slip in a turn).
    impratio 9600: the friction rows' impedance relative to the normal row's. The wheel-floor pairs
      below hold the normal row at impedance 0.001 (a soft spring-damper); 9600 x 0.001 / 0.999 = 9.6
      puts the friction rows at imp / (1 - imp) = 9.6 (imp 0.906), the friction stiffness that the
      issue 14 contact had (impedance 0.49 x impratio 10): the same creep of a rolling wheel.
  Wheel-floor contact: the explicit pairs below (the wheel geoms of wmr.xml take part in no other
  collision), so that the normal row and the friction rows get their own reference dynamics
  (solref vs solreffriction; issue 23, docs/mujoco_plant.md "A tyre-like normal law"):
    solimp 0 0.001 0.0001 0.5 1: impedance rising from 0 at first touch to 0.001 at 0.1 mm, then flat.
    solref -9000 -95 (direct form): on the flat part the normal row is the spring-damper
      p'' = -9000 p - 95 p' (per unit of the row's effective mass): 15 Hz, damping ratio 0.5, a static
      sag of 0.50 mm (a stiff rubber tyre, 94 kN/m under the 46.9 N wheel load).
    solreffriction -1 -0.505: the friction rows' reference -505 v_slip [1/s], the damping of the
      issue 14 contact's friction rows (2 / (0.99 x 4 ms)).
  The pairs' friction is the plant's: it writes the friction rule's value into pair_friction.
  The floor's own solref/solimp matter only for the caster (priority 2 wins, frictionless).
-->
<mujoco model="wmr scene">
  <include file="wmr.xml"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="9600"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="40 40" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 10" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="50 50 0.05" material="grid" condim="3" priority="0"
          friction="1 0.005 0.0001" solref="0.004 1" solimp="0 0.99 0.0003 0.5 3"/>
  </worldbody>

  <contact>
    <pair name="wheel_right_floor" geom1="floor" geom2="wheel_right" condim="3" friction="1 1 0.005 0.0001 0.0001"
          solimp="0 0.001 0.0001 0.5 1" solref="-9000 -95" solreffriction="-1 -0.505"/>
    <pair name="wheel_left_floor" geom1="floor" geom2="wheel_left" condim="3" friction="1 1 0.005 0.0001 0.0001"
          solimp="0 0.001 0.0001 0.5 1" solref="-9000 -95" solreffriction="-1 -0.505"/>
  </contact>
</mujoco>
