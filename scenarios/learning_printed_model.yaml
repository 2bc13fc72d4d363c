name: learning_printed_model
description: |
  Online learning (least-squares critic, paper W(0)) with the printed M and B of eq (4) as the
  controller's nominal model while both plants are the derived robot; starting on the curve.
duration: 60.0
plants: [mujoco, analytic]
robot: {controller_model: printed, analytic_model: derived}
controller:
  type: irl_do
  preset: learning_direct   # the actor drives from t = 0, as when the bounds below were measured
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]
expect:
  # measured: with the printed M and B in G = [0; Z] the recorded windows are not those of any
  # quadratic value: no evaluation passes the positive-definiteness check on either plant, W2 stays
  # rand(9) (0.928 from the reference) and the robot stays 0.25 m RMS off the path.
  after: 30.0
  min_rms_error: 0.1
