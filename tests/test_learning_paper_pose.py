"""Learning from the paper's own start on both plants (issue 19): the seed study, the frozen evaluation
and the position-gain study, sharing one set of runs (module-scoped: 8 seeds x 2 plants learn, each
learned W frozen from the paper's pose, one frozen LQR per plant; two batches). Slow: ~35 runs of
60 s.

The ``learning`` preset: the behaviour input u_r = -Z^-1 zeta2 drives until the supervisor hands over
to the learned policy (docs/wmr_controllers.md, "Learning from the paper's pose").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.supervision import LEARNED
from controllers.weights_io import save_weights
from controllers.wmr.irl_do import learning_settings, value_basis
from controllers.wmr.lqr_reference import lqr_solution
from controllers.wmr.tracking import NominalModel
from wmr_mj.params import RobotParams, wheel_dynamics
from wmr_mj.run import metrics
from wmr_mj.run.experiment import run_batch, run_scenario
from wmr_mj.scenario.definition import load

pytestmark = pytest.mark.slow

SEEDS, PLANTS = range(8), ("analytic", "mujoco")
# issue 19's acceptance for paper_curve_learning (after 30 s) and for the frozen evaluation
WEIGHT_DISTANCE, FIXED_POINT_GAP, RMS_WHILE_PROBING, HANDOVER_BY = 0.10, 0.02, 0.02, 45.0
FROZEN_COST_RATIO = 1.10
FULL_RATE = {"recording.series_rate": 1000.0}


def last_finite(values) -> float:
    values = np.ravel(values)
    return float(values[np.isfinite(values)][-1])


def forward_speed(result) -> np.ndarray:
    heading = result.states[:, 2]
    return result.velocity[:, 0] * np.cos(heading) + result.velocity[:, 1] * np.sin(heading)


def last_backing(result) -> float:
    """The last time M moved backwards faster than 0.2 m/s (-inf if never)."""
    backing = np.nonzero(forward_speed(result) < -0.2)[0]
    return float(result.time[backing[-1]]) if len(backing) else -math.inf


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The runs in two batches (``run_batch``: each cell its single run bit for bit, on these learning
    cells ``tests/test_batch.py::test_a_learning_run_to_its_fixed_point_in_a_batch_concludes_as_alone``):
    the LQRs and the 16 learning runs, then the 16 frozen runs of the weights those learned."""
    folder = tmp_path_factory.mktemp("paper_pose")
    lqrs = [load("paper_curve_learning_frozen", {
        "plants": [plant], "controller": {"type": "reference", "preset": "learning"}, **FULL_RATE})
        for plant in PLANTS]
    learning = [load("paper_curve_learning", {
        "plants": [plant], "seed": seed, "controller.save_weights": str(folder / "kept.npz"),
        "recording.series_rate": 10.0}) for plant in PLANTS for seed in SEEDS]
    outcomes = run_batch(lqrs + learning)
    runs = {(plant, "lqr"): outcome.results[plant] for plant, outcome in zip(PLANTS, outcomes)}
    frozen = []
    for scenario, learned in zip(learning, outcomes[len(lqrs):]):
        plant, seed = scenario.plants[0], scenario.seed
        result = learned.results[plant]
        runs[plant, seed] = {"metrics": learned.metrics[plant], "handover": last_finite(result.signals["handover_time"]),
                             "fallbacks": last_finite(result.signals["fallback_count"]),
                             "mode": last_finite(result.signals["mode"]), "weights": learned.weights[plant]}
        path = save_weights(folder / f"learned_{seed}_{plant}.npz", learned.weights[plant])
        frozen.append(load("paper_curve_learning_frozen", {
            "plants": [plant], "seed": seed, "controller.initial_weights": str(path),
            "controller.initial_weights_from": None, **FULL_RATE}))  # the weights of the run above
    for scenario, outcome in zip(frozen, run_batch(frozen)):
        runs[scenario.plants[0], scenario.seed]["frozen"] = outcome.results[scenario.plants[0]]
    return runs


def learned(run) -> bool:
    m = run["metrics"]
    return (m.status == "completed" and m.weight_distance <= WEIGHT_DISTANCE
            and m.weight_distance_to_fixed_point <= FIXED_POINT_GAP and m.rms_error <= RMS_WHILE_PROBING
            and run["handover"] <= HANDOVER_BY and run["fallbacks"] == 0 and run["mode"] == LEARNED)


@pytest.mark.parametrize("plant", PLANTS)
def test_seven_of_eight_seeds_learn_from_the_paper_pose(study, plant):
    """Within 10% of the LQR weights and 2% of the run's own fixed point, handed over by 45 s, never
    fallen back, RMS <= 2 cm over 30-60 s while probing: at least 7 of 8 seeds."""
    assert sum(learned(study[plant, seed]) for seed in SEEDS) >= 7


