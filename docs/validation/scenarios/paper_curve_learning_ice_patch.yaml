name: paper_curve_learning_ice_patch
description: |
  The paper's pose and W(0) across the 6 m band of wet ice (friction 0.02) at x = 36..42 m of
  ice_patch: paper_curve_learning (the learning preset, a behaviour input driving until the
  supervisor hands over), 80 s.
duration: 80.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning
terrain:
  patches:
    - {x_range: [36.0, 42.0], y_range: [-100.0, 100.0], friction: 0.02}
slip: {type: friction}   # the analytic plant slips by the friction law too (MuJoCo by its contacts)
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  # measured (seed 0): both plants learn before the band and keep the weights through it: MuJoCo 2.6%
  # from the LQR reference (0.04% from its own fixed point), hand-over at 26.8 s; on the ice the
  # wheels spin (12.4 m/s), the robot slides off, the supervisor falls back to the behaviour input at
  # 40.6 s (|e| > 0.3 m) and hands over again at 52.7 s; RMS 0.25 m over 30-80 s. Analytic (friction
  # slip): 3.5%, hand-over 27.8 s, fall-back 40.6 s, again 65.3 s, RMS 0.91 m. Bounds: the weights as
  # paper_curve_learning's, the error about 2x (MuJoCo) and 1.6x (analytic).
  after: 30.0
  max_weight_distance: 0.10
  max_weight_distance_to_fixed_point: 0.02
  mujoco:
    rms_error: 0.5
  analytic:
    rms_error: 1.5
