"""Recordings that stay small: chunked runs, decimated Results and recordings, full-rate online metrics
(bit-identical to a whole-array computation on the full-rate record, the estimation figures, cost_feedback
and the weight distances included), whole-run metrics."""

from __future__ import annotations

import json
import signal
from collections import OrderedDict
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from controllers.wmr.irl_do import IrlDoController
from controllers.wmr.lqr_reference import learning_distances
from controllers.wmr.along_run import lumped_disturbance_along_run
from wmr_mj import cli
from wmr_mj.outputs.recording.reader import read_series
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.terrain import FrictionPatch
from wmr_mj.run import experiment, metrics, runner
from wmr_mj.run.experiment import TrueLumpedDisturbance, run_scenario
from wmr_mj.run.record import stride
from wmr_mj.scenario.run_sections import RecordingRates
from wmr_mj.run.result import Result
from wmr_mj.compose import build
from wmr_mj.scenario.definition import ScenarioError, load, parse
from wmr_mj.run.estimation_metrics import normalised_error_squared
from wmr_mj.trajectories import Line

SHORT = str(Path(__file__).parent / "scenarios" / "short_line.yaml")
SERIES = ("time", "states", "inputs", "commanded", "velocity", "reference", "reference_acceleration",
          "slip_longitudinal", "slip_lateral", "normal_force", "wheel_contact", "disturbance")


def assert_same_rows(a: Result, b: Result, rows=slice(None)) -> None:
    for name in SERIES:
        np.testing.assert_array_equal(getattr(a, name)[rows], getattr(b, name), err_msg=name)
    assert a.signals.keys() == b.signals.keys()
    for name in a.signals:
        np.testing.assert_array_equal(a.signals[name][rows], b.signals[name], err_msg=name)
    assert (a.status, a.cause, a.end_time) == (b.status, b.cause, b.end_time)


def loop(scenario, name="analytic", **options) -> Result:
    return runner.simulate(build.plant(scenario, name), build.controller(scenario), build.trajectory(scenario),
                           scenario.initial_pose, scenario.duration, scenario.control_period, scenario.seed,
                           scenario.limits, **options)


REFERENCE = parse({"name": "r", "duration": 1.5, "plants": ["analytic"], "controller": {"type": "reference"},
                   "control_period": 2, "expect": {"after": 0.5}}, "test")


@pytest.mark.parametrize("chunk_steps", [1, 7, 500, 1499, 1500, 1501])
def test_any_chunk_size_gives_the_same_rows(chunk_steps):
    whole = loop(REFERENCE)
    assert whole.time.size == 1501 and whole.stride == 1
    assert_same_rows(whole, loop(REFERENCE, chunk_steps=chunk_steps))


@pytest.mark.parametrize("record_stride", [3, 10, 1500])
def test_a_stride_keeps_every_kth_row_and_the_last(record_stride):
    whole = loop(REFERENCE)
    kept = loop(REFERENCE, record_stride=record_stride, chunk_steps=333)
    rows = np.r_[0:1501:record_stride]
    rows = rows if rows[-1] == 1500 else np.append(rows, 1500)
    assert kept.stride == record_stride
    assert_same_rows(whole, kept, rows)


def test_a_diverged_run_ends_its_last_chunk_like_the_whole_record():
    paper = load("paper_curve", {"plants": ["analytic"]})
    whole, chunked = loop(paper), loop(paper, chunk_steps=100)
    assert (whole.status, whole.cause) == ("diverged", "singular")
    assert_same_rows(whole, chunked)


def test_consumers_get_bounded_chunks_in_order_while_the_run_goes():
    seen, progress = [], []
    loop(REFERENCE, consumers=[lambda c: seen.append((c.start, c.rows.time.size, c.final, progress[-1]))],
         chunk_steps=400, progress=progress.append)
    starts = [s for s, _, _, _ in seen]
    assert starts == sorted(starts) and starts[0] == 0
    assert sum(n for _, n, _, _ in seen) == 1501
    assert all(n <= 401 for _, n, _, _ in seen)
    assert [final for _, _, final, _ in seen] == [False] * (len(seen) - 1) + [True]
    assert seen[0][3] < 0.5  # the first chunk is handed on early in the run, not at its end


