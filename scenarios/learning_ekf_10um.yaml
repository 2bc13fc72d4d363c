name: learning_ekf_10um
description: |
  Online learning (least-squares critic, paper W(0), start on the curve) reading the EKF's pose:
  100 Hz fixes with 10 um and 1e-5 rad noise fused with 4096-count encoders and a gyro, so that
  the pose is smooth between fixes; e' from the encoder rates. The observer gain is 200, not the
  preset's 500: l multiplies the sensed zeta2's noise, and at 500 even the frozen LQR reference
  saturates the torque on 53% of the steps (learning_fixes_10um holds the raw fixes instead).
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning_direct   # the actor drives from t = 0, as when the bounds below were measured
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
  # measured (seed 0): analytic: actor weights 4.7% from the LQR reference and 0.10% from the run's
  # own batch least-squares fixed point (200 of 299 evaluations accepted), RMS 14.3 mm while
  # probing; MuJoCo: 16.9% and 0.17%, RMS 84 mm (82 accepted). The frozen LQR reference under the
  # same sensing and observer: 0.39 / 0.48 mm (analytic / MuJoCo). Seeds 1, 2: analytic 13.9 / 4.7%
  # (75 / 15 mm), MuJoCo 12.8 / 22.4% (58 / 15 mm). With l = 500: nothing accepted, 2.6-2.8 m.
  after: 30.0
  max_weight_distance_to_fixed_point: 0.02
  analytic:
    rms_error: 0.02
    max_weight_distance: 0.10
  mujoco:
    rms_error: 0.15
    max_weight_distance: 0.25
