name: paper_curve_learning_gradient
description: |
  Online learning from the paper's W(0) (ones(9), rand(9)) with the gradient critic (29) in the study
  configuration that learns locally (learner on zeta/0.01, alpha1 = 1e4, observer on the known terms of (14) with l = 500, a
  0.1 N m multi-sine probe kept on; docs/wmr_controllers.md). It documents a failure: from the paper's
  pose the weights never approach the LQR solution and the robot does not track: the tracked point
  falls more than 8 m behind on both plants (the successful start-up transient of
  paper_curve_lookahead peaks at 5.2 m).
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
    # measured (issue 23's tyre-like wheel-floor pairs, mujoco 4.2.0): completes 60 s and does not
    # track: RMS 5.80 m over 30-60 s (the same with the start moved by 1e-9 and 1e-6 m), actor weights
    # 77 % from the LQR reference, 0.36 % of wheel-steps airborne (all tipping). With the widened-ramp
    # contact it lost the curve (8 m behind at 16.819 s), with the contact of issue 14 it completed at
    # RMS 4.29 m, before issue 14 it lost it at 16.28 s: this learner tracks with none of them, and
    # which way its sliding start-up ends depends on the contact. Bound: the failure to track.
    after: 30.0
    min_rms_error: 1.0
  analytic:
    # measured: 8 m at 29.76 s
    diverges: {cause: position_error, between: [27.0, 33.0]}
