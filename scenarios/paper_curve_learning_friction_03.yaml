name: paper_curve_learning_friction_03
description: |
  paper_curve_learning (the learning preset: behaviour input until the hand-over, paper W(0), the
  paper's pose q(0) = (0.75, 1, 0), curve (38), tau_d, 60 s) on a floor of friction 0.3.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning
terrain: {floor_friction: 0.3}
slip: {type: friction}   # the analytic plant slips by the friction law too (MuJoCo by its contacts)
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
