name: ice_patch
description: |
  The completed controller (reference weights) crosses a 6 m band of wet ice (friction 0.02) at
  x = 36..42 m while tracking the paper's curve. At friction 0.05 the band has no visible effect
  (steady tracking needs almost no traction: tau_d acts at the wheel joints); at 0.02 the robot
  slides off the curve by up to 3.8 m, the wheels spin (up to 18 m/s) and hop (airborne in 7% of the
  steps of 35-70 s); it leaves the band at 42 s and is within 5 cm of the target 15 s later, 5 mm
  20 s later.
duration: 80.0
plants: [mujoco, analytic]
controller:
  type: reference
terrain:
  patches:
    - {x_range: [36.0, 42.0], y_range: [-100.0, 100.0], friction: 0.02}
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  # measured over 65-80 s: RMS 0.51 / 0.41 mm, max 1.3 / 0.7 mm (MuJoCo / analytic); with the start
  # moved by 1e-12 or 1e-9 m: 0.50 / 0.49 mm RMS, 1.2 mm max; bounds about 4x
  after: 65.0
  rms_error: 0.002
  max_error: 0.005
