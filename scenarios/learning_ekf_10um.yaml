name: learning_ekf_10um
description: |
  Online learning (least-squares critic, paper W(0), start on the curve) reading the EKF's pose:
  100 Hz fixes with 10 um and 1e-5 rad noise fused with 4096-count encoders and a gyro, so that
  the pose is smooth between fixes; e' from the encoder rates. The learning preset (behaviour
  input until the hand-over) with value iteration: policy iteration's fixed point of these windows
  is 5-8% from the LQR's (seeds 0, 2), value iteration's 2.9-5.3% (issue 19). The observer gain is 200, not
  the preset's 500: l multiplies the sensed zeta2's noise, and at 500 even the frozen LQR
  reference saturates the torque on 53% of the steps (learning_fixes_10um holds the raw fixes instead).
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
initial_pose: [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]
sensing:
  pose_source: ekf
  fixes: {enabled: true, rate: 100.0, position_noise: 1.0e-5, heading_noise: 1.0e-5, latency: 0.0}
  encoders: {enabled: true, counts_per_revolution: 4096}
  gyro: {enabled: true}
expect:
  # measured, seeds 0-7 (MuJoCo in tests/test_learning_paper_pose.py): MuJoCo: actor weights 1.6-5.0%
  # from the LQR reference, <= 0.29% from the run's own (value-iteration) fixed point, hand-over
  # 14.6-27.8 s, RMS 13.9-16.4 mm while probing (seed 0: 2.8%, 0.29%, 14.3 mm; policy iteration's
  # fixed point of the same windows 7.9% from the reference). Analytic: 2.7-6.4% (seed 0: 2.7%, 0.29%,
  # 14.3 mm). Before (learning_direct, policy iteration): MuJoCo 10.3-22.4% on the 6 seeds that
  # accepted anything, 0 of 8 within 10%; analytic 4 of 8. Bounds: the acceptance of issue 19.
  after: 30.0
  rms_error: 0.02
  max_weight_distance: 0.10
  max_weight_distance_to_fixed_point: 0.02
