# expect: plants[1]
name: bad
plants: [mujoco, gazebo]
