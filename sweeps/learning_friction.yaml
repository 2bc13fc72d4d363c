name: learning_friction
description: |
  Does the learner, started as the paper starts it, learn on a floor of lower friction? The
  paper_curve_learning scenario (learning preset: behaviour input until the hand-over, paper W(0),
  the paper's pose, curve (38), tau_d, 60 s) over floor friction 1, 0.7, 0.5, 0.3, 0.2 x seeds 0-7,
  on MuJoCo (contact friction) and on the analytic plant with friction slip (slip type friction:
  the regularised Coulomb law with MuJoCo's friction rule). Learning succeeds when the run
  completes, the actor weights end within 10% of the LQR reference and the tracked point within
  2 cm RMS over 30-60 s while probing.
base: paper_curve_learning
set:
  controller.save_weights: null
  slip: {type: friction}
product:
  terrain.floor_friction: [1.0, 0.7, 0.5, 0.3, 0.2]
  seed: [0, 1, 2, 3, 4, 5, 6, 7]
maps:
  - {kind: grid, metric: weight_distance, x: terrain.floor_friction, y: seed}
  - {kind: grid, metric: rms_error, x: terrain.floor_friction, y: seed}
  - {kind: grid, metric: status, x: terrain.floor_friction, y: seed}
  - {kind: threshold, x: terrain.floor_friction, failure: {weight_distance: 0.10, rms_error: 0.02}}
