"""The WMR controllers over a leading cell axis (the batch protocol of ``controllers.batch``).

Vectorised here, cell i bit for bit its per-robot controller (tests/test_batch_controllers.py):

* ``BatchTrackingLayer``: ``controllers.wmr.tracking.TrackingLayer.update`` (eqs 5-16) on (k, N) blocks;
* ``FrozenIrlDoBatch``: IRL+DO with frozen weights (the "reference" controller, and ``irl_do`` with
  ``learning: false``): the tracking layer, the observer (32)-(33) in its selection form, the
  frozen actor (30) and the torque scaling;
* ``LearningIrlDoBatch``: IRL+DO learning, the gradient law (29) in every form or the off-policy
  least-squares critic with policy or value iteration (every preset that learns), on ``controllers.batch_irl``;
* ``KanayamaBatch``: ``controllers.wmr.kanayama.KanayamaController``.

Each is built from N configured per-robot controllers (``batch_of``), which stay the one place
where settings are checked and random draws made: ``reset(seeds)`` resets them and copies what
their reset drew. Plug-ins (and the library's options no scenario builds: ``batch_learner_problem``)
run through ``controllers.batch.PerCellBatch``.

Bit for bit: the per-robot code computes on Python floats, and numpy's elementwise +, -, *, /
round as they do; the expressions here keep the per-robot order of operations, with the entries
that share an operation as the rows of one block. numpy's sin, cos, atan2 and sqrt gave math's
results on every one of 6e5 arguments here (no SIMD libm in this numpy build; with one, e.g. SVML
on AVX-512, they may differ by an ulp: the tests would say so). The per-robot observer's BLAS
products (G_u u over its (previous | current) block) are the same BLAS calls here, once per cell
through a stacked ``np.matmul``. Nothing reduces over the cell axis.

With the extra ``[jit]`` the per-step arithmetic of the tracking layer, the observer (around that
``np.matmul``, kept), the frozen actor, the torque and Kanayama runs in the compiled kernels of
``controllers.wmr.batch_kernels``, chosen at construction (``controllers.compiled``): the same
expressions per cell, the same bits; the numpy code below is the path without them.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from controllers import compiled
from controllers.basis import QuadraticBasis
from controllers.batch_irl import BatchLeastSquaresLearner, batch_learner, batch_learner_problem, learner_batch_key
from controllers.batch import (BatchKey, BatchReference, BatchSensed, CellEnds, PerCellBatch, per_cell_batch_key,
                               scaled_to_limit_batch)
from controllers.interface import Controller
from controllers.wmr import batch_kernels
from controllers.wmr.irl_do import IrlDoController
from controllers.wmr.kanayama import KanayamaController
from controllers.wmr.tracking import TrackingLayer

# rows of BatchTrackingLayer.values: zeta, e, e', xi1, kappa, kappa^-1, Z, T = kappa M^-1 J, Z^-1, E
# (2x2 matrices row by row), then c, s, nu, w and g = -c_B w (what model_disturbance_of reads)
_ZETA, _E, _ED, _XI, _K, _KI, _Z, _T, _ZI, _EM = 0, 4, 6, 8, 10, 14, 18, 22, 26, 30
_C, _S, _NU, _W, _G = 34, 35, 36, 38, 39
_ROWS = 40
# a 2x2 product X = A B, entries (row by row) as rows of (4, N) blocks: X = A[_LEFT] B[_RIGHT_LEFT] +
# A[_RIGHT] B[_RIGHT_RIGHT], i.e. x_ij = a_i1 b_1j + a_i2 b_2j, the per-robot layer's order of terms;
# two products at once with the indices twice (the ``2`` forms)
_LEFT, _RIGHT = np.array([0, 0, 2, 2]), np.array([1, 1, 3, 3])
_RIGHT_LEFT, _RIGHT_RIGHT = np.array([0, 1, 0, 1]), np.array([2, 3, 2, 3])
_LEFT2, _RIGHT2 = np.tile(_LEFT, 2), np.tile(_RIGHT, 2)
_RIGHT_LEFT2, _RIGHT_RIGHT2 = np.tile(_RIGHT_LEFT, 2), np.tile(_RIGHT_RIGHT, 2)
# the inverse of a 2x2 matrix: (k22, -k12, -k21, k11) / det
_ADJUGATE = np.array([3, 1, 2, 0])
_ADJUGATE_SIGN = np.array([1.0, -1.0, -1.0, 1.0])[:, None]
_PLUS_MINUS = np.array([1.0, -1.0])[:, None]


def batch_values_layout() -> tuple[slice, slice, slice, slice]:
    """Rows of ``BatchTrackingLayer.values`` holding zeta, kappa, Z and E (entries row-major)."""
    return slice(_ZETA, _ZETA + 4), slice(_K, _K + 4), slice(_Z, _Z + 4), slice(_EM, _EM + 4)


def _per_cell(values) -> np.ndarray:
    return np.array([float(v) for v in values])


class BatchTrackingLayer:
    """``TrackingLayer.update`` for N cells; each cell keeps its own model, L, lambda and thresholds.

    Parameters
    ----------
    layers : the per-robot layers, one per cell, with equal ``singularity`` and ``velocity_source``.

    Attributes
    ----------
    values : (40, N): row q is quantity q of every cell (the per-robot ``values`` order, then c, s,
        nu (2), w, g = -c_B w and the four entries of kappa M^-1 J); zeta is rows 0-3, e rows 4-5.
    kappa_det : (N,) det kappa.
    near_singular_steps : (N,) int.
    singular : (N,) bool, cells whose plain inverse met the singular line (``singularity="none"``).
    """

    def __init__(self, layers: Sequence[TrackingLayer]):
        first = layers[0]
        for layer in layers:
            if (layer.singularity, layer.velocity_source) != (first.singularity, first.velocity_source):
                raise ValueError("layers: expected one singularity handling and velocity source for the batch")
        self.singularity, self.velocity_source = first.singularity, first.velocity_source
        n = self.size = len(layers)
        # One layer for every cell (a recorded run's samples as cells, coordinates_along_run): its
        # numbers filled, not gathered cell by cell; the same arrays either way.
        alike = all(layer is first for layer in layers)

        def per_cell(get) -> np.ndarray:
            return np.full(n, float(get(first))) if alike else _per_cell(get(layer) for layer in layers)

        def per_cell_entries(get) -> np.ndarray:
            return np.repeat(np.array(get(first), dtype=float)[:, None], n, axis=1) if alike else (
                np.array([get(layer) for layer in layers]).T)

        self._r = per_cell(lambda layer: layer.model.wheel_radius)
        self._b = per_cell(lambda layer: layer.model.half_track)
        self._look_ahead = per_cell(lambda layer: layer.look_ahead)
        self.lam = per_cell(lambda layer: layer.lam)
        self._threshold = per_cell(lambda layer: layer.det_threshold)
        self._damping = per_cell(lambda layer: layer.damping)
        self._neg_coriolis = per_cell(lambda layer: -layer.model.coriolis_coefficient)
        self._half_r = 0.5 * self._r
        self._half_r_over_b = 0.5 * self._r / self._b
        # M, M^-1 and M^-1 J entries per cell: (4, N), as the per-robot layer's tuples
        # M, M^-1 and M^-1 J entries per cell, gathered as the 2x2 products use them (_LEFT ...)
        m = per_cell_entries(lambda layer: layer._m)
        m_inv = per_cell_entries(lambda layer: layer._m_inv)
        m_inv_j = per_cell_entries(lambda layer: layer._m_inv_j)
        # [M^-1; M^-1 J] as the right factors of (Z | T) = kappa (M^-1 | M^-1 J)
        self._z_t_left = np.concatenate((m_inv[_RIGHT_LEFT], m_inv_j[_RIGHT_LEFT]))
        self._z_t_right = np.concatenate((m_inv[_RIGHT_RIGHT], m_inv_j[_RIGHT_RIGHT]))
        self._minus_plus_one = np.array([-1.0, 1.0])[:, None]
        # kappa's rows as (. 0.5) r, signs folded in: x 0.5 is exact (no argument here is subnormal), so
        # (x 0.5) r = x (0.5 r) and -((x 0.5) r) = x (-0.5 r), bit for bit
        self._half_r_plus_minus = np.array([self._half_r, -self._half_r])
        self._half_r_minus_plus = np.array([-self._half_r, self._half_r])
        self._rotation = np.zeros((2, 2, n))
        self._vectors = np.zeros((2, 3, n))
        # the gathered entries of kappa, kappa^-1 for the 2x2 products (``take`` into these), and the
        # left factors of (Z^-1 | T kappa^-1) = (M | T) kappa^-1: M's entries fixed, T's filled per update
        self._adjugate = np.zeros((4, n))
        self._gathered = np.zeros((4, 8, n))
        self._zi_e_left = np.concatenate((m[_LEFT], np.zeros((4, n))))
        self._zi_e_right = np.concatenate((m[_RIGHT], np.zeros((4, n))))
        self.values = np.zeros((_ROWS, n))
        # det kappa, then the last regular inverse (a singular cell keeps it): one block for the kernel
        self._inverse_state = np.zeros((5, n))
        self.kappa_det, self._inv = self._inverse_state[0], self._inverse_state[1:5]
        self.near_singular_steps = np.zeros(n, dtype=np.int64)
        self.singular = np.zeros(n, dtype=bool)
        # the numbers per cell in the rows of batch_kernels' tracking constants
        self._constants = np.concatenate((np.array([self._r, self._b, self._look_ahead, self.lam, self._threshold,
                                                    self._damping, self._neg_coriolis, self._half_r,
                                                    self._half_r_over_b]), m, m_inv, m_inv_j))
        self._kernel = compiled.chosen(batch_kernels.track)
        self._disturbance_kernel = compiled.chosen(batch_kernels.model_disturbance)
        self._flags = ((batch_kernels.POSE_MOTION if self.velocity_source != "wheels" else 0)
                       | (batch_kernels.PLAIN_INVERSE if self.singularity == "none" else 0))
        self.reset()

    def reset(self) -> None:
        """As ``TrackingLayer.reset`` for every cell."""
        self.near_singular_steps.fill(0)
        self.singular.fill(False)
        self._inv.fill(0.0)

    def update(self, pose: np.ndarray, velocity: np.ndarray, wheel_rate: np.ndarray, ref_position: np.ndarray,
               ref_velocity: np.ndarray) -> None:
        """``TrackingLayer.update`` on (N, .) rows; the results go to ``values`` (see the class).

        The same products and sums per cell as the per-robot layer's, grouped into (k, N) blocks so
        that one numpy call does the entries that share an operation (the 2x2 products as two). A
        cell's division by zero or overflow is its own NaN or infinity, without a warning.
        """
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            self.update_unchecked(pose, velocity, wheel_rate, ref_position, ref_velocity)

    def update_unchecked(self, pose: np.ndarray, velocity: np.ndarray, wheel_rate: np.ndarray,
                         ref_position: np.ndarray, ref_velocity: np.ndarray) -> None:
        """``update`` for a caller that has silenced numpy's floating-point warnings itself."""
        if self._kernel is not None:
            self._kernel(pose, velocity, wheel_rate, ref_position, ref_velocity, self._constants, self.values,
                         self._inverse_state, self.near_singular_steps, self.singular, self._flags)
            return
        v = self.values
        L, lam = self._look_ahead, self.lam
        rotation = self._rotation        # (2, 2, N): [[c, -s], [s, c]] as the factors of x and y
        c, s = np.cos(pose[:, 2], out=rotation[0, 0]), np.sin(pose[:, 2], out=rotation[1, 0])
        rotation[1, 1] = c
        np.negative(s, out=rotation[0, 1])
        # the vectors rotated into the robot frame: p_T - p_P, p_T' (and p_T' - p_P' from the pose's motion)
        vectors = self._vectors          # (2, 3, N): component, vector
        np.subtract(ref_position.T, pose[:, :2].T, out=vectors[:, 0])
        vectors[:, 0] -= L * rotation[:, 0]
        vectors[:, 1] = ref_velocity.T
        nu_r, nu_l = wheel_rate.T
        w = np.multiply(self._half_r_over_b, nu_r - nu_l, out=v[_W])
        pose_motion = self.velocity_source != "wheels"
        if pose_motion:
            lw = L * velocity[:, 2]
            np.subtract(ref_velocity.T, velocity[:, :2].T, out=vectors[:, 2])
            vectors[0, 2] += lw * s
            vectors[1, 2] -= lw * c
        x_terms = rotation[0][:, None] * vectors[0]     # c x, -s x of each vector
        y_terms = rotation[1][:, None] * vectors[1]     # s y, c y
        np.add(x_terms[0, :2], y_terms[0, :2], out=v[_E:_XI + 1:4])        # e1, xi1
        np.add(x_terms[1, :2], y_terms[1, :2], out=v[_E + 1:_XI + 2:4])    # e2, xi2
        e = v[_E:_E + 2]
        ed = v[_ED:_ED + 2]
        if pose_motion:
            # e' = w_m J e + R (p_T' - p_P'): (w_m e2 + c pdx) + s pdy, (-w_m e1 - s pdx) + c pdy
            np.multiply(velocity[:, 2], e[::-1], out=ed)
            np.negative(ed[1], out=ed[1])
            ed += x_terms[:, 2]
            ed += y_terms[:, 2]
        else:
            # eq (6) without slip: (w e2 - v) + xi1, -w (e1 + L) + xi2
            speed = self._half_r * (nu_r + nu_l)
            np.add(w * e[1] - speed, v[_XI], out=ed[0])
            np.add((-w) * (e[0] + L), v[_XI + 1], out=ed[1])
        v[_ZETA:_ZETA + 2] = e
        np.add(ed, lam * e, out=v[_ZETA + 2:_ZETA + 4])
        # kappa of (6) with the look-ahead: ((e2/b - 1) 0.5) r, (-(e2/b + 1) 0.5) r, then
        # ((-(e1 + L)) 0.5) r / b and its negation (the per-robot layer's expressions, signs folded in)
        kappa = v[_K:_K + 4]
        np.add(e[1] / self._b, self._minus_plus_one, out=kappa[0:2])
        kappa[0:2] *= self._half_r_plus_minus
        np.multiply(e[0] + L, self._half_r_minus_plus, out=kappa[2:4])
        kappa[2:4] /= self._b
        pairs = kappa[0:2] * kappa[3:1:-1]            # k11 k22, k12 k21
        det = np.subtract(pairs[0], pairs[1], out=self.kappa_det)
        near = np.abs(det) < self._threshold
        self.near_singular_steps += near
        inverse = v[_KI:_KI + 4]
        gathered = self._gathered
        adjugate = kappa.take(_ADJUGATE, axis=0, out=self._adjugate, mode="wrap")
        adjugate *= _ADJUGATE_SIGN
        np.divide(adjugate, det, out=inverse)
        if np.count_nonzero(near):
            self._near_inverse(near, kappa, det, inverse)
        if self.singularity == "none":
            self._inv[:] = inverse      # the last regular inverse, which a singular cell keeps
        # Z = kappa M^-1 and T = kappa M^-1 J in one product; then Z^-1 = M kappa^-1 and
        # E = g T kappa^-1 (g = -c_B w) in one: the per-robot layer's sums, term by term
        kappa_left = kappa.take(_LEFT2, axis=0, out=gathered[0], mode="wrap")
        kappa_right = kappa.take(_RIGHT2, axis=0, out=gathered[1], mode="wrap")
        z_t = np.multiply(kappa_left, self._z_t_left, out=v[_Z:_T + 4])
        z_t += kappa_right * self._z_t_right
        t = v[_T:_T + 4]
        left, right = self._zi_e_left, self._zi_e_right
        t.take(_LEFT, axis=0, out=left[4:], mode="wrap")
        t.take(_RIGHT, axis=0, out=right[4:], mode="wrap")
        inverse_left = inverse.take(_RIGHT_LEFT2, axis=0, out=gathered[2], mode="wrap")
        inverse_right = inverse.take(_RIGHT_RIGHT2, axis=0, out=gathered[3], mode="wrap")
        zi_e = np.multiply(left, inverse_left, out=v[_ZI:_EM + 4])
        zi_e += right * inverse_right
        g = np.multiply(self._neg_coriolis, w, out=v[_G])
        zi_e[4:] *= g
        v[_C:_S + 1] = rotation[:, 0]
        v[_NU:_NU + 2] = wheel_rate.T

    def _near_inverse(self, near: np.ndarray, kappa: np.ndarray, det: np.ndarray, inverse: np.ndarray) -> None:
        """The inverse of the near-singular cells: frozen at its last regular value (a fault) with
        ``singularity="none"``, else the damped kappa^T (kappa kappa^T + delta^2 I)^-1 of the per-robot layer."""
        if self.singularity == "none":
            self.singular |= near
            np.copyto(inverse, self._inv, where=near)
            return
        k11, k12, k21, k22 = kappa
        ratio = det / self._threshold
        delta2 = self._damping * (1.0 - ratio * ratio)
        a11 = (k11 * k11 + k12 * k12) + delta2
        a12 = k11 * k21 + k12 * k22
        a22 = (k21 * k21 + k22 * k22) + delta2
        det_a = a11 * a22 - a12 * a12
        b11, b12, b22 = a22 / det_a, -a12 / det_a, a11 / det_a
        damped = np.array([k11 * b11 + k21 * b12, k11 * b12 + k21 * b22, k12 * b11 + k22 * b12, k12 * b12 + k22 * b22])
        np.copyto(inverse, damped, where=near)

    def model_disturbance_of(self, ref_acceleration: np.ndarray) -> np.ndarray:
        """``TrackingLayer.model_disturbance_of(axt, ayt, 0, 0)`` for every cell: (2, N), its sums term by term.

        d = -Z tau_d - kappa M^-1 B nu + kappa' nu + xi1' + lambda e' - E e' with tau_d = 0 (kept, for its
        signed zeros), the two rows of each term in one call.
        """
        if self._disturbance_kernel is not None:
            d = np.empty((2, self.size))
            self._disturbance_kernel(self.values, self._constants, ref_acceleration, d)
            return d
        v = self.values
        axt, ayt = ref_acceleration.T
        ed, xi, w, g = v[_ED:_ED + 2], v[_XI:_XI + 2], v[_W], v[_G]
        nu_r, nu_l = v[_NU], v[_NU + 1]
        t, e_matrix = v[_T:_T + 4], v[_EM:_EM + 4]
        no_torque = v[_Z:_Z + 4] * 0.0
        d = np.add(no_torque[0::2], no_torque[1::2])
        np.negative(d, out=d)
        d += g * (t[0::2] * nu_r + t[1::2] * nu_l)                      # -kappa M^-1 B nu = g (kappa M^-1 J) nu
        d += ((ed[::-1] * _PLUS_MINUS) * self._half_r_over_b) * (nu_r - nu_l)   # kappa' nu: (e2', -e1') r/(2b) (nu_R - nu_L)
        # xi1' = w J xi1 + R(theta) p_T'': (w xi2 + c axt) + s ayt, (-w xi1 - s axt) + c ayt
        d += ((w * xi[::-1]) * _PLUS_MINUS + self._rotation[0] * axt) + self._rotation[1] * ayt
        d += self.lam * ed
        d -= e_matrix[0::2] * ed[0] + e_matrix[1::2] * ed[1]
        return d


