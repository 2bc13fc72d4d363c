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

import contextlib
import math
import sys
import traceback
from types import SimpleNamespace
from typing import Callable, Generator, Sequence

import numpy as np

from controllers import compiled
from controllers.batch import BatchController, BatchReference, BatchSensed, NotATorque, PerCellBatch
from controllers.interface import Controller
from wmr_mj.plants.base import LAYOUT, SIZE
from wmr_mj.run import batch_kernel
from wmr_mj.run.record import CHUNK_STEPS, Consumer, DerivedSignal
from wmr_mj.run.result import COMPLETED, DIVERGED, FAILED, INTERRUPTED, Result, describe_error
from wmr_mj.run.runner import _OBS, _Layout, _interrupts_held, torque_problem
from wmr_mj.scenario.run_sections import DivergenceLimits, step_count
from wmr_mj.trajectories import Trajectory

# Rows of the batch's buffer per cell: a chunk of this many cell-rows in all (about 15 MB at 60
# columns), at least _MIN_CHUNK_STEPS and at most CHUNK_STEPS per cell. A buffer rewritten chunk after
# chunk stays in the caches and has its pages faulted in once; one that held whole runs (500,000
# cell-rows before) paid the kernel's zeroing of fresh pages for every row: the reference loop at
# N = 64, 5 s cells, 635 -> 582 us a batch step (CPU time, medians of 4 interleaved rounds, load 12).
_BATCH_BUFFER_ROWS = 32_000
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
    # A batch of cells of different controllers (wmr_mj.run.sub_batches.SubBatches) gives each cell's
    # signals and controller name
    sizes = getattr(controller, "cell_signal_sizes", controller.signal_sizes)
    loop = BatchLoop(plant, trajectories, initial_poses, durations, control_period, controller.tracking_offset,
                     limits, sizes, progress, controller_name=getattr(controller, "cell_names", controller.name),
                     record_strides=record_strides, derived=derived, consumers=consumers,
                     chunk_steps=batch_chunk_steps(n) if chunk_steps is None else chunk_steps,
                     retire=getattr(controller, "retire", None))
    loop.run(controller, details)
    results = loop.results()
    for result, text in zip(results, details):
        result.traceback = text
    return results


