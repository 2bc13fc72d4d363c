name: learning_odometry_gyro
description: |
  Online learning (least-squares critic, paper W(0), start on the curve) reading odometry from
  4096-count encoders with the heading from a noisy gyro; e' from the encoder rates.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning_direct   # the actor drives from t = 0, as when the bounds below were measured
  velocity_source: wheels
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]
sensing:
  pose_source: odometry_gyro
  encoders: {enabled: true, counts_per_revolution: 4096}
  gyro: {enabled: true}
expect:
  # measured: no evaluation passes on either plant (W2 stays rand(9)); odometry with gyro heading drifts
  # 3.3 mm per metre (the gyro's 1e-3 rad/s/sqrt(Hz) white noise integrated), the estimate ends 0.23 m
  # off; true RMS 0.36 / 0.91 m, believed 0.22 / 0.81 m (MuJoCo / analytic). A documented failure.
  after: 30.0
  min_rms_error: 0.1
