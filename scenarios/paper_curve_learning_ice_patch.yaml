name: paper_curve_learning_ice_patch
description: |
  paper_curve_learning (the learning preset: behaviour input until the hand-over, paper W(0), the
  paper's pose) across the 6 m band of wet ice (friction 0.02) at x = 36..42 m of ice_patch; 80 s.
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
