name: model_mismatch
description: |
  The completed controller (reference weights, LQR on the printed model) believing the paper's
  printed M and B (m11 0.5275 instead of 0.4825, B without a: 5x too large), on the true robot.
  The observer absorbs the mismatch as part of the lumped d; the error grows about ten-fold.
duration: 60.0
plants: [mujoco, analytic]
robot: {controller_model: printed, analytic_model: derived}
controller:
  type: reference
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  # measured: RMS 6.6 / 6.7 mm, max 27 / 32 mm (MuJoCo / analytic); the bound is the issue-4 target
  # for the reference mode, 1 cm RMS (1.5x the measured value)
  after: 30.0
  rms_error: 0.01
  max_error: 0.05
