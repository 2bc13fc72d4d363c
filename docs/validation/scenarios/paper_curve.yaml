name: paper_curve
description: |
  Section 4 verbatim: the AC2NN IRL + disturbance-observer controller as printed (L = 0, the plain
  inverse of kappa, the printed Bellman signs (24)-(29), actor law (31), observer fed u_d only (33)),
  section 4.1's gains, W1(0) = ones(9), W2(0) = rand(9) from the seed, q(0) = [0.75, 1, 0], curve (38),
  d = [1 + sin 0.2t; 1 + cos 0.2t] as tau_d. It documents what happens: the target passes the axle
  line (det kappa = 0) at about 2 s and the controller cannot act ("singular"), on both plants.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: paper
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  # measured: MuJoCo 1.93 s, analytic 2.07 s
  diverges: {cause: singular, between: [1.5, 2.5]}
