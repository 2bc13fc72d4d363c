name: circle
description: |
  The completed controller (reference weights, L = 0.3 m) on a circle of radius 2 m at 0.5 m/s,
  starting on the circle facing along it, with the paper's tau_d.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: reference
trajectory: {type: circle, radius: 2.0, speed: 0.5}
disturbance: {type: paper_sinusoid}
initial_pose: [0.0, -2.0, 0.0]
expect:
  # measured: RMS 0.35 / 0.35 mm, max 0.46 / 0.44 mm, never at the torque limit, the paths 0.09 mm
  # apart (MuJoCo / analytic); bounds about 4x; target for the reference mode 1 cm RMS
  after: 30.0
  rms_error: 0.0015
  max_error: 0.002
  max_saturated_fraction: 0.01
  analytic:
    max_gap_to_mujoco: 0.0004
