# expect: dt
name: bad
dt: 0.005
plants: [mujoco]
