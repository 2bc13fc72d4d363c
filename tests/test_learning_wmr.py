"""Online learning on the robot with the least-squares critic (issue 8): the paper's W(0), both plants.

The default suite runs the shipped ``paper_curve_learning`` (seed 0) on the analytic plant and the
learn-then-evaluate pair; the failure of the direct preset from the paper's pose is slow; the seed
study over both plants is tests/test_learning_paper_pose.py.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from wmr_mj.run import metrics
from wmr_mj.run.experiment import run_batch, run_scenario
from wmr_mj.scenario.definition import load

# The acceptance of issue 8 for paper_curve_learning, after 30 s.
WEIGHT_DISTANCE, FIXED_POINT_GAP, RMS_WHILE_PROBING = 0.10, 0.02, 0.02


@lru_cache(maxsize=None)
def learning_metrics(plant: str, seed: int):
    outcome = run_scenario(load("paper_curve_learning", {"seed": seed, "controller.save_weights": None}), [plant])
    return outcome.metrics[plant]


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
    """Over 50-60 s the frozen learned weights track within 1 mm with J_r at most 1.10x the LQR's
    (issue 19's bound; measured 0.99x, 0.141 mm against the LQR's 0.141 mm)."""
    frozen, reference = learned_then_frozen
    assert frozen.status == "completed"
    assert not frozen.signals["probe"][:-1].any()
    steady, lqr = metrics.compute(frozen, 50.0), metrics.compute(reference, 50.0)
    assert steady.rms_error <= 0.001
    assert steady.cost_feedback <= 1.10 * lqr.cost_feedback


@pytest.mark.xfail(strict=True, reason="RMS 0.43 mm over 30-60 s, but J_r 1.15x the LQR's: the learned position gain "
                                       "(K1, 27% off) leaves more of the start-up excursion in the slow mode "
                                       "(docs/wmr_controllers.md)")
def test_learned_weights_frozen_track_within_1_mm_over_the_last_half(learned_then_frozen):
    frozen, reference = learned_then_frozen
    window, lqr = metrics.compute(frozen, 30.0), metrics.compute(reference, 30.0)
    assert window.rms_error <= 0.001
    assert abs(window.cost_feedback - lqr.cost_feedback) <= 0.10 * lqr.cost_feedback


@pytest.mark.slow
@pytest.mark.parametrize("plant, seed, rms_at_least", [("analytic", 1, 1.0), ("mujoco", 0, 0.5)])
def test_with_the_actor_driving_from_the_start_the_paper_pose_is_not_learned(plant, seed, rms_at_least):
    """The preset before issue 19 (learning_direct: no behaviour input): from the paper's pose the
    rand(9) policy backs into a run whose windows evaluate no policy: no evaluation is accepted and
    the robot stays far off (measured: analytic seed 1 3.14 m, MuJoCo seed 0 0.97 m RMS over 30-60 s)."""
    outcome = run_scenario(load("paper_curve_learning", {"seed": seed, "plants": [plant], "controller.save_weights": None,
                                                         "controller.preset": "learning_direct"}))
    result, m = outcome.results[plant], outcome.metrics[plant]
    assert np.nanmax(result.signals["critic_evaluations"][:, 0]) == 0
    assert m.rms_error >= rms_at_least


def forward_speed(result):
    """Speed of M along the robot's heading [m/s], per recorded row."""
    heading = result.states[:, 2]
    return result.velocity[:, 0] * np.cos(heading) + result.velocity[:, 1] * np.sin(heading)


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_from_the_paper_pose_every_paper_policy_stays_reversed_and_only_the_lqr_turns_round(plant):
    """Why the actor cannot drive from the paper's pose (docs/wmr_controllers.md): with the
    target running off at 1 m/s, the LQR and every rand(9) policy (W(0), frozen) first back up, and
    only the LQR's gains turn the robot round; each rand(9) keeps the tracked point 0.5 m or more
    from the target over 30-60 s, where the learner sees only the probe's local excursions."""
    every_10_ms = {"recording.series_rate": 100.0, "controller.save_weights": None}
    # one batch (run_batch: each cell its run alone, tests/test_batch.py)
    lqr, *policies = run_batch([load("paper_curve_learning", {
        "plants": [plant], "controller": {"type": "reference", "preset": "learning"}, **every_10_ms})] + [
        load("paper_curve_learning", {"plants": [plant], "seed": seed, "controller.learning": False, **every_10_ms})
        for seed in range(8)])
    result = lqr.results[plant]
    backing = forward_speed(result) < -0.2
    assert backing.any() and result.time[np.argmax(backing)] < 1.0
    assert lqr.metrics[plant].rms_error <= 0.001
    for seed, frozen in enumerate(policies):
        result = frozen.results[plant]
        backing = forward_speed(result) < -0.2
        assert backing.any() and result.time[np.argmax(backing)] < 1.0
        late = result.time >= 30.0
        offset = np.linalg.norm(result.signals["zeta"][late, :2], axis=1)
        assert result.status != "completed" or np.nanmin(offset) > 0.5, seed
