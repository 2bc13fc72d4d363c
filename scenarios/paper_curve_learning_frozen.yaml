name: paper_curve_learning_frozen
description: |
  Evaluation of what paper_curve_learning learned (run it first: its save_weights writes the files
  read here, one per plant): the learned W1, W2 frozen, probe off, from the paper's pose, 60 s.
  Compare cost_feedback with paper_curve_lookahead (the frozen LQR weights) on the same plant.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning
  learning: false
  initial_weights: learned/paper_curve_learning_{plant}.npz
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  after: 30.0
