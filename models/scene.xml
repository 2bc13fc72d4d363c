<!--
  Level floor, light and the WMR (wmr.xml). wmr_mj.plants.mujoco sets the timestep, the gravity
  (tilted for a slope) and the per-wheel friction at run time; this file is the default scene.
  Options:
    timestep 1 ms: the 4 ms contact time constant of wmr.xml must be >= 2 steps (MuJoCo clamps it).
    implicitfast: implicit in the velocity-dependent forces, the MuJoCo recommendation.
    cone elliptic: the Coulomb cone itself; a sliding wheel then has friction / normal = mu exactly
      (pyramidal: 0.94 +- 0.10 at mu = 0.2, and twice the slip in a turn).
    impratio 10: friction dimensions stiffer than the normal one; halves the longitudinal creep of
      a rolling wheel with the soft-onset solimp of wmr.xml.
  The floor's solref/solimp only matter for geoms of equal priority; the robot's geoms win.
-->
<mujoco model="wmr scene">
  <include file="wmr.xml"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>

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
</mujoco>
