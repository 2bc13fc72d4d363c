"""The opt-in batch protocol: one controller object steps N cells of a lockstep batch at once.

A batch runner (issue 20) steps N robots together (``mujoco.batch`` on MuJoCo, numpy on the analytic
plant) and hands the controller the whole batch's signals with a leading cell axis. A controller
type that implements ``BatchController`` computes every cell's torque with a few vectorised numpy
calls instead of N Python calls; any other controller (a plug-in, or a built-in mode that is not
vectorised) runs through ``PerCellBatch``, which calls N per-robot controllers cell by cell.

Cells are independent: nothing reduces across the cell axis, so cell i's numbers do not depend on
the batch's size or on the other cells (tests/test_batch_controllers.py holds a cell equal to the
per-robot controller and to itself in batches of 1, 7 and 64). A cell that faults, raises or goes
non-finite is that cell's end (``faults``, ``errors``), never the batch's exception; the runner
then ``retire``s it, and a retired cell's torque stays zero.

What may differ between the cells of one batch is every number (gains, torque limit, the nominal
model, initial weights, seeds, look-ahead ...); what must be equal is the structure of the
computation: ``batch_key`` of a controller returns it, and cells whose keys differ go to different
batches.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Hashable, NamedTuple, Protocol, Sequence

import numpy as np

from controllers.interface import Controller, ReferenceSample


@dataclass
class BatchSensed:
    """``controllers.interface.SensedSignals`` with a leading cell axis (cell i is row i).

    Attributes
    ----------
    time : float, seconds since reset; the batch is lockstep, so every cell has the same.
    pose : (N, 3) x_M, y_M [m], theta [rad].
    velocity : (N, 3) xdot_M, ydot_M [m/s], yaw rate [rad/s], world frame.
    wheel_angle : (N, 2) right, left [rad].
    wheel_rate : (N, 2) right, left [rad/s].
    applied_torque : (N, 2) right, left torque applied over the last step [N m].
    """

    time: float
    pose: np.ndarray
    velocity: np.ndarray
    wheel_angle: np.ndarray
    wheel_rate: np.ndarray
    applied_torque: np.ndarray

    @classmethod
    def zeros(cls, size: int) -> "BatchSensed":
        """All-zero signals of ``size`` cells at t = 0 (buffers a runner fills in place)."""
        return cls(0.0, np.zeros((size, 3)), np.zeros((size, 3)), np.zeros((size, 2)), np.zeros((size, 2)),
                   np.zeros((size, 2)))

    def cell(self, i: int) -> "CellSensed":
        """Cell i's signals as a per-robot ``SensedSignals`` (row views: no copy)."""
        return CellSensed(self, i)


class CellSensed:
    """One cell of a ``BatchSensed`` as a ``controllers.interface.SensedSignals`` (views of its rows)."""

    __slots__ = ("_batch", "pose", "velocity", "wheel_angle", "wheel_rate", "applied_torque")

    def __init__(self, batch: BatchSensed, i: int):
        self._batch = batch
        self.pose, self.velocity = batch.pose[i], batch.velocity[i]
        self.wheel_angle, self.wheel_rate = batch.wheel_angle[i], batch.wheel_rate[i]
        self.applied_torque = batch.applied_torque[i]

    @property
    def time(self) -> float:
        return self._batch.time


class BatchReference(NamedTuple):
    """``controllers.interface.ReferenceSample`` with a leading cell axis: each (N, 2), world frame.

    Attributes
    ----------
    position : (N, 2) [m]
    velocity : (N, 2) [m/s]
    acceleration : (N, 2) [m/s^2]
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def cell(self, i: int) -> ReferenceSample:
        """Cell i's sample as a per-robot ``ReferenceSample`` (row views)."""
        return ReferenceSample(self.position[i], self.velocity[i], self.acceleration[i])


