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
  # measured: analytic: RMS 2.0 mm, max 8.9 mm over 30-60 s: the learned weights leave the start-up
  # excursion ~12 s after the LQR's (0.40 mm RMS with the same observer); over 50-60 s 0.12 mm and
  # J_r 0.65x the LQR's. MuJoCo learned nothing (rand(9) frozen): RMS 0.94 m. Bounds about 2.5x.
  after: 30.0
  analytic:
    rms_error: 0.005
    max_error: 0.02
  mujoco:
    min_rms_error: 0.5
