name: low_friction
description: |
  The completed controller (reference weights, L = 0.3 m) on a floor of friction 0.2, paper pose.
  A wheel then transmits about 0.2 * 47 N * 0.15 m = 1.4 N m: the start-up turn commands 5 N m, the
  wheels spin (up to 39 m/s), the robot is left behind and the MuJoCo run diverges; the analytic
  (no-slip) plant tracks.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: reference
terrain: {floor_friction: 0.2}
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  mujoco:
    # measured (contact of issue 14, capped friction reference): lost by saturation at 17.70 s, the
    # same with the start moved by 1e-15..1e-9 m; the left wheel is off the floor from 3 s on (the
    # gyroscopic roll moment of a wheel spinning at up to 480 rad/s exceeds the tipping moment).
    # Before: 20 m behind at 12.94 s (11.15-13.21 s), with sliding wheels erupting (66 % airborne).
    diverges: {cause: [position_error, saturation], between: [15.0, 20.0]}
  analytic:
    # measured: RMS 0.59 mm, max 2.1 mm (the no-slip plant is paper_curve_lookahead's run)
    after: 30.0
    rms_error: 0.002
    max_error: 0.006
