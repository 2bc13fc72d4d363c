"""``BatchLoop.steps``'s compiled row copies and screens (``wmr_mj.run.batch_kernel``) against its numpy
path and against each cell's single run: the same rows, statuses, causes and end times, bit for bit."""

from __future__ import annotations

import contextlib
import math

import numpy as np
import pytest

from controllers import compiled
from test_batch import differences
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.batching import batch_plant
from wmr_mj.run.batch import BatchLoop, per_cell, simulate_batch
from wmr_mj.run.runner import simulate
from wmr_mj.scenario.run_sections import DivergenceLimits
from wmr_mj.trajectories import Line, PaperCurve

needs_kernels = pytest.mark.skipif(not compiled.active(), reason="numba absent or WMR_MJ_JIT=0")


class Scripted:
    """A per-robot controller of fixed torques, NaN from ``nan_from`` s on, with one signal (the time)."""

    name, signal_sizes, fault = "scripted", {"clock": 1}, None

    def __init__(self, torque=(1.0, 0.9), nan_from: float = math.inf, tracking_offset: float = 0.3):
        self.torque, self.nan_from, self.tracking_offset = np.array(torque), nan_from, tracking_offset
        self._t = 0.0

    def reset(self, seed):
        self._t = 0.0

    def __call__(self, t, sensed, reference):
        self._t = t
        return np.array([math.nan, 0.0]) if t >= self.nan_from else self.torque

    def write_signals(self, out):
        out[0] = self._t


# Cell by cell: controller, torque limit, trajectory, duration, limits. Their ends: completed, a
# position error, a NaN torque, saturation, a shorter cell on another trajectory, no error limit.
CELLS = [
    (dict(), math.inf, PaperCurve(), 0.6, DivergenceLimits()),
    (dict(), math.inf, PaperCurve(), 0.6, DivergenceLimits(max_position_error=0.4)),
    (dict(nan_from=0.2), math.inf, PaperCurve(), 0.6, DivergenceLimits()),
    (dict(torque=(9.0, -9.0)), 5.0, PaperCurve(), 0.6, DivergenceLimits(max_saturation_time=0.05)),
    (dict(torque=(0.5, 0.5)), math.inf, Line(), 0.3, DivergenceLimits()),
    (dict(torque=(-1.0, 2.0)), 3.0, PaperCurve(), 0.6, DivergenceLimits(max_position_error=math.inf)),
]


def run_cells(cells, control_period: int, chunk_steps: int | None, numpy_only: bool = False):
    """The batched run of ``cells`` (its loop built in ``compiled.numpy_only()`` if ``numpy_only``)."""
    plant = batch_plant([AnalyticPlant(torque_limit=limit) for _, limit, *_ in cells])
    controller = per_cell([Scripted(**kwargs) for kwargs, *_ in cells])
    poses = np.array([[0.0, 0.8 + 0.01 * i, 0.1 * i] for i in range(len(cells))])
    with compiled.numpy_only() if numpy_only else contextlib.nullcontext():
        return simulate_batch(plant, controller, [c[2] for c in cells], poses, [c[3] for c in cells],
                              control_period, limits=[c[4] for c in cells], chunk_steps=chunk_steps)


@pytest.mark.parametrize("control_period, chunk_steps", [(1, None), (2, 97)])
def test_the_loop_s_kernels_and_numpy_path_give_each_cell_its_single_run(control_period, chunk_steps):
    compiled_run = run_cells(CELLS, control_period, chunk_steps)
    numpy_run = run_cells(CELLS, control_period, chunk_steps, numpy_only=True)
    alone = []
    for i, (kwargs, limit, trajectory, duration, limits) in enumerate(CELLS):
        pose = np.array([0.0, 0.8 + 0.01 * i, 0.1 * i])
        alone.append(simulate(AnalyticPlant(torque_limit=limit), Scripted(**kwargs), trajectory, pose, duration,
                              control_period, limits=limits, chunk_steps=chunk_steps or 10_000))
    for i, (a, b, c) in enumerate(zip(compiled_run, numpy_run, alone)):
        assert differences(a, b) == [], i
        assert differences(c, b) == [], i
    assert [(r.status, r.cause) for r in numpy_run] == [
        ("completed", ""), ("diverged", "position_error"), ("diverged", "non_finite"), ("diverged", "saturation"),
        ("completed", ""), ("completed", "")]
    assert 0.0 < numpy_run[1].end_time < 0.6 and numpy_run[3].end_time < 0.6
    assert numpy_run[2].end_time == pytest.approx(0.2) and numpy_run[4].end_time == pytest.approx(0.3)


