"""Issue 9's acceptance: odometry against quantisation, drift under slip, EKF consistency, bad input.

Each figure is measured on a closed loop of the shipped reference controller reading its estimate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from wmr_mj import cli
from wmr_mj.run.experiment import run_scenario
from wmr_mj.scenario.definition import load, parse
from wmr_mj.run.estimation_metrics import normalised_error_squared

R, B = 0.15, 0.3
ON_THE_CURVE = [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483]


def _analytic_odometry(counts):
    scenario = parse({"name": "odometry", "plants": ["analytic"], "controller": {"type": "reference"},
                      "sensing": {"pose_source": "odometry",
                                  "encoders": {"enabled": True, "counts_per_revolution": counts}}})
    return run_scenario(scenario).results["analytic"]


def _last_estimate(result):
    estimate = result.signals["estimated_pose"]
    last = np.flatnonzero(np.isfinite(estimate[:, 0]))[-1]
    return last, estimate


def test_unquantised_odometry_without_slip_is_the_true_pose_after_60_s():
    result = _analytic_odometry(None)
    last, estimate = _last_estimate(result)
    assert result.time[last] >= 59.99
    assert np.linalg.norm(estimate[last, :2] - result.pose[last, :2]) <= 1e-5
    assert abs(estimate[last, 2] - result.pose[last, 2]) <= 1e-9


def test_quantised_odometry_errs_as_the_counts_predict():
    """With readings phi_hat = q floor(phi / q) the odometry is the exact one of the read angles, so

    * its heading error is r/(2b) (eps_R - eps_L), eps = phi_hat - phi in (-q, 0], at every instant
      (bounded by r q / (2b) = 3.8e-4 rad at 4096 counts), and
    * its position error is at most r q (1 + turn) + r q / (2b) * s (integrating by parts the exact
      arc over the read angles), s the distance travelled and turn the total |turning| of the estimate.
    """
    result = _analytic_odometry(4096)
    q = 2 * math.pi / 4096
    last, estimate = _last_estimate(result)
    rows = slice(0, last + 1)
    angles = result.states[rows, 3:5]
    residual = q * np.floor(angles / q) - angles
    predicted_heading = R / (2 * B) * (residual[:, 0] - residual[:, 1])
    assert np.max(np.abs(estimate[rows, 2] - result.pose[rows, 2] - predicted_heading)) <= 1e-9
    assert np.max(np.abs(predicted_heading)) <= R * q / (2 * B)
    distance = np.sum(np.linalg.norm(np.diff(result.pose[rows, :2], axis=0), axis=1))
    turn = np.sum(np.abs(np.diff(estimate[rows, 2])))
    bound = R * q * (1 + turn) + R * q / (2 * B) * distance
    error = np.linalg.norm(estimate[rows, :2] - result.pose[rows, :2], axis=1)
    assert np.max(error) <= bound
    assert np.max(error) > 0  # quantisation is there at all


@pytest.fixture(scope="module")
def mujoco_odometry():
    return {name: run_scenario(load(name, {"plants": ["mujoco"]})).metrics["mujoco"]
            for name in ("odometry_curve", "odometry_ice_patch")}


def test_odometry_drifts_under_a_millimetre_per_metre_at_friction_1(mujoco_odometry):
    assert mujoco_odometry["odometry_curve"].estimation.drift_per_metre <= 1e-3


def test_odometry_on_ice_drifts_ten_times_more_and_the_true_error_exceeds_the_believed(mujoco_odometry):
    dry, ice = mujoco_odometry["odometry_curve"], mujoco_odometry["odometry_ice_patch"]
    assert ice.estimation.drift_per_metre >= 10 * dry.estimation.drift_per_metre
    assert ice.rms_error > ice.estimation.believed_rms_error
    assert ice.max_error > ice.estimation.believed_max_error


def _analytic_ekf(latency_compensation: bool, seed: int = 0):
    """The EKF whose noise model is the analytic plant's: no slip, the gyro's white noise, the fixes'."""
    scenario = parse({
        "name": "ekf", "plants": ["analytic"], "controller": {"type": "reference"}, "initial_pose": ON_THE_CURVE,
        "seed": seed,
        "sensing": {"pose_source": "ekf", "encoders": {"enabled": True},
                    "gyro": {"enabled": True, "noise_density": 1e-3},
                    "fixes": {"enabled": True, "rate": 10.0, "position_noise": 0.005, "heading_noise": 0.01,
                              "latency": 0.05},
                    "ekf": {"distance_noise": 0.0, "lateral_noise": 0.0,
                            "latency_compensation": latency_compensation}},
        "expect": {"after": 5.0}})
    outcome = run_scenario(scenario)
    return outcome.results["analytic"], outcome.metrics["analytic"]


SPACING = 5.0  # [s] between NEES samples: longer than the estimate's correlation time (docs/sensing.md)


def _sampled_nees(result) -> np.ndarray:
    times = np.arange(SPACING, 60.0, SPACING)
    rows = np.round(times / (result.dt * result.stride)).astype(int)  # the Result keeps every stride-th step
    assert np.allclose(result.time[rows], times)
    return normalised_error_squared(result)[rows]


def _in_band(samples: np.ndarray) -> tuple[bool, float, float, float]:
    """Whether the mean of ``samples`` lies in the two-sided 95% band of chi-square(3N) / N."""
    n = samples.size
    low, high = chi2.ppf(0.025, 3 * n) / n, chi2.ppf(0.975, 3 * n) / n
    return bool(low <= np.mean(samples) <= high), float(np.mean(samples)), low, high


def test_ekf_is_consistent_and_latency_compensation_pays():
    result, metrics = _analytic_ekf(True)
    inside, *figures = _in_band(_sampled_nees(result))
    assert inside, figures
    late, late_metrics = _analytic_ekf(False)
    assert late_metrics.estimation.rms_error > 3 * metrics.estimation.rms_error


@pytest.mark.slow
def test_ekf_is_consistent_over_eight_seeds():
    """The pooled NEES of seeds 0-7 (8 x 11 samples; one seed alone leaves its band: docs/sensing.md)."""
    pooled = np.concatenate([_sampled_nees(_analytic_ekf(True, seed)[0]) for seed in range(8)])
    inside, *figures = _in_band(pooled)
    assert inside, figures


@pytest.mark.parametrize("stem, field", [
    ("sensing_negative_rate", "sensing.fixes.rate"),
    ("sensing_negative_noise", "sensing.gyro.noise_density"),
    ("sensing_latency_longer_than_run", "sensing.fixes.latency"),
    ("sensing_counts_below_one", "sensing.encoders.counts_per_revolution"),
    ("sensing_unknown_pose_source", "sensing.pose_source"),
    ("sensing_pose_source_needs_sensor", "sensing.pose_source"),
    ("actuation_negative_lag", "actuation.torque_lag"),
])
def test_bad_sensing_input_is_one_line_and_exit_2(stem, field, capsys):
    from pathlib import Path

    path = Path(__file__).parent / "scenarios" / "bad" / f"{stem}.yaml"
    assert cli.main(["run", str(path), "--no-rrd"]) == cli.EXIT_BAD_INPUT
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{path}: {field}: ") and "expected" in lines[0], lines
