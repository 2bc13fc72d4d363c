"""The WMR controllers over a leading cell axis (the batch protocol of ``controllers.batch``).

Vectorised here, cell i bit for bit its per-robot controller (tests/test_batch_controllers.py):

* ``BatchTrackingLayer``: ``controllers.wmr.tracking.TrackingLayer.update`` (eqs 5-16) on (N,) arrays;
* ``FrozenIrlDoBatch``: IRL+DO with frozen weights (the "reference" controller, and ``irl_do`` with
  ``learning: false``): the tracking layer, the observer (32)-(33) in its selection form, the
  frozen actor (30) and the torque scaling;
* ``KanayamaBatch``: ``controllers.wmr.kanayama.KanayamaController``.

Each is built from N configured per-robot controllers (``batch_of``), which stay the one place
where settings are checked and random draws made: ``reset(seeds)`` resets them and copies what
their reset drew. Every other mode (learning) runs through ``controllers.batch.PerCellBatch``.

Bit for bit: the per-robot code computes on Python floats, and numpy's elementwise +, -, *, /
round as they do; the expressions here keep the per-robot order of operations. numpy's sin, cos,
atan2 and sqrt gave math's results on every one of 6e5 arguments here (no SIMD libm in this numpy
build; with one, e.g. SVML on AVX-512, they may differ by an ulp: the test says which). The
per-robot observer's BLAS products (G_u u over its (previous | current) block) are the same BLAS
calls here, once per cell through a stacked ``np.matmul``. Nothing reduces over the cell axis.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from controllers.basis import QuadraticBasis
from controllers.batch import BatchKey, BatchReference, BatchSensed, PerCellBatch, per_cell_batch_key, \
    scaled_to_limit_batch
from controllers.interface import Controller
from controllers.wmr.irl_do import IrlDoController
from controllers.wmr.kanayama import KanayamaController
from controllers.wmr.tracking import TrackingLayer

# rows of BatchTrackingLayer.values: the per-robot layer's 30 values (zeta, e, e', xi1, kappa,
# kappa^-1, Z, Z^-1, E), then what model_disturbance_of reads from its ``_last``
_ZETA, _E, _ED, _XI, _K, _KI, _Z, _ZI, _EM = 0, 4, 6, 8, 10, 14, 18, 22, 26
_C, _S, _NU, _W, _G, _T = 30, 31, 32, 34, 35, 36
_ROWS = 40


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
        models = [layer.model for layer in layers]
        self._r = _per_cell(m.wheel_radius for m in models)
        self._b = _per_cell(m.half_track for m in models)
        self._look_ahead = _per_cell(layer.look_ahead for layer in layers)
        self.lam = _per_cell(layer.lam for layer in layers)
        self._threshold = _per_cell(layer.det_threshold for layer in layers)
        self._damping = _per_cell(layer.damping for layer in layers)
        self._neg_coriolis = _per_cell(-m.coriolis_coefficient for m in models)
        self._half_r = 0.5 * self._r
        self._half_r_over_b = 0.5 * self._r / self._b
        # M, M^-1 and M^-1 J entries per cell: (4, N), as the per-robot layer's tuples
        self._m = np.array([layer._m for layer in layers]).T.copy()
        self._m_inv = np.array([layer._m_inv for layer in layers]).T.copy()
        self._m_inv_j = np.array([layer._m_inv_j for layer in layers]).T.copy()
        self.values = np.zeros((_ROWS, n))
        self.kappa_det = np.zeros(n)
        self.near_singular_steps = np.zeros(n, dtype=np.int64)
        self.singular = np.zeros(n, dtype=bool)
        self._inv = np.zeros((4, n))
        self.reset()

    def reset(self) -> None:
        """As ``TrackingLayer.reset`` for every cell."""
        self.near_singular_steps.fill(0)
        self.singular.fill(False)
        self._inv.fill(0.0)

    def update(self, pose: np.ndarray, velocity: np.ndarray, wheel_rate: np.ndarray, ref_position: np.ndarray,
               ref_velocity: np.ndarray) -> None:
        """``TrackingLayer.update`` on (N, .) rows; the results go to ``values`` (see the class)."""
        v = self.values
        x, y, th = pose.T
        nu_r, nu_l = wheel_rate.T
        xt, yt = ref_position.T
        vxt, vyt = ref_velocity.T
        r, b, L, lam = self._r, self._b, self._look_ahead, self.lam
        c, s = np.cos(th, out=v[_C]), np.sin(th, out=v[_S])
        dx = (xt - x) - L * c
        dy = (yt - y) - L * s
        e1 = c * dx + s * dy
        e2 = (-s) * dx + c * dy
        xi1 = c * vxt + s * vyt
        xi2 = (-s) * vxt + c * vyt
        speed = self._half_r * (nu_r + nu_l)
        w = self._half_r_over_b * (nu_r - nu_l)
        if self.velocity_source == "wheels":
            ed1 = (w * e2 - speed) + xi1
            ed2 = (-w) * (e1 + L) + xi2
        else:
            xd, yd, wm = velocity.T
            lw = L * wm
            pdx = (vxt - xd) + lw * s
            pdy = (vyt - yd) - lw * c
            ed1 = (wm * e2 + c * pdx) + s * pdy
            ed2 = ((-wm) * e1 - s * pdx) + c * pdy
        k11 = ((e2 / b - 1.0) * 0.5) * r
        k12 = ((-(e2 / b + 1.0)) * 0.5) * r
        k21 = (((-(e1 + L)) * 0.5) * r) / b
        k22 = -k21
        det = k11 * k22 - k12 * k21
        near = np.abs(det) < self._threshold
        self.near_singular_steps += near
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inv = [k22 / det, -k12 / det, -k21 / det, k11 / det]
            if near.any():
                if self.singularity == "none":
                    # the plain inverse is unusable there: the cell faults, its last regular inverse stays
                    self.singular |= near
                    for q in range(4):
                        inv[q] = np.where(near, self._inv[q], inv[q])
                else:
                    ratio = det / self._threshold
                    delta2 = self._damping * (1.0 - ratio * ratio)
                    a11 = (k11 * k11 + k12 * k12) + delta2
                    a12 = k11 * k21 + k12 * k22
                    a22 = (k21 * k21 + k22 * k22) + delta2
                    det_a = a11 * a22 - a12 * a12
                    b11, b12, b22 = a22 / det_a, -a12 / det_a, a11 / det_a
                    damped = (k11 * b11 + k21 * b12, k11 * b12 + k21 * b22, k12 * b11 + k22 * b12,
                              k12 * b12 + k22 * b22)
                    for q in range(4):
                        inv[q] = np.where(near, damped[q], inv[q])
        i11, i12, i21, i22 = inv
        self._inv[:] = inv
        mi11, mi12, mi21, mi22 = self._m_inv
        m11, m12, m21, m22 = self._m
        j11, j12, j21, j22 = self._m_inv_j
        g = np.multiply(self._neg_coriolis, w, out=v[_G])
        t11 = np.add(k11 * j11, k12 * j21, out=v[_T])
        t12 = np.add(k11 * j12, k12 * j22, out=v[_T + 1])
        t21 = np.add(k21 * j11, k22 * j21, out=v[_T + 2])
        t22 = np.add(k21 * j12, k22 * j22, out=v[_T + 3])
        rows = (e1, e2, ed1 + lam * e1, ed2 + lam * e2, e1, e2, ed1, ed2, xi1, xi2,
                k11, k12, k21, k22, i11, i12, i21, i22,
                k11 * mi11 + k12 * mi21, k11 * mi12 + k12 * mi22, k21 * mi11 + k22 * mi21, k21 * mi12 + k22 * mi22,
                m11 * i11 + m12 * i21, m11 * i12 + m12 * i22, m21 * i11 + m22 * i21, m21 * i12 + m22 * i22,
                g * (t11 * i11 + t12 * i21), g * (t11 * i12 + t12 * i22), g * (t21 * i11 + t22 * i21),
                g * (t21 * i12 + t22 * i22))
        for q, row in enumerate(rows):
            v[q] = row
        v[_NU] = nu_r
        v[_NU + 1] = nu_l
        v[_W] = w
        self.kappa_det[:] = det

    def model_disturbance_of(self, ref_acceleration: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``TrackingLayer.model_disturbance_of(axt, ayt, 0, 0)`` for every cell: (d1, d2), each (N,)."""
        v = self.values
        axt, ayt = ref_acceleration.T
        c, s, ed1, ed2, xi1, xi2, w, g = v[_C], v[_S], v[_ED], v[_ED + 1], v[_XI], v[_XI + 1], v[_W], v[_G]
        nu_r, nu_l = v[_NU], v[_NU + 1]
        t11, t12, t21, t22 = v[_T:_T + 4]
        z11, z12, z21, z22 = v[_Z:_Z + 4]
        e11, e12, e21, e22 = v[_EM:_EM + 4]
        lam = self.lam
        spin = nu_r - nu_l
        kd_nu1 = (ed2 * self._half_r_over_b) * spin
        kd_nu2 = ((-ed1) * self._half_r_over_b) * spin
        xid1 = (w * xi2 + c * axt) + s * ayt
        xid2 = ((-w) * xi1 - s * axt) + c * ayt
        # tau_d = 0, kept as the per-robot form has it (its signed zeros)
        d1 = ((((-(z11 * 0.0 + z12 * 0.0)) + g * (t11 * nu_r + t12 * nu_l)) + kd_nu1 + xid1) + lam * ed1
              - (e11 * ed1 + e12 * ed2))
        d2 = ((((-(z21 * 0.0 + z22 * 0.0)) + g * (t21 * nu_r + t22 * nu_l)) + kd_nu2 + xid2) + lam * ed2
              - (e21 * ed1 + e22 * ed2))
        return d1, d2


