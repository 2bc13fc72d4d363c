name: ice_patch
description: |
  The completed controller (reference weights) crosses a 6 m band of wet ice (friction 0.02) at
  x = 36..42 m while tracking the paper's curve. At friction 0.05 the band has no visible effect
  (steady tracking needs almost no traction: tau_d acts at the wheel joints); at 0.02 the robot
  slides off the curve by up to 2.8 m and the wheels spin (up to 18 m/s). When the spinning right
  wheel regains grip at the band's edge (42 s) the robot yaws hard and the gyroscopic roll moment of
  the spinning wheels lifts one wheel: airborne in 0.95% of the run's wheel-steps (mujoco 4.2.0,
  issue 23's tyre-like wheel-floor pairs), all of it tipping: the robot rolls onto its right wheel
  after 42.8 s, up to 25.4 deg of roll and 18.0 deg of pitch, and falls back (0.944% tipping and
  0.003% hopping before the classification counted the chassis' rotation and a tip's rebound; the
  widened-ramp contact before it: 1.28% airborne, 1.05% tipping, 0.22% hopping, the rebounds of the
  landing and of the sliding left wheel). It recovers 20.0 s after the band (25.1 s before).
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
limits:
  # The left wheel's torque sits at its 5 N m limit from the band's entry (36.48 s) until the robot is
  # back on its wheels: 9.59 s with the widened-ramp contact, 10.37 s with the tyre-like pairs (issue 23),
  # over the default 10 s, which would end the run as diverged 0.37 s before the torque leaves the
  # limit; the run then recovers (RMS 0.41 mm over 70-80 s). 12 s: the crossing's own saturation with
  # a margin, still far below a robot that never regains the curve.
  max_saturation_time: 12.0
expect:
  mujoco:
    # measured over 70-80 s (contact of issue 14): RMS 0.61 mm, max 1.5 mm, the same with the start
    # moved by 1e-15..1e-9 m; bounds about 3x. Issue 23's tyre-like pairs: RMS 0.414 mm, max 0.646 mm
    # (the widened ramp: 0.585 / 1.425 mm). Before the contact fix the wheels hopped off the ice
    # (3.2 % airborne, 19 kN spikes) and the run was within 1.3 mm over 65-80 s; now it recovers
    # from a lifted wheel and needs 5 s longer (14.5 mm at 65 s).
    after: 70.0
    rms_error: 0.002
    max_error: 0.005
  analytic:
    # measured over 65-80 s: RMS 0.41 mm, max 0.7 mm; with the start moved by 1e-12 or 1e-9 m:
    # 0.49 mm RMS, 1.2 mm max; bounds about 4x
    after: 65.0
    rms_error: 0.002
    max_error: 0.005
