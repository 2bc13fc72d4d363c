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
    # measured: 20 m behind at 12.94 s; with the start moved by 1e-15..1e-9 m it is lost by
    # saturation at 11.15 s or 20 m behind at 13.21 s (the sliding start-up is chaotic)
    diverges: {cause: [position_error, saturation], between: [10.0, 15.0]}
  analytic:
    # measured: RMS 0.59 mm, max 2.1 mm (the no-slip plant is paper_curve_lookahead's run)
    after: 30.0
    rms_error: 0.002
    max_error: 0.006
