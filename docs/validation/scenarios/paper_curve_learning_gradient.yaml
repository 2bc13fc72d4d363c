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
    # measured (contact of issue 23, mujoco 4.2.0): 8 m behind at 16.819 s (16.818 s with the start
    # moved by 1e-6 m, 16.788 s by 1 mm), 1.74 % of wheel-steps airborne (1.70 % tipping, 0.04 %
    # hopping). With the contact of issue 14 it completed 60 s at RMS 4.29 m over 30-60 s: the
    # sliding start-up (wheels at up to 4.6 m/s) now rides its sliding wheels at the rolling depth
    # instead of a third of it, and this learner, which tracks in neither case, loses the curve.
    # Before issue 14: 8 m behind at 16.28 s, the start-up erupting (2.9 % airborne, 3.6 kN).
    diverges: {cause: position_error, between: [15.0, 19.0]}
  analytic:
    # measured: 8 m at 29.76 s
    diverges: {cause: position_error, between: [27.0, 33.0]}
