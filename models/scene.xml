<mujoco model="wmr scene">
  <include file="wmr.xml"/>

  <!-- 1 ms step: the contact time constant 0.004 s of the collision class must be >= 2 steps -->
  <option timestep="0.001" integrator="implicitfast"/>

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
          friction="1 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.001 0.5 2"/>
  </worldbody>
</mujoco>
