# expect: trajectory.type
name: bad
trajectory: {type: [circle]}