class _IrlDoBatch(CellEnds):
    """What the IRL+DO batches share: the tracking layer, the observer and u_d, the torque, the ends.

    A subclass computes u_r (and the probe's row of the outputs) in ``_regulate``.
    """

    def __init__(self, controllers: Sequence[IrlDoController]):
        keys = {batch_key(c) for c in controllers}
        if len(keys) != 1:
            raise ValueError(f"controllers: expected IRL+DO controllers of one batch key "
                             f"(controllers.wmr.batch.batch_key), got {len(keys)} different ones")
        self.cells = list(controllers)
        first = self.cells[0]
        n = len(self.cells)
        self._start_cells(n)
        self.name = first.name
        self.signal_sizes = dict(first.signal_sizes)
        self.tracking_offset = _per_cell(c.tracking_offset for c in self.cells)
        self.layer = BatchTrackingLayer([c.layer for c in self.cells])
        self._torque_limit = _per_cell(c.settings.torque_limit for c in self.cells)
        self._observer = first.observer is not None
        self._known_terms = first._known_terms
        self._compensation_only = self._observer and first.observer.observer_input == "compensation_only"
        # the observer's gains, eta, the carried G_d d_hat + F / 2 and the estimate without the known
        # terms: rows of one block (batch_kernels' observer state)
        self._observer_state = np.zeros((batch_kernels.OBSERVER_ROWS, n))
        self._observer_gain, self._eta = self._observer_state[0:2], self._observer_state[2:4]
        self._carried, self._estimate_rows = self._observer_state[4:6], self._observer_state[6:8]
        if self._observer:
            # rho = l [0 I] zeta: the observer's row gains l P[i, r_i] on the rows it picks (2, 3)
            self._observer_gain[:] = np.array([c.observer._row_gains for c in self.cells]).T   # (2, N)
        self._n_terms = first.basis.n_terms
        # the observer's G_u at the previous and the current state, per cell, as its (previous |
        # current) block: products of the same BLAS calls as the per-robot observer
        self._input_pair = np.zeros((n, 8, 2))
        self._products = np.zeros((n, 8, 1))
        self._held = np.zeros((n, 2, 1))
        self._estimate = np.zeros((n, 2, 1))
        self._compensation = np.zeros((n, 2, 1))
        self._beta = np.zeros((n, 2, 2))
        self._ud_terms = np.zeros((2, 2, n))
        self._observer_kernels = (compiled.chosen(batch_kernels.observer_inputs),
                                  compiled.chosen(batch_kernels.observer_update))
        self._torque_kernel = compiled.chosen(batch_kernels.irl_do_torque)
        self._finite = np.zeros(n, dtype=bool)
        # d_hat, u_r, u_d, probe, torque: the per-robot ``_outputs``, one row each entry (10, N)
        self._outputs = np.zeros((10, n))
        self.torque = np.zeros((n, 2))
        self._peak, self._scale, self._saturated = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)

    def reset(self, seeds: Sequence[int]) -> None:
        """Each cell's ``IrlDoController.reset(seeds[i])`` (its draws), then the batch's state from it."""
        seeds = list(seeds)
        if len(seeds) != self.size:
            raise ValueError(f"seeds: expected {self.size} seeds, got {len(seeds)}")
        halves = set()
        for controller, seed in zip(self.cells, seeds):
            controller.reset(int(seed))
            if self._observer:
                halves.add(controller.observer._input_half)
        if len(halves) > 1:
            raise ValueError("controllers: their observers were stepped differently before (expected "
                             "controllers fresh from their factory)")
        self._half = halves.pop() if halves else 0
        self.layer.reset()
        self._started = False
        self._t_prev: float | None = None
        self._outputs.fill(0.0)
        self._compensation.fill(0.0)
        self.torque.fill(0.0)
        self._restart_cells()

    def __call__(self, t: float, sensed: BatchSensed, reference: BatchReference) -> np.ndarray:
        """(N, 2) torques; ``IrlDoController.__call__`` per cell."""
        layer, out = self.layer, self._outputs
        with np.errstate(all="ignore"):   # a cell's NaN or overflow is its fault below, not a warning
            layer.update_unchecked(sensed.pose, sensed.velocity, sensed.wheel_rate, reference.position,
                                   reference.velocity)
            # a cell meeting the singular line returns at once alone: its other outputs keep the last call's
            before = out.copy() if np.count_nonzero(layer.singular) else None
            h = None if self._t_prev is None else t - self._t_prev
            if h is not None and not h > 0.0:
                raise ValueError(f"t = {t!r}: expected a time after the previous call ({self._t_prev!r})")
            v = layer.values
            if self._observer:
                if self._observer_kernels[0] is not None:
                    self._observe_compiled(v, sensed.applied_torque, reference.acceleration, h)
                else:
                    self._observe(v, sensed.applied_torque, reference.acceleration, h)
            ur = self._regulate(t, v, sensed.applied_torque, h)
            tau = out[8:10]
            if self._torque_kernel is not None:
                finite = self._finite
                self._torque_kernel(out, self._torque_limit, self._saturated, finite)
            else:
                np.add(ur, out[4:6], out=tau)
                finite = np.isfinite(tau)
                finite = finite[0] & finite[1]
                scaled_to_limit_batch(tau[0], tau[1], self._torque_limit, self._peak, self._scale,
                                      self._saturated)
        if np.count_nonzero(finite) < self.size or np.count_nonzero(layer.singular):
            self._end(~finite | layer.singular, finite, before)
        self.torque[:] = tau.T
        if self.retired:
            self.torque[~self.active] = 0.0
        self._t_prev = t
        return self.torque

    def _end(self, ended: np.ndarray, finite: np.ndarray, before: np.ndarray | None) -> None:
        """The cells that faulted this call: "singular" (the plain inverse) before "non_finite", as alone."""
        out = self._outputs
        for i in np.flatnonzero(ended & self.active).tolist():
            if self.layer.singular[i]:
                self._end_cell(i, "singular")
                out[:, i] = before[:, i]
            else:
                self._end_cell(i, "non_finite")
            out[8:10, i] = 0.0

    def _observe_compiled(self, v: np.ndarray, applied: np.ndarray, acceleration: np.ndarray,
                          h: float | None) -> None:
        """``_observe`` in two kernels around the BLAS product G_u u (``batch_kernels``)."""
        inputs, update = self._observer_kernels
        half = self._half = 1 - self._half
        inputs(v, applied, self._compensation, self._input_pair, self._held, half, self._started,
               self._compensation_only)
        if self._started:
            np.matmul(self._input_pair, self._held, out=self._products)
        update(v, self.layer._constants, acceleration, self._products, self._observer_state, self._outputs,
               self._estimate, self._beta, 0.0 if h is None else h, half, self._started, self._known_terms,
               self._compensation_only)
        self._started = True
        if self._compensation_only:
            np.matmul(self._beta, self._estimate, out=self._compensation)

    def _observe(self, v: np.ndarray, applied: np.ndarray, acceleration: np.ndarray, h: float | None) -> None:
        """The observer (32)-(33) on the rows [0 I] picks, as ``DisturbanceObserver._update_selected``:
        d_hat, the lumped estimate (the known terms added back), and u_d = -Z^-1 d_hat (37) into the
        outputs' rows."""
        zeta = v[_ZETA:_ZETA + 4]
        ed = zeta[2:4] - self.layer.lam * zeta[0:2]          # e' = zeta2 - lambda zeta1
        e_matrix = v[_EM:_EM + 4]
        drift = e_matrix[0::2] * ed[0]                       # F's rows 3, 4: E e' (+ the known terms of d)
        drift += e_matrix[1::2] * ed[1]
        if self._known_terms:
            known = self.layer.model_disturbance_of(acceleration)
            drift += known
        # G_u = [0; Z] into the block's other half, which becomes the current one
        half = self._half = 1 - self._half
        self._input_pair[:, 4 * half + 2:4 * half + 4] = v[_Z:_Z + 4].T.reshape(self.size, 2, 2)
        half_drift = 0.5 * drift
        gain, eta = self._observer_gain, self._eta
        # d_hat is the estimate, or with the known terms of d the estimate plus them
        d = self._outputs[0:2]
        estimate = self._estimate_rows if self._known_terms else d
        if self._started:
            self._held[:, :, 0] = self._compensation[:, :, 0] if self._compensation_only else applied
            products = np.matmul(self._input_pair, self._held, out=self._products)[:, :, 0].T
            before, now = (6, 2) if half == 0 else (2, 6)
            # eta' = -l P [G_d d_hat + F + G_u u], G_u u by the trapezoid over the step
            bracket = products[before:before + 2] + products[now:now + 2]
            bracket *= 0.5
            bracket += self._carried
            bracket += half_drift
            bracket *= gain
            bracket *= h
            eta -= bracket
            estimate = np.multiply(gain, zeta[2:4], out=estimate)
            estimate += eta
        else:
            # eta such that d_hat = 0 (the initial estimate) at the first state
            np.subtract(0.0, gain * zeta[2:4], out=eta)
            estimate.fill(0.0)
            self._started = True
        if self._compensation_only:
            self._estimate[:, :, 0] = estimate.T
            np.negative(v[_ZI:_ZI + 4].T.reshape(self.size, 2, 2), out=self._beta)
            np.matmul(self._beta, self._estimate, out=self._compensation)
        # G_d d_hat + F / 2 on the picked rows
        np.add(half_drift, estimate, out=self._carried)
        if self._known_terms:
            np.add(estimate, known, out=d)
        # u_d = -Z^-1 d_hat (37): -(zi11 d1 + zi12 d2), -(zi21 d1 + zi22 d2)
        terms = np.multiply(v[_ZI:_ZI + 4].reshape(2, 2, self.size), d, out=self._ud_terms)
        ud = np.add(terms[:, 0], terms[:, 1], out=self._outputs[4:6])
        np.negative(ud, out=ud)

    def write_signals(self, out: np.ndarray) -> None:
        """Each cell's ``IrlDoController.write_signals`` into its row of ``out`` (N, width)."""
        layer, k = self.layer, self._n_terms
        out[:, 0:6] = layer.values[0:6].T
        out[:, 6] = layer.kappa_det
        out[:, 7] = layer.near_singular_steps
        out[:, 8:8 + 2 * k] = self.weights
        i = 8 + 2 * k
        out[:, i] = self._bellman
        out[:, i + 1:i + 11] = self._outputs.T
        self._write_learning_signals(out[:, i + 11:])

    def _write_learning_signals(self, out: np.ndarray) -> None:
        """The signals after the per-robot controller's outputs (none when frozen)."""


