name: figure_eight
description: |
  The completed controller (reference weights, L = 0.3 m) on a 6 x 3 m figure eight of period 60 s
  (the curvature changes sign twice per lap), starting at its centre facing along it (45 deg), paper tau_d.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: reference
trajectory: {type: figure_eight, half_length: 3.0, half_width: 1.5, period: 60.0}
disturbance: {type: paper_sinusoid}
initial_pose: [0.0, 0.0, 0.7854]
expect:
  # measured: RMS 0.35 / 0.35 mm, max 0.45 / 0.46 mm, never at the torque limit, the paths 0.12 mm
  # apart (MuJoCo / analytic); bounds about 4x; target for the reference mode 1 cm RMS
  after: 30.0
  rms_error: 0.0015
  max_error: 0.002
  max_saturated_fraction: 0.01
  analytic:
    max_gap_to_mujoco: 0.0005
