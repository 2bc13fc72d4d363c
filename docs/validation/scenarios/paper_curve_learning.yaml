name: paper_curve_learning
description: |
  Online learning with the off-policy least-squares critic from the paper's W(0) (W1 = ones(9),
  W2 = rand(9) from the seed) and the paper's pose q(0) = (0.75, 1, 0): curve (38), the paper's
  tau_d, friction 1, 60 s. The learned weights are used from t = 0; paper_curve_learning_frozen
  runs this scenario first and evaluates its final weights (--set controller.save_weights=FILE
  saves them). Measured over seeds 0-7 in docs/wmr_controllers.md.
duration: 60.0
plants: [mujoco, analytic]
controller:
  type: irl_do
  preset: learning
trajectory: {type: paper_curve}
disturbance: {type: paper_sinusoid}
initial_pose: [0.75, 1.0, 0.0]
expect:
  # measured (seed 0): analytic: the first evaluation is accepted at 10 s; actor weights 2.1% from
  # the LQR reference and 0.09% from the run's own batch least-squares fixed point at 60 s; RMS
  # 14.3 mm while probing (the probe's own wander). MuJoCo: no evaluation passes the gate and the
  # positive-definiteness check: W2 stays rand(9) (0.925 away), RMS 0.97 m. Seeds 0-7: 1 of 8
  # (analytic) and 0 of 8 (MuJoCo) converge: from this pose every rand(9) policy backs up within
  # 0.45 s and settles into a steady backward run 1-2 m off the path (the LQR backs up too, and
  # turns round by 11.4 s), whose value is infinite (docs/wmr_controllers.md). Bounds: the
  # acceptance of issue 8 (analytic), a documented failure (MuJoCo).
  after: 30.0
  analytic:
    rms_error: 0.02
    max_weight_distance: 0.10
    max_weight_distance_to_fixed_point: 0.02
  mujoco:
    min_rms_error: 0.5