class FrozenIrlDoBatch:
    """IRL+DO with frozen weights (``IrlDoController`` whose ``_fast_frozen`` path runs) for N cells.

    Parameters
    ----------
    controllers : per-robot ``IrlDoController`` s, one per cell, with equal ``frozen_batch_key``.
    """

    def __init__(self, controllers: Sequence[IrlDoController]):
        keys = {frozen_batch_key(c) for c in controllers}
        if len(keys) != 1 or None in keys:
            raise ValueError("controllers: expected frozen IRL+DO controllers of one batch key "
                             f"(controllers.wmr.batch.frozen_batch_key), got {sorted(map(str, keys))}")
        self.cells = list(controllers)
        first = self.cells[0]
        n = self.size = len(self.cells)
        self.name = first.name
        self.signal_sizes = dict(first.signal_sizes)
        self.tracking_offset = _per_cell(c.tracking_offset for c in self.cells)
        self.layer = BatchTrackingLayer([c.layer for c in self.cells])
        self._torque_limit = _per_cell(c.settings.torque_limit for c in self.cells)
        self._observer = first.observer is not None
        self._known_terms = first._known_terms
        self._compensation_only = self._observer and first.observer.observer_input == "compensation_only"
        if self._observer:
            # rho = l [0 I] zeta: the observer's row gains l P[i, r_i] on the rows it picks (2, 3)
            self._observer_gain = np.array([c.observer._row_gains for c in self.cells]).T.copy()   # (2, N)
        k = first.basis.n_terms
        self._n_terms = k
        self.weights = np.zeros((n, 2 * k))
        self._policy = np.zeros((8, n))
        # the observer's G_u at the previous and the current state, per cell, as its (previous |
        # current) block: products of the same BLAS calls as the per-robot observer
        self._input_pair = np.zeros((n, 8, 2))
        self._products = np.zeros((n, 8, 1))
        self._held = np.zeros((n, 2, 1))
        self._eta = np.zeros((2, n))
        self._estimate = np.zeros((n, 2, 1))
        self._compensation = np.zeros((n, 2, 1))
        self._beta = np.zeros((n, 2, 2))
        self._carried = np.zeros((2, n))
        # d_hat, u_r, u_d, probe, torque per cell, as the per-robot ``_outputs`` rows
        self._outputs = np.zeros((n, 10))
        self.torque = np.zeros((n, 2))
        self._peak, self._scale, self._saturated = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
        self.active = np.ones(n, dtype=bool)
        self.faults: list[str | None] = [None] * n
        self.errors: list[BaseException | None] = [None] * n
        self.reset(range(n))

    def reset(self, seeds: Sequence[int]) -> None:
        """Each cell's ``IrlDoController.reset(seeds[i])``; its frozen policy and weights are copied."""
        seeds = list(seeds)
        if len(seeds) != self.size:
            raise ValueError(f"seeds: expected {self.size} seeds, got {len(seeds)}")
        halves = set()
        for i, (controller, seed) in enumerate(zip(self.cells, seeds)):
            controller.reset(int(seed))
            self._policy[:, i] = controller._frozen_policy
            self.weights[i] = controller.learner.weights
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
        self.active[:] = True
        self.faults[:] = [None] * self.size
        self.errors[:] = [None] * self.size

    def retire(self, cells) -> None:
        """Stop reporting ``cells``: their torque stays zero (they are still computed, masked)."""
        self.active[cells] = False

    def __call__(self, t: float, sensed: BatchSensed, reference: BatchReference) -> np.ndarray:
        """(N, 2) torques; ``IrlDoController.__call__`` per cell."""
        layer = self.layer
        with np.errstate(all="ignore"):   # a cell's NaN or overflow is its fault below, not a warning
            layer.update(sensed.pose, sensed.velocity, sensed.wheel_rate, reference.position, reference.velocity)
            # a cell meeting the singular line returns at once alone: its other outputs keep the last call's
            before = self._outputs.copy() if (layer.singular & self.active).any() else None
            h = None if self._t_prev is None else t - self._t_prev
            if h is not None and not h > 0.0:
                raise ValueError(f"t = {t!r}: expected a time after the previous call ({self._t_prev!r})")
            v = layer.values
            z1, z2, z3, z4 = v[_ZETA:_ZETA + 4]
            z11, z12, z21, z22 = v[_Z:_Z + 4]
            zi11, zi12, zi21, zi22 = v[_ZI:_ZI + 4]
            out = self._outputs
            if self._observer:
                d1, d2 = self._observe(v, sensed.applied_torque, reference.acceleration, h)
                ud_r = -(zi11 * d1 + zi12 * d2)
                ud_l = -(zi21 * d1 + zi22 * d2)
                out[:, 0], out[:, 1], out[:, 4], out[:, 5] = d1, d2, ud_r, ud_l
            p = self._policy
            g1 = ((p[0] * z1 + p[1] * z2) + p[2] * z3) + p[3] * z4
            g2 = ((p[4] * z1 + p[5] * z2) + p[6] * z3) + p[7] * z4
            ur_r = out[:, 2]
            ur_l = out[:, 3]
            np.negative(z11 * g1 + z21 * g2, out=ur_r)
            np.negative(z12 * g1 + z22 * g2, out=ur_l)
            tau_r, tau_l = out[:, 8], out[:, 9]
            np.add(ur_r, out[:, 4], out=tau_r)
            np.add(ur_l, out[:, 5], out=tau_l)
            finite = np.isfinite(tau_r) & np.isfinite(tau_l)
            scaled_to_limit_batch(tau_r, tau_l, self._torque_limit, self._peak, self._scale, self._saturated)
        ended = ~finite | layer.singular
        if ended.any():
            self._end(ended, finite, before)
        self.torque[:] = out[:, 8:10]
        self.torque[~self.active] = 0.0
        self._t_prev = t
        return self.torque

    def _end(self, ended: np.ndarray, finite: np.ndarray, before: np.ndarray | None) -> None:
        """The cells that faulted this call: "singular" (the plain inverse) before "non_finite", as alone."""
        out = self._outputs
        for i in np.flatnonzero(ended & self.active).tolist():
            if self.layer.singular[i]:
                self.faults[i] = "singular"
                out[i] = before[i]
                out[i, 8:10] = 0.0
            elif not finite[i]:
                self.faults[i] = "non_finite"
                out[i, 8:10] = 0.0
            self.active[i] = False

    def _observe(self, v: np.ndarray, applied: np.ndarray, acceleration: np.ndarray, h: float | None):
        """The observer (32)-(33) on the rows [0 I] picks, as ``DisturbanceObserver._update_selected``; returns
        d_hat (the lumped estimate, the known terms added back), each (N,)."""
        lam = self.layer.lam
        z1, z2, z3, z4 = v[_ZETA:_ZETA + 4]
        e11, e12, e21, e22 = v[_EM:_EM + 4]
        ed1, ed2 = z3 - lam * z1, z4 - lam * z2
        drift3, drift4 = e11 * ed1 + e12 * ed2, e21 * ed1 + e22 * ed2
        if self._known_terms:
            known1, known2 = self.layer.model_disturbance_of(acceleration)
            drift3, drift4 = drift3 + known1, drift4 + known2
        # G_u = [0; Z] into the block's other half, which becomes the current one
        half = self._half = 1 - self._half
        current = self._input_pair[:, 4 * half:4 * half + 4]
        current[:, 2, 0], current[:, 2, 1], current[:, 3, 0], current[:, 3, 1] = v[_Z:_Z + 4]
        gain = self._observer_gain
        if self._started:
            held = self._held
            held[:, :, 0] = self._compensation[:, :, 0] if self._compensation_only else applied
            products = np.matmul(self._input_pair, held, out=self._products)[:, :, 0].T
            before, now = (4, 0) if half == 0 else (0, 4)
            eta, carried = self._eta, self._carried
            for q, (row, drift) in enumerate(((2, drift3), (3, drift4))):
                bracket = ((products[before + row] + products[now + row]) * 0.5 + carried[q]) + 0.5 * drift
                eta[q] -= (gain[q] * bracket) * h
            estimate1, estimate2 = gain[0] * z3 + eta[0], gain[1] * z4 + eta[1]
        else:
            # eta such that d_hat = 0 (the initial estimate) at the first state
            self._eta[0], self._eta[1] = 0.0 - gain[0] * z3, 0.0 - gain[1] * z4
            estimate1, estimate2 = np.zeros(self.size), np.zeros(self.size)
            self._started = True
        self._estimate[:, 0, 0], self._estimate[:, 1, 0] = estimate1, estimate2
        if self._compensation_only:
            beta = self._beta
            beta[:, 0, 0], beta[:, 0, 1], beta[:, 1, 0], beta[:, 1, 1] = (-q for q in v[_ZI:_ZI + 4])
            np.matmul(beta, self._estimate, out=self._compensation)
        # G_d d_hat + F / 2 on the picked rows
        self._carried[0] = 0.5 * drift3 + estimate1
        self._carried[1] = 0.5 * drift4 + estimate2
        if self._known_terms:
            return estimate1 + known1, estimate2 + known2
        return estimate1, estimate2

    def write_signals(self, out: np.ndarray) -> None:
        """Each cell's ``IrlDoController.write_signals`` into its row of ``out`` (N, width)."""
        layer, k = self.layer, self._n_terms
        out[:, 0:6] = layer.values[0:6].T
        out[:, 6] = layer.kappa_det
        out[:, 7] = layer.near_singular_steps
        out[:, 8:8 + 2 * k] = self.weights
        i = 8 + 2 * k
        out[:, i] = math.nan
        out[:, i + 1:i + 11] = self._outputs


