name: ekf_ice_patch
description: |
  The EKF fusing odometry (4096-count encoders) and a gyro with localisation fixes at 10 Hz, 5 mm
  and 0.01 rad noise, 50 ms latency (a state buffer replays the late fixes), on the floor of
  odometry_ice_patch: the fixes pull the estimate back after the slide across the ice.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: reference
terrain:
  patches:
    - {x_range: [36.0, 42.0], y_range: [-100.0, 100.0], friction: 0.02}
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]
sensing:
  pose_source: ekf
  encoders: {enabled: true, counts_per_revolution: 4096}
  gyro: {enabled: true, noise_density: 0.001}
  fixes: {enabled: true, rate: 10.0, position_noise: 0.005, heading_noise: 0.01, latency: 0.05}
  # measured before the Contact: merge: estimation RMS over 30-60 s 37.8 / 12.6 / 9.3 mm on MuJoCo with
  # 1e-3 / 1e-2 / 3e-2 m/sqrt(m)
  ekf: {distance_noise: 0.01, lateral_noise: 0.01}
expect:
  # measured on main b0d49dc (Contact: cb902cc) merged, MuJoCo / analytic, t >= 30 s: estimation RMS
  # 12.7 / 3.9 mm, final 4.2 / 4.3 mm; true RMS 197 / 8.1 mm, max 467 / 15.5 mm (MuJoCo: the slide across
  # the ice, which the controller sees: believed RMS 199 mm); time-averaged NEES 8.9 / 1.6 (the same to
  # 2 digits with the start moved by 1e-9 m). Bounds 3x, the analytic RMS at the reference
  # mode's 1 cm target
  after: 30.0
  mujoco: {estimation_rms_error: 0.04, rms_error: 0.6, max_error: 1.5}
  analytic: {estimation_rms_error: 0.012, rms_error: 0.01, max_error: 0.05}
