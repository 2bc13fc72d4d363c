name: paper_curve_learning_frozen
description: |
  Evaluation of what paper_curve_learning learns: before each plant's run, paper_curve_learning
  runs on that plant (same seed and --set overrides, in process, nothing written), and its final
  W1, W2 are frozen here, probe off, from the paper's pose, 60 s. Compare cost_feedback with
  paper_curve_lookahead (the frozen LQR weights) on the same plant.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning
  learning: false
  initial_weights_from: paper_curve_learning
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  # measured (seed 0, the weights paper_curve_learning learned with the behaviour input of issue 19):
  # analytic: RMS 0.43 mm, over 50-60 s 0.141 mm and J_r 0.99x the LQR's (LQR with the same observer
  # 0.396 / 0.141 mm); MuJoCo: 0.49 mm, 0.137 mm, 1.02x (LQR 0.514 / 0.135 mm). Seeds 0-7 in
  # docs/wmr_controllers.md: the learned weights turn round at 8.8-22.5 s (LQR 11.3 / 8.8 s), RMS over
  # 30-60 s 0.36-29 mm. Bounds about 2.5x seed 0.
  after: 30.0
  rms_error: 0.0012