class KanayamaBatch:
    """``KanayamaController`` for N cells (gains, torque limit and model per cell).

    Parameters
    ----------
    controllers : per-robot ``KanayamaController`` s, one per cell.
    """

    name = "kanayama"

    def __init__(self, controllers: Sequence[KanayamaController]):
        self.cells = list(controllers)
        n = self.size = len(self.cells)
        self.signal_sizes = dict(self.cells[0].signal_sizes)
        self.tracking_offset = np.zeros(n)
        models = [c.model for c in self.cells]
        self._r = _per_cell(m.wheel_radius for m in models)
        self._b = _per_cell(m.half_track for m in models)
        self._m = np.array([c._m for c in self.cells]).T.copy()
        self._coriolis_rate = _per_cell(m.coriolis_coefficient * 0.5 * m.wheel_radius / m.half_track
                                        for m in models)
        self._k_x, self._k_y, self._k_theta, self._k_p, self._k_i = (
            _per_cell(getattr(c, name) for c in self.cells) for name in ("k_x", "k_y", "k_theta", "k_p", "k_i"))
        self._limit = _per_cell(c.torque_limit for c in self.cells)
        self._signals = np.zeros((11, n))
        self.torque = np.zeros((n, 2))
        self._peak, self._scale, self._saturated = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
        self._integral = np.zeros((2, n))
        self._previous_command = np.zeros((2, n))
        self._previous_rate = np.zeros((2, n))
        self._last_torque = np.zeros((2, n))
        self._heading_ref = np.zeros(n)
        self.active = np.ones(n, dtype=bool)
        self.faults: list[str | None] = [None] * n
        self.errors: list[BaseException | None] = [None] * n
        self.reset(range(n))

    def reset(self, seeds: Sequence[int]) -> None:
        """Zero the integrators and the command history (Kanayama draws no random numbers)."""
        if len(list(seeds)) != self.size:
            raise ValueError(f"seeds: expected {self.size} seeds")
        self._integral.fill(0.0)
        self._started = False
        self._previous_time = 0.0
        self._last_torque.fill(0.0)
        self._saturated.fill(False)
        self._signals.fill(0.0)
        self.torque.fill(0.0)
        self.active[:] = True
        self.faults[:] = [None] * self.size
        self.errors[:] = [None] * self.size

    def retire(self, cells) -> None:
        """Stop reporting ``cells``: their torque stays zero."""
        self.active[cells] = False

    def __call__(self, t: float, sensed: BatchSensed, reference: BatchReference) -> np.ndarray:
        """(N, 2) torques; ``KanayamaController.__call__`` per cell."""
        with np.errstate(all="ignore"):
            return self._torques(t, sensed, reference)

    def _torques(self, t: float, sensed: BatchSensed, reference: BatchReference) -> np.ndarray:
        r, b = self._r, self._b
        x, y, th = sensed.pose.T
        nu_r, nu_l = sensed.wheel_rate.T
        xt, yt = reference.position.T
        vxt, vyt = reference.velocity.T
        axt, ayt = reference.acceleration.T
        speed2 = vxt * vxt + vyt * vyt
        v_r = np.sqrt(speed2)
        moving = v_r > 1e-6
        # a reference at rest has no heading: keep the last one (the robot's at the start)
        held = self._heading_ref if self._started else th
        theta_r = np.where(moving, np.arctan2(vyt, vxt), held)
        w_r = np.where(moving, (vxt * ayt - vyt * axt) / speed2, 0.0)
        self._heading_ref = theta_r
        c, s = np.cos(th), np.sin(th)
        dx, dy = xt - x, yt - y
        sig = self._signals
        ex = np.add(c * dx, s * dy, out=sig[0])
        ey = np.add((-s) * dx, c * dy, out=sig[1])
        turn = theta_r - th
        eth = np.arctan2(np.sin(turn), np.cos(turn), out=sig[2])
        v_c = np.add(v_r * np.cos(eth), self._k_x * ex, out=sig[3])
        w_c = np.add(w_r, v_r * (self._k_y * ey + self._k_theta * np.sin(eth)), out=sig[4])
        bw = b * w_c
        nu_cr = np.divide(v_c + bw, r, out=sig[5])
        nu_cl = np.divide(v_c - bw, r, out=sig[6])
        integral = self._integral
        if not self._started or t <= self._previous_time:
            acc_r = acc_l = 0.0
        else:
            h = t - self._previous_time
            acc_r = (nu_cr - self._previous_command[0]) / h
            acc_l = (nu_cl - self._previous_command[1]) / h
            applied_r, applied_l = sensed.applied_torque.T
            # integrate the rate error over the last period unless the last command was saturated
            unsaturated = (~self._saturated & (np.abs(applied_r - self._last_torque[0]) < 1e-9)
                           & (np.abs(applied_l - self._last_torque[1]) < 1e-9))
            for q in range(2):
                np.add(integral[q], h * (self._previous_command[q] - self._previous_rate[q]), out=integral[q],
                       where=unsaturated)
        self._previous_command[0], self._previous_command[1] = nu_cr, nu_cl
        self._previous_rate[0], self._previous_rate[1] = nu_r, nu_l
        self._previous_time = t
        self._started = True
        a_r = (acc_r + self._k_p * (nu_cr - nu_r)) + self._k_i * integral[0]
        a_l = (acc_l + self._k_p * (nu_cl - nu_l)) + self._k_i * integral[1]
        m11, m12, m21, m22 = self._m
        # B(w) nu = c_B w [nu_l, -nu_r] with w from the measured wheel rates (eq 3)
        cw = self._coriolis_rate * (nu_r - nu_l)
        tau_r = np.add(m11 * a_r + m12 * a_l, cw * nu_l, out=sig[9])
        tau_l = np.subtract(m21 * a_r + m22 * a_l, cw * nu_r, out=sig[10])
        scaled_to_limit_batch(tau_r, tau_l, self._limit, self._peak, self._scale, self._saturated)
        self._last_torque[:] = sig[9:11]
        sig[7:9] = integral
        self.torque[:] = sig[9:11].T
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


def batch_key(controller: Controller) -> BatchKey:
    """What every cell of a batch with ``controller`` must share: equal keys can share a batch.

    Kanayama: nothing but its type (every gain is per cell). Frozen IRL+DO: ``frozen_batch_key``.
    Any other controller (learning IRL+DO, plug-ins) runs cell by cell (``PerCellBatch``) and
    needs the same name and signal layout (``per_cell_batch_key``).
    """
    if isinstance(controller, KanayamaController):
        return ("kanayama",)
    if isinstance(controller, IrlDoController):
        key = frozen_batch_key(controller)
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
    return PerCellBatch(controllers)


def batch_factory(factory):
    """``contexts -> batch controller`` from a per-robot ``factory(context) -> Controller``: the per-robot
    factory resolves each cell's settings (weights files, presets) as it does alone."""
    def make(contexts):
        return batch_of([factory(context) for context in contexts])
    return make
