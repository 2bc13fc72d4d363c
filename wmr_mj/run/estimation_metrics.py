"""How well the robot knew where it was: estimation error, drift per metre, believed vs true tracking error.

Computed from a ``Result`` whose controller ran under sensing (signals ``estimated_pose``,
``estimated_velocity`` and, for the EKF, ``estimate_covariance``; ``wmr_mj.sensing.loop``). Row k of
those signals is what the controller read at time k; the last row of a run is NaN (no call), so
"final" means the last row with an estimate. ``EstimationAccumulator`` takes a run's full-rate
chunks as they come (``wmr_mj.run.record``), as ``wmr_mj.run.metrics.Accumulator`` does; ``compute``
feeds it a full-rate ``Result`` at once, to the same bits.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from wmr_mj.run.record import Chunk
from wmr_mj.run.result import Result


@dataclass(frozen=True)
class EstimationMetrics:
    """Estimation figures of one run (errors of M's estimate, the truth being the plant's pose).

    Attributes
    ----------
    rms_error : RMS distance of the estimated M from the true M over [after, end] [m].
    final_error : that distance at the last estimate [m].
    final_heading_error : estimated minus true heading there [rad].
    distance : length of the true path of M over the run [m].
    drift_per_metre : final_error / distance.
    believed_rms_error, believed_max_error : the tracking error the controller believed (its
        estimated tracked point against the target) over [after, end] [m], to set beside the true
        ``rms_error``, ``max_error`` of the run.
    nees : time-averaged normalised estimation error squared e^T P^-1 e of (x, y, theta) over
        [after, end] (3 for a consistent filter; NaN without a covariance).
    """

    rms_error: float
    final_error: float
    final_heading_error: float
    distance: float
    drift_per_metre: float
    believed_rms_error: float
    believed_max_error: float
    nees: float

    def to_dict(self) -> dict:
        """Plain-data form."""
        return asdict(self)


def normalised_error_squared(result: Result) -> np.ndarray:
    """(N,) e^T P^-1 e of each row with an EKF covariance (NaN elsewhere), heading error wrapped."""
    covariance = result.signals["estimate_covariance"]
    error = result.signals["estimated_pose"] - result.pose
    error[:, 2] = np.angle(np.exp(1j * error[:, 2]))
    p11, p12, p13, p22, p23, p33 = covariance.T
    matrix = np.stack([np.stack([p11, p12, p13], -1), np.stack([p12, p22, p23], -1), np.stack([p13, p23, p33], -1)], -2)
    out = np.full(len(error), np.nan)
    rows = np.isfinite(covariance).all(axis=1) & np.isfinite(error).all(axis=1)
    out[rows] = np.einsum("ni,ni->n", error[rows], np.linalg.solve(matrix[rows], error[rows][:, :, None])[:, :, 0])
    return out


def compute(result: Result, after: float) -> EstimationMetrics | None:
    """The figures of a full-rate ``result`` over the window from ``after`` [s]; None for a run without sensing."""
    accumulator = EstimationAccumulator(len(result.time), after)
    accumulator(Chunk(result, 0, True))
    return accumulator.metrics()


class EstimationAccumulator:
    """The estimation figures of one run, from its full-rate chunks as they come (a
    ``wmr_mj.run.record.Consumer``); nothing for a run without an ``estimated_pose`` signal.

    Keeps four floats per row once an estimate comes, for the sums: the estimation and believed
    tracking errors and e^T P^-1 e of the rows in the window (in order), and the length of each step
    of M; the rest is the last row with an estimate.

    Parameters
    ----------
    capacity : most rows the run can have.
    after : start of the evaluation window [s].
    """

    def __init__(self, capacity: int, after: float = 0.0) -> None:
        self.after = float(after)
        self._capacity = capacity
        self._window: np.ndarray | None = None  # (3, capacity): error, believed error, NEES of window rows
        self._steps = np.empty(0)  # step lengths of M: row k is the step from row k to row k + 1
        self._count = 0  # window rows so far
        self._last = -1  # index of the last row with an estimate
        self._final_error = self._final_heading_error = float("nan")
        self._previous: np.ndarray | None = None  # M at the row before the chunk
        self._covariance = False

    def __call__(self, chunk: Chunk) -> None:
        r, start = chunk.rows, chunk.start
        estimate = r.signals.get("estimated_pose")
        if estimate is None:
            return
        if self._window is None:
            self._window, self._steps = np.empty((3, self._capacity)), np.empty(max(self._capacity - 1, 0))
            self._covariance = "estimate_covariance" in r.signals
        pose = r.pose
        known = np.isfinite(estimate).all(axis=1) & np.isfinite(pose).all(axis=1)
        window = known & (r.time >= self.after - 0.5 * r.dt)
        error = np.linalg.norm(estimate[:, :2] - pose[:, :2], axis=1)
        offset = r.tracking_offset
        believed_point = estimate[:, :2] + offset * np.column_stack((np.cos(estimate[:, 2]), np.sin(estimate[:, 2])))
        believed = np.linalg.norm(r.reference[:, :2] - believed_point, axis=1)
        count, stop = self._count, self._count + int(np.count_nonzero(window))
        self._window[0, count:stop] = error[window]
        self._window[1, count:stop] = believed[window]
        self._window[2, count:stop] = normalised_error_squared(r)[window] if self._covariance else np.nan
        self._count = stop
        path = pose[:, :2] if self._previous is None else np.concatenate((self._previous, pose[:, :2]))
        first = start - 1 if self._previous is not None else start
        self._steps[first:first + len(path) - 1] = np.linalg.norm(np.diff(path, axis=0), axis=1)
        self._previous = pose[-1:, :2].copy()
        rows = np.flatnonzero(known)
        if rows.size:
            last = int(rows[-1])
            self._last = start + last
            self._final_error = float(error[last])
            self._final_heading_error = float(estimate[last, 2] - pose[last, 2])

    def metrics(self) -> EstimationMetrics | None:
        """The figures, once the run's chunks have come (None if none had an estimate)."""
        if self._window is None:
            return None
        if not self._count:
            nan = float("nan")
            return EstimationMetrics(nan, nan, nan, nan, nan, nan, nan, nan)
        error, believed, nees = self._window[:, :self._count]
        distance = float(np.sum(self._steps[:self._last]))
        return EstimationMetrics(
            rms_error=float(np.sqrt(np.mean(error ** 2))),
            final_error=self._final_error,
            final_heading_error=self._final_heading_error,
            distance=distance,
            drift_per_metre=self._final_error / distance if distance > 0 else float("nan"),
            believed_rms_error=float(np.sqrt(np.mean(believed ** 2))),
            believed_max_error=float(np.max(believed)),
            nees=float(np.nanmean(nees)) if self._covariance else float("nan"),
        )
