name: payload_step
description: |
  paper_curve_lookahead with a 5 kg payload put on the platform at G at t = 30 s (the paper's
  other motivation): both plants take the new mass and inertia (MuJoCo's base body, the analytic
  plant's eq (4) terms), the controller keeps Table 1 as its nominal model.
duration: 40.0
plants: [mujoco, analytic]
controller:
  type: reference
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
payload: {mass: 5.0, time: 30.0}
expect:
  # measured over 30-40 s: RMS 0.91 / 0.87 mm, max 2.25 / 2.09 mm (MuJoCo / analytic), paths
  # 0.18 mm apart; without the payload 0.90 / 0.86 mm, 2.25 / 2.09 mm (35 s: 0.60 vs 0.56 mm on
  # MuJoCo): the observer absorbs the 8 % heavier wheel-space inertia (M11). The same with the start moved
  # by 1e-9 m. Bounds about 3x; issue 14 asks the plants to agree within 1 cm.
  after: 30.0
  rms_error: 0.003
  max_error: 0.006
  analytic:
    max_gap_to_mujoco: 0.0005
