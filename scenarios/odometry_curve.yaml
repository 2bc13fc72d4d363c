name: odometry_curve
description: |
  The completed controller (reference weights) reading wheel odometry instead of the true pose:
  4096-count encoders, rates from edge timing over 10 ms, exact arc integration of each increment;
  friction 1, starting on the paper's curve with the tracked point on the target. Contact creep of
  the MuJoCo tyres is the only slip; the estimate drifts by it and the robot tracks the path it
  believes it is on.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: reference
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]
sensing:
  pose_source: odometry
  encoders: {enabled: true, counts_per_revolution: 4096}
expect:
  # measured on main b0d49dc (Contact: cb902cc) merged, MuJoCo / analytic, t >= 30 s: true RMS 26.7 /
  # 0.41 mm, max 35.1 / 0.65 mm, believed RMS 0.39 / 0.39 mm; estimation RMS 26.6 / 0.13 mm; drift 0.50 /
  # 0.0023 mm per metre over 69.2 m (the same to 3 digits with the start moved by 1e-9 m). With issue 23's
  # tyre-like wheel-floor pairs (wheels rolling on r under their static load), MuJoCo: true RMS 20.0 mm,
  # max 24.8 mm, estimation RMS 19.8 mm, drift 0.35 mm per metre. MuJoCo's true error is the odometry drift (contact creep),
  # not tracking: bounds 3x, the drift at the issue's 1 mm per metre
  after: 30.0
  mujoco: {rms_error: 0.08, max_error: 0.1, estimation_rms_error: 0.08, max_drift_per_metre: 0.001}
  analytic: {rms_error: 0.0015, max_error: 0.0025, estimation_rms_error: 0.0005, max_drift_per_metre: 1.0e-5}