class BatchController(Protocol):
    """N controllers of one type stepped together, cell i as the per-robot controller would be.

    Attributes
    ----------
    name : as the per-robot controller's (one for the batch).
    size : N, the number of cells.
    tracking_offset : (N,) L of each cell [m].
    signal_sizes : ordered name -> length of one cell's signals (equal for all cells).
    faults : length-N sequence: None while cell i can act, else its cause string (the causes the
        per-robot controller reports: "singular", "non_finite", ...).
    errors : length-N sequence: None, or the exception cell i raised (the per-robot controller
        would have raised it: the runner reports it as that cell's failure).
    active : (N,) bool, the cells still computed; ``retire`` clears entries.
    """

    name: str
    size: int
    tracking_offset: np.ndarray
    signal_sizes: dict[str, int]
    faults: Sequence[str | None]
    errors: Sequence[BaseException | None]
    active: np.ndarray

    def reset(self, seeds: Sequence[int]) -> None:
        """Reset cell i as the per-robot ``reset(seeds[i])`` (the same draws); every cell active again."""
        ...

    def __call__(self, t: float, sensed: BatchSensed, reference: BatchReference) -> np.ndarray:
        """(N, 2) wheel torques [N m] for the period starting at ``t``; zero rows for retired or ended cells."""
        ...

    def write_signals(self, out: np.ndarray) -> None:
        """Write each cell's signals of the last call into its row of ``out`` (N, width)."""
        ...

    def retire(self, cells) -> None:
        """Stop computing ``cells`` (indices or a boolean mask): their runs ended."""
        ...


class CellEnds:
    """The per-cell end bookkeeping every batch controller shares: ``active``, ``faults``, ``errors``.

    A subclass calls ``_start_cells(n)`` once and ``_restart_cells()`` in its ``reset``; ``retired``
    says whether any cell has ended (so that the per-call masking can be skipped until one has).
    """

    def _start_cells(self, size: int) -> None:
        self.size = size
        self.active = np.ones(size, dtype=bool)
        self.faults: list[str | None] = [None] * size
        self.errors: list[BaseException | None] = [None] * size
        self.retired = False

    def _restart_cells(self) -> None:
        self.active[:] = True
        self.faults[:] = [None] * self.size
        self.errors[:] = [None] * self.size
        self.retired = False

    def _end_cell(self, i: int, fault: str | None = None) -> None:
        if fault is not None:
            self.faults[i] = fault
        self.active[i] = False
        self.retired = True

    def retire(self, cells) -> None:
        """Stop computing (or reporting) ``cells``, indices or a boolean mask: their runs ended; their
        torque stays zero."""
        self.active[cells] = False
        self.retired = not self.active.all()


class NotATorque(ValueError):
    """A per-robot controller returned something that is not a wheel torque pair (``PerCellBatch``'s
    ``torque_problem``); the message is the one-line error a single run reports ("returned ...")."""