class FrozenIrlDoBatch(_IrlDoBatch):
    """IRL+DO with frozen weights (``IrlDoController`` whose ``_fast_frozen`` path runs) for N cells.

    Parameters
    ----------
    controllers : per-robot ``IrlDoController`` s, one per cell, with equal ``frozen_batch_key``.
    """

    def __init__(self, controllers: Sequence[IrlDoController]):
        if frozen_batch_key(controllers[0]) is None:
            raise ValueError("controllers: expected IRL+DO controllers with frozen weights")
        super().__init__(controllers)
        n = self.size
        self.weights = np.zeros((n, 2 * self._n_terms))
        self._policy = np.zeros((2, 4, n))    # rows of P[2:] / R: g = P[2:] zeta / R
        self._bellman = math.nan
        self._actor_kernel = compiled.chosen(batch_kernels.frozen_actor)
        self.reset(range(n))

    def reset(self, seeds: Sequence[int]) -> None:
        """Each cell's ``IrlDoController.reset(seeds[i])``; its frozen policy and weights are copied."""
        super().reset(seeds)
        for i, controller in enumerate(self.cells):
            self._policy[:, :, i] = np.reshape(controller._frozen_policy, (2, 4))
            self.weights[i] = controller.learner.weights

    def _regulate(self, t: float, v: np.ndarray, applied: np.ndarray, h: float | None) -> np.ndarray:
        """The frozen actor (30): g = P[2:] zeta / R, u_r = -Z^T g, into the outputs' u_r rows."""
        if self._actor_kernel is not None:
            self._actor_kernel(v, self._policy, self._outputs)
            return self._outputs[2:4]
        zeta, z = v[_ZETA:_ZETA + 4], v[_Z:_Z + 4]
        terms = self._policy * zeta
        g = terms[:, 0] + terms[:, 1]
        g += terms[:, 2]
        g += terms[:, 3]
        ur = self._outputs[2:4]
        np.add(z[0:2] * g[0], z[2:4] * g[1], out=ur)
        np.negative(ur, out=ur)
        return ur


