name: baseline_curve
description: |
  Classical baseline on the paper's scenario: Kanayama kinematic tracking of M with a computed-torque
  PI wheel-rate loop (controllers/kanayama.py), paper pose, curve (38), paper tau_d, 5 N m limit.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: kanayama
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  # measured: RMS 0.46 / 0.32 mm, max 0.71 / 0.41 mm, at the limit 8.5% of the steps, paths 0.39 mm
  # apart (MuJoCo / analytic); bounds 3-4x; issue-4 target 2 cm RMS
  after: 30.0
  rms_error: 0.002
  max_error: 0.003
  max_saturated_fraction: 0.15
  analytic:
    max_gap_to_mujoco: 0.0015
