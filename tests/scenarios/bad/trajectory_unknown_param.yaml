# expect: trajectory.amplitude
name: bad
trajectory: {type: line, amplitude: 2}
