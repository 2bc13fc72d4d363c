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