@compiled.kernel
def _learner_inputs_kernel(v, s0_inv, applied, outputs, behaviour_gains, state_scale, x, g, u_applied, ud_then,
                           behaviour, error):
    # behaviour, error: (0, 2), (0,) when the learner has no behaviour policy, no supervisor
    for i in range(x.shape[0]):
        s0 = s0_inv[i]
        for r in range(4):
            x[i, r] = v[_ZETA + r, i] * s0
        for a in range(2):
            for b in range(2):
                g[i, 2 + a, b] = v[_Z + 2 * a + b, i] * s0
            u_applied[i, a] = applied[i, a] - ud_then[i, a]
            ud_then[i, a] = outputs[4 + a, i]
        if behaviour.shape[0]:
            c1, c2 = behaviour_gains[0, i], behaviour_gains[1, i]
            gz0 = c1 * v[_ZETA, i] + c2 * v[_ZETA + 2, i]
            gz1 = c1 * v[_ZETA + 1, i] + c2 * v[_ZETA + 3, i]
            for r in range(2):
                behaviour[i, r] = -(v[_ZI + 2 * r, i] * gz0 + v[_ZI + 2 * r + 1, i] * gz1)
        if error.shape[0]:
            error[i] = state_scale[i] * np.hypot(x[i, 0], x[i, 1])   # numba's np.hypot is numpy's (libm)


