name: friction_robustness
description: |
  At which floor friction does each built-in controller lose the paper's curve on MuJoCo? The
  paper's scenario (pose, curve (38), tau_d, 5 N m limit), floor friction from 1 down to
  0.05 (8 values, log spaced) x the three controllers x 4 seeds, 40 s each (the start-up turn and
  catch-up take most of the first 20 s at friction 1), errors over 30-40 s. irl_do (the completed
  preset, learning online) draws W(0) from the seed; on the deterministic reference and Kanayama
  cells the seed moves the start by 1e-9 m.
base: paper_curve_lookahead
set:
  duration: 40.0
  plants: [mujoco]
  expect: {after: 30.0}
product:
  terrain.floor_friction: {start: 1.0, stop: 0.05, count: 8, scale: log}
  controller: [{type: irl_do}, {type: reference}, {type: kanayama}]
  seed: [0, 1, 2, 3]
maps:
  - {kind: grid, metric: rms_error, x: terrain.floor_friction, y: controller.type, log_x: true}
  - {kind: grid, metric: status, x: terrain.floor_friction, y: controller.type, log_x: true}
  - {kind: threshold, x: terrain.floor_friction, failure: {rms_error: 0.05}, group_by: [controller.type], log_x: true}
expect:
  # measured on MuJoCo (main b0d49dc, after the contact fix cb902cc), first failure (not completed,
  # or RMS error over 30-40 s > 5 cm), the same for all 4 seeds: irl_do 1.0 (learning online from a
  # drawn W(0), it tracks 1.08 m off at friction 1, 0.36 m at 0.6518, saturated 10 s below);
  # reference 0.4249 (0.90 / 0.96 mm at 1 / 0.6518, then 10 s at the torque limit at 10.0 s);
  # Kanayama 0.277 (0.49 mm down to 0.4249, then saturated at 23.1 s). Before the contact fix the
  # reference's start-up was chaotic at 0.6518 (2 of 4 seeds lost): it is not any more. The bounds
  # are the grid values measured: a grid step either way is a change of the result, not noise.
  # Issue 23's tyre-like wheel-floor pairs (mujoco 4.2.0, 2026-12-22; the reference rows re-measured,
  # 32 cells, irl_do not): reference 0.6518 on all 4 seeds: at 0.6518 (a wheel's traction 4.6 N m,
  # under the 5 N m limit) the start-up's saturated torques now spin the wheels (17 m/s) and the yawing
  # wheels' gyroscopic moment tips the robot (22 deg of roll, 3.7 % of wheel-steps airborne, 3.6 %
  # tipping), which completes but is 54.9 mm RMS over 30-40 s (> 5 cm); at 0.4249 20 m behind at 14.3 s
  # (before, 10 s at the limit at 10.0 s); 1.0 unchanged (0.90 mm). Kanayama (smoke, seed 0) still 0.277.
  # The full sweep re-run with the tyre pairs (2026-12-22, mujoco 4.2.0, 96 cells): irl_do 1.0 on all 4
  # seeds (1.08 m RMS at friction 1, 0.336 m at 0.6518, saturated at 10.0 s at 0.4249), Kanayama 0.277
  # on all 4 (0.38 mm down to 0.4249, saturated at 23.1 s at 0.277): the bounds hold unchanged.
  - {threshold: terrain.floor_friction, where: {controller.type: irl_do}, first_failure: [1.0, 1.0]}
  - {threshold: terrain.floor_friction, where: {controller.type: reference}, first_failure: [0.6518, 0.6518]}
  - {threshold: terrain.floor_friction, where: {controller.type: kanayama}, first_failure: [0.277, 0.277]}
smoke:
  # CI: the grid values around the two model-based controllers' failures, one seed (8 cells; the
  # same resolved scenarios as the full sweep's, so a folder holding one serves the other)
  product:
    terrain.floor_friction: [1.0, 0.6518, 0.4249, 0.277]
    controller: [{type: reference}, {type: kanayama}]
    seed: [0]
  expect:
    - {threshold: terrain.floor_friction, where: {controller.type: reference}, first_failure: [0.6518, 0.6518]}
    - {threshold: terrain.floor_friction, where: {controller.type: kanayama}, first_failure: [0.277, 0.277]}
