name: pd_feedforward
description: |
  Your own controller in a scenario (docs/own_controller.md): a PD law with reference feed-forward
  on the nominal model, from pd_feedforward.py beside this file, on the paper's curve from a start on
  it (P on the target), with the paper's tau_d, which it does not compensate.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: python
  factory: pd_feedforward.py:make         # relative to this file's folder
  params: {kp: 100.0, kd: 20.0, look_ahead: 0.3}
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]
expect:
  # measured (main cab5436): RMS 6.56 / 6.56 mm, max 9.92 / 9.94 mm (the uncompensated tau_d), at the
  # torque limit in 2.6 / 2.6% of the steps (the start, at rest behind a moving target), the paths
  # 0.084 mm apart (MuJoCo / analytic); bounds about 3x; target of a baseline 2 cm RMS
  after: 30.0
  rms_error: 0.02
  max_error: 0.03
  max_saturated_fraction: 0.08
  analytic:
    max_gap_to_mujoco: 0.0003
