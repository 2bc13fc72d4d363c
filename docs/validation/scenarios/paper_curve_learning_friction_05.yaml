name: paper_curve_learning_friction_05
description: |
  The paper's pose and W(0) on a floor of friction 0.5: paper_curve_learning (the learning preset,
  a behaviour input driving until the supervisor hands over; curve (38), tau_d, 60 s).
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning
terrain: {floor_friction: 0.5}
slip: {type: friction}   # the analytic plant slips by the friction law too (MuJoCo by its contacts)
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  # measured (seed 0; seeds 0-7 in sweeps/learning_friction.yaml, all lost): both plants lose the
  # start-up before any evaluation is accepted: the behaviour input's demand -Z^-1 (0.5 zeta1 + zeta2)
  # far from the path holds the torque at the 5 N m limit, above the traction of a wheel
  # (0.5 * 47 N * 0.15 m = 3.5 N m), the wheels spin and the run ends 10 s at the limit: MuJoCo at
  # 19.60 s with the widened-ramp contact, at 10.001 s (10 s at the limit from the start; the same with
  # the start moved by 1e-9 and 1e-6 m) with issue 23's tyre-like wheel-floor pairs, the analytic
  # plant (friction slip) at 16.86 s. The frozen LQR reference (same observer)
  # completes at 0.5 on the analytic plant (0.18 mm RMS over 30-60 s). With torque_limit 3 N m the
  # analytic run learns (1.9%, hand-over 26.8 s) but lags behind: 1.23 m RMS over 30-60 s.
  mujoco:
    diverges: {cause: saturation, between: [9.0, 13.0]}
  analytic:
    diverges: {cause: saturation, between: [14.0, 19.0]}
