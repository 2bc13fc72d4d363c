"""Sensor and actuator models (wmr_mj.sensing) and the sensing loop that feeds a controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.run.experiment import run_scenario
from wmr_mj.run.runner import simulate
from wmr_mj.compose import build
from wmr_mj.scenario.definition import parse
from wmr_mj.sensing.actuation import Actuation, ActuatedPlant
from wmr_mj.sensing.encoders import EncoderPair, Encoders
from wmr_mj.sensing.fixes import Fixes, FixSource
from wmr_mj.sensing.gyro import Gyro, GyroSensor
from wmr_mj.sensing.loop import Believed, SensingController
from wmr_mj.sensing.section import Sensing

COUNT = 2 * math.pi / 4096


def test_encoder_reading_is_the_count_below_the_angle():
    pair = EncoderPair(Encoders(enabled=True), 0.001)
    pair.reset(0.0, 0.0)
    pair.read(2.5 * COUNT, -2.5 * COUNT)
    assert (pair.angle_right, pair.angle_left) == pytest.approx((2 * COUNT, -3 * COUNT))


@pytest.mark.parametrize("rate", [6.7, -3.1, 0.9])
def test_edge_timed_rate_of_a_steady_wheel_is_exact(rate):
    pair = EncoderPair(Encoders(enabled=True, rate_window=0.01), 0.001)
    pair.reset(0.0, 0.0)
    for k in range(1, 200):
        pair.read(rate * 0.001 * k, 0.5 * rate * 0.001 * k)
    assert pair.rate_right == pytest.approx(rate, rel=1e-9)
    assert pair.rate_left == pytest.approx(0.5 * rate, rel=1e-9)


def test_differenced_rate_is_quantised_to_counts_per_window():
    pair = EncoderPair(Encoders(enabled=True, rate_window=0.01, rate_method="difference"), 0.001)
    pair.reset(0.0, 0.0)
    for k in range(1, 200):
        pair.read(6.7 * 0.001 * k, 0.0)
    counts = pair.rate_right * 0.01 / COUNT
    assert counts == pytest.approx(round(counts), abs=1e-9) and abs(pair.rate_right - 6.7) <= COUNT / 0.01


def test_gyro_noise_bias_and_random_walk_have_their_stated_sizes():
    period, steps = 0.001, 20_000
    noisy = GyroSensor(Gyro(enabled=True, noise_density=0.01, bias=0.02), period)
    noisy.reset(3)
    errors = []
    for _ in range(steps):
        noisy.read(0.0)
        errors.append(noisy.rate)
    errors = np.array(errors)
    assert np.mean(errors) == pytest.approx(0.02, abs=4 * 0.01 / math.sqrt(period * steps))
    assert np.std(errors) == pytest.approx(0.01 / math.sqrt(period), rel=0.03)
    walk = GyroSensor(Gyro(enabled=True, noise_density=0.0, bias_random_walk=0.1), period)
    ends = []
    for seed in range(200):
        walk.reset(seed)
        for _ in range(1000):
            walk.read(0.0)
        ends.append(walk.rate)
    assert np.std(ends) == pytest.approx(0.1 * math.sqrt(1.0), rel=0.15)


def test_sensor_streams_are_independent_of_each_other_and_of_the_seed_stream():
    gyro = GyroSensor(Gyro(enabled=True, noise_density=1.0), 1.0)
    fixes = FixSource(Fixes(enabled=True, rate=1.0, position_noise=1.0, latency=0.0), 1.0)
    gyro.reset(5)
    fixes.reset(5)
    gyro.read(0.0)
    fixes.poll(0, 0.0, 0.0, 0.0)
    first_gyro, first_fix = gyro.increment, fixes.arrived[0][0]
    plain = np.random.default_rng(5).standard_normal()
    assert len({first_gyro, first_fix, plain}) == 3
    gyro.reset(5)
    gyro.read(0.0)
    assert gyro.increment == first_gyro  # the same seed repeats its stream


def test_fixes_come_at_their_rate_late_by_their_latency_and_not_in_dropouts():
    fixes = FixSource(Fixes(enabled=True, rate=10.0, position_noise=0.0, heading_noise=0.0, latency=0.05,
                            dropouts=((0.25, 0.45),)), 0.001)
    fixes.reset(0)
    arrivals = []
    for step in range(1001):
        fixes.poll(step, step * 0.001, 0.0, 0.0)
        arrivals += [(step, taken, x) for x, _, _, taken, _ in fixes.arrived]
    taken = [round(t, 6) for _, t, _ in arrivals]
    assert taken == [0.0, 0.1, 0.2, 0.5, 0.6, 0.7, 0.8, 0.9]
    assert all(step == round((t + 0.05) / 0.001) and x == pytest.approx(t) for step, t, x in arrivals)


def test_motor_lag_is_the_exact_first_order_response_and_the_delay_whole_steps():
    plant = AnalyticPlant(dt=0.001, torque_limit=math.inf)
    lagged = ActuatedPlant(plant, Actuation(torque_lag=0.02, command_delay=3))
    lagged.reset(np.zeros(3))
    applied = []
    for _ in range(100):
        applied.append(lagged.step(np.array([1.0, -2.0])).sensed.applied_torque.copy())
    applied = np.array(applied)
    assert np.all(applied[:3] == 0.0)
    # the mean over step k (k = 0 the first step after the delay) of 1 - exp(-t/T)
    k = np.arange(97)
    mean = 1.0 - 0.02 / 0.001 * (np.exp(-k * 0.001 / 0.02) - np.exp(-(k + 1) * 0.001 / 0.02))
    assert np.allclose(applied[3:, 0], mean, atol=1e-12)
    assert np.allclose(applied[3:, 1], -2.0 * mean, atol=1e-12)


class _Spy:
    """A controller that keeps what it was handed."""

    name, tracking_offset, fault = "spy", 0.0, None
    signal_sizes = {"u": 2}

    def reset(self, seed):
        self.handed = []

    def __call__(self, t, sensed, reference):
        self.handed.append(sensed)
        return np.zeros(2)

    def write_signals(self, out):
        out[:2] = 0.0


@pytest.mark.parametrize("source", ["fixes", "odometry", "odometry_gyro", "ekf"])
def test_a_controller_under_sensing_cannot_reach_the_true_pose(source):
    sensing = Sensing(pose_source=source, encoders=Encoders(enabled=True), gyro=Gyro(enabled=True),
                      fixes=Fixes(enabled=True))
    spy = _Spy()
    loop = SensingController(spy, sensing, 0.15, 0.3, 0.001)
    plant = AnalyticPlant()
    from wmr_mj.trajectories import PaperCurve

    simulate(plant, loop, PaperCurve(), np.array([0.75, 1.0, 0.0]), 0.2)
    handed = spy.handed[-1]
    assert type(handed) is Believed
    assert set(Believed.__slots__) == {"time", "values", "pose", "velocity", "wheel_angle", "wheel_rate",
                                       "applied_torque"}
    assert not hasattr(handed, "truth") and not hasattr(handed, "__dict__")
    observation = plant.reset(np.zeros(3))  # the one observation the plant updates in place
    for name in Believed.__slots__[1:]:  # the buffer and its views
        assert not np.shares_memory(getattr(handed, name), observation.values)


def test_sensing_off_builds_the_bare_controller_and_plant():
    scenario = parse({"name": "plain", "plants": ["analytic"], "duration": 1.0})
    assert not isinstance(build.controller(scenario), SensingController)
    assert isinstance(build.plant(scenario, "analytic"), AnalyticPlant)


def test_a_transparent_sensing_loop_and_the_explicit_defaults_leave_every_result_bit_identical():
    """Sensors on that nothing reads (a gyro in truth mode) change no bit; nor does writing the defaults."""
    base = {"name": "same", "plants": ["mujoco", "analytic"], "duration": 3.0, "controller": {"type": "reference"}}
    plain = run_scenario(parse(base))
    explicit = run_scenario(parse({**base, "sensing": {"pose_source": "truth"}, "actuation": {"torque_lag": 0.0}}))
    wrapped = run_scenario(parse({**base, "sensing": {"gyro": {"enabled": True}}}))
    for plant, result in plain.results.items():
        for other in (explicit.results[plant], wrapped.results[plant]):
            assert np.array_equal(result.states, other.states)
            assert np.array_equal(result.inputs, other.inputs, equal_nan=True)
            for name, values in result.signals.items():
                assert np.array_equal(values, other.signals[name], equal_nan=True), name


def test_the_recording_holds_the_estimate_beside_the_truth_and_the_summary_its_errors(tmp_path):
    from wmr_mj.outputs.recording.reader import read_series
    from wmr_mj.outputs.recording.writer import write_recording
    from wmr_mj.outputs.summary import summary_dict

    scenario = parse({"name": "odo", "plants": ["analytic"], "duration": 1.0, "controller": {"type": "reference"},
                      "sensing": {"pose_source": "odometry", "encoders": {"enabled": True}},
                      "recording": {"series_rate": 1000.0}})  # every row, the last estimate's included
    outcome = run_scenario(scenario)
    result = outcome.results["analytic"]
    path = write_recording(tmp_path / "odo.rrd", [result])
    _, estimate = read_series(path, "/analytic/signals/estimated_pose")
    _, truth = read_series(path, "/analytic/estimation/true_pose")
    rows = np.isfinite(result.signals["estimated_pose"][:, 0])
    assert np.allclose(estimate, result.signals["estimated_pose"], equal_nan=True)
    assert np.allclose(truth, result.pose)
    estimation = summary_dict(outcome)["runs"]["analytic"]["metrics"]["estimation"]
    error = np.linalg.norm(result.signals["estimated_pose"][rows][-1, :2] - result.pose[rows][-1, :2])
    assert estimation["final_error"] == pytest.approx(error)
    assert set(estimation) >= {"rms_error", "drift_per_metre", "believed_rms_error", "nees"}


@pytest.mark.parametrize("controller", [{"type": "kanayama"}, {"type": "irl_do", "preset": "learning"},
                                        {"type": "reference"}])
def test_sensing_composes_with_every_controller_type(controller):
    scenario = parse({"name": "any", "plants": ["analytic"], "duration": 0.5, "controller": controller,
                      "initial_pose": [-0.21213203435596426, 0.7878679656440357, 0.7853981633974483],
                      "sensing": {"pose_source": "ekf", "encoders": {"enabled": True}, "gyro": {"enabled": True},
                                  "fixes": {"enabled": True}},
                      "actuation": {"torque_lag": 0.005, "command_delay": 2}})
    outcome = run_scenario(scenario)
    result = outcome.results["analytic"]
    assert result.status == "completed"
    assert {"estimated_pose", "estimated_velocity", "estimate_covariance"} <= set(result.signals)
    assert outcome.metrics["analytic"].estimation.rms_error < 0.01


def test_bounds_on_the_estimate_are_checked():
    from wmr_mj.run.metrics import check
    from wmr_mj.scenario.definition import Bounds

    scenario = parse({"name": "odo", "plants": ["analytic"], "duration": 1.0, "controller": {"type": "reference"},
                      "sensing": {"pose_source": "odometry", "encoders": {"enabled": True}}})
    metrics = run_scenario(scenario).metrics["analytic"]
    rows = check(metrics, Bounds(estimation_rms_error=1.0, max_drift_per_metre=1e-12, min_drift_per_metre=0.0))
    verdicts = {(row.metric, row.bound.split()[0]): row.passed for row in rows}
    assert verdicts == {("status", "completed"): True, ("estimation_rms", "<="): True,
                        ("drift_per_metre", "<="): False, ("drift_per_metre", ">="): True}
