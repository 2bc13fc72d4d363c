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
  # measured: RMS 0.60 / 0.59 mm, max 2.2 / 2.1 mm (MuJoCo / analytic); issue-4 target 1 cm RMS
  after: 30.0
  rms_error: 0.002
  max_error: 0.005
  max_torque: 5.0