class LearningIrlDoBatch(_IrlDoBatch):
    """IRL+DO learning for N cells, ``controllers.batch_irl`` underneath: the gradient law (29) in
    every form, or the off-policy least-squares critic (policy iteration; a behaviour input and the
    hand-over supervisor or not); any probe.

    A cell's per-robot controller (``cells[i]``) gets its learning state back when the cell retires
    (``hand_back``): its ``weight_set()`` and its learner's ``least_squares_fixed_point()`` are then
    those of its run alone (what ``wmr_mj.run.experiment`` concludes a run with).

    Parameters
    ----------
    controllers : per-robot ``IrlDoController`` s with equal ``batch_key`` whose learner
        ``controllers.batch_irl.batch_learner_problem`` accepts.
    """

    def __init__(self, controllers: Sequence[IrlDoController]):
        super().__init__(controllers)
        n, cells = self.size, self.cells
        settings = [c.settings for c in cells]
        self.learner = batch_learner([c.learner for c in cells])
        self._least_squares = isinstance(self.learner, BatchLeastSquaresLearner)
        self.weights = self.learner.weights
        self._state_scale = _per_cell(s.learner_state_scale for s in settings)
        self._scale_inverse = _per_cell(c._s0_inv for c in cells)
        self._learn_after = _per_cell(s.learn_after for s in settings)
        self._gains = np.array([c._gains for c in cells]).T.copy()         # (2, N) alpha1, alpha2 as configured
        self._behaviour_gains = np.array([(s.behaviour_position_gain, s.behaviour_velocity_gain)
                                          for s in settings]).T.copy()
        self._x = np.zeros((n, 4))
        self._input_matrix = np.zeros((n, 4, 2))
        self._ud_then = np.zeros((n, 2))
        self._u_applied = np.zeros((n, 2))
        self._behaviour = np.zeros((n if self.learner.behaviour else 0, 2))
        self._error = np.zeros(0 if self.learner.supervisor is None else n)
        self._inputs_kernel = compiled.chosen(_learner_inputs_kernel)
        self.reset(range(n))

    def reset(self, seeds: Sequence[int]) -> None:
        """Each cell's ``IrlDoController.reset(seeds[i])`` (W2(0) and the probe drawn from it), copied."""
        super().reset(seeds)
        self._learning_on = np.array([c._learning_on for c in self.cells])
        self.learner.reset()
        self._ud_then.fill(0.0)
        self._bellman = self.learner.bellman_residual
        self._handed_back = np.zeros(self.size, dtype=bool)
        self._singular_rows = None
        self._learning_width = sum(self.signal_sizes.values()) - (19 + 2 * self._n_terms)

    def hand_back(self, cells) -> None:
        """Write the learning state of ``cells`` (indices; those handed back before are skipped) into
        their per-robot controllers' learners (``controllers.batch_irl``'s ``hand_back``)."""
        fresh = [i for i in np.asarray(cells, dtype=np.int64).reshape(-1).tolist() if not self._handed_back[i]]
        self.learner.hand_back(fresh)
        self._handed_back[fresh] = True

    def retire(self, cells) -> None:
        """``CellEnds.retire``, the retired cells' learning state handed back (``hand_back``)."""
        super().retire(cells)
        self.hand_back(np.flatnonzero(~self.active))

    def _regulate(self, t: float, v: np.ndarray, applied: np.ndarray, h: float | None) -> np.ndarray:
        """u_r from the batched learner on zeta / s0 with G = [0; Z] / s0 (``IrlDoController.__call__``)."""
        learner = self.learner
        meeting = self.layer.singular & self.active
        self._singular_rows = None
        if np.count_nonzero(meeting):
            # alone, a cell meeting the singular line returns before its learner steps: its end state is
            # this one, handed back, and so are the learning signals of its last row (write_signals)
            ids = np.flatnonzero(meeting)
            self.hand_back(ids)
            learning = np.empty((self.size, self._learning_width))
            self._write_learning_signals(learning)
            self._singular_rows = (ids, self.weights[ids], self._bellman[ids], learning[ids])
        starting = ~self._learning_on & (t >= self._learn_after)
        if np.count_nonzero(starting):
            self._learning_on |= starting
            learner.critic_gain[starting], learner.actor_gain[starting] = self._gains[:, starting]
        x, g, u_applied, behaviour, error = self._learner_inputs(v, applied)
        command = learner.advance(x, g, None if h is None else u_applied, h, behaviour, error)
        ur = self._outputs[2:4]
        ur[:] = command.T
        self._outputs[6:8] = learner.probe_signal.T
        return ur

    def _learner_inputs(self, v: np.ndarray, applied: np.ndarray):
        """The learner's x = zeta / s0, G, the input that reached u_r over the last step, the behaviour
        input and the supervisor's error (None without either); the u_d of this step kept for the next."""
        learner = self.learner
        x, g = self._x, self._input_matrix
        behaviour = self._behaviour if learner.behaviour else None
        error = self._error if learner.supervisor is not None else None
        s0_inv = self._scale_inverse
        if self._inputs_kernel is not None:
            self._inputs_kernel(v, s0_inv, applied, self._outputs, self._behaviour_gains, self._state_scale, x, g,
                                self._u_applied, self._ud_then, self._behaviour, self._error)
            return x, g, self._u_applied, behaviour, error
        zeta = v[_ZETA:_ZETA + 4]
        np.multiply(zeta, s0_inv, out=x.T)
        g[:, 2:4] = (v[_Z:_Z + 4] * s0_inv).T.reshape(self.size, 2, 2)
        # what reached the u_r channel last step: the applied torque minus the u_d then
        u_applied = applied - self._ud_then
        self._ud_then[:] = self._outputs[4:6].T
        if behaviour is not None:
            # u_r = -Z^-1 (c1 zeta1 + c2 zeta2) through the layer's damped inverse
            c1, c2 = self._behaviour_gains
            gz = c1 * zeta[0:2] + c2 * zeta[2:4]
            zi = v[_ZI:_ZI + 4]
            behaviour = np.negative(zi[0::2] * gz[0] + zi[1::2] * gz[1]).T
        if error is not None:
            # |e| [m] from the learner's x (np.hypot: the per-robot math.hypot can differ in the last
            # bit; the error is only compared with the supervisor's bounds)
            error = self._state_scale * np.hypot(x[:, 0], x[:, 1])
        return x, g, u_applied, behaviour, error

    def write_signals(self, out: np.ndarray) -> None:
        """``_IrlDoBatch.write_signals``; a cell that met the singular line this step keeps the learning
        signals from before the learner's step, as it does alone."""
        super().write_signals(out)
        if self._singular_rows is not None:
            ids, weights, bellman, learning = self._singular_rows
            i = 8 + 2 * self._n_terms
            out[ids, 8:i], out[ids, i], out[ids, i + 11:] = weights, bellman, learning

    def _write_learning_signals(self, out: np.ndarray) -> None:
        """critic_conditioning, critic_gate, critic_evaluations, and with a supervisor mode,
        handover_time, fallback_count."""
        if self._least_squares:
            out[:, 0:5] = self.learner.least_squares_signals
        supervisor = self.learner.supervisor
        if supervisor is not None:
            out[:, 5], out[:, 6], out[:, 7] = supervisor.mode, supervisor.handover_time, supervisor.fallback_count


