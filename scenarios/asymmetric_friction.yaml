name: asymmetric_friction
description: |
  The completed controller (reference weights) with the left tyre at friction 0.2 and the right at 1
  (a wheel on a wet stripe): the start-up turn slides the left wheel, the observer absorbs the
  asymmetry afterwards.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: reference
terrain: {wheel_friction: [1.0, 0.2]}
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  # measured (MuJoCo): RMS 2.4 mm, max 11.8 mm; issue-4 target for the reference mode 1 cm RMS
  after: 30.0
  rms_error: 0.008
  max_error: 0.03
  max_torque: 5.0
