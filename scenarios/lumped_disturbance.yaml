name: lumped_disturbance
description: |
  The paper's "random disturbance" read as the lumped d of (14) instead of tau_d of (4): injected
  as the torque -Z^-1 d at the plant's state, it needs 3-14 N m, beyond the 5 N m limit. The
  completed controller (reference weights) saturates: on MuJoCo the wheels slide and the run
  diverges; the analytic plant does not diverge but does not track either (RMS 1.36 m over the last
  half): its bound says it must not track.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: reference
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid, injection: lumped}
initial_pose: [0.75, 1.0, 0.0]
expect:
  mujoco:
    # measured (contact of issue 14): 20 m off at 4.94 s; with the start moved by 1e-15, 1e-12,
    # 1e-9 m, 20 m off at 12.31, 4.88, 4.82 s (sliding wheels: chaotic). Before the contact fix:
    # saturation at 10.00-11.96 s or 20 m off at 10.41 s.
    diverges: {cause: [saturation, position_error], between: [4.0, 14.0]}
  analytic:
    # measured: RMS 1.36 m, max 3.30 m over 30-60 s; the bound records the failure (it must not track)
    after: 30.0
    min_rms_error: 1.0
