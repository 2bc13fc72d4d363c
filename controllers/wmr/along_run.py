"""The tracking layer's quantities along a recorded run: the error coordinates and the true lumped d of
(14) that the observer estimates (a run's ``d_true`` signal, the observer's tests), all samples at once.

Every sample is one cell of a ``BatchTrackingLayer`` (the per-robot ``TrackingLayer.update``'s
operations elementwise, the same bits), but where a sample needs the one before it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.wmr.batch import BatchTrackingLayer, batch_values_layout
from controllers.wmr.tracking import TrackingLayer


@dataclass(frozen=True)
class RunCoordinates:
    """Error coordinates along a recorded run (see ``coordinates_along_run``), arrays over N samples.

    Attributes
    ----------
    zeta : (N, 4).
    e_matrix, z, kappa : (N, 2, 2).
    kappa_det : (N,).
    """

    zeta: np.ndarray
    e_matrix: np.ndarray
    z: np.ndarray
    kappa: np.ndarray
    kappa_det: np.ndarray


def coordinates_along_run(layer: TrackingLayer, pose: np.ndarray, velocity: np.ndarray, wheel_rate: np.ndarray,
                          ref_position: np.ndarray, ref_velocity: np.ndarray, reset: bool = True) -> RunCoordinates:
    """Apply ``layer.update`` to each sample of a recorded run (arrays with a leading axis N).

    ``layer`` keeps the look-ahead, lambda and singularity handling of the controller being
    analysed (its counter and fault are reset first, unless ``reset`` is False to go on from the
    samples before, and left as the run leaves them).
    """
    pose, velocity, wheel_rate, ref_position, ref_velocity = (
        np.asarray(a, dtype=float) for a in (pose, velocity, wheel_rate, ref_position, ref_velocity))
    n = pose.shape[0]
    for name, arr, width in (("pose", pose, 3), ("velocity", velocity, 3), ("wheel_rate", wheel_rate, 2),
                             ("ref_position", ref_position, 2), ("ref_velocity", ref_velocity, 2)):
        if arr.shape != (n, width):
            raise ValueError(f"{name}: expected shape ({n}, {width}), got {arr.shape}")
    if reset:
        layer.reset()
    rows = _coordinates_over_rows(layer, pose, velocity, wheel_rate, ref_position, ref_velocity)
    if rows is not None:
        return rows
    zeta, e_matrix = np.empty((n, 4)), np.empty((n, 2, 2))
    z, kappa, det = np.empty((n, 2, 2)), np.empty((n, 2, 2)), np.empty(n)
    for k in range(n):
        layer.update(pose[k], velocity[k], wheel_rate[k], ref_position[k], ref_velocity[k])
        zeta[k] = layer.zeta
        e_matrix[k] = layer.e_matrix
        z[k] = layer.z
        kappa[k] = layer.kappa
        det[k] = layer.kappa_det
    return RunCoordinates(zeta, e_matrix, z, kappa, det)


def _coordinates_over_rows(layer: TrackingLayer, pose, velocity, wheel_rate, ref_position,
                           ref_velocity) -> RunCoordinates | None:
    """``coordinates_along_run`` with every sample a cell of one ``BatchTrackingLayer`` (the per-robot
    update's operations elementwise, the same bits), None where a sample needs the one before it: the
    only memory of ``update`` is the last regular inverse, which a near-singular sample reads under
    ``singularity="none"`` (then the caller goes sample by sample). ``layer`` is left as the samples
    leave it (its last update made again, the near-singular count of all of them)."""
    n = pose.shape[0]
    if n < 2:
        return None
    rows = BatchTrackingLayer([layer] * n)
    rows.update(pose, velocity, wheel_rate, ref_position, ref_velocity)
    if layer.singularity == "none" and np.count_nonzero(rows.singular):
        return None
    zeta, kappa, z, e_matrix = (rows.values[part].T.copy() for part in batch_values_layout())
    near = int(np.count_nonzero(rows.near_singular_steps))
    layer.update(pose[-1], velocity[-1], wheel_rate[-1], ref_position[-1], ref_velocity[-1])
    layer.near_singular_steps += near - int(layer.near_singular)
    return RunCoordinates(zeta, e_matrix.reshape(n, 2, 2), z.reshape(n, 2, 2), kappa.reshape(n, 2, 2),
                          rows.kappa_det.copy())


def lumped_disturbance_along_run(layer: TrackingLayer, time: np.ndarray, pose: np.ndarray, velocity: np.ndarray,
                                 wheel_rate: np.ndarray, ref_position: np.ndarray, ref_velocity: np.ndarray,
                                 torque: np.ndarray, reset: bool = True) -> np.ndarray:
    """The true lumped d of (14) along a recorded run, as the observer of a controller sees it.

    d is whatever closes (15) for the nominal E and Z the controller uses:
    ``d = zeta2' - E zeta2 + lambda E zeta1 - Z tau``, with zeta2' from finite differences of the
    recorded zeta2. This holds for any plant (slip, model mismatch, tau_d all land in d), which is
    why it differences zeta2 rather than evaluating (14) (``TrackingLayer.model_disturbance``
    evaluates (14) for the nominal no-slip plant).

    Parameters
    ----------
    layer : a TrackingLayer configured like the controller (model, L, lambda, singularity handling).
    time : (N,) sample times [s], strictly increasing.
    pose, velocity : (N, 3) sensed pose and velocity of M at each sample.
    wheel_rate : (N, 2).
    ref_position, ref_velocity : (N, 2) the reference sample given to the controller at each time.
    torque : (N, 2) torque applied from sample k to sample k+1.
    reset : reset ``layer`` first; False goes on from the samples before (a run taken in parts that
        overlap by a sample: the layer's only memory, the last regular inverse of kappa, is the same).

    Returns
    -------
    (N, 2) d at the interval midpoints ``(t_k + t_k+1)/2`` for k < N-1; the last row repeats the one before.
    """
    time = np.asarray(time, dtype=float)
    torque = np.asarray(torque, dtype=float)
    n = time.shape[0]
    if n < 2 or time.ndim != 1 or np.any(np.diff(time) <= 0.0):
        raise ValueError("time: expected a strictly increasing (N,) array with N >= 2")
    if torque.shape != (n, 2):
        raise ValueError(f"torque: expected shape ({n}, 2), got {torque.shape}")
    run = coordinates_along_run(layer, pose, velocity, wheel_rate, ref_position, ref_velocity, reset)
    lam = layer.lam
    # Forward difference over [t_k, t_k+1], where tau_k was held; the model terms are averaged over
    # the interval's two ends, so d is second-order accurate at the midpoint.
    zeta2_dot = np.diff(run.zeta[:, 2:], axis=0) / np.diff(time)[:, None]
    drift = np.einsum("nij,nj->ni", run.e_matrix, run.zeta[:, 2:] - lam * run.zeta[:, :2])
    drift_mid = 0.5 * (drift[1:] + drift[:-1])
    z_mid = 0.5 * (run.z[1:] + run.z[:-1])
    d = np.empty((n, 2))
    d[:-1] = zeta2_dot - drift_mid - np.einsum("nij,nj->ni", z_mid, torque[:-1])
    d[-1] = d[-2]
    return d
