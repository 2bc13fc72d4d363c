# expect: trajectory.radius
name: bad
trajectory: {type: circle, radius: 0}
