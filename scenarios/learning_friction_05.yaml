name: learning_friction_05
description: |
  Online learning (least-squares critic, paper W(0)) on a floor of friction 0.5, starting on the curve
  at rest (from the paper's pose the start-up turn makes the wheels spin at low friction).
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning_direct   # the actor drives from t = 0, as when the bounds below were measured
terrain: {floor_friction: 0.5}
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]
expect:
  # measured: both plants learn from the paper's W(0): actor weights 2.95 / 2.93% from the LQR
  # reference (MuJoCo / analytic), 0.1% from the run's batch least-squares fixed point; RMS 14.3 mm
  # while probing; peak slip 0.8 mm/s (friction 0.5 holds the probed robot from a start on the curve).
  after: 30.0
  rms_error: 0.02
  max_weight_distance: 0.15
  max_weight_distance_to_fixed_point: 0.02