class PerCellBatch(CellEnds):
    """The batch protocol over N per-robot controllers, called cell by cell.

    The route for every controller without a vectorised batch form (plug-ins, and the built-in modes
    listed in docs/controllers.md): cell i is exactly its per-robot controller, and an exception in
    one cell (in ``reset``, ``__call__`` or ``write_signals``) lands in ``errors[i]`` (with its
    traceback, ``traceback.format_exception(errors[i])``) and retires that cell only.

    Parameters
    ----------
    controllers : sequence of ``controllers.interface.Controller``, one per cell, of one type
        (the same ``name`` and ``signal_sizes``).
    torque_problem : optional ``value -> str``, what keeps a returned value from being a torque pair
        ("" if nothing; a runner's check, e.g. ``wmr_mj.run.runner.torque_problem``): a cell whose
        controller returns such a value fails with ``errors[i]`` a ``NotATorque``. None: no check.
    """

    def __init__(self, controllers: Sequence[Controller], torque_problem: Callable[[object], str] | None = None):
        self.cells = list(controllers)
        if not self.cells:
            raise ValueError("controllers: expected at least one per-robot controller")
        first = self.cells[0]
        for i, other in enumerate(self.cells[1:], 1):
            if other.name != first.name or dict(other.signal_sizes) != dict(first.signal_sizes):
                raise ValueError(f"controllers[{i}]: expected the name and signal_sizes of controllers[0] "
                                 f"({first.name!r}), got {other.name!r}")
        self.name = first.name
        self._start_cells(len(self.cells))
        self.signal_sizes = dict(first.signal_sizes)
        self.tracking_offset = np.array([float(c.tracking_offset) for c in self.cells])
        self.torque = np.zeros((self.size, 2))
        self._called: list[int] = []
        self._torque_problem = torque_problem

    def _fail(self, i: int, err: BaseException) -> None:
        self.errors[i] = err
        self._end_cell(i)
        self.torque[i] = 0.0

    def reset(self, seeds: Sequence[int]) -> None:
        """``reset(seeds[i])`` of each cell's controller; a cell whose reset raises fails."""
        if len(seeds) != self.size:
            raise ValueError(f"seeds: expected {self.size} seeds, got {len(seeds)}")
        self._restart_cells()
        self._called = []
        self.torque.fill(0.0)
        for i, (controller, seed) in enumerate(zip(self.cells, seeds)):
            try:
                controller.reset(int(seed))
            except (Exception, SystemExit) as err:  # noqa: BLE001 - the cell's failure, not the batch's
                self._fail(i, err)

    def __call__(self, t: float, sensed: BatchSensed, reference: BatchReference) -> np.ndarray:
        """Each active cell's torque from its own controller; a raised exception ends that cell."""
        self._called = np.flatnonzero(self.active).tolist()
        for i in self._called:
            controller = self.cells[i]
            try:
                tau = controller(t, sensed.cell(i), reference.cell(i))
                fault = controller.fault
                if fault is None and not (tau.__class__ is np.ndarray and tau.shape == (2,) and tau.dtype.kind == "f"):
                    problem = self._torque_problem(tau) if self._torque_problem is not None else ""
                    if problem:
                        self._fail(i, NotATorque(f"returned {problem}"))
                        continue
                self.torque[i] = tau
            except (Exception, SystemExit) as err:  # noqa: BLE001 - a plug-in's bug fails its cell
                self._fail(i, err)
                continue
            if fault is not None:
                self._end_cell(i, fault)
                self.torque[i] = 0.0
        return self.torque

    def write_signals(self, out: np.ndarray) -> None:
        """The ``write_signals`` of each cell called last (also one that faulted there, as the runner
        records a faulted step alone, and one that returned no torque) into its row; a cell that raised
        has a NaN row, as alone."""
        for i in self._called:
            if self.errors[i] is not None and not isinstance(self.errors[i], NotATorque):
                out[i] = np.nan
                continue
            try:
                self.cells[i].write_signals(out[i])
            except (Exception, SystemExit) as err:  # noqa: BLE001
                out[i] = np.nan
                self._fail(i, err)


BatchKey = Hashable


def per_cell_batch_key(controller: Controller) -> BatchKey:
    """What cells run through ``PerCellBatch`` together must share: the name and the signal layout."""
    return ("per_cell", controller.name, tuple(dict(controller.signal_sizes).items()))


def scaled_to_limit_batch(right: np.ndarray, left: np.ndarray, limit: np.ndarray, peak: np.ndarray,
                          scale: np.ndarray, saturated: np.ndarray) -> None:
    """``controllers.wmr.irl_do.scaled_to_limit`` on (N,) arrays, in place, bit for bit.

    ``peak``, ``scale`` are (N,) scratch, ``saturated`` (N,) bool receives which cells scaled. The
    per-robot form's min/max of the scaled entries against +-limit are ``np.minimum``/``np.maximum``
    here (equal for finite numbers; the per-robot ``max`` of a NaN and a number depends on their order).
    """
    np.maximum(np.abs(right, out=peak), np.abs(left, out=scale), out=peak)
    np.greater(peak, limit, out=saturated)
    if np.count_nonzero(saturated):
        np.divide(limit, peak, out=scale)
        negative = -limit
        np.copyto(right, np.minimum(np.maximum(right * scale, negative), limit), where=saturated)
        np.copyto(left, np.minimum(np.maximum(left * scale, negative), limit), where=saturated)
