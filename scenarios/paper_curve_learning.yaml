name: paper_curve_learning
description: |
  Online learning with the off-policy least-squares critic from the paper's W(0) (W1 = ones(9),
  W2 = rand(9) from the seed) and the paper's pose q(0) = (0.75, 1, 0): curve (38), the paper's
  tau_d, friction 1, 60 s. The learned weights are used from t = 0 and saved for
  paper_curve_learning_frozen. Measured over seeds 0-7 in docs/wmr_controllers.md.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning
  save_weights: learned/paper_curve_learning.npz
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  after: 30.0
