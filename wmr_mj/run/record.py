"""What a run keeps and hands on: full-rate chunks for consumers as the run goes, decimated rows for its Result.

The runner records into a bounded buffer and, every ``CHUNK_STEPS`` steps, hands the rows it has
completed to its consumers as a ``Chunk``: a ``Result`` of views over those rows at the full rate,
with ``start`` (their first row's index in the run) and ``final``. Metrics, derived signals and the
recording are built from chunks while the run goes, so the process keeps per step only what its
consumers keep (``docs/speed.md``, "Memory"); ``RowKeeper`` keeps every ``stride``-th row (and the
last) for the ``Result`` the runner returns.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol, Sequence

import numpy as np

from wmr_mj.run.result import Result

# Rows per chunk: a buffer of ~100 columns is ~8 MB; a Rerun chunk costs ~1.1 kB of framing per
# entity, so at 1 ms one chunk per 10 s adds ~2.5 kB per simulated second per plant.
CHUNK_STEPS = 10_000


def stride(rate: float, dt: float) -> int:
    """Steps of ``dt`` between samples at ``rate`` [Hz] (at least 1)."""
    return max(1, int(round(1.0 / (rate * dt))))


@dataclass(frozen=True)
class Chunk:
    """Consecutive rows of a run at the full rate.

    Attributes
    ----------
    rows : the rows as a ``Result`` (its ``time`` runs from ``start * dt``); per-step series describe
        the step after each row, as in any ``Result``. Its arrays may be views of the runner's
        buffer, valid during the call only: copy what you keep. In the final chunk, ``status``,
        ``cause`` and ``end_time`` are the run's and the last row is the run's last.
    start : index of the first row in the run.
    final : True for the last chunk of the run.
    """

    rows: Result
    start: int
    final: bool


Consumer = Callable[[Chunk], None]


class DerivedSignal(Protocol):
    """A signal computed from the recorded rows (not by the controller), at the full rate.

    ``name`` and ``size`` name its columns in ``Result.signals``. ``fill`` writes ``out[offset:]``,
    the rows ``span.time[offset:]`` of a chunk; ``span`` starts with the row before them when there
    is one (``offset`` = 1) and, unless ``final``, ends with the row after them (a look-ahead for
    finite differences).
    """

    name: str
    size: int

    def fill(self, span: Result, offset: int, final: bool, out: np.ndarray) -> None: ...


def take(result: Result, rows: np.ndarray | slice) -> Result:
    """A ``Result`` of ``rows`` of ``result``: copies for indices, views for a slice."""
    return Result(
        plant=result.plant, controller=result.controller, dt=result.dt, control_period=result.control_period,
        tracking_offset=result.tracking_offset, torque_limit=result.torque_limit, time=result.time[rows],
        states=result.states[rows], inputs=result.inputs[rows], commanded=result.commanded[rows],
        velocity=result.velocity[rows], reference=result.reference[rows],
        reference_acceleration=result.reference_acceleration[rows], slip_longitudinal=result.slip_longitudinal[rows],
        slip_lateral=result.slip_lateral[rows], normal_force=result.normal_force[rows],
        wheel_contact=result.wheel_contact[rows], disturbance=result.disturbance[rows], tilt=result.tilt[rows],
        lift=result.lift[rows],
        signals={name: values[rows] for name, values in result.signals.items()},
        status=result.status, cause=result.cause, end_time=result.end_time, stride=result.stride,
        error=result.error,
    )


def selected(start: int, count: int, every: int, final: bool) -> np.ndarray:
    """Indices into a chunk of ``count`` rows from row ``start`` of the rows a ``every``-th sampling keeps
    (row indices divisible by ``every``, and the run's last row in the final chunk)."""
    first = -start % every
    rows = np.arange(first, count, every)
    if final and count and (rows.size == 0 or rows[-1] != count - 1):
        rows = np.append(rows, count - 1)
    return rows


class RowKeeper:
    """Keeps every ``stride``-th row of a run (and its last) in one preallocated block; ``result()`` returns them.

    The runner hands it the rows of its buffer (``keep``) as it hands chunks on: each kept row is
    copied whole, its per-step entries (``step_columns``, read one row down: ``runner._Layout.view``)
    from the row after it, so that a chunk costs a few block copies whatever the columns.

    Parameters
    ----------
    stride : keep rows 0, stride, 2 stride, ... and the last.
    capacity : most rows the run can have.
    width : columns of the runner's buffer.
    step_columns : slices of the columns that describe the step after a row, read from the next row.
    view : ``view(rows, time)``: the kept rows (shifted) with their times as a ``Result``.
    """

    def __init__(self, stride: int, capacity: int, width: int, step_columns: Sequence[slice],
                 view: Callable[[np.ndarray, np.ndarray], Result]) -> None:
        if stride < 1:
            raise ValueError(f"stride = {stride!r}: expected a whole number >= 1")
        self.stride = int(stride)
        rows = capacity // self.stride + 2
        self._rows = np.empty((rows, width))  # every row is written before result() reads it
        self._time = np.empty(rows)
        self._step_columns, self._view = tuple(step_columns), view
        self._count = 0
        self._ending: tuple | None = None

    def keep(self, buffer: np.ndarray, first: int, stop: int, start: int, final: bool, dt: float,
             ending: tuple[str, str, float, str] | None = None) -> None:
        """Keep the rows of ``buffer[first:stop]`` (run rows from ``start``) that the stride selects;
        ``buffer[stop]`` completes the last one's step. ``ending``: (status, cause, end_time, error) of
        the final hand-on."""
        count = stop - first
        n = self._count
        if self.stride == 1:
            rows, after, stop_kept = slice(first, stop), slice(first + 1, stop + 1), n + count
            self._time[n:stop_kept] = np.arange(start, start + count) * dt
        else:
            picked = selected(start, count, self.stride, final)
            rows, after, stop_kept = first + picked, first + picked + 1, n + len(picked)
            self._time[n:stop_kept] = (start + picked) * dt
        kept = self._rows[n:stop_kept]
        kept[:] = buffer[rows]
        for columns in self._step_columns:
            kept[:, columns] = buffer[after, columns]
        self._count = stop_kept
        if final:
            self._ending = ending

    def result(self) -> Result:
        """The kept rows (views of the preallocated block, cut at the last kept row)."""
        if self._ending is None:
            raise ValueError("RowKeeper: the run's last rows were not kept")
        result = self._view(self._rows[:self._count], self._time[:self._count])
        result.status, result.cause, result.end_time, result.error = self._ending
        result.stride = self.stride
        return result
