"""The closed loop: a plant, a controller and a reference stepped together, recorded, checked.

The runner owns time (it counts steps; ``t = k * dt``), the plant owns the physics, the controller
the control law. The controller is called every ``control_period`` physics steps and its torque is
held in between (the control step is a whole multiple of the physics step, as in dm_control).
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import traceback
from dataclasses import dataclass
from typing import Callable, Generator, Iterator, Sequence

import numpy as np

from controllers.interface import Controller
from wmr_mj.plants.base import LAYOUT, SIZE, Plant
from wmr_mj.run import signals
from wmr_mj.run.record import CHUNK_STEPS, Chunk, Consumer, DerivedSignal, RowKeeper
from wmr_mj.run.result import COMPLETED, DIVERGED, FAILED, INTERRUPTED, Result, describe_error
from wmr_mj.scenario.run_sections import DivergenceLimits, step_count
from wmr_mj.trajectories import Trajectory, sample_views

# Columns of the buffer the loop records into: the plant's observation (plants.base.LAYOUT), then
# these, then the controller's and the derived signals (_Layout).
_OBS = slice(0, SIZE)
_RUNNER_COLUMNS = (("commanded", 2), ("reference", 6))
# Observation entries that report what acted over the step before their row: a Result reads them
# one row down, so that its row k describes the step from t_k to t_k+1 (_Layout.view)
STEP_COLUMNS = ("applied_torque", "normal_force", "wheel_contact", "disturbance", "lift")
_PAIR = (2,)
_EXPECTED_TORQUE = "(expected a torque of shape (2,): right, left [N m], real numbers)"


def torque_problem(value) -> str:
    """What keeps ``value`` from being a wheel torque pair, in words ("" if nothing): a shape other
    than (2,), a complex, boolean or non-numeric value (NaN and infinity are numbers: the run's
    divergence criteria stop them)."""
    try:
        array = np.asarray(value)
    except Exception:  # noqa: BLE001 - numpy refuses a ragged or strange object: it is not a torque
        array = np.asarray(None)
    kind = array.dtype.kind
    if kind == "c":
        return f"a complex torque {np.array2string(array, threshold=4)} {_EXPECTED_TORQUE}"
    if kind not in "fiu":
        shown = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
        return f"{shown if value is None else f'{shown} of type {type(value).__name__}'} {_EXPECTED_TORQUE}"
    if array.shape != _PAIR:
        return f"shape {array.shape} {_EXPECTED_TORQUE}"
    return ""


def simulate(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    initial_pose: np.ndarray,
    duration: float,
    control_period: int = 1,
    seed: int = 0,
    limits: DivergenceLimits = DivergenceLimits(),
    progress: Callable[[float], None] | None = None,
    record_stride: int = 1,
    derived: Sequence[DerivedSignal] = (),
    consumers: Sequence[Consumer] = (),
    chunk_steps: int = CHUNK_STEPS,
) -> Result:
    """Run one closed loop for ``duration`` seconds and return its record.

    Parameters
    ----------
    plant : a reset-able plant (MuJoCo or analytic).
    controller : the controller; it is ``reset(seed)`` before the run.
    trajectory : the reference, sampled at every step (and given to every controller call).
    initial_pose : (x, y, theta) of M at t = 0.
    duration : simulated time [s], a whole multiple of ``plant.dt``.
    control_period : physics steps per controller call (>= 1).
    seed : seed handed to the controller's reset.
    limits : divergence criteria: runaway position error of the tracked point, saturation of the
        applied torque for longer than allowed, a non-finite state or command, a controller fault.
    progress : called with the completed fraction about a hundred times per run.
    record_stride : the returned Result keeps every ``record_stride``-th row and the last (1: all).
    derived : signals computed from the full-rate rows (e.g. the true lumped d), added to ``signals``.
    consumers : called with every ``Chunk`` of full-rate rows, in order, as the run goes (metrics,
        a recording); the last chunk has ``final`` set and the run's status.
    chunk_steps : rows per chunk (the buffer the loop records into holds about this many).

    Returns
    -------
    Result
        Truncated at the last complete row; ``status`` says how the run ended. A Ctrl-C during the
        run ends it with status "interrupted" and keeps what was recorded (one during the hand-over
        of a chunk is held until the chunk is complete, so consumers never see half of one).
    """
    try:
        controller.reset(seed)
        reset_error = None
    except (Exception, SystemExit) as err:  # noqa: BLE001 - reported as a failure at its first call
        reset_error = err
    loop = ClosedLoop(plant, trajectory, initial_pose, duration, control_period, controller.tracking_offset, limits,
                      controller.signal_sizes, progress, controller_name=controller.name, record_stride=record_stride,
                      derived=derived, consumers=consumers, chunk_steps=chunk_steps)
    sensed, reference, signals, dt = loop.sensed, loop.reference, loop.signals, plant.dt
    write_signals = controller.write_signals
    steps = loop.steps()
    send = steps.send
    details = ""
    try:
        k = next(steps)
        if reset_error is not None:
            details = "".join(traceback.format_exception(reset_error))
            loop.fail(steps, describe_error(reset_error))
        else:
            while True:
                try:
                    tau = controller(k * dt, sensed, reference)
                    write_signals(signals[k - loop.base])
                    fault = controller.fault
                # A controller's bug (a plug-in's, or ours), sys.exit in it included: keep the run so far
                except (Exception, SystemExit) as err:  # noqa: BLE001
                    signals[k - loop.base] = np.nan  # write_signals may have written part of the row
                    details = "".join(traceback.format_exception(err))
                    loop.fail(steps, describe_error(err))
                    break
                if fault is None and tau.__class__ is str:  # a string sent is a fault: this one is no torque
                    loop.fail(steps, f"returned {torque_problem(tau)}")
                    break
                k = send(tau if fault is None else fault)
    except StopIteration:
        pass
    except KeyboardInterrupt:
        loop.interrupt(steps)
    result = loop.result()
    result.traceback = details
    return result


class _ControllerRaised(Exception):
    """Thrown into ``ClosedLoop.steps`` when the controller raised at the control instant it yielded."""


class ClosedLoop:
    """The physics side of one closed loop, stepped by whoever computes the torque.

    ``steps()`` is a generator that records every physics step into a bounded buffer, checks the
    divergence criteria and yields the index k of each control instant t_k = k dt; the caller
    writes its signals into ``signals[k - base]`` and sends back the torque to hold for the next
    ``control_period`` steps (or a fault string, which stops the run as diverged; anything that is
    not two real numbers, ``torque_problem``, stops it as failed). The runner sends a
    controller's torque, ``wmr_mj.gym.TrackingEnv`` an agent's action: one stepping code for both.
    Full-rate chunks go to the consumers as the buffer fills; when the generator ends, ``result()``
    holds the rows kept at ``record_stride``.

    Parameters
    ----------
    plant, trajectory, initial_pose, duration, control_period, limits : as for ``simulate``.
    tracking_offset : L of the tracked point whose error the divergence criteria watch [m].
    signal_sizes : controller signal columns of the record (``signals`` is their view).
    progress, record_stride, derived, consumers : as for ``simulate``.
    controller_name : the ``controller`` of the chunks and the Result.
    chunk_steps : rows per chunk, as for ``simulate``; None keeps the whole run in the buffer and
        hands it on once at the end (``base`` stays 0: buffer row k is step k), for a caller that
        reads or writes rows of steps already taken.

    Attributes
    ----------
    sensed, reference : what a controller reads at the yielded instant (updated in place).
    record : the buffer; its row j is row ``base + j`` of the run.
    base : run row of the buffer's row 0 (moves at each hand-over).
    signals : view of ``record`` where the caller writes its signals at row k - base; the
        generator holds them over the steps between control instants.
    slices : columns of ``record`` by name.
    status, cause : how the run ended (set when the generator ends).
    last_row : last complete row of the run (set when the generator ends).
    """

    def __init__(self, plant: Plant, trajectory: Trajectory, initial_pose: np.ndarray, duration: float,
                 control_period: int = 1, tracking_offset: float = 0.0, limits: DivergenceLimits = DivergenceLimits(),
                 signal_sizes: dict[str, int] | None = None, progress: Callable[[float], None] | None = None, *,
                 controller_name: str = "", record_stride: int = 1, derived: Sequence[DerivedSignal] = (),
                 consumers: Sequence[Consumer] = (), chunk_steps: int | None = CHUNK_STEPS):
        if control_period < 1 or int(control_period) != control_period:
            raise ValueError(f"control_period = {control_period!r}: expected a whole number >= 1")
        if chunk_steps is not None and chunk_steps < 1:
            raise ValueError(f"chunk_steps = {chunk_steps!r}: expected a whole number >= 1")
        self.plant, self.trajectory, self.limits, self.progress = plant, trajectory, limits, progress
        self.control_period = int(control_period)
        self.tracking_offset = float(tracking_offset)
        self.n_steps = step_count(duration, plant.dt)
        self._layout = _Layout(plant, controller_name, self.tracking_offset, dict(signal_sizes or {}),
                               self.control_period, derived)
        self.slices = self._layout.slices
        self._keeper = self._layout.keeper(record_stride, self.n_steps + 1)
        self._consumers = tuple(consumers)
        # Rows are recorded into a bounded buffer. At the top of a step at local row flush_at, rows
        # first .. flush_at-2 are handed on (row flush_at-1 completes their per-step entries and is
        # their finite-difference look-ahead); the last two rows move to the front (row 0: context of
        # the next chunk, row 1: its first row), so a row is never handed on before the run's last row
        # is known. The three rows after flush_at take the saturation stop and the final NaN row.
        whole = self.n_steps + 1 if chunk_steps is None else min(chunk_steps + 2, self.n_steps + 1)
        self._flush_at = whole
        self.record = np.full((whole + 3, self._layout.width), np.nan)
        self.signals = self.record[:, self._layout.signals]
        self.base = 0
        self._reference_buffer = np.zeros(6)
        self.reference = sample_views(self._reference_buffer)
        self.observation = plant.reset(np.asarray(initial_pose, dtype=float))
        self.sensed = self.observation.sensed
        self.status, self.cause = INTERRUPTED, "interrupted"
        self.error = ""
        self.last_row = 0
        self._ended = False

    def steps(self) -> Generator[int, np.ndarray | str, None]:
        """Record and step the loop; yield each control index k, receive the torque to hold (or a fault).

        One generator per ``ClosedLoop`` (the plant was reset for it at construction).
        """
        plant, buffer, dt, control_period = self.plant, self.record, self.plant.dt, self.control_period
        n_steps, signal_view, progress = self.n_steps, self.signals, self.progress
        layout, consumers, flush_at = self._layout, self._consumers, self._flush_at
        s_cmd, s_ref = self.slices["commanded"], self.slices["reference"]
        reference_buffer = self._reference_buffer
        sample_into = self.trajectory.sample_into
        values = self.observation.values
        # Scalars read through memoryviews come out as Python floats (numpy indexing makes numpy
        # scalars, whose arithmetic in the checks below is several times slower)
        observed, referenced = memoryview(values), memoryview(reference_buffer)
        applied_right = LAYOUT["applied_torque"].start
        tau = np.zeros(2)
        saturated_steps = 0
        saturation_limit = int(math.ceil(self.limits.max_saturation_time / dt - 1e-9))
        at_limit = plant.torque_limit * (1.0 - 1e-12)
        offset = self.tracking_offset
        max_error = self.limits.max_position_error
        progress_every = max(1, n_steps // 100)

        status, cause = COMPLETED, ""
        complete = -1  # last row whose observation, reference and command are all written
        base, first = 0, 0  # run row of buffer row 0; first buffer row not yet handed on
        try:
            for k in range(n_steps + 1):
                j = k - base
                if j == flush_at:
                    with _interrupts_held():
                        layout.hand_on(buffer, 0, j, first, base, False, consumers, self._keeper)
                        buffer[:2] = buffer[j - 2:j]
                        buffer[2:] = np.nan
                        base, first, j = k - 2, 1, 2
                        self.base = base
                t = k * dt
                row = buffer[j]
                row[_OBS] = values
                sample_into(t, reference_buffer)
                row[s_ref] = reference_buffer
                x, y, theta = observed[0], observed[1], observed[2]
                ex = referenced[0] - x - offset * math.cos(theta)
                ey = referenced[1] - y - offset * math.sin(theta)
                error = math.hypot(ex, ey)
                if not math.isfinite(error):
                    status, cause = DIVERGED, "non_finite"
                    complete = k
                    break
                if error > max_error:
                    status, cause = DIVERGED, "position_error"
                    complete = k
                    break
                if k == n_steps:
                    complete = k
                    break
                if k % control_period == 0:
                    command = yield k
                    if command.__class__ is str:
                        status, cause = DIVERGED, command
                        complete = k
                        break
                    tau = np.asarray(command)
                    if tau.shape != _PAIR or tau.dtype.kind != "f":
                        problem = torque_problem(command)
                        if problem:  # as a fault of the controller at this instant: the row has no command
                            status, cause, complete = FAILED, "controller_error", k
                            self.error = f"returned {problem}"
                            break
                        tau = tau.astype(float)
                else:
                    signal_view[j] = signal_view[j - 1]
                row[s_cmd] = tau
                if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
                    status, cause = DIVERGED, "non_finite"
                    complete = k
                    break
                complete = k
                plant.step(tau)
                if abs(observed[applied_right]) >= at_limit or abs(observed[applied_right + 1]) >= at_limit:
                    saturated_steps += 1
                    if saturated_steps > saturation_limit:
                        status, cause = DIVERGED, "saturation"
                        buffer[j + 1, _OBS] = values
                        sample_into(t + dt, reference_buffer)
                        buffer[j + 1, s_ref] = reference_buffer
                        complete = k + 1
                        break
                else:
                    saturated_steps = 0
                if progress is not None and k % progress_every == 0:
                    progress(k / n_steps)
        except (KeyboardInterrupt, GeneratorExit):
            status, cause = INTERRUPTED, "interrupted"
        except _ControllerRaised as raised:
            # row k has its observation and reference, no command: as a fault reported by the controller
            status, cause, complete = FAILED, "controller_error", k
            self.error = str(raised)
        self.status, self.cause, self.last_row = status, cause, max(complete, 0)
        last = self.last_row - base
        # The last row starts no step: its per-step entries are NaN (the row after it may hold a
        # partly written step).
        buffer[last + 1] = np.nan
        with _interrupts_held(run_ended=True):
            layout.hand_on(buffer, 0, last + 1, first, base, True, consumers, self._keeper, status, cause, self.error)
        self._ended = True
        if progress is not None:
            progress(1.0)

    def fail(self, steps: Generator, error: str) -> None:
        """End ``steps`` as failed: the controller raised ``error`` (one line) at the control instant
        ``steps`` yielded last."""
        with contextlib.suppress(StopIteration):
            steps.throw(_ControllerRaised(error))

    def interrupt(self, steps: Generator) -> None:
        """End ``steps`` as interrupted (a Ctrl-C that reached the caller, e.g. inside its controller)."""
        with contextlib.suppress(StopIteration, KeyboardInterrupt):
            steps.throw(KeyboardInterrupt())

    def result(self, last_row: int | None = None) -> Result:
        """The rows kept at ``record_stride`` once the generator has ended; with ``last_row``, a copy of
        the buffer's rows 0 .. ``last_row`` as they are now (a loop with ``chunk_steps=None``; status
        "interrupted" while it runs; derived signals are filled only at the hand-over)."""
        if last_row is None:
            return self._keeper.result()
        if self.base:
            raise ValueError("ClosedLoop.result: rows were handed on (expected a loop with chunk_steps=None)")
        rows = self.record[:last_row + 2].copy()
        rows[last_row + 1] = np.nan  # row last_row starts no step
        result = self._layout.view(rows, 0, last_row + 1, 0)
        status, cause = (self.status, self.cause) if self._ended else (INTERRUPTED, "interrupted")
        result.status, result.cause, result.end_time = status, cause, last_row * self.plant.dt
        result.error = self.error if self._ended else ""
        return result


@contextlib.contextmanager
def _interrupts_held(run_ended: bool = False) -> Iterator[None]:
    """Hold a Ctrl-C (SIGINT) that arrives in the block and raise it when the block is done.

    Under the CLI's handlers (``wmr_mj.run.signals.install``) through ``signals.held``, where a
    signal after the run has ended (``run_ended``) is only noted (it sets the exit status); with
    Python's default handler in the main thread by swapping it; elsewhere (worker threads, a
    caller's own handler) the block runs as it is.
    """
    if signals.installed():
        with signals.held(reraise=not run_ended):
            yield
        return
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return
    held: list[int] = []
    signal.signal(signal.SIGINT, lambda number, frame: held.append(number))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if held:
        raise KeyboardInterrupt


def _merged(parts: Sequence[slice]) -> list[slice]:
    """``parts`` (sorted, disjoint slices) with adjacent ones joined: fewer, larger copies."""
    merged: list[slice] = []
    for part in parts:
        if merged and merged[-1].stop == part.start:
            merged[-1] = slice(merged[-1].start, part.stop)
        else:
            merged.append(part)
    return merged


class _Layout:
    """Columns of the runner's buffer: the plant's observation (``plants.base.LAYOUT``), the
    runner's own columns, the controller's signals, the derived signals; and the ``Result`` view of rows."""

    def __init__(self, plant: Plant, controller_name: str, tracking_offset: float, signal_sizes: dict[str, int],
                 control_period: int, derived: Sequence[DerivedSignal], signal_columns: int | None = None) -> None:
        # signal_columns: the columns kept for the controller's signals, at least their total (default);
        # a batch of cells of different controllers gives every cell the widest (wmr_mj.run.sub_batches)
        self.slices = dict(LAYOUT)
        own = SIZE + sum(size for _, size in _RUNNER_COLUMNS)
        signal_width = sum(signal_sizes.values())
        if signal_columns is not None and signal_columns < signal_width:
            raise ValueError(f"signal_columns = {signal_columns!r}: expected at least the signals' {signal_width}")
        self.signals = slice(own, own + (signal_width if signal_columns is None else signal_columns))
        named = [(SIZE, _RUNNER_COLUMNS + tuple(signal_sizes.items())),
                 (self.signals.stop, tuple((d.name, d.size) for d in derived))]
        for width, columns in named:
            for name, size in columns:
                if name in self.slices:
                    raise ValueError(f"derived signal {name!r}: the name is taken (expected a new signal name)")
                self.slices[name] = slice(width, width + size)
                width += size
        self.width = width
        self.signal_names = (*signal_sizes, *(d.name for d in derived))
        self.derived = tuple(derived)
        self.step_columns = _merged([LAYOUT[name] for name in STEP_COLUMNS])
        self.meta = dict(plant=plant.name, controller=controller_name, dt=plant.dt,
                         control_period=int(control_period), tracking_offset=tracking_offset,
                         torque_limit=plant.torque_limit)

    def keeper(self, stride: int, capacity: int) -> RowKeeper:
        """A ``RowKeeper`` of this buffer's rows (``hand_on`` feeds it)."""
        return RowKeeper(stride, capacity, self.width, self.step_columns,
                         lambda rows, time: self.result_of(rows, rows, time))

    def hand_on(self, buffer: np.ndarray, span_start: int, span_stop: int, first: int, base: int, final: bool,
                consumers: Sequence[Consumer], keeper: RowKeeper, status: str = COMPLETED, cause: str = "",
                error: str = "") -> None:
        """Fill the derived signals over buffer rows [span_start, span_stop) and hand rows
        [first, span_stop) (or [first, span_stop - 1) with a look-ahead row, unless ``final``) on to
        the consumers and the keeper."""
        if self.derived:
            span = self.view(buffer, span_start, span_stop, base + span_start)
            for signal in self.derived:
                signal.fill(span, first - span_start, final, buffer[span_start:span_stop, self.slices[signal.name]])
        stop = span_stop if final else span_stop - 1
        if stop <= first:
            return
        end_time = float((base + stop - 1) * self.meta["dt"])
        if consumers:
            rows = self.view(buffer, first, stop, base + first)
            if final:
                rows.status, rows.cause, rows.error, rows.end_time = status, cause, error, end_time
            chunk = Chunk(rows, base + first, final)
            for consume in consumers:
                consume(chunk)
        keeper.keep(buffer, first, stop, base + first, final, self.meta["dt"], (status, cause, end_time, error))

    def view(self, buffer: np.ndarray, lo: int, hi: int, start: int) -> Result:
        """Buffer rows [lo, hi) as a ``Result`` whose first row is row ``start`` of the run.

        The observation in row k+1 reports what acted over the step before it; those entries are
        read one row down, so that row k describes the step from t_k to t_k+1.
        """
        return self.result_of(buffer[lo:hi], buffer[lo + 1:hi + 1], np.arange(start, start + hi - lo) * self.meta["dt"])

    def result_of(self, rows: np.ndarray, after: np.ndarray, time: np.ndarray) -> Result:
        """``rows`` at ``time`` as a ``Result``, the entries of ``STEP_COLUMNS`` read from ``after``."""
        columns = self.slices

        def cols(name: str) -> np.ndarray:
            return rows[:, columns[name]]

        def step(name: str) -> np.ndarray:
            return after[:, columns[name]]  # one of STEP_COLUMNS

        reference = columns["reference"].start
        return Result(
            **self.meta,
            time=time,
            states=np.hstack((cols("pose"), cols("wheel_angle"), cols("wheel_rate"))),
            inputs=step("applied_torque"),
            commanded=cols("commanded"),
            velocity=cols("velocity"),
            reference=rows[:, reference:reference + 4],
            reference_acceleration=rows[:, reference + 4:reference + 6],
            slip_longitudinal=cols("slip_longitudinal"),
            slip_lateral=rows[:, columns["slip_lateral"].start],
            normal_force=step("normal_force"),
            wheel_contact=step("wheel_contact"),
            disturbance=step("disturbance"),
            tilt=cols("tilt"),
            lift=step("lift"),
            signals={name: cols(name) for name in self.signal_names},
        )
