"""Online learning on the robot with the least-squares critic (issue 8): the paper's W(0), both plants.

The default suite runs the shipped ``paper_curve_learning`` (seed 0) on the analytic plant and the
learn-then-evaluate pair; the seed study over both plants is slow.
"""

from __future__ import annotations

from functools import lru_cache

import pytest

from wmr_mj import cli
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


def run(*argv: str) -> int:
    return cli.main(list(argv))


@pytest.fixture(scope="module")
def learned_then_frozen(tmp_path_factory):
    """paper_curve_learning saves its weights; paper_curve_learning_frozen runs them with the probe off;
    the LQR reference with the same observer settings runs beside it (analytic plant)."""
    folder = tmp_path_factory.mktemp("learned")
    common = ["--set", "plants=[analytic]", "--no-rrd"]
    assert run("run", "paper_curve_learning", *common, "--summary", str(folder / "learn.json"),
               "--set", f"controller.save_weights={folder / 'learned.npz'}") == 0
    frozen = run_scenario(load("paper_curve_learning_frozen", {
        "plants": ["analytic"], "controller.initial_weights": str(folder / "learned_{plant}.npz")}))
    reference = run_scenario(load("paper_curve_learning_frozen", {
        "plants": ["analytic"], "controller": {"type": "reference", "preset": "learning"}}))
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


@pytest.mark.xfail(strict=True, reason="the learned weights leave the paper-pose start-up excursion ~12 s later than "
                                       "the LQR's: 2.0 mm RMS over 30-60 s (docs/wmr_controllers.md)")
def test_learned_weights_frozen_track_within_1_mm_over_the_last_half(learned_then_frozen):
    frozen, reference = learned_then_frozen
    window, lqr = metrics.compute(frozen, 30.0), metrics.compute(reference, 30.0)
    assert window.rms_error <= 0.001
    assert abs(window.cost_feedback - lqr.cost_feedback) <= 0.10 * lqr.cost_feedback


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
@pytest.mark.xfail(strict=True, reason="from the paper's pose most rand(9) policies hold the robot metres off the "
                                       "path, where their value is not quadratic: no evaluation passes (docs)")
def test_seven_of_eight_seeds_converge(plant):
    assert sum(converged(learning_metrics(plant, seed)) for seed in range(8)) >= 7