class BatchLoop:
    """The physics side of N closed loops in lockstep (``runner.ClosedLoop`` over cells).

    ``steps()`` is a generator that records every physics step of the running cells, checks each
    cell's divergence criteria and yields the index k of each control instant t_k = k dt at which a
    cell runs; the caller writes the cells' signals into ``signals[:, k - base]``, may end cells at
    that instant (``stop``: a controller's failure or fault) and sends back the (N, 2) torques to
    hold for the next ``control_period`` steps (the rows of the running cells, ``active``, are read).
    ``run`` drives it with a ``BatchController``; ``wmr_mj.gym.vector.TrackingVectorEnv`` with an
    agent's actions. When the generator ends, ``results()`` holds each cell's rows.

    Parameters are those of ``simulate_batch``, per cell where that says so; ``tracking_offset`` (N,);
    ``chunk_steps`` None keeps the whole run in the buffer (``base`` stays 0, as ``ClosedLoop``'s);
    ``signal_sizes`` and ``controller_name`` one for every cell, or one per cell (a batch of cells of
    different controllers, ``wmr_mj.run.sub_batches``).

    Attributes
    ----------
    sensed, reference : what a batch controller reads at the yielded instant (updated in place).
    record : the buffer, (N, rows, columns); its row j of cell i is row ``base + j`` of cell i's run.
    base : run row of the buffer's row 0.
    signals : view of ``record`` where the caller writes the cells' signals at row k - base.
    active : indices of the cells still running (sorted).
    status, cause, error, last_row : per cell, how and where its run ended (set as it ends).
    """

    def __init__(self, plant, trajectories: Sequence[Trajectory], initial_poses, durations: Sequence[float],
                 control_period: int, tracking_offset, limits: Sequence[DivergenceLimits] | None,
                 signal_sizes: dict[str, int] | Sequence[dict[str, int]], progress: Callable[[float], None] | None = None,
                 *, controller_name: str | Sequence[str] = "", record_strides: Sequence[int] | None = None,
                 derived: Sequence[Sequence[DerivedSignal]] | None = None,
                 consumers: Sequence[Sequence[Consumer]] | None = None, chunk_steps: int | None = CHUNK_STEPS,
                 retire: Callable[[np.ndarray], None] | None = None):
        n = plant.n
        if control_period < 1 or int(control_period) != control_period:
            raise ValueError(f"control_period = {control_period!r}: expected a whole number >= 1")
        if chunk_steps is not None and chunk_steps < 1:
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
        sizes = [dict(signal_sizes)] * n if isinstance(signal_sizes, dict) else [dict(s) for s in signal_sizes]
        names = [controller_name] * n if isinstance(controller_name, str) else list(controller_name)
        if len(sizes) != n or len(names) != n:
            raise ValueError(f"signal_sizes, controller_name: expected one or {n} (one per cell)")
        # Cells of different controllers (wmr_mj.run.sub_batches) keep the widest signals' columns, so that
        # the signals are one (N, columns) view; a cell's derived signals follow them
        columns = max(sum(s.values()) for s in sizes)
        self._layouts = [_Layout(SimpleNamespace(name=plant.name, dt=plant.dt, torque_limit=float(plant.torque_limit[i])),
                                 names[i], float(self.offset[i]), sizes[i], self.control_period, derived[i],
                                 columns) for i in range(n)]
        layout = max(self._layouts, key=lambda lay: lay.width)
        self.slices = layout.slices
        self._keepers = [lay.keeper(stride, int(steps) + 1) for lay, stride, steps in zip(self._layouts, strides, self.n_steps)]
        self._consumers = [tuple(c) for c in consumers]
        self._retire = retire
        longest = int(self.n_steps.max())
        # The buffer's rows as ClosedLoop's (its comment): flush_at rows, then three for the ends
        whole = longest + 1 if chunk_steps is None else min(chunk_steps + 2, longest + 1)
        self._flush_at = whole
        # A row's columns are written as its step goes (the observation and reference first, the rest NaN
        # until the command and signals come): no fill of the whole buffer, at its start or its flushes
        self.record = np.empty((n, whole + 3, layout.width))
        self.record[:, 0:2] = np.nan  # read by an interruption before the first row is complete
        self._cell_rows = [self.record[i, :, :lay.width] for i, lay in enumerate(self._layouts)]
        self.signals = self.record[:, :, layout.signals]
        self._signal_columns = layout.signals
        self.base, self._first, self._k = 0, 0, 0
        self.reference_values = np.zeros((n, 6))  # position, velocity, acceleration of each cell's target
        values = self.reference_values
        self.reference = BatchReference(values[:, 0:2], values[:, 2:4], values[:, 4:6])
        # Cells that follow one trajectory share its sample (trajectories are frozen dataclasses); a
        # group of every cell writes through a slice (a view, not an index array's copy)
        groups: dict = {}
        for i, trajectory in enumerate(trajectories):
            groups.setdefault(trajectory, []).append(i)
        self._trajectory_groups = [(trajectory, slice(None) if len(ids) == n else np.array(ids))
                                   for trajectory, ids in groups.items()]
        self._sample = np.zeros(6)
        # The compiled path's samples: one row per trajectory, each cell's row index
        self._group_samples = np.zeros((len(groups), 6))
        self._cell_groups = np.zeros(n, dtype=np.int64)
        for g, ids in enumerate(groups.values()):
            self._cell_groups[ids] = g
        self._sample_rows = [(trajectory, self._group_samples[g]) for g, trajectory in enumerate(groups)]
        self._kernels = tuple(compiled.chosen(k) for k in (batch_kernel.record_observation,
                                                            batch_kernel.record_command,
                                                            batch_kernel.count_saturation))
        # The screen of the position error: np.hypot (libm's, also the kernel's) and the single run's
        # math.hypot (CPython's own) differ in the last bits, so a cell whose libm norm comes within
        # 2**-46 of its limit (or is not finite) is decided with math.hypot (``_check_positions``)
        self._screen = np.minimum(self.max_error * (1.0 - 2.0 ** -46), sys.float_info.max)
        self._gap = np.empty((n, 2))
        plant.reset(np.asarray(initial_poses, dtype=float).reshape(n, 3))
        observed = plant.observations.values
        self.sensed = BatchSensed(0.0, *(observed[:, LAYOUT[name]] for name in
                                         ("pose", "velocity", "wheel_angle", "wheel_rate", "applied_torque")))
        self.active = np.arange(n)
        self._ended = np.zeros(n, dtype=bool)  # not in active: their error is not checked any more
        self.status = [INTERRUPTED] * n
        self.cause = ["interrupted"] * n
        self.error = [""] * n
        self.last_row = np.zeros(n, dtype=np.int64)

    def _sample_into(self, t: float, ids: np.ndarray | None = None) -> None:
        """Each cell's reference at ``t`` into ``reference.values`` (of the cells ``ids``; None: all)."""
        sample, values = self._sample, self.reference_values
        for trajectory, cells in self._trajectory_groups:
            if ids is not None:
                cells = np.intersect1d(np.arange(self.n)[cells], ids)
                if not cells.size:
                    continue
            trajectory.sample_into(t, sample)
            values[cells] = sample

    def stop(self, ids: np.ndarray, status: str, cause: str, errors: Sequence[str] | None = None) -> None:
        """End the running cells ``ids`` at the instant ``steps`` yielded last (their row k has its
        observation, reference and signals, no command), with ``status``, ``cause`` and one-line ``errors``."""
        self._end(np.asarray(ids, dtype=np.int64), status, cause, self._k, errors)

    def _end(self, ids: np.ndarray, status: str, cause: str, row: int, errors: Sequence[str] | None = None) -> None:
        """End the cells ``ids`` at their row ``row`` (the last complete one) and hand their last rows on."""
        if not len(ids):
            return
        buffer, base, first = self.record, self.base, self._first
        last = max(row, 0) - base
        self._ended[ids] = True
        buffer[ids, last + 1] = np.nan  # the last row starts no step
        for position, i in enumerate(ids.tolist()):
            self.status[i], self.cause[i] = status, cause
            if errors is not None:
                self.error[i] = errors[position]
            self.last_row[i] = max(row, 0)
            with _interrupts_held(run_ended=True):
                self._layouts[i].hand_on(self._cell_rows[i], 0, last + 1, first, base, True, self._consumers[i],
                                         self._keepers[i], status, cause, self.error[i])
        self.active = np.setdiff1d(self.active, ids)
        if self._retire is not None:
            self._retire(ids)

    def _flush(self, k: int, j: int) -> None:
        """Hand the running cells' rows before row ``j`` on and move the last two to the front (``ClosedLoop``)."""
        buffer = self.record
        with _interrupts_held():
            buffer[:, j] = np.nan  # the look-ahead of the derived signals' last row, unwritten as ClosedLoop's
            for i in self.active.tolist():
                self._layouts[i].hand_on(self._cell_rows[i], 0, j, self._first, self.base, False, self._consumers[i],
                                         self._keepers[i])
            buffer[:, :2] = buffer[:, j - 2:j]
            self.base, self._first = k - 2, 1

    def _check_positions(self, cells: np.ndarray, k: int) -> None:
        """End those of the running ``cells`` (the screen's) whose tracked point's error (``math.hypot`` of
        their gap, as the single run's) is not finite or beyond their limit, or whose run ends at ``k``."""
        gap, max_error, n_steps = self._gap.tolist(), self.max_error.tolist(), self.n_steps
        bad, far, done = [], [], []
        for i in cells.tolist():
            error = math.hypot(gap[i][0], gap[i][1])
            if not math.isfinite(error):
                bad.append(i)
            elif error > max_error[i]:
                far.append(i)
            elif n_steps[i] == k:
                done.append(i)
        for ids, status, cause in ((bad, DIVERGED, "non_finite"), (far, DIVERGED, "position_error"),
                                   (done, COMPLETED, "")):
            self._end(np.array(ids, dtype=np.int64), status, cause, k)

    def _stop_saturated(self, over: np.ndarray, j: int, t: float, k: int) -> None:
        """End the cells ``over`` for a torque held at its limit too long, their row ``j + 1`` the
        observation after step ``k`` (as ``ClosedLoop``'s)."""
        buffer, reference = self.record, self.reference_values
        buffer[over, j + 1] = np.nan
        buffer[over, j + 1, _OBS] = self.plant.observations.values[over]
        self._sample_into(t + self.dt, over)
        buffer[over, j + 1, self.slices["reference"]] = reference[over]
        self._end(over, DIVERGED, "saturation", k + 1)

    def steps(self) -> Generator[int, np.ndarray | None, None]:
        """Record and step the running cells; yield each control index k, receive the (N, 2) torques.

        One generator per ``BatchLoop`` (the plant was reset for it at construction). The row copies
        and the checks' screens are compiled kernels (``wmr_mj.run.batch_kernel``) or numpy calls
        elementwise over the cells (no reduction across them decides a cell's numbers, a cell's
        outcome is decided by the single run's arithmetic), so that a step of running cells costs a
        fixed number of calls whatever N.
        """
        n, plant, buffer, dt, control_period = self.n, self.plant, self.record, self.dt, self.control_period
        values, reference, signal_view = plant.observations.values, self.reference_values, self.signals
        s_cmd, s_ref, s_obs, s_signals = self.slices["commanded"], self.slices["reference"], _OBS, self._signal_columns
        flush_at, n_steps, screen, saturation_limit = self._flush_at, self.n_steps, self._screen, self.saturation_limit
        offset, gap, ended = self.offset, self._gap, self._ended
        offset_column = offset[:, None]
        at_limit = plant.torque_limit * (1.0 - 1e-12)
        at_limit_column = at_limit[:, None]
        applied = LAYOUT["applied_torque"]
        ending_steps = set(n_steps.tolist())
        longest = int(n_steps.max())
        progress, progress_every = self.progress, max(1, longest // 100)
        record_observation, record_command, count_saturation = self._kernels
        samples, cell_groups, sample_rows = self._group_samples, self._cell_groups, self._sample_rows
        marked = np.zeros(n, dtype=bool)
        tau = np.zeros((n, 2))
        heading, lever = np.empty((n, 2)), np.empty((n, 2))
        error, within = np.empty(n), np.empty(n, dtype=bool)
        magnitude, saturated = np.empty((n, 2)), np.empty((n, 2), dtype=bool)
        saturated_steps = np.zeros(n, dtype=np.int64)
        counting = False  # whether any cell's saturated_steps is nonzero (numpy path)
        complete = -1  # last row of the running cells whose observation, reference and command are written
        try:
            for k in range(longest + 1):
                j = k - self.base
                if j == flush_at:
                    self._flush(k, j)
                    j = 2
                t = k * dt
                if record_observation is not None:
                    for trajectory, sample in sample_rows:
                        trajectory.sample_into(t, sample)
                    marked_count = record_observation(buffer, j, values, samples, cell_groups, reference, s_ref.start,
                                                      SIZE, offset, ended, screen, n_steps, k, gap, marked)
                    if marked_count:
                        self._check_positions(np.flatnonzero(marked), k)
                        if not self.active.size:
                            break
                else:
                    row = buffer[:, j]
                    row[:, s_obs] = values
                    row[:, SIZE:] = np.nan
                    self._sample_into(t)
                    row[:, s_ref] = reference
                    # The tracked point's gap (runner.ClosedLoop.steps, elementwise over the cells) and its
                    # screen; a cell that ended counts as within its limit
                    with np.errstate(all="ignore"):  # a diverged cell's state is NaN or infinite
                        np.cos(values[:, 2], out=heading[:, 0])
                        np.sin(values[:, 2], out=heading[:, 1])
                        np.multiply(offset_column, heading, out=lever)
                        np.subtract(reference[:, 0:2], values[:, 0:2], out=gap)
                        gap -= lever
                        np.hypot(gap[:, 0], gap[:, 1], out=error)
                    if len(self.active) != n:
                        error[ended] = 0.0
                    np.less_equal(error, screen, out=within)
                    if k in ending_steps or not within.all():
                        cells = self.active
                        self._check_positions(cells[~within[cells] | (n_steps[cells] == k)], k)
                        if not self.active.size:
                            break
                if k % control_period == 0:
                    self._k = k
                    self.sensed.time = t
                    command = yield k
                    cells = self.active
                    if not cells.size:
                        break
                    if (record_command is not None and command.__class__ is np.ndarray and command.dtype.char == "d"
                            and command.shape == tau.shape):
                        if record_command(buffer, j, tau, command, ended, True, s_cmd.start, 0, 0, marked):
                            self._end(np.flatnonzero(marked), DIVERGED, "non_finite", k)
                            if not self.active.size:
                                break
                    else:
                        if len(cells) == n:
                            np.copyto(tau, command)
                            total = tau.sum()
                        else:
                            tau[cells] = command[cells]
                            total = tau[cells].sum()
                        buffer[:, j, s_cmd] = tau
                        if not math.isfinite(total):  # a non-finite torque (or a sum that overflowed)
                            wrong = cells[~np.isfinite(tau[cells]).all(axis=1)]
                            self._end(wrong, DIVERGED, "non_finite", k)
                            if not self.active.size:
                                break
                elif record_command is not None:
                    record_command(buffer, j, tau, tau, ended, False, s_cmd.start, s_signals.start, s_signals.stop,
                                   marked)
                else:
                    signal_view[:, j] = signal_view[:, j - 1]
                    buffer[:, j, s_cmd] = tau
                cells = self.active
                complete = k
                plant.step(tau, cells)
                if count_saturation is not None:
                    if count_saturation(values, applied.start, at_limit, ended, saturated_steps, saturation_limit,
                                        marked):
                        self._stop_saturated(np.flatnonzero(marked), j, t, k)
                        if not self.active.size:
                            break
                else:
                    np.abs(values[:, applied], out=magnitude)
                    np.greater_equal(magnitude, at_limit_column, out=saturated)
                    if saturated.any():
                        counting = True
                        saturated_steps = np.where(saturated.any(axis=1), saturated_steps + 1, 0)
                        over = cells[saturated_steps[cells] > saturation_limit[cells]]
                        if over.size:
                            self._stop_saturated(over, j, t, k)
                            if not self.active.size:
                                break
                    elif counting:
                        saturated_steps[:] = 0
                        counting = False
                if progress is not None and k % progress_every == 0:
                    progress(k / longest)
        except (KeyboardInterrupt, GeneratorExit):
            self._end(self.active, INTERRUPTED, "interrupted", complete)
        if progress is not None:
            progress(1.0)

    def interrupt(self, steps: Generator) -> None:
        """End ``steps`` with its running cells interrupted (a Ctrl-C that reached the caller)."""
        with contextlib.suppress(StopIteration, KeyboardInterrupt):
            steps.throw(KeyboardInterrupt())

    def run(self, controller: BatchController, details: list[str]) -> None:
        """Step every cell with ``controller`` until it ends (its ``n_steps``, a divergence or a
        failure); ``details[i]``: the traceback of cell i's failure."""
        steps = self.steps()
        send, signal_view, dt = steps.send, self.signals, self.dt
        errors = getattr(controller, "errors", None)
        faults = controller.faults
        # A cell's error or fault appears as one more non-None entry: counted in C, scanned when it grows
        seen_errors = seen_faults = 0
        try:
            k = next(steps)
            while True:
                try:
                    command = controller(k * dt, self.sensed, self.reference)
                    controller.write_signals(signal_view[:, k - self.base])
                except (Exception, SystemExit) as err:  # noqa: BLE001 - a batch controller's bug fails its cells
                    signal_view[self.active, k - self.base] = np.nan
                    line, text = describe_error(err), "".join(traceback.format_exception(err))
                    for i in self.active.tolist():
                        details[i] = text
                    self.stop(self.active, FAILED, "controller_error", [line] * len(self.active))
                    k = send(None)
                    continue
                if errors is not None and len(errors) - errors.count(None) != seen_errors:
                    seen_errors = len(errors) - errors.count(None)
                    failed = [i for i in self.active.tolist() if errors[i] is not None]
                    lines = []
                    for i in failed:
                        line, details[i] = cell_error(errors[i])
                        lines.append(line)
                    self.stop(np.array(failed, dtype=np.int64), FAILED, "controller_error", lines)
                if len(faults) - faults.count(None) != seen_faults:
                    seen_faults = len(faults) - faults.count(None)
                    by_cause: dict[str, list[int]] = {}
                    for i in self.active.tolist():
                        if faults[i] is not None:
                            by_cause.setdefault(str(faults[i]), []).append(i)
                    for cause, ids in by_cause.items():
                        self.stop(np.array(ids, dtype=np.int64), DIVERGED, cause)
                k = send(command)
        except StopIteration:
            pass
        except KeyboardInterrupt:
            self.interrupt(steps)

    def results(self) -> list[Result]:
        """Each cell's rows kept at its record stride (once ``steps`` has ended)."""
        return [keeper.result() for keeper in self._keepers]
