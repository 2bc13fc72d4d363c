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
  # the wheels spin before any evaluation is accepted: MuJoCo (widened-ramp contact) fell 20 m behind at
  # 13.51 s (seeds 0-7: 11.3-23.4 s); with issue 23's tyre-like wheel-floor pairs it ends 10 s at the
  # limit at 16.128 s (the same with the start moved by 1e-9 and 1e-6 m); the analytic plant (friction
  # slip) ends 10 s at the limit at 10.92 s (10.91-10.95 s).
  mujoco:
    diverges: {cause: saturation, between: [14.0, 19.0]}
  analytic:
    diverges: {cause: saturation, between: [9.0, 13.0]}
