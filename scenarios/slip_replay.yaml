name: slip_replay
description: |
  Does the paper's slip model explain MuJoCo's motion? The Kanayama baseline drives a tight circle
  (radius 1 m at 1 m/s) on a floor of friction 0.3, starting from rest on it: the wheels slide. The
  analytic (derived) plant, under its own copy of the same controller, replays the longitudinal and
  lateral slip MuJoCo measured; if eqs (1)-(4) with their slip terms are complete, both runs coincide.
  Measured: the two paths stay within 0.74 mm of each other (0.76 m apart without the replay), and
  the analytic run inherits MuJoCo's tracking error (1.4 mm RMS against 1.1; 1e-7 m without slip).
duration: 20.0
plants: [mujoco, analytic]
controller: {type: kanayama}
terrain: {floor_friction: 0.3}
trajectory: {type: circle, radius: 1.0, speed: 1.0}
disturbance: {type: none}
initial_pose: [0.0, -1.0, 0.0]
slip: {type: replay}
expect:
  # measured over 10-20 s: RMS 1.09 / 1.37 mm, max 1.22 / 1.51 mm (MuJoCo / analytic), the paths
  # 0.29 mm apart (without the replay: 0.76 m apart, and this check fails); bounds about 3x
  after: 10.0
  rms_error: 0.003
  max_error: 0.004
  analytic:
    max_gap_to_mujoco: 0.001
