name: lumped_disturbance
description: |
  The paper's "random disturbance" read as the lumped d of (15) instead of tau_d of (4): injected
  as the torque -Z^-1 d at the plant's state, it needs 3-14 N m, beyond the 5 N m limit. The
  completed controller (reference weights) saturates: on MuJoCo the wheels slide and the run
  diverges; the analytic plant does not diverge but does not track either (RMS 1.57 m over the last
  half): its bound records that failure, it is not a target.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: reference
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid, injection: lumped}
initial_pose: [0.75, 1.0, 0.0]
expect:
  mujoco:
    # measured: 10 s at the limit by 10.68 s
    diverges: {cause: saturation, between: [9.5, 12.0]}
  analytic:
    # measured: RMS 1.57 m, max 5.6 m over 30-60 s
    after: 30.0
    rms_error: 2.0
