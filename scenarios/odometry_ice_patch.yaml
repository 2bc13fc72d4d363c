name: odometry_ice_patch
description: |
  Wheel odometry (as odometry_curve) while the robot crosses the 6 m ice band (friction 0.02) of
  ice_patch, from a start on the paper's curve: the wheels slip, odometry integrates rotation that
  never became motion, and the controller tracks the curve it believes it is on, metres from the
  real one. The analytic plant (no slip) shows what quantisation alone leaves.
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
  pose_source: odometry
  encoders: {enabled: true, counts_per_revolution: 4096}
expect:
  # measured on main b0d49dc (Contact: cb902cc) merged, MuJoCo / analytic, t >= 30 s: true RMS 4.37 m /
  # 0.41 mm, max 9.15 m / 0.65 mm; believed RMS 0.245 m / 0.39 mm, max 0.557 m / 0.70 mm; estimation RMS
  # 4.30 m / 0.13 mm; drift 130 / 0.0023 mm per metre (4.38 m, 131 mm per metre with the start moved by
  # 1e-9 m). MuJoCo records the failure:
  # the odometry drifts and the robot does not track (bounds about 1/4 of the measured)
  after: 30.0
  mujoco: {min_rms_error: 1.0, min_drift_per_metre: 0.03}
  analytic: {rms_error: 0.0015, max_error: 0.0025, estimation_rms_error: 0.0005, max_drift_per_metre: 1.0e-5}