class Interrupting:
    """A consumer that sends this process a Ctrl-C (SIGINT) while it takes its first chunk."""

    def __init__(self):
        self.chunks = []

    def __call__(self, chunk):
        self.chunks.append((chunk.start, chunk.rows.time.size, chunk.final, chunk.rows.status))
        if len(self.chunks) == 1:
            signal.raise_signal(signal.SIGINT)


@pytest.fixture
def python_ctrl_c():
    """Python's own SIGINT handler for the test: a process started with SIGINT ignored (under nohup, as a
    background job of a non-interactive shell) keeps it ignored, and the raised signal would do nothing."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def test_ctrl_c_during_a_hand_over_waits_for_the_chunk_then_ends_the_run(python_ctrl_c):
    first, second = Interrupting(), []
    result = loop(REFERENCE, consumers=[first, lambda c: second.append((c.start, c.rows.time.size, c.final))],
                  chunk_steps=200)
    assert result.status == "interrupted"
    assert [c[:3] for c in first.chunks] == second  # the second consumer saw the first chunk too
    assert len(second) == 2 and second[1][2]  # then the final chunk: the row the run stopped at
    assert second[1][0] + second[1][1] - 1 == round(result.end_time / result.dt)
    assert np.all(np.isnan(result.inputs[-1]))


@pytest.mark.parametrize("chunk_steps", [1, 97, 1498, 1500])  # 1498: a hand-over at the last step
def test_true_lumped_d_in_chunks_equals_the_whole_record_computation(chunk_steps):
    controller = build.controller(REFERENCE)
    result = runner.simulate(build.plant(REFERENCE, "analytic"), controller, build.trajectory(REFERENCE),
                             REFERENCE.initial_pose, REFERENCE.duration, 2, derived=[TrueLumpedDisturbance(controller.layer)],
                             chunk_steps=chunk_steps)
    twin = TrueLumpedDisturbance(controller.layer)._twin
    whole = lumped_disturbance_along_run(twin, result.time, result.pose, result.velocity, result.states[:, 5:7],
                                         result.reference[:, :2], result.reference[:, 2:4], result.inputs)
    np.testing.assert_array_equal(result.signals["d_true"], whole)


# -- metrics at the full rate ---------------------------------------------------------------------------


def oracle(result: Result, after: float, mujoco: Result | None) -> dict:
    """The window metrics of a full-rate Result from whole arrays, as they were computed before chunking."""
    window = result.time >= after - 0.5 * result.dt
    error = result.position_error
    tail = error[window]
    steps = window.copy()
    steps[-1] = False
    zeta, u_r = result.signals.get("zeta"), result.signals.get("u_r")
    cost = cost_feedback = float("nan")
    if zeta is not None and steps.any():
        state_cost = np.sum(zeta[steps] ** 2, axis=1)
        cost = float(np.sum(state_cost + np.sum(result.inputs[steps] ** 2, axis=1)) * result.dt)
        if u_r is not None:
            cost_feedback = float(np.sum(state_cost + np.sum(u_r[steps] ** 2, axis=1)) * result.dt)

    def finite_max(x):
        x = x[np.isfinite(x)]
        return float(np.max(x)) if x.size else float("nan")

    gap = float("nan")
    if mujoco is not None:
        n = min(result.time.size, mujoco.time.size)
        gap = finite_max(np.linalg.norm(result.states[:n, :2] - mujoco.states[:n, :2], axis=1)[window[:n]])
    return dict(
        status=result.status, cause=result.cause, end_time=result.end_time, after=after,
        rms_error=float(np.sqrt(np.mean(tail**2))) if tail.size else float("nan"),
        max_error=float(np.max(tail)) if tail.size else float("nan"),
        rms_error_axle=float(np.sqrt(np.mean(np.linalg.norm(result.reference[:, :2] - result.states[:, :2],
                                                             axis=1)[window] ** 2))),
        final_error=float(error[-1]), max_torque=finite_max(np.abs(result.inputs)),
        saturated_fraction=float(np.mean(np.any(np.abs(result.inputs[:-1]) >= result.torque_limit * (1 - 1e-12),
                                                axis=1))),
        cost=cost, max_slip=finite_max(np.abs(result.slip_longitudinal[window])),
        min_normal_force=-finite_max(-result.normal_force[window]), gap_to_mujoco=gap,
        estimation=estimation_oracle(result, after), cost_feedback=cost_feedback)


def estimation_oracle(result: Result, after: float) -> dict | None:
    """The estimation figures of a full-rate Result from whole arrays, as they were computed before chunking."""
    estimate = result.signals.get("estimated_pose")
    if estimate is None:
        return None
    known = np.isfinite(estimate).all(axis=1) & np.isfinite(result.pose).all(axis=1)
    window = known & (result.time >= after - 0.5 * result.dt)
    error = np.linalg.norm(estimate[:, :2] - result.pose[:, :2], axis=1)
    last = int(np.flatnonzero(known)[-1])
    distance = float(np.sum(np.linalg.norm(np.diff(result.pose[: last + 1, :2], axis=0), axis=1)))
    heading = estimate[:, 2]
    believed_point = estimate[:, :2] + result.tracking_offset * np.column_stack((np.cos(heading), np.sin(heading)))
    believed = np.linalg.norm(result.reference[:, :2] - believed_point, axis=1)[window]
    nees = float("nan")
    if "estimate_covariance" in result.signals:
        nees = float(np.nanmean(normalised_error_squared(result)[window]))
    return dict(rms_error=float(np.sqrt(np.mean(error[window] ** 2))), final_error=float(error[last]),
                final_heading_error=float(estimate[last, 2] - result.pose[last, 2]), distance=distance,
                drift_per_metre=float(error[last] / distance),
                believed_rms_error=float(np.sqrt(np.mean(believed ** 2))), believed_max_error=float(np.max(believed)),
                nees=nees)


def full_rate_runs(scenario) -> tuple[dict[str, Result], dict[str, dict[str, float]]]:
    """Every plant of ``scenario`` at the full rate, as ``run_scenario`` runs them, and the weight
    distances of a learning controller at the end of each run."""
    runs: dict[str, Result] = {}
    learned: dict[str, dict[str, float]] = {}
    for name in experiment.plant_order(scenario):
        controller = build.controller(scenario, name)
        core = getattr(controller, "inner", controller)
        runs[name] = runner.simulate(
            build.plant(scenario, name, runs.get("mujoco")), controller, build.trajectory(scenario),
            scenario.initial_pose, experiment._duration(scenario, name, runs.get("mujoco")), scenario.control_period,
            scenario.seed, scenario.limits, derived=experiment._derived_signals(core))
        if isinstance(core, IrlDoController) and not core.settings.frozen:
            learned[name] = learning_distances(core)
    return runs, learned


def assert_metrics_are_the_full_rate_ones(scenario):
    outcome = run_scenario(scenario)
    runs, learned = full_rate_runs(scenario)
    for name, result in runs.items():
        expected = oracle(result, scenario.expect.for_plant(name).after or 0.0,
                          runs.get("mujoco") if name != "mujoco" else None)
        nan = float("nan")
        expected.update(learned.get(name, dict.fromkeys(("weight_distance", "fixed_point_distance",
                                                           "weight_distance_to_fixed_point"), nan)))
        measured = outcome.metrics[name].to_dict()
        assert same(measured, {**expected, "whole_run": measured["whole_run"]}), name
        whole_record = metrics.compute(result, patches=scenario.terrain.patches)
        assert same(measured["whole_run"], whole_record.to_dict()["whole_run"]), name
        kept = outcome.results[name]
        rows = np.round(kept.time / scenario.dt).astype(int)
        assert kept.stride == stride(scenario.recording.series_rate, scenario.dt) == 10
        assert_same_rows(result, kept, rows)  # the kept rows, d_true included, are the full-rate ones


def same(a: dict, b: dict) -> bool:
    """Equal dicts, a float NaN equal to NaN."""
    return a.keys() == b.keys() and all(
        same(a[k], b[k]) if isinstance(a[k], dict) and isinstance(b[k], dict)
        else (a[k] == b[k] or (a[k] != a[k] and b[k] != b[k])) for k in a)


SHIPPED_SHORT = {
    "paper_curve": {},  # diverges at ~2 s on both plants
    "paper_curve_lookahead": {"duration": 6.0, "expect": {"after": 3.0}},
    "slip_replay": {"duration": 4.0, "expect": {"after": 2.0}},  # replay and gap
    "ekf_ice_patch": {"duration": 3.0, "expect": {"after": 1.0}},  # estimation figures (EKF: NEES)
    "odometry_curve": {"duration": 3.0, "plants": ["analytic"], "expect": {"after": 1.0}},  # no covariance
    # the least-squares critic's first evaluation at 10 s: cost_feedback and the weight distances
    "paper_curve_learning": {"duration": 11.0, "plants": ["analytic"], "expect": {"after": 5.0},
                             "controller.save_weights": None},
}
# the whole runs; of the learning one, the analytic run, whose least-squares fixed point exists at 60 s
SHIPPED_WHOLE = {"paper_curve_lookahead": {}, "ice_patch": {}, "slip_replay": {}, "ekf_ice_patch": {},
                 "paper_curve_learning": {"plants": ["analytic"], "controller.save_weights": None}}


@pytest.mark.parametrize("name", SHIPPED_SHORT)
def test_metrics_of_a_decimated_chunked_run_are_the_full_rate_ones_to_the_bit(name, monkeypatch):
    monkeypatch.setattr(experiment, "simulate", partial(runner.simulate, chunk_steps=777))
    assert_metrics_are_the_full_rate_ones(load(name, SHIPPED_SHORT[name]))


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED_WHOLE)
def test_metrics_of_shipped_scenarios_are_the_full_rate_ones_to_the_bit(name):
    assert_metrics_are_the_full_rate_ones(load(name, SHIPPED_WHOLE[name]))


def test_metrics_refuse_a_decimated_result():
    with pytest.raises(ValueError, match="full rate"):
        metrics.compute(loop(REFERENCE, record_stride=10))


class Scripted:
    """Open-loop torque from a function of time (no signals)."""

    name, tracking_offset, fault = "scripted", 0.0, None
    signal_sizes: dict = OrderedDict()

    def __init__(self, torque):
        self.torque = torque

    def reset(self, seed):
        pass

    def __call__(self, t, sensed, reference):
        return np.asarray(self.torque(t), dtype=float)

    def write_signals(self, out):
        pass


def test_whole_run_figures_cover_every_step_and_the_window_does_not():
    # Straight ahead at 0.5 m/s beside a target at 0.5 m/s on a line 0.1 m to the left: a constant
    # cross-track error of 0.1 m; a torque pulse in the first second slips nothing on the analytic plant.
    result = runner.simulate(AnalyticPlant(), Scripted(lambda t: (0.0, 0.0)), Line(speed=0.0, start=(0.0, 0.1)),
                             np.zeros(3), 2.0)
    result.slip_longitudinal[500, 1] = -3.0  # as a plant would report a spin at t = 0.5 s
    result.normal_force[:] = 40.0
    result.normal_force[100:150, 0] = 0.0  # the right wheel off the ground for 50 steps ...
    result.wheel_contact[200:230, 1] = 0.0  # ... and the left one for 30
    m = metrics.compute(result, after=1.0)
    assert m.max_slip == 0.0 and m.whole_run.peak_slip == 3.0
    assert m.min_normal_force == 40.0 and m.whole_run.min_normal_force == 0.0
    assert m.whole_run.airborne_fraction == 80 / (2 * 2000)
    # a planar plant has no chassis tilt and classifies no lift
    assert all(np.isnan(getattr(m.whole_run, name)) for name in ("peak_roll", "peak_pitch", "airborne_tipping",
                                                                   "airborne_hopping"))
    result.tilt[:] = 0.0
    result.tilt[700, 0], result.tilt[900, 1] = -0.02, 0.03
    result.lift[:] = 0.0
    result.lift[100:150, 0] = 1.0  # the right wheel's lift a tip ...
    result.lift[200:230, 1] = 2.0  # ... the left one's a hop
    m = metrics.compute(result, after=1.0)
    assert (m.whole_run.peak_roll, m.whole_run.peak_pitch) == (0.02, 0.03)
    assert (m.whole_run.airborne_tipping, m.whole_run.airborne_hopping) == (50 / (2 * 2000), 30 / (2 * 2000))
    assert np.isnan(m.whole_run.worst_lateral_deviation)  # the reference is at rest: no direction of travel
    assert np.isnan(m.whole_run.recovery_time) and np.isnan(m.whole_run.patch_exit_time)


def test_cross_track_error_leaves_out_the_lag_along_the_path():
    # M at rest at the origin, the target running along y = 0.1 at 0.5 m/s: the position error grows,
    # the cross-track error stays 0.1 m.
    result = runner.simulate(AnalyticPlant(), Scripted(lambda t: (0.0, 0.0)), Line(speed=0.5, start=(0.0, 0.1)),
                             np.zeros(3), 1.0)
    m = metrics.compute(result)
    assert m.whole_run.worst_lateral_deviation == pytest.approx(0.1, abs=1e-12)
    assert m.max_error > 0.5


def test_recovery_time_runs_from_leaving_the_patch_until_the_error_stays_within_tolerance():
    # Drive straight ahead from rest through a patch that M crosses between about t = 0.2 s and 1 s;
    # the target is M itself offset by an error we script: 5 cm until t = 1.5 s, then 1 mm.
    result = runner.simulate(AnalyticPlant(), Scripted(lambda t: (0.3, 0.3)), Line(speed=0.0), np.zeros(3), 2.0)
    x = result.states[:, 0]
    error = np.where(result.time < 1.5, 0.05, 0.001)
    result.reference[:, :2] = result.states[:, :2] + np.column_stack((np.zeros_like(error), error))
    patch = FrictionPatch(x_range=(float(x[200]), float(x[1000])), y_range=(-1.0, 1.0), friction=0.1)
    inside = np.flatnonzero((x >= x[200]) & (x <= x[1000]))
    assert inside[-1] == 1000 and np.all(np.diff(x) > 0)  # M leaves the patch before the error drops
    m = metrics.compute(result, patches=[patch])
    exit_row = inside[-1] + 1
    assert m.whole_run.patch_exit_time == exit_row * result.dt
    assert m.whole_run.recovery_time == pytest.approx(1.5 - exit_row * result.dt, abs=1e-12)
    assert metrics.RECOVERY_TOLERANCE == 0.005
    # never recovered: the error is above the tolerance at the end
    result.reference[-1, 1] += 0.1
    assert np.isnan(metrics.compute(result, patches=[patch]).whole_run.recovery_time)
    # still on the patch at the end: no exit
    wide = FrictionPatch(x_range=(0.1, 100.0), y_range=(-1.0, 1.0), friction=0.1)
    assert np.isnan(metrics.compute(result, patches=[wide]).whole_run.patch_exit_time)


@pytest.mark.slow
def test_ice_patch_summary_reports_whole_run_slip_airborne_fraction_and_recovery(tmp_path):
    summary = tmp_path / "ice.json"
    assert cli.main(["run", "ice_patch", "--plant", "mujoco", "--no-rrd", "--summary", str(summary)]) == 0
    m = json.loads(summary.read_text())["runs"]["mujoco"]["metrics"]
    whole = m["whole_run"]
    assert set(whole) == {"peak_slip", "min_normal_force", "airborne_fraction", "airborne_tipping", "airborne_hopping",
                          "peak_roll", "peak_pitch", "worst_lateral_deviation", "patch_exit_time", "recovery_time"}
    # the evaluation window (65-80 s) sees steady tracking; the whole run sees the wheels spin on the ice
    assert m["max_slip"] < 0.01 < 1.0 < whole["peak_slip"]
    assert whole["min_normal_force"] <= m["min_normal_force"]
    assert 0.0 <= whole["airborne_fraction"] < 1.0
    assert whole["airborne_tipping"] + whole["airborne_hopping"] == pytest.approx(whole["airborne_fraction"])
    assert 0.0 < whole["peak_roll"] < 0.5 and 0.0 < whole["peak_pitch"] < 0.5
    assert whole["worst_lateral_deviation"] > 0.1  # it slides off the curve on the ice
    assert 42.0 <= whole["patch_exit_time"] <= 43.0  # the band ends at x = 42 m
    assert 0.0 < whole["recovery_time"] < 80.0 - whole["patch_exit_time"]


# -- the scenario's recording section and the written recording -------------------------------------------


def test_the_recording_section_defaults_and_rejects_bad_rates():
    assert parse({"name": "x"}, "t").recording == RecordingRates(series_rate=100.0, frame_rate=30.0)
    with pytest.raises(ScenarioError) as err:
        parse({"name": "x", "recording": {"series_rate": 0, "frame_rate": -1}}, "t")
    assert any("recording.series_rate" in line for line in err.value.lines)
    assert any("recording.frame_rate" in line for line in err.value.lines)


def test_default_recording_is_decimated_and_its_summary_equals_the_full_rate_one(tmp_path):
    paths = {}
    for label, extra in (("default", []), ("full", ["--set", "recording.series_rate=1000",
                                                    "--set", "recording.frame_rate=1000"])):
        rrd, summary = tmp_path / f"{label}.rrd", tmp_path / f"{label}.json"
        assert cli.main(["run", SHORT, "--out", str(rrd), "--summary", str(summary), *extra]) == 0
        paths[label] = (rrd, json.loads(summary.read_text())["runs"])
    assert paths["default"][1] == paths["full"][1]  # metrics, checks and sample count alike
    times, error = read_series(paths["default"][0], "/analytic/tracking/position_error")
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-9)  # 100 Hz
    full_times, full_error = read_series(paths["full"][0], "/analytic/tracking/position_error")
    assert full_times.size == 4001 and times.size == 401
    np.testing.assert_array_equal(error, full_error[::10])
    frames, _ = read_series(paths["default"][0], "/analytic/robot", "Transform3D:translation")
    # 30 Hz: every 33rd step, and the last row
    np.testing.assert_allclose(frames, np.append(np.r_[0:4001:33], 4000) * 1e-3, atol=1e-9)
    # The logged data, not the file: the dashboard's blueprint is a fixed ~0.2 MB whatever the duration.
    assert _temporal_bytes(paths["default"][0]) < _temporal_bytes(paths["full"][0]) / 5


def _temporal_bytes(path: Path) -> int:
    from rerun.chunk import RrdReader

    return sum(chunk.to_record_batch().nbytes for chunk in RrdReader(path).stream().filter(is_static=False).to_chunks())


def test_the_recording_is_sent_in_chunks_as_the_run_goes(tmp_path, monkeypatch):
    from rerun.chunk import RrdReader

    monkeypatch.setattr(experiment, "simulate", partial(runner.simulate, chunk_steps=1000))
    rrd = tmp_path / "chunks.rrd"
    assert cli.main(["run", SHORT, "--out", str(rrd)]) == 0
    chunks = [c for c in RrdReader(rrd).stream().to_chunks()
              if c.entity_path == "/analytic/tracking/position_error" and not c.is_static]
    assert len(chunks) >= 4  # one per chunk of the run (Rerun may split, never merge, them)
    times, _ = read_series(rrd, "/analytic/tracking/position_error")
    assert times.size == 401 and np.all(np.diff(times) > 0)


def static_value(path, entity, component):
    from rerun.chunk import RrdReader

    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        if chunk.entity_path == entity and chunk.is_static and component in batch.schema.names:
            value = batch.column(component).to_pylist()[-1]
    return value


def test_a_recording_written_in_chunks_holds_what_one_written_at_once_does(tmp_path):
    from wmr_mj.outputs.recording.writer import RecordingWriter, write_recording
    from wmr_mj.run.record import Chunk, take

    result = loop(REFERENCE)
    result.states[-1] = np.nan  # a run that ended on a non-finite state: its last row is not drawn
    options = dict(series_stride=10, pose_rate=30.0)
    whole = write_recording(tmp_path / "whole.rrd", [result], **options)
    parts = tmp_path / "parts.rrd"
    with RecordingWriter(parts, **options) as writer:
        log = writer.plant(result.plant)
        for a, b in ((0, 400), (400, 401), (401, 1200), (1200, 1501)):
            log(Chunk(take(result, slice(a, b)), a, b == 1501))
    for entity, component in (("tracking/position_error", "Scalars:scalars"), ("torques/applied", "Scalars:scalars"),
                              ("signals/critic_weights", "Scalars:scalars"), ("robot", "Transform3D:translation"),
                              ("robot/wheel_left/spin", "Transform3D:quaternion"), ("top_view/p", "Points2D:positions")):
        for got, expected in zip(read_series(parts, f"/analytic/{entity}", component),
                                 read_series(whole, f"/analytic/{entity}", component)):
            np.testing.assert_array_equal(got, expected, err_msg=entity)
    frames, _ = read_series(parts, "/analytic/robot", "Transform3D:translation")
    assert frames[-1] == pytest.approx(1.499)  # the last finite pose
    for entity, component in (("top_view/path_m", "LineStrips2D:strips"), ("reference/path", "LineStrips3D:strips"),
                              ("", "status")):
        assert static_value(parts, f"/analytic{'/' if entity else ''}{entity}", component) == \
            static_value(whole, f"/analytic{'/' if entity else ''}{entity}", component), entity
