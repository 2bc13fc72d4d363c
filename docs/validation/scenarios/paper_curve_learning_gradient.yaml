name: paper_curve_learning_gradient
description: |
  Online learning from the paper's W(0) (ones(9), rand(9)) with the gradient critic (29) in the study
  configuration that learns locally (learner on zeta/0.01, alpha1 = 1e4, observer on the known terms of (14) with l = 500, a
  0.1 N m multi-sine probe kept on; docs/wmr_controllers.md). It documents a failure: from the paper's
  pose the weights never approach the LQR solution and the robot does not track: on the analytic
  plant the tracked point falls more than 8 m behind, on MuJoCo it stays 4.3 m behind (RMS over
  30-60 s; the successful start-up transient of paper_curve_lookahead peaks at 5.2 m).
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning_gradient
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
limits: {max_position_error: 8.0}
expect:
  mujoco:
    # measured (contact of issue 14): completes 60 s, RMS 4.29 m, max 6.42 m over 30-60 s (the same
    # with the start moved by 1e-15..1e-9 m). Before the contact fix: 8 m behind at 16.28 s, with
    # the sliding start-up erupting (2.9 % of wheel-steps airborne, 3.6 kN spikes; now 1.0 %, 0.8 kN).
    after: 30.0
    min_rms_error: 1.0
  analytic:
    # measured: 8 m at 29.76 s
    diverges: {cause: position_error, between: [27.0, 33.0]}
