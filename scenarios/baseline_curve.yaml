name: baseline_curve
description: |
  Classical baseline on the paper's curve (38): Kanayama kinematic tracking of M with a computed-torque
  PI wheel-rate loop, paper disturbance tau_d and initial pose, both plants at friction 1.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: kanayama
trajectory:
  type: paper_curve
disturbance:
  type: paper_sinusoid
expect:
  after: 30.0
