name: learning_ice_patch
description: |
  Online learning (least-squares critic, paper W(0)) across the 6 m band of wet ice (friction 0.02)
  at x = 36..42 m of ice_patch, starting on the curve; 80 s.
duration: 80.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning_direct   # the actor drives from t = 0, as when the bounds below were measured
terrain:
  patches:
    - {x_range: [36.0, 42.0], y_range: [-100.0, 100.0], friction: 0.02}
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]
expect:
  # measured: MuJoCo: learns before the band (5.6% at the end), then the wheels spin on the ice
  # (15.7 m/s) and the torque sits at its limit: diverged (saturation) at 46.08 s. Analytic (no
  # slip): 3.0% from the reference, RMS 15.1 mm.
  after: 30.0
  mujoco:
    diverges: {cause: saturation, between: [40.0, 55.0]}
  analytic:
    rms_error: 0.02
    max_weight_distance: 0.10
