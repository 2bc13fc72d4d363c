# expect: initial_pose
name: bad
initial_pose: [0.75, 1.0]
