"""How well the robot knew where it was: estimation error, drift per metre, believed vs true tracking error.

Computed from a ``Result`` whose controller ran under sensing (signals ``estimated_pose``,
``estimated_velocity`` and, for the EKF, ``estimate_covariance``; ``wmr_mj.sensing.loop``). Row k of
those signals is what the controller read at time k; the last row of a run is NaN (no call), so
"final" means the last row with an estimate.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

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
    """The figures of ``result`` over the window from ``after`` [s]; None for a run without sensing."""
    estimate = result.signals.get("estimated_pose")
    if estimate is None:
        return None
    known = np.isfinite(estimate).all(axis=1) & np.isfinite(result.pose).all(axis=1)
    window = known & (result.time >= after - 0.5 * result.dt)
    if not window.any():
        nan = float("nan")
        return EstimationMetrics(nan, nan, nan, nan, nan, nan, nan, nan)
    error = np.linalg.norm(estimate[:, :2] - result.pose[:, :2], axis=1)
    last = int(np.flatnonzero(known)[-1])
    steps = np.linalg.norm(np.diff(result.pose[: last + 1, :2], axis=0), axis=1)
    distance = float(np.sum(steps))
    offset = result.tracking_offset
    believed_point = estimate[:, :2] + offset * np.column_stack((np.cos(estimate[:, 2]), np.sin(estimate[:, 2])))
    believed = np.linalg.norm(result.reference[:, :2] - believed_point, axis=1)[window]
    nees = float("nan")
    if "estimate_covariance" in result.signals:
        nees = float(np.nanmean(normalised_error_squared(result)[window]))
    return EstimationMetrics(
        rms_error=float(np.sqrt(np.mean(error[window] ** 2))),
        final_error=float(error[last]),
        final_heading_error=float(estimate[last, 2] - result.pose[last, 2]),
        distance=distance,
        drift_per_metre=float(error[last] / distance) if distance > 0 else float("nan"),
        believed_rms_error=float(np.sqrt(np.mean(believed ** 2))),
        believed_max_error=float(np.max(believed)),
        nees=nees,
    )