def _gap_norms_that_differ(count: int) -> list[tuple[np.ndarray, float, float]]:
    """Initial poses whose tracked point's error at t = 0 rounds differently in libm's hypot (numpy's,
    the kernels') and CPython's ``math.hypot`` (the single run's): (pose, libm's, CPython's)."""
    rng = np.random.default_rng(7)
    target = PaperCurve().values(0.0)
    plant, found = AnalyticPlant(), []
    while len(found) < count:
        x, y, theta = rng.uniform(-0.5, 0.5), rng.uniform(0.5, 1.5), rng.uniform(-3.0, 3.0)
        values = plant.reset(np.array([x, y, theta])).values
        px, py, heading = values[0], values[1], values[2]
        gap_x = (target[0] - px) - 0.3 * math.cos(heading)
        gap_y = (target[1] - py) - 0.3 * math.sin(heading)
        libm, python = float(np.hypot(gap_x, gap_y)), math.hypot(gap_x, gap_y)
        if libm != python:
            found.append((np.array([x, y, theta]), libm, python))
    return found


@pytest.mark.parametrize("numpy_only", [False, True])
def test_an_error_at_its_limit_ends_a_cell_as_the_single_run_s_math_hypot_decides(numpy_only):
    """A limit between the two roundings of one error: the single run decides with CPython's hypot, and
    so does the batch (the libm norm only screens), whichever of the two is larger."""
    found = _gap_norms_that_differ(4)
    limits = [DivergenceLimits(max_position_error=min(libm, python)) for _, libm, python in found]
    poses = np.array([pose for pose, _, _ in found])
    plant = batch_plant([AnalyticPlant() for _ in found])
    controller = per_cell([Scripted() for _ in found])
    with compiled.numpy_only() if numpy_only else contextlib.nullcontext():
        batched = simulate_batch(plant, controller, [PaperCurve()] * len(found), poses, [0.05] * len(found),
                                 limits=limits)
    alone = [simulate(AnalyticPlant(), Scripted(), PaperCurve(), pose, 0.05, limits=lim)
             for pose, lim in zip(poses, limits)]
    expected = ["position_error" if python > libm else "" for _, libm, python in found]
    assert [r.cause for r in alone] == expected
    assert [r.cause for r in batched] == expected
    assert [r.end_time for r in batched] == [r.end_time for r in alone]


@needs_kernels
def test_the_rows_in_the_buffer_are_the_numpy_path_s_as_the_run_goes():
    """Every row the loop has written (observation, reference, command, signals; NaN where none came)
    is the numpy path's at every control instant, cells ending on the way."""
    def rows_as_it_goes(numpy_only: bool) -> list[np.ndarray]:
        plant = batch_plant([AnalyticPlant(torque_limit=limit) for _, limit, *_ in CELLS])
        controller = per_cell([Scripted(**kwargs) for kwargs, *_ in CELLS])
        controller.reset([0] * len(CELLS))
        poses = np.array([[0.0, 0.8 + 0.01 * i, 0.1 * i] for i in range(len(CELLS))])
        with compiled.numpy_only() if numpy_only else contextlib.nullcontext():
            loop = BatchLoop(plant, [c[2] for c in CELLS], poses, [c[3] for c in CELLS], 2,
                             controller.tracking_offset, [c[4] for c in CELLS], controller.signal_sizes,
                             chunk_steps=61)
        assert (loop._kernels[0] is None) == numpy_only
        steps, seen = loop.steps(), []
        try:
            k = next(steps)
            while True:
                command = controller(k * loop.dt, loop.sensed, loop.reference)
                controller.write_signals(loop.signals[:, k - loop.base])
                seen.append((k, loop.base, loop.active.copy(), loop.record[:, :k - loop.base + 1].copy()))
                k = steps.send(command)
        except StopIteration:
            pass
        return seen, [(s, c, r) for s, c, r in zip(loop.status, loop.cause, loop.last_row.tolist())]

    compiled_rows, compiled_ends = rows_as_it_goes(False)
    numpy_rows, numpy_ends = rows_as_it_goes(True)
    assert compiled_ends == numpy_ends
    assert len(compiled_rows) == len(numpy_rows) > 100
    for (k, base, active, rows), (k2, base2, active2, rows2) in zip(compiled_rows, numpy_rows):
        assert (k, base) == (k2, base2) and np.array_equal(active, active2)
        # the running cells' rows (an ended cell's rows are handed on and left)
        assert np.array_equal(rows[active], rows2[active], equal_nan=True), k
