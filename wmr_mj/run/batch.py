"""Closed loops over a batch axis: N cells stepped in lockstep, each recorded and checked as if alone (issue 20).

``simulate_batch`` is ``wmr_mj.run.runner.simulate`` for N cells that share a time step, a control
period, a plant kind and a controller type: one batch plant (``wmr_mj.plants.cells``) and one
``BatchController`` step them together, and every cell has its own buffer rows, divergence checks,
derived signals, consumers and ``Result``. A cell that diverges or fails stops at its step with its
own status, cause and time (it is masked: neither stepped nor controlled again) while the others
go on; its last chunk reaches its consumers when it stops.

The controller side is ``controllers.batch``'s protocol (``BatchController`` over ``BatchSensed`` and
``BatchReference``, views of the batch's observation and reference rows): a type's vectorised batch
(``controllers.wmr.batch``) or ``per_cell`` (``PerCellBatch`` over N per-robot ``Controller``s), where a
controller that raises (sys.exit included) or returns no torque fails its own cell with the single
run's one-line error and traceback.
"""

from __future__ import annotations

import math
import traceback
from types import SimpleNamespace
from typing import Callable, Sequence

import numpy as np

from controllers.batch import BatchController, BatchReference, BatchSensed, NotATorque, PerCellBatch
from controllers.interface import Controller
from wmr_mj.plants.base import LAYOUT
from wmr_mj.run.record import CHUNK_STEPS, Consumer, DerivedSignal, RowKeeper
from wmr_mj.run.result import COMPLETED, DIVERGED, FAILED, INTERRUPTED, Result, describe_error
from wmr_mj.run.runner import _OBS, _Layout, _interrupts_held, torque_problem
from wmr_mj.scenario.run_sections import DivergenceLimits, step_count
from wmr_mj.trajectories import Trajectory

# Rows of the batch's buffer per cell: a chunk of this many cell-rows in all (about 240 MB at 60
# columns), at most CHUNK_STEPS per cell, so that a batch of 256 cells stays far below 2 GB.
_BATCH_BUFFER_ROWS = 500_000
_MIN_CHUNK_STEPS = 500


def per_cell(controllers: Sequence[Controller]) -> PerCellBatch:
    """The batch over N per-robot controllers called cell by cell, with the single run's torque check."""
    return PerCellBatch(controllers, torque_problem)


def cell_error(err: BaseException) -> tuple[str, str]:
    """(one-line error, traceback) of a cell's failure as a single run reports it (``errors[i]`` of a
    ``BatchController``): a returned non-torque has its line and no traceback."""
    if isinstance(err, NotATorque):
        return str(err), ""
    return describe_error(err), "".join(traceback.format_exception(err))


