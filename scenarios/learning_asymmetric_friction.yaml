name: learning_asymmetric_friction
description: |
  Online learning (least-squares critic, paper W(0)) with the left tyre at friction 0.1 and the right at 1,
  starting on the curve.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning_direct   # the actor drives from t = 0, as when the bounds below were measured
terrain: {wheel_friction: [1.0, 0.1]}
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]
expect:
  # measured: MuJoCo: no evaluation passes (W2 stays rand(9), 0.925 away), RMS 0.41 m; the analytic
  # plant (no slip: wheel friction has no effect on it) learns to 2.9%, RMS 14.3 mm.
  after: 30.0
  mujoco:
    min_rms_error: 0.2
  analytic:
    rms_error: 0.02
    max_weight_distance: 0.10
