name: paper_curve_learning_friction_03
description: |
  The paper's pose and W(0) on a floor of friction 0.3: paper_curve_learning (the learning preset,
  a behaviour input driving until the supervisor hands over; curve (38), tau_d, 60 s).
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
expect:
  # measured (seed 0; seeds 0-7 in sweeps/learning_friction.yaml, all lost): as at friction 0.5, the
  # behaviour input's start-up demand saturates the torque above the traction (2.1 N m a wheel) and
  # the wheels spin before any evaluation is accepted: MuJoCo falls 20 m behind at 13.58 s (seeds 0-7:
  # 11.3-23.4 s), the analytic plant (friction slip) ends 10 s at the limit at 10.92 s (10.91-10.95 s).
  mujoco:
    diverges: {cause: position_error, between: [11.0, 16.0]}
  analytic:
    diverges: {cause: saturation, between: [9.0, 13.0]}
