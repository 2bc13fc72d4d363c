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
  after: 30.0
