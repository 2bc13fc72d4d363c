name: learning_fixes_1mm
description: |
  Online learning (least-squares critic, paper W(0), start on the curve) reading 100 Hz fixes with
  1 mm and 1e-3 rad noise, no latency, the latest fix held; e' from the encoder rates.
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
  fixes: {enabled: true, rate: 100.0, position_noise: 1.0e-3, heading_noise: 1.0e-3, latency: 0.0}
  encoders: {enabled: true, counts_per_revolution: 4096}
expect:
  # measured: as learning_fixes_10um, worse: at the limit 69 / 80% of the steps, true RMS 4.44 / 3.78 m
  # (MuJoCo / analytic); on the analytic plant a few evaluations pass and the weights end 3.5x the
  # reference away. A documented failure.
  after: 30.0
  min_rms_error: 1.0
