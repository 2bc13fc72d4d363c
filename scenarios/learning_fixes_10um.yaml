name: learning_fixes_10um
description: |
  Online learning (least-squares critic, paper W(0), start on the curve) reading localisation fixes:
  100 Hz, 10 um and 1e-5 rad noise, no latency, the latest fix held; e' from the encoder rates.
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
  pose_source: fixes
  fixes: {enabled: true, rate: 100.0, position_noise: 1.0e-5, heading_noise: 1.0e-5, latency: 0.0}
  encoders: {enabled: true, counts_per_revolution: 4096}
expect:
  # measured: learning does not survive held 100 Hz fixes: the observer (l = 500) reads the 10 ms
  # staircase of the held pose as disturbance, the torque sits at its limit in 58 / 61% of the steps
  # and no evaluation passes (W2 stays rand(9)); true RMS 2.57 / 2.75 m (MuJoCo / analytic) while the
  # estimate is 6.1 mm from the truth. A documented failure.
  after: 30.0
  min_rms_error: 1.0
