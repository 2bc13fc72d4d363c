name: learning_friction_05
description: |
  Online learning (least-squares critic, paper W(0)) on a floor of friction 0.5, starting on the curve
  at rest (from the paper's pose the start-up turn makes the wheels spin at low friction).
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning
terrain: {floor_friction: 0.5}
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]
expect:
  after: 30.0