class KanayamaBatch(CellEnds):
    """``KanayamaController`` for N cells (gains, torque limit and model per cell).

    Parameters
    ----------
    controllers : per-robot ``KanayamaController`` s, one per cell.
    """

    name = "kanayama"

    def __init__(self, controllers: Sequence[KanayamaController]):
        self.cells = list(controllers)
        n = len(self.cells)
        self._start_cells(n)
        self.signal_sizes = dict(self.cells[0].signal_sizes)
        self.tracking_offset = np.zeros(n)
        models = [c.model for c in self.cells]
        self._r = _per_cell(m.wheel_radius for m in models)
        self._b = _per_cell(m.half_track for m in models)
        m = np.array([c._m for c in self.cells]).T
        self._m_left, self._m_right = m[0::2], m[1::2]     # (m11, m21) and (m12, m22): tau = M a + B nu
        self._b_plus_minus = np.array([self._b, -self._b])        # (b w_c) (-1) = (-b) w_c, bit for bit
        self._cos_sin = np.zeros((2, n))
        self._coriolis_rate = _per_cell(m.coriolis_coefficient * 0.5 * m.wheel_radius / m.half_track
                                        for m in models)
        self._k_x, self._k_y, self._k_theta, self._k_p, self._k_i = (
            _per_cell(getattr(c, name) for c in self.cells) for name in ("k_x", "k_y", "k_theta", "k_p", "k_i"))
        self._limit = _per_cell(c.torque_limit for c in self.cells)
        # e_x, e_y, e_theta, v_c, w_c, the wheel commands, the integrals, the torques (the per-robot
        # signals): the integrals and the torque of the last call are kept in their rows
        self._signals = np.zeros((11, n))
        self.torque = np.zeros((n, 2))
        self._peak, self._scale, self._saturated = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
        self._integral = self._signals[7:9]
        self._previous_command = np.zeros((2, n))
        self._previous_rate = np.zeros((2, n))
        self._last_torque = self._signals[9:11]
        self._heading_ref = np.zeros(n)
        self._kernel = compiled.chosen(batch_kernels.kanayama)
        # batch_kernels' Kanayama constants and history: the last command, wheel rates and heading
        self._constants = np.concatenate((np.array([self._r, self._b, self._coriolis_rate, self._k_x, self._k_y,
                                                    self._k_theta, self._k_p, self._k_i, self._limit]), m))
        self._history = np.zeros((5, n))
        self.reset(range(n))

    def reset(self, seeds: Sequence[int]) -> None:
        """Zero the integrators and the command history (Kanayama draws no random numbers)."""
        if len(list(seeds)) != self.size:
            raise ValueError(f"seeds: expected {self.size} seeds")
        self._started = False
        self._previous_time = 0.0
        self._saturated.fill(False)
        self._signals.fill(0.0)
        self.torque.fill(0.0)
        self._restart_cells()

    def __call__(self, t: float, sensed: BatchSensed, reference: BatchReference) -> np.ndarray:
        """(N, 2) torques; ``KanayamaController.__call__`` per cell."""
        if self._kernel is not None:
            self._kernel(sensed.pose, sensed.wheel_rate, sensed.applied_torque, reference.position,
                         reference.velocity, reference.acceleration, self._constants, self._signals, self._history,
                         self._saturated, self.torque, float(t), self._previous_time, self._started)
            self._previous_time = float(t)
            self._started = True
            if self.retired:
                self.torque[~self.active] = 0.0
            return self.torque
        with np.errstate(all="ignore"):
            return self._torques(t, sensed, reference)

    def _torques(self, t: float, sensed: BatchSensed, reference: BatchReference) -> np.ndarray:
        """The per-robot arithmetic per cell, the right and left (or x and y) entries as the rows of (2, N) blocks."""
        sig = self._signals
        velocity, acceleration = reference.velocity.T, reference.acceleration.T
        th = sensed.pose[:, 2]
        squares = velocity * velocity
        speed2 = squares[0] + squares[1]
        v_r = np.sqrt(speed2)
        moving = v_r > 1e-6
        # a reference at rest has no heading: keep the last one (the robot's at the start)
        held = self._heading_ref if self._started else th
        theta_r = np.arctan2(velocity[1], velocity[0])
        cross = velocity * acceleration[::-1]            # x' y'', y' x''
        w_r = (cross[0] - cross[1]) / speed2
        if np.count_nonzero(moving) < self.size:
            theta_r = np.where(moving, theta_r, held)
            w_r = np.where(moving, w_r, 0.0)
        self._heading_ref = theta_r
        cos_sin = self._cos_sin
        np.cos(th, out=cos_sin[0])
        np.sin(th, out=cos_sin[1])
        d = (reference.position - sensed.pose[:, :2]).T
        # e_x, e_y in the robot frame: c dx + s dy, and (-s dx) + c dy as c dy - s dx
        along = cos_sin * d
        np.add(along[0], along[1], out=sig[0])
        across = cos_sin * d[::-1]
        np.subtract(across[0], across[1], out=sig[1])
        error = sig[0:2]
        turn = theta_r - th
        eth = np.arctan2(np.sin(turn), np.cos(turn), out=sig[2])
        v_c = np.add(v_r * np.cos(eth), self._k_x * error[0], out=sig[3])
        w_c = np.add(w_r, v_r * (self._k_y * error[1] + self._k_theta * np.sin(eth)), out=sig[4])
        # eqs (2)-(3) inverted without slip: (v_c +- b w_c) / r
        command = np.add(v_c, self._b_plus_minus * w_c, out=sig[5:7])
        command /= self._r
        rate = sensed.wheel_rate.T
        integral = self._integral
        if not self._started or t <= self._previous_time:
            acc = 0.0
        else:
            h = t - self._previous_time
            acc = (command - self._previous_command) / h
            # integrate the rate error over the last period unless the last command was saturated
            steady = np.abs(sensed.applied_torque.T - self._last_torque) < 1e-9
            unchanged = steady[0] & steady[1]
            np.add(integral, h * (self._previous_command - self._previous_rate), out=integral,
                   where=unchanged & ~self._saturated)
        self._previous_command[:] = command
        self._previous_rate[:] = rate
        self._previous_time = t
        self._started = True
        a = (acc + self._k_p * (command - rate)) + self._k_i * integral
        # B(w) nu = c_B w [nu_l, -nu_r] with w from the measured wheel rates (eq 3)
        cw = self._coriolis_rate * (rate[0] - rate[1])
        tau = np.add(self._m_left * a[0], self._m_right * a[1], out=sig[9:11])
        tau += cw * (rate[::-1] * _PLUS_MINUS)
        scaled_to_limit_batch(tau[0], tau[1], self._limit, self._peak, self._scale, self._saturated)
        self.torque[:] = tau.T
        if self.retired:
            self.torque[~self.active] = 0.0
        return self.torque

    def write_signals(self, out: np.ndarray) -> None:
        """Each cell's ``KanayamaController.write_signals`` into its row of ``out``."""
        out[:, :11] = self._signals.T


