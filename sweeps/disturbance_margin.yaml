name: disturbance_margin
description: |
  How much of the paper's disturbance does the observer absorb? The completed controller (reference
  weights, L = 0.3 m) on the paper's scenario, 40 s, errors over 30-40 s, with tau_d = s [1 + sin 0.2t;
  1 + cos 0.2t] for scales s from 0 to 4 (bias and amplitude scaled together: a zip), observer on
  and off, on both plants; two seeds (start moved by 1e-9 m) to show whether the outcome is chaotic.
base: paper_curve_lookahead
set:
  duration: 40.0
  expect: {after: 30.0}
zip:
  disturbance.bias: [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0]
  disturbance.amplitude: [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0]
product:
  controller.disturbance_observer: [true, false]
  seed: [0, 1]
maps:
  - {kind: grid, metric: rms_error, x: disturbance.bias, y: controller.disturbance_observer}
  - {kind: grid, metric: status, x: disturbance.bias, y: controller.disturbance_observer}
  - {kind: threshold, x: disturbance.bias, failure: {rms_error: 0.01}, group_by: [controller.disturbance_observer]}
expect:
  # measured (main b0d49dc, after the contact fix cb902cc; the same before it), first failure
  # (not completed, or RMS error over 30-40 s > 1 cm), the same for both seeds: observer on, MuJoCo
  # 3.0 (20 m off at 5.5 s; at 2.0 it tracks to 1.1 mm), analytic 2.0 (10 s at the torque limit,
  # 11.7 s); observer off, 0.0 on both plants: without the observer the completed controller
  # tracks 1.05 m (MuJoCo) / 0.54 m (analytic) off even with no disturbance (the observer carries
  # the lumped terms of (14), README). Bounds: the grid values. Re-run with issue 23's tyre-like pairs
  # (2026-12-22, mujoco 4.2.0): the same first failures; MuJoCo with the observer 1.04 mm RMS at 2.0.
  - {threshold: disturbance.bias, where: {plant: mujoco, controller.disturbance_observer: true}, first_failure: [3.0, 3.0]}
  - {threshold: disturbance.bias, where: {plant: analytic, controller.disturbance_observer: true}, first_failure: [2.0, 2.0]}
  - {threshold: disturbance.bias, where: {controller.disturbance_observer: false}, first_failure: [0.0, 0.0]}
smoke:
  # CI: the scales around the observer's margin, one seed (6 cells, 2 plants; the full sweep's scenarios)
  zip:
    disturbance.bias: [1.0, 2.0, 3.0]
    disturbance.amplitude: [1.0, 2.0, 3.0]
  product:
    controller.disturbance_observer: [true, false]
    seed: [0]
  expect:
    - {threshold: disturbance.bias, where: {plant: mujoco, controller.disturbance_observer: true}, first_failure: [3.0, 3.0]}
    - {threshold: disturbance.bias, where: {plant: analytic, controller.disturbance_observer: true}, first_failure: [2.0, 2.0]}
    - {threshold: disturbance.bias, where: {controller.disturbance_observer: false}, first_failure: [1.0, 1.0]}
