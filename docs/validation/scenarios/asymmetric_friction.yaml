name: asymmetric_friction
description: |
  The completed controller (reference weights) with the left tyre at friction 0.1 and the right at 1
  (one wheel on a wet stripe), starting on the paper's curve with the tracked point on the target,
  facing along it. The robot tracks as on a uniform floor: steady tracking asks little of the
  ground, and the start needs 4% of the steps at the torque limit. At 0.05 the left wheel cannot
  carry the start and the run is lost by saturation at 29.6 s. (From the paper's pose, the start-up
  turn slides the wheel and the outcome becomes chaotic: RMS 0.5-20 mm for starts 1e-12..1e-9 m
  apart, so that is not a usable check.)
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: reference
terrain: {wheel_friction: [1.0, 0.1]}
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]
expect:
  # measured: RMS 0.39 / 0.40 mm, max 0.60 / 0.60 mm, at the limit 4.0 / 0.9% of the steps,
  # the paths 0.05 mm apart (MuJoCo / analytic); bounds about 4x, target for the reference mode 1 cm
  after: 30.0
  rms_error: 0.0015
  max_error: 0.0025
  max_saturated_fraction: 0.1
  analytic:
    max_gap_to_mujoco: 0.0005