@pytest.mark.parametrize("plant", PLANTS)
def test_learned_weights_frozen_turn_round_and_cost_at_most_the_lqr(study, plant):
    """Frozen, probe off, from the paper's pose: every seed that learned turns round (no backing
    after 30 s), and for at least 7 of 8 J_r over 50-60 s is at most 1.10x the frozen LQR's."""
    lqr_cost = metrics.compute(study[plant, "lqr"], 50.0).cost_feedback
    within = 0
    for seed in SEEDS:
        frozen = study[plant, seed]["frozen"]
        assert frozen.status == "completed", seed
        assert not frozen.signals["probe"][:-1].any()
        if learned(study[plant, seed]):
            assert last_backing(frozen) < 30.0, seed
        within += metrics.compute(frozen, 50.0).cost_feedback <= FROZEN_COST_RATIO * lqr_cost
    assert within >= 7


def curve_yaw_rates(start: float = 30.0, end: float = 60.0, count: int = 31) -> np.ndarray:
    """The yaw rate of the paper's curve (38), x = t, y = sin(t/2) + t/2 + 1, sampled over [start, end]."""
    t = np.linspace(start, end, count)
    vy, ay = 0.5 * np.cos(0.5 * t) + 0.5, -0.25 * np.sin(0.5 * t)
    return ay / (1.0 + vy**2)


@pytest.mark.parametrize("plant", PLANTS)
def test_the_learned_position_gain_carries_the_error_and_the_rest_of_the_policy_is_the_lqr(study, plant):
    """The K1 study (u_r = -K1 zeta1 - K2 zeta2, K = R^-1 B^T P): on every seed that learned, K2 and the
    slowest linearised pole are within 5% of the LQR's (measured <= 2.2%, <= 2.6%), K1 is off by at
    least 3x K2's relative error and at most 60% (measured 5-50%, 7-25x K2's), and the LQR linearised
    along the curve's yaw rate (|w| <= 0.21 rad/s, its K1 averaged over 30-60 s) explains it on at
    most 3 seeds (measured 2 of 8 analytic, 1 of 8 MuJoCo closer to it than to the zero-yaw-rate LQR)."""
    params = RobotParams()
    model = NominalModel.from_dynamics(params.wheel_radius, params.half_track, wheel_dynamics(params, "derived"))
    settings = learning_settings()
    lqr = lqr_solution(model, settings.look_ahead, settings.lam)
    along_curve = np.mean([lqr_solution(model, settings.look_ahead, settings.lam, yaw_rate=w).gain
                           for w in curve_yaw_rates()], axis=0)
    basis = value_basis(settings)
    closer_to_curve = 0
    for seed in SEEDS:
        run = study[plant, seed]
        if not learned(run):
            continue
        gain = lqr.b.T @ basis.weights_to_matrix(run["weights"].actor) / settings.input_cost
        k1_error = np.linalg.norm(gain[:, :2] - lqr.gain[:, :2]) / np.linalg.norm(lqr.gain[:, :2])
        k2_error = np.linalg.norm(gain[:, 2:] - lqr.gain[:, 2:]) / np.linalg.norm(lqr.gain[:, 2:])
        slowest = np.linalg.eigvals(lqr.a - lqr.b @ gain).real.max()
        assert k2_error <= 0.05 and 3.0 * k2_error <= k1_error <= 0.6, (seed, k1_error, k2_error)
        assert slowest == pytest.approx(lqr.closed_loop_poles.real.max(), rel=0.05)
        closer_to_curve += (np.linalg.norm(gain[:, :2] - along_curve[:, :2]) < np.linalg.norm(gain[:, :2] - lqr.gain[:, :2]))
    assert closer_to_curve <= 3


def test_learning_under_the_ekf_reaches_ten_percent_on_six_of_eight_seeds_on_mujoco():
    """learning_ekf_10um (start on the curve, the EKF's pose, value iteration): at least 6 of 8 seeds
    within 10% of the LQR weights and 2% of their own fixed point, tracking within 2 cm while probing
    (measured 8 of 8: 1.6-5.0%, <= 0.29%, 13.9-16.4 mm; with policy iteration and the actor driving
    0 of 8: 10.3-22.4%, docs/wmr_controllers.md)."""
    within = 0
    for seed in SEEDS:
        m = run_scenario(load("learning_ekf_10um", {"plants": ["mujoco"], "seed": seed})).metrics["mujoco"]
        within += (m.status == "completed" and m.weight_distance <= WEIGHT_DISTANCE
                   and m.weight_distance_to_fixed_point <= FIXED_POINT_GAP and m.rms_error <= RMS_WHILE_PROBING)
    assert within >= 6
