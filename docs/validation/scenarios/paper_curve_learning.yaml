name: paper_curve_learning
description: |
  Online learning with the off-policy least-squares critic from the paper's W(0) (W1 = ones(9),
  W2 = rand(9) from the seed) and the paper's pose q(0) = (0.75, 1, 0): curve (38), the paper's
  tau_d, friction 1, 60 s. The learning preset: the behaviour input u_r = -Z^-1 (0.5 zeta1 + zeta2)
  (+ probe) drives while the learner evaluates and improves its own policy off-policy, until the
  supervisor hands over (issue 19). paper_curve_learning_frozen runs this scenario first and
  evaluates its final weights (--set controller.save_weights=FILE saves them). Seeds 0-7 in
  docs/wmr_controllers.md ("Learning from the paper's pose").
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  # measured, seeds 0-7 (tests/test_learning_paper_pose.py): analytic: actor weights 1.1-3.0% from
  # the LQR reference, <= 0.16% from the run's own batch least-squares fixed point, turned round by
  # 4.1 s, first evaluation accepted at 6.4-12.6 s, hand-over at 17.6-28.6 s, no fall-back, RMS
  # 13.9-16.4 mm over 30-60 s while probing (seed 0: 1.7%, 0.10%, 23.0 s, 14.3 mm). MuJoCo: 1.3-2.7%,
  # <= 0.15%, turned round by 4.2 s, accepted from 8.6-14.6 s, hand-over 18.0-28.4 s, no fall-back,
  # RMS 13.9-16.4 mm (seed 0: 1.9%, 0.08%, 26.8 s, 14.3 mm). With the actor driving from t = 0
  # (preset learning_direct) 1 of 8 (analytic) and 0 of 8 (MuJoCo) seeds learned. Bounds: the
  # acceptance of issue 19.
  after: 30.0
  rms_error: 0.02
  max_weight_distance: 0.10
  max_weight_distance_to_fixed_point: 0.02
