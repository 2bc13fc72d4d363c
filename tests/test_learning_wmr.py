"""Online learning on the robot with the least-squares critic (issue 8): the paper's W(0), both plants.

The default suite runs the shipped ``paper_curve_learning`` (seed 0) on the analytic plant and the
learn-then-evaluate pair; the seed study over both plants is slow.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from wmr_mj.run import metrics
from wmr_mj.run.experiment import run_scenario
from wmr_mj.scenario.definition import load

# The acceptance of issue 8 for paper_curve_learning, after 30 s.
WEIGHT_DISTANCE, FIXED_POINT_GAP, RMS_WHILE_PROBING = 0.10, 0.02, 0.02


@lru_cache(maxsize=None)
def learning_metrics(plant: str, seed: int):
    outcome = run_scenario(load("paper_curve_learning", {"seed": seed, "controller.save_weights": None}), [plant])
    return outcome.metrics[plant]


def converged(m) -> bool:
    return (m.status == "completed" and m.weight_distance <= WEIGHT_DISTANCE
            and m.weight_distance_to_fixed_point <= FIXED_POINT_GAP and m.rms_error <= RMS_WHILE_PROBING)


def test_paper_curve_learning_converges_from_the_paper_initial_weights_on_the_analytic_plant():
    m = learning_metrics("analytic", 0)
    assert m.status == "completed"
    assert m.weight_distance <= WEIGHT_DISTANCE
    assert m.weight_distance_to_fixed_point <= FIXED_POINT_GAP
    assert m.rms_error <= RMS_WHILE_PROBING


@pytest.fixture(scope="module")
def learned_then_frozen():
    """paper_curve_learning_frozen runs paper_curve_learning first and freezes its final weights, probe
    off; the LQR reference with the same observer settings runs beside it (analytic plant)."""
    every_step = {"recording.series_rate": 1000.0}  # full-rate Results: their metrics over other windows below
    frozen = run_scenario(load("paper_curve_learning_frozen", {"plants": ["analytic"], **every_step}))
    assert frozen.learning["analytic"]["status"] == "completed"
    reference = run_scenario(load("paper_curve_learning_frozen", {
        "plants": ["analytic"], "controller": {"type": "reference", "preset": "learning"}, **every_step}))
    return frozen.results["analytic"], reference.results["analytic"]


def test_learned_weights_frozen_beat_the_lqr_reference_in_the_steady_state(learned_then_frozen):
    """Over 50-60 s the frozen learned weights track within 1 mm with J_r at most the LQR's (the LQR
    is optimal only for the zero-yaw-rate linearisation; measured 0.65x)."""
    frozen, reference = learned_then_frozen
    assert frozen.status == "completed"
    assert not frozen.signals["probe"][:-1].any()
    steady, lqr = metrics.compute(frozen, 50.0), metrics.compute(reference, 50.0)
    assert steady.rms_error <= 0.001
    assert steady.cost_feedback <= lqr.cost_feedback


@pytest.mark.xfail(strict=True, reason="the learned weights turn the robot round from the paper-pose start-up "
                                       "reversal ~6 s later than the LQR's: 2.0 mm RMS over 30-60 s (docs/wmr_controllers.md)")
def test_learned_weights_frozen_track_within_1_mm_over_the_last_half(learned_then_frozen):
    frozen, reference = learned_then_frozen
    window, lqr = metrics.compute(frozen, 30.0), metrics.compute(reference, 30.0)
    assert window.rms_error <= 0.001
    assert abs(window.cost_feedback - lqr.cost_feedback) <= 0.10 * lqr.cost_feedback


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
@pytest.mark.xfail(strict=True, reason="from the paper's pose no rand(9) policy turns the robot round: a steady "
                                       "backward run 0.9-2.3 m from the target, infinite value, nothing to fit "
                                       "(the test below)")
def test_seven_of_eight_seeds_converge(plant):
    assert sum(converged(learning_metrics(plant, seed)) for seed in range(8)) >= 7


def forward_speed(result):
    """Speed of M along the robot's heading [m/s], per recorded row."""
    heading = result.states[:, 2]
    return result.velocity[:, 0] * np.cos(heading) + result.velocity[:, 1] * np.sin(heading)


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_from_the_paper_pose_every_paper_policy_stays_reversed_and_only_the_lqr_turns_round(plant):
    """Why seven of eight cannot converge from the paper's pose (docs/wmr_controllers.md): with the
    target running off at 1 m/s, the LQR and every rand(9) policy (W(0), frozen) first back up, and
    only the LQR's gains turn the robot round; each rand(9) keeps the tracked point 0.5 m or more
    from the target over 30-60 s, where the learner sees only the probe's local excursions."""
    every_10_ms = {"recording.series_rate": 100.0, "controller.save_weights": None}
    lqr = run_scenario(load("paper_curve_learning", {
        "plants": [plant], "controller": {"type": "reference", "preset": "learning"}, **every_10_ms}))
    result = lqr.results[plant]
    backing = forward_speed(result) < -0.2
    assert backing.any() and result.time[np.argmax(backing)] < 1.0
    assert lqr.metrics[plant].rms_error <= 0.001
    for seed in range(8):
        frozen = run_scenario(load("paper_curve_learning", {
            "plants": [plant], "seed": seed, "controller.learning": False, **every_10_ms}))
        result = frozen.results[plant]
        backing = forward_speed(result) < -0.2
        assert backing.any() and result.time[np.argmax(backing)] < 1.0
        late = result.time >= 30.0
        offset = np.linalg.norm(result.signals["zeta"][late, :2], axis=1)
        assert result.status != "completed" or np.nanmin(offset) > 0.5, seed
