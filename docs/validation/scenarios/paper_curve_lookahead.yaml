name: paper_curve_lookahead
description: |
  The completed controller on the paper's scenario: tracking point L = 0.3 m ahead of M (no
  singularity at the goal), the consistent forms of (24)-(33), and the actor/critic weights frozen at
  the LQR solution of the zeta-system linearised at zero error (what the structure can achieve;
  learning is studied in paper_curve_learning). Paper pose, curve (38), paper tau_d, 5 N m limit.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: reference
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  # measured: RMS 0.60 / 0.59 mm, max 2.2 / 2.1 mm, at the limit 11.9 / 11.0% of the steps (the
  # start-up), paths 0.16 mm apart (MuJoCo / analytic); bounds 2.5-3.5x; issue-4 target 1 cm RMS
  after: 30.0
  rms_error: 0.002
  max_error: 0.006
  max_saturated_fraction: 0.2
  analytic:
    max_gap_to_mujoco: 0.0005