def frozen_batch_key(controller: IrlDoController) -> BatchKey | None:
    """What frozen IRL+DO cells of one batch share (None if ``controller`` does not run frozen).

    The structure of the computation only: the name, the basis's terms, the singularity handling
    and velocity source of the tracking layer, and whether there is an observer, on which model
    and fed what. Every number (L, lambda, the thresholds, the gains, the weights, the torque limit,
    the nominal model) may differ per cell.
    """
    if not (controller._fast_frozen and isinstance(controller.basis, QuadraticBasis)):
        return None
    s = controller.settings
    observer = controller.observer is not None
    return ("irl_do_frozen", controller.name, controller.basis.labels, s.singularity, s.velocity_source, observer,
            s.observer_model if observer else None, s.observer_input if observer else None)


def learning_batch_key(controller: IrlDoController) -> BatchKey | None:
    """What learning IRL+DO cells of one batch share (None if the learner has no batched form).

    The structure: ``frozen_batch_key``'s (the layer and the observer), and the learner's
    (``controllers.batch_irl.learner_batch_key``: the basis, the window T, ``critic_law``,
    ``bellman_form``, ``actor_law``, the critic integrator, the probe correction, whether there is a
    probe (its modes and tones), a behaviour input and a supervisor (its number of windows)). Gains,
    R, Q, s0, the gate, the forgetting time, the probe's amplitudes, band and stop, the behaviour
    gains, the supervisor's thresholds, ``learn_after`` and every weight may differ per cell.
    """
    if controller._fast_frozen or batch_learner_problem(controller.learner) is not None:
        return None
    s = controller.settings
    observer = controller.observer is not None
    return ("irl_do_learning", controller.name, s.singularity, s.velocity_source, observer,
            s.observer_model if observer else None, s.observer_input if observer else None,
            learner_batch_key(controller.learner))


