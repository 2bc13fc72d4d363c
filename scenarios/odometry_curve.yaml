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
  after: 30.0
