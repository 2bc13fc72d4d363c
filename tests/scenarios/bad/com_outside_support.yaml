# expect: robot.table1.com_offset
name: bad
plants: [mujoco]
robot: {table1: {com_offset: 0.0}}
