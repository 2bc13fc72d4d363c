name: paper_curve_learning_ekf_10um
description: |
  learning_ekf_10um from the paper's pose: the learning preset (behaviour input until the hand-over)
  with value iteration, reading the EKF's pose (100 Hz fixes, 10 um and 1e-5 rad noise, fused with
  4096-count encoders and a gyro); e' from the encoder rates, observer gain 200.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning
  improvement: value_iteration
  velocity_source: wheels
  observer_gain: 200.0
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
sensing:
  pose_source: ekf
  fixes: {enabled: true, rate: 100.0, position_noise: 1.0e-5, heading_noise: 1.0e-5, latency: 0.0}
  encoders: {enabled: true, counts_per_revolution: 4096}
  gyro: {enabled: true}
expect:
  # measured, seeds 0-3: analytic: learns on all four (actor weights 2.8-5.0% from the LQR reference,
  # <= 0.23% from their own fixed point, hand-over 19.4-28.0 s); seed 0: 5.0%, 0.19%, hand-over 28.0 s,
  # RMS 14.5 mm over 30-60 s while probing. MuJoCo (widened-ramp contact): seeds 0-2 end 10 s at the
  # torque limit at 11.7 s with nothing accepted; seed 3 completes and learns (3.9%, hand-over 33.0 s).
  # MuJoCo with issue 23's tyre-like wheel-floor pairs, seed 0: completes and learns, RMS 14.2 mm over
  # 30-60 s, actor weights 6.6% from the LQR reference (5.7% / 5.1% with the start moved by 1e-9 /
  # 1e-6 m), 0.25% from their own fixed point; its start-up tips the robot (3.1% of wheel-steps
  # airborne, 2.98% tipping, up to 11 deg of roll) and recovers, where the earlier contact held the
  # torque at the limit for 10 s. Bounds: both plants the acceptance of paper_curve_learning.
  mujoco:
    after: 30.0
    rms_error: 0.02
    max_weight_distance: 0.10
    max_weight_distance_to_fixed_point: 0.02
  analytic:
    after: 30.0
    rms_error: 0.02
    max_weight_distance: 0.10
    max_weight_distance_to_fixed_point: 0.02
