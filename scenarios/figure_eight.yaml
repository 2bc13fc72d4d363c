name: figure_eight
description: |
  The completed controller (reference weights, L = 0.3 m) on a 6 x 3 m figure eight of period 60 s
  (the curvature changes sign twice per lap), starting at its centre facing along it, paper tau_d.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: reference
trajectory: {type: figure_eight, half_length: 3.0, half_width: 1.5, period: 60.0}
disturbance: {type: paper_sinusoid}
initial_pose: [0.0, 0.0, 0.4636]
expect:
  # measured: RMS 0.43 / 0.43 mm, max 0.67 / 0.67 mm (MuJoCo / analytic)
  after: 30.0
  rms_error: 0.002
  max_error: 0.003
  max_torque: 5.0