def batch_key(controller: Controller) -> BatchKey:
    """What every cell of a batch with ``controller`` must share: equal keys can share a batch.

    Kanayama: nothing but its type (every gain is per cell). IRL+DO: ``frozen_batch_key`` or
    ``learning_batch_key``. Any other controller (plug-ins, subclasses of the built-in ones, which
    may change what a call does) runs cell by cell (``PerCellBatch``) and needs the same name and
    signal layout (``per_cell_batch_key``).
    """
    if type(controller) is KanayamaController:
        return ("kanayama",)
    if type(controller) is IrlDoController:
        key = frozen_batch_key(controller)
        if key is not None:
            return key
        key = learning_batch_key(controller)
        if key is not None:
            return key
    return per_cell_batch_key(controller)


def batch_of(controllers: Sequence[Controller]):
    """The batch controller over ``controllers`` (one per cell, equal ``batch_key``): the vectorised
    form where there is one, else ``PerCellBatch``."""
    keys = {batch_key(c) for c in controllers}
    if len(keys) != 1:
        raise ValueError(f"controllers: expected one batch key for all cells, got {len(keys)} different ones "
                         "(group cells by controllers.wmr.batch.batch_key)")
    key = keys.pop()
    if key[0] == "kanayama":
        return KanayamaBatch(controllers)
    if key[0] == "irl_do_frozen":
        return FrozenIrlDoBatch(controllers)
    if key[0] == "irl_do_learning":
        return LearningIrlDoBatch(controllers)
    return PerCellBatch(controllers)


def batch_factory(factory):
    """``contexts -> batch controller`` from a per-robot ``factory(context) -> Controller``: the per-robot
    factory resolves each cell's settings (weights files, presets) as it does alone."""
    def make(contexts):
        return batch_of([factory(context) for context in contexts])
    return make
