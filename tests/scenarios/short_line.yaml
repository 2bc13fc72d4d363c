name: short_line
description: A 4 s straight line for the CLI tests, Kanayama on the analytic plant.
duration: 4.0
plants: [analytic]
initial_pose: [0.0, 0.2, 0.0]
trajectory: {type: line, speed: 0.5}
disturbance: {type: none}
controller: {type: kanayama}
expect:
  after: 3.0
  rms_error: 0.01
  max_error: 0.02
  max_torque: 10.0
