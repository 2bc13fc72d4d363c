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
expect:
  # measured (branch learning of issue 19, 40 cells, 12.5 min with 1 worker on the loaded machine):
  # MuJoCo learns on 8 of 8 seeds at friction 1 and 0.7 (1.1-3.0% from the LQR weights, RMS
  # 13.9-16.4 mm) and loses every seed from 0.5 down, in the start-up, before any evaluation is
  # accepted (10 s at the torque limit or 20 m behind at 9.9-23.4 s): first failure 0.5 for all 8.
  # The analytic plant with friction slip: 8 of 8 at 0.7, 5 of 8 at 1 (seeds 1, 2, 4 sit at the
  # torque limit from t = 0 and end at 10.0 s, which MuJoCo and the no-slip plant do not), none
  # from 0.5: first failure 1.0 (seeds 1, 2, 4) or 0.5. Re-run with issue 23's tyre-like pairs
  # (2026-12-22, mujoco 4.2.0): the same; MuJoCo 8 of 8 at 1 and 0.7 (1.1-3.0%, 13.9-16.4 mm), every
  # seed lost from 0.5 (at the torque limit at 10.0-19.6 s).
  - {threshold: terrain.floor_friction, where: {plant: mujoco}, first_failure: [0.5, 0.5]}
  - {threshold: terrain.floor_friction, where: {plant: analytic}, first_failure: [0.5, 1.0]}
smoke:
  # one seed at the two frictions either side of MuJoCo's first failure (4 runs of <= 60 s)
  product:
    terrain.floor_friction: [0.7, 0.5]
    seed: [0]
  expect:
    - {threshold: terrain.floor_friction, where: {plant: mujoco}, first_failure: [0.5, 0.5]}
    - {threshold: terrain.floor_friction, where: {plant: analytic}, first_failure: [0.5, 0.5]}