def batch_chunk_steps(n: int) -> int:
    """Rows per chunk for a batch of ``n`` cells: its buffer stays near ``_BATCH_BUFFER_ROWS`` rows."""
    return int(min(CHUNK_STEPS, max(_MIN_CHUNK_STEPS, _BATCH_BUFFER_ROWS // max(n, 1))))


def simulate_batch(
    plant,
    controller: BatchController,
    trajectories: Sequence[Trajectory],
    initial_poses: np.ndarray,
    durations: Sequence[float],
    control_period: int = 1,
    seeds: Sequence[int] | None = None,
    limits: Sequence[DivergenceLimits] | None = None,
    progress: Callable[[float], None] | None = None,
    record_strides: Sequence[int] | None = None,
    derived: Sequence[Sequence[DerivedSignal]] | None = None,
    consumers: Sequence[Sequence[Consumer]] | None = None,
    chunk_steps: int | None = None,
) -> list[Result]:
    """Run N closed loops in lockstep and return each cell's record, as ``simulate`` would alone.

    Parameters
    ----------
    plant : a batch plant of N cells (``wmr_mj.plants.cells``).
    controller : a ``BatchController`` of N cells (e.g. ``per_cell``); ``reset(seeds)`` first.
    trajectories, initial_poses, durations, seeds, limits, record_strides, derived, consumers : per cell,
        as ``simulate``'s arguments of one run.
    control_period : physics steps per controller call, common to the cells.
    progress : called with the completed fraction of the longest cell.
    chunk_steps : rows per chunk (default ``batch_chunk_steps(N)``).

    Returns
    -------
    list of Result, one per cell.
    """
    n = plant.n
    seeds = [0] * n if seeds is None else list(seeds)
    details = [""] * n
    controller.reset(seeds)
    loop = BatchLoop(plant, trajectories, initial_poses, durations, control_period, controller.tracking_offset,
                     limits, controller.signal_sizes, progress, controller_name=controller.name,
                     record_strides=record_strides, derived=derived, consumers=consumers,
                     chunk_steps=batch_chunk_steps(n) if chunk_steps is None else chunk_steps)
    loop.run(controller, details)
    results = loop.results()
    for result, text in zip(results, details):
        result.traceback = text
    return results


class BatchLoop:
    """The physics side of N closed loops in lockstep (``runner.ClosedLoop`` over cells).

    Parameters are those of ``simulate_batch``, per cell where that says so; ``tracking_offset`` (N,).
    """

    def __init__(self, plant, trajectories: Sequence[Trajectory], initial_poses, durations: Sequence[float],
                 control_period: int, tracking_offset, limits: Sequence[DivergenceLimits] | None,
                 signal_sizes: dict[str, int], progress: Callable[[float], None] | None = None, *,
                 controller_name: str = "", record_strides: Sequence[int] | None = None,
                 derived: Sequence[Sequence[DerivedSignal]] | None = None,
                 consumers: Sequence[Sequence[Consumer]] | None = None, chunk_steps: int = CHUNK_STEPS):
        n = plant.n
        if control_period < 1 or int(control_period) != control_period:
            raise ValueError(f"control_period = {control_period!r}: expected a whole number >= 1")
        if chunk_steps < 1:
            raise ValueError(f"chunk_steps = {chunk_steps!r}: expected a whole number >= 1")
        if len(trajectories) != n or len(durations) != n:
            raise ValueError(f"trajectories, durations: expected {n} (one per cell)")
        self.plant, self.n, self.progress = plant, n, progress
        self.control_period = int(control_period)
        self.dt = plant.dt
        self.n_steps = np.array([step_count(d, plant.dt) for d in durations])
        limits = [DivergenceLimits()] * n if limits is None else list(limits)
        self.max_error = np.array([lim.max_position_error for lim in limits])
        self.saturation_limit = np.array([int(math.ceil(lim.max_saturation_time / plant.dt - 1e-9)) for lim in limits])
        self.offset = np.asarray(tracking_offset, dtype=float).reshape(n)
        derived = [()] * n if derived is None else [tuple(d) for d in derived]
        consumers = [()] * n if consumers is None else [tuple(c) for c in consumers]
        strides = [1] * n if record_strides is None else list(record_strides)
        self._layouts = [_Layout(SimpleNamespace(name=plant.name, dt=plant.dt, torque_limit=float(plant.torque_limit[i])),
                                 controller_name, float(self.offset[i]), dict(signal_sizes), self.control_period,
                                 derived[i]) for i in range(n)]
        layout = self._layouts[0]
        if any(lay.width != layout.width for lay in self._layouts):
            raise ValueError("derived: expected the same derived signals in every cell")
        self.slices = layout.slices
        self._keepers = [RowKeeper(strides[i], int(self.n_steps[i]) + 1) for i in range(n)]
        self._consumers = [(*consumers[i], self._keepers[i]) for i in range(n)]
        longest = int(self.n_steps.max())
        whole = min(chunk_steps + 2, longest + 1)
        self._flush_at = whole
        self.record = np.full((n, whole + 3, layout.width), np.nan)
        self.signals = self.record[:, :, layout.signals]
        self.reference_values = np.zeros((n, 6))  # position, velocity, acceleration of each cell's target
        values = self.reference_values
        self.reference = BatchReference(values[:, 0:2], values[:, 2:4], values[:, 4:6])
        # Cells that follow one trajectory share its sample (trajectories are frozen dataclasses)
        groups: dict = {}
        for i, trajectory in enumerate(trajectories):
            groups.setdefault(trajectory, []).append(i)
        self._trajectory_groups = [(trajectory, np.array(ids)) for trajectory, ids in groups.items()]
        self._sample = np.zeros(6)
        plant.reset(np.asarray(initial_poses, dtype=float).reshape(n, 3))
        observed = plant.observations.values
        self.sensed = BatchSensed(0.0, *(observed[:, LAYOUT[name]] for name in
                                         ("pose", "velocity", "wheel_angle", "wheel_rate", "applied_torque")))
        self.status = [INTERRUPTED] * n
        self.cause = ["interrupted"] * n
        self.error = [""] * n
        self.last_row = np.zeros(n, dtype=np.int64)

    def _sample_into(self, t: float, ids: np.ndarray | None = None) -> None:
        """Each cell's reference at ``t`` into ``reference.values`` (of the cells ``ids``; None: all)."""
        sample, values = self._sample, self.reference_values
        for trajectory, cells in self._trajectory_groups:
            if ids is not None:
                cells = np.intersect1d(cells, ids)
                if not cells.size:
                    continue
            trajectory.sample_into(t, sample)
            values[cells] = sample

    def run(self, controller: BatchController, details: list[str]) -> None:
        """Step every cell until it ends (its ``n_steps``, a divergence or a failure)."""
        plant, buffer, dt, control_period = self.plant, self.record, self.dt, self.control_period
        values = plant.observations.values
        reference = self.reference_values
        s_cmd, s_ref, s_obs = self.slices["commanded"], self.slices["reference"], _OBS
        signal_view = self.signals
        layouts, consumers, flush_at, n = self._layouts, self._consumers, self._flush_at, self.n
        offset, max_error, n_steps = self.offset, self.max_error, self.n_steps
        at_limit = plant.torque_limit * (1.0 - 1e-12)
        applied = LAYOUT["applied_torque"]
        tau = np.zeros((n, 2))
        saturated_steps = np.zeros(n, dtype=np.int64)
        complete = np.full(n, -1, dtype=np.int64)
        active = np.arange(n)
        errors = getattr(controller, "errors", None)
        faults = controller.faults
        retire = getattr(controller, "retire", None)
        longest = int(n_steps.max())
        progress, progress_every = self.progress, max(1, longest // 100)
        state = SimpleNamespace(base=0, first=0)

        def end(ids: np.ndarray, status: str, cause: str, rows: np.ndarray | int, error: list[str] | None = None) -> None:
            """End the cells ``ids`` with ``status`` and ``cause``, their last complete rows ``rows``."""
            nonlocal active
            if not len(ids):
                return
            rows = np.broadcast_to(rows, (len(ids),))
            base, first = state.base, state.first
            for position, (i, row) in enumerate(zip(ids.tolist(), rows.tolist())):
                self.status[i], self.cause[i] = status, cause
                if error is not None:
                    self.error[i] = error[position]
                self.last_row[i] = max(row, 0)
                last = int(self.last_row[i]) - base
                buffer[i, last + 1] = np.nan  # the last row starts no step
                with _interrupts_held(run_ended=True):
                    layouts[i].hand_on(buffer[i], 0, last + 1, first, base, True, consumers[i], status, cause,
                                       self.error[i])
            active = np.setdiff1d(active, ids)
            if retire is not None:
                retire(ids)

        try:
            for k in range(longest + 1):
                if not active.size:
                    break
                j = k - state.base
                if j == flush_at:
                    with _interrupts_held():
                        for i in active.tolist():
                            layouts[i].hand_on(buffer[i], 0, j, state.first, state.base, False, consumers[i])
                        buffer[:, :2] = buffer[:, j - 2:j]
                        buffer[:, 2:] = np.nan
                        state.base, state.first, j = k - 2, 1, 2
                t = k * dt
                row = buffer[:, j]
                row[:, s_obs] = values
                self._sample_into(t)
                row[:, s_ref] = reference
                # The tracked point's error (runner.ClosedLoop.steps, elementwise over the active cells)
                # (a slice while every cell runs: views, not the copies of an index array)
                cells, sel = active, (slice(None) if len(active) == n else active)
                theta, cell_offset = values[sel, 2], offset[sel]
                with np.errstate(all="ignore"):
                    ex = reference[sel, 0] - values[sel, 0] - cell_offset * np.cos(theta)
                    ey = reference[sel, 1] - values[sel, 1] - cell_offset * np.sin(theta)
                    error = np.sqrt(ex * ex + ey * ey)
                bad = ~np.isfinite(error)
                far = ~bad & (error > max_error[sel])
                done = ~bad & ~far & (n_steps[sel] == k)
                if bad.any() or far.any() or done.any():
                    end(cells[bad], DIVERGED, "non_finite", k)
                    end(cells[far], DIVERGED, "position_error", k)
                    end(cells[done], COMPLETED, "", k)
                    if not active.size:
                        break
                    sel = slice(None) if len(active) == n else active
                if k % control_period == 0:
                    self.sensed.time = t
                    try:
                        command = controller(t, self.sensed, self.reference)
                        controller.write_signals(signal_view[:, j])
                    except (Exception, SystemExit) as err:  # noqa: BLE001 - a batch controller's bug fails its cells
                        signal_view[active, j] = np.nan
                        line, text = describe_error(err), "".join(traceback.format_exception(err))
                        for i in active.tolist():
                            details[i] = text
                        end(active, FAILED, "controller_error", k, [line] * len(active))
                        break
                    if errors is not None:
                        failed = [i for i in active.tolist() if errors[i] is not None]
                        lines = []
                        for i in failed:
                            line, details[i] = cell_error(errors[i])
                            lines.append(line)
                        end(np.array(failed, dtype=np.int64), FAILED, "controller_error", k, lines)
                    by_cause: dict[str, list[int]] = {}
                    for i in active.tolist():
                        if faults[i] is not None:
                            by_cause.setdefault(str(faults[i]), []).append(i)
                    for cause, ids in by_cause.items():
                        end(np.array(ids, dtype=np.int64), DIVERGED, cause, k)
                    if not active.size:
                        break
                    sel = slice(None) if len(active) == n else active
                    tau[sel] = command[sel]
                else:
                    signal_view[sel, j] = signal_view[sel, j - 1]
                row[:, s_cmd] = tau
                finite = np.isfinite(tau[sel]).all(axis=1)
                if not finite.all():
                    end(active[~finite], DIVERGED, "non_finite", k)
                    if not active.size:
                        break
                cells, sel = active, (slice(None) if len(active) == n else active)
                complete[sel] = k
                plant.step(tau, active)
                torque = values[sel, applied]
                limit = at_limit[sel]
                saturated = (np.abs(torque[:, 0]) >= limit) | (np.abs(torque[:, 1]) >= limit)
                counts = np.where(saturated, saturated_steps[sel] + 1, 0)
                saturated_steps[sel] = counts
                over = cells[counts > self.saturation_limit[sel]]
                if over.size:
                    buffer[over, j + 1, s_obs] = values[over]
                    self._sample_into(t + dt, over)
                    buffer[over, j + 1, s_ref] = reference[over]
                    end(over, DIVERGED, "saturation", k + 1)
                if progress is not None and k % progress_every == 0:
                    progress(k / longest)
        except KeyboardInterrupt:
            end(active, INTERRUPTED, "interrupted", complete[active])
        if progress is not None:
            progress(1.0)

    def results(self) -> list[Result]:
        """Each cell's rows kept at its record stride (once ``run`` has returned)."""
        return [keeper.result() for keeper in self._keepers]
