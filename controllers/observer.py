"""Nonlinear disturbance observer (paper eqs 32-33) and disturbance compensation (34-37).

For xdot = F(x) + G_u(x) u + G_d(x) d with F, G_u, G_d known and d unknown, the observer of
Yang, Chen and Li (2011) (the paper's ref [37]) is

    d_hat = eta + rho(x),    eta' = -h(x) [G_d(x) (eta + rho(x)) + F(x) + G_u(x) u],   h = d rho / dx,

here with rho(x) = l P x for a selection P (p x n) and a gain l > 0, so that
d/dt (d - d_hat) = d' - l P G_d (d - d_hat): with P G_d = I the estimate follows d at rate l, and a
disturbance of slope |d'| is tracked with a steady error |d'| / l.

The compensation (34) is u_d = beta(x) d_hat. For a matched disturbance G_u = G_d Z (the paper's
error system has G_u = [0; Z], G_d = [0; I], eq 16), G_u u_d + G_d d_hat = G_d (Z u_d + d_hat) = 0
for beta = -Z^-1 (36)-(37). (35) prints G_u = Z^-1 G_d; that is not the paper's own (16), while
(36) is consistent with G_u = G_d Z.
"""

from __future__ import annotations

import struct
from typing import Callable, Literal

import numpy as np

from controllers.stepping import checked_step, dot

ObserverInput = Literal["full", "compensation_only"]
OBSERVER_INPUTS: tuple[str, ...] = ("full", "compensation_only")

MatrixOrFunction = np.ndarray | Callable[[np.ndarray], np.ndarray]


def compensation_gain(input_matrix: np.ndarray, disturbance_matrix: np.ndarray,
                      damping: float = 0.0) -> np.ndarray:
    """beta = -Z^+ of (36) for G_u = G_d Z, from the two input maps at one state.

    Parameters
    ----------
    input_matrix : ndarray, shape (n, m)
        G_u(x).
    disturbance_matrix : ndarray, shape (n, p)
        G_d(x).
    damping : float, default 0
        lambda >= 0 of a damped inverse.

    Returns
    -------
    ndarray, shape (m, p)
        With Z = G_d^+ G_u (exact when G_u's columns lie in the range of G_d, least squares
        otherwise): -Z^-1 when Z is square and invertible; the Moore-Penrose -Z^+ (singular
        values below 1e-10 of the largest dropped, so no input is spent on directions Z cannot
        reach) when it is not; with damping > 0, -Z^T (Z Z^T + lambda^2 I)^-1, whose norm is at
        most 1 / (2 lambda) however close Z is to singular.
    """
    input_matrix = np.asarray(input_matrix, dtype=float)
    disturbance_matrix = np.asarray(disturbance_matrix, dtype=float)
    if input_matrix.ndim != 2 or disturbance_matrix.ndim != 2 or input_matrix.shape[0] != disturbance_matrix.shape[0]:
        raise ValueError("input_matrix, disturbance_matrix: expected 2-D arrays with the same number of rows, "
                         f"got {input_matrix.shape} and {disturbance_matrix.shape}")
    if not damping >= 0:
        raise ValueError(f"damping: expected lambda >= 0, got {damping}")
    z = np.linalg.pinv(disturbance_matrix) @ input_matrix
    if damping > 0:
        return -z.T @ np.linalg.inv(z @ z.T + damping * damping * np.eye(z.shape[0]))
    return -np.linalg.pinv(z, rcond=1e-10)


def _single_entry(row: np.ndarray) -> tuple[int | None, float] | None:
    """(column, value) of the one non-zero entry of ``row``, (None, 0.0) if it is all zero, None if it has more."""
    (nonzero,) = np.nonzero(row)
    if nonzero.size > 1:
        return None
    return (None, 0.0) if nonzero.size == 0 else (int(nonzero[0]), float(row[nonzero[0]]))


def _selection_form(selection: np.ndarray, disturbance_matrix: np.ndarray | None):
    """(state picked by each row of P, (column, value) of each picked row of G_d), or None.

    The selection form (see ``DisturbanceObserver``) needs each row of P to pick one state and
    G_d constant with at most one non-zero entry in each picked row (P = [0 I], G_d = [0; I]).
    """
    if disturbance_matrix is None:
        return None
    picks = [_single_entry(row) for row in selection]
    if any(pick is None or pick[0] is None for pick in picks):
        return None
    rows = tuple(column for column, _ in picks)
    entries = [_single_entry(disturbance_matrix[r]) for r in rows]
    return None if None in entries else (rows, entries)


def _constant_or_function(value: MatrixOrFunction, zero_state: np.ndarray):
    """(array or None, function or None, a sample value at x = 0 for shape checks)."""
    if callable(value):
        return None, value, np.asarray(value(zero_state), dtype=float)
    array = np.array(value, dtype=float)
    return array, None, array


class DisturbanceObserver:
    """Nonlinear disturbance observer (32)-(33) with rho(x) = l P x and compensation (34).

    Parameters
    ----------
    drift : ndarray (n, n) or callable x -> ndarray (n,)
        F(x) of (16); a matrix A means F(x) = A x.
    input_matrix : ndarray (n, m) or callable x -> ndarray (n, m)
        G_u(x).
    disturbance_matrix : ndarray (n, p) or callable x -> ndarray (n, p)
        G_d(x).
    selection : ndarray, shape (p, n)
        P of rho(x) = l P x. The estimate converges at rate l along each eigenvalue of P G_d
        (choose P with P G_d = I, e.g. P = G_d^T for G_d = [0; I]).
    gain : float
        l > 0 [1/s]. Integrated at the caller's step h, the estimate needs h l |eig(P G_d)| < 2.
    observer_input : {"full", "compensation_only"}, default "full"
        The input u in (33): "full" uses the input the caller says was applied; "compensation_only"
        uses the observer's own u_d only, as (33) prints it: the estimate then converges to
        d + Z (u - u_d) and the compensation cancels the rest of the control.
    compensation_gain : ndarray (m, p) or callable x -> ndarray (m, p), optional
        beta(x) of (34); default ``compensation_gain(G_u(x), G_d(x))`` evaluated at each state
        (-Z^-1 of (36) where Z is invertible, -Z^+ where not). That default is general but costs
        two pseudo-inverses per step (~30 us); a caller who knows Z passes its inverse here.
    initial_estimate : array_like, shape (p,), default zeros
        d_hat at the first update after reset.

    Attributes
    ----------
    disturbance_estimate : ndarray, shape (p,)
        d_hat at the last state (a view, updated in place).
    compensation : ndarray, shape (m,)
        u_d = beta(x) d_hat at the last state.
    time : float
        Sum of the steps since reset [s].
    signal_sizes : dict of str to int

    Notes
    -----
    Integration over a step of length h, input held: eta advances with F(x) and G_u(x) u averaged
    over the step's two ends (trapezoid, both states measured) and G_d d_hat at the step's start
    (explicit Euler), so the estimation error obeys e_{k+1} = (I - h l P G_d) e_k up to O(h^2).

    Selection form: when each row of P has a single non-zero entry (P = [0 I] of the paper's error
    system) and G_d is constant with at most one non-zero entry in each row P picks (G_d = [0; I]),
    h(x) = l P reads only p entries of the bracket of (33), and every product there but G_u u and
    beta d_hat is one multiplication. The observer recognises this at construction and then keeps
    eta, d_hat and G_d d_hat + F/2 on the p picked rows in Python floats, in the same order of
    operations as the matrix form, and leaves to numpy only the products with general entries
    (the same BLAS calls as the matrix form, whose multiply-adds are fused and so cannot be
    reproduced in Python 3.11): the results are bit for bit those of the matrix form, at 3 numpy
    calls per update instead of 17 (G_u u at both ends of the step is one product of the
    (previous | current) block of G_u).
    """

    def __init__(self, drift: MatrixOrFunction, input_matrix: MatrixOrFunction,
                 disturbance_matrix: MatrixOrFunction, selection: np.ndarray, gain: float, *,
                 observer_input: ObserverInput = "full",
                 compensation_gain: MatrixOrFunction | None = None, initial_estimate=None):
        selection = np.array(selection, dtype=float)
        if selection.ndim != 2:
            raise ValueError(f"selection: expected a (p, n) matrix, got shape {selection.shape}")
        p, n = selection.shape
        zero_state = np.zeros(n)
        if callable(drift):
            self._drift_matrix, self._drift_fn = None, drift
            drift_sample = np.asarray(drift(zero_state), dtype=float)
            if drift_sample.shape != (n,):
                raise ValueError(f"drift: expected F(x) of shape ({n},), got {drift_sample.shape}")
        else:
            self._drift_matrix, self._drift_fn = np.array(drift, dtype=float), None
            if self._drift_matrix.shape != (n, n):
                raise ValueError(f"drift: expected a ({n}, {n}) matrix or a function, got shape {self._drift_matrix.shape}")
        self._input, self._input_fn, g_u = _constant_or_function(input_matrix, zero_state)
        if g_u.ndim != 2 or g_u.shape[0] != n:
            raise ValueError(f"input_matrix: expected shape ({n}, m), got {g_u.shape}")
        m = g_u.shape[1]
        self._disturbance, self._disturbance_fn, g_d = _constant_or_function(
            disturbance_matrix, zero_state)
        if g_d.shape != (n, p):
            raise ValueError(f"disturbance_matrix: expected shape ({n}, {p}) to match selection, got {g_d.shape}")
        if not gain > 0:
            raise ValueError(f"gain: expected l > 0 [1/s], got {gain}")
        if observer_input not in OBSERVER_INPUTS:
            raise ValueError(f"observer_input: expected one of {OBSERVER_INPUTS}, got {observer_input!r}")
        if compensation_gain is None:
            self._beta, self._beta_fn = None, None
        else:
            self._beta, self._beta_fn, beta = _constant_or_function(compensation_gain, zero_state)
            if beta.shape != (m, p):
                raise ValueError(f"compensation_gain: expected shape ({m}, {p}), got {beta.shape}")
        initial = np.zeros(p) if initial_estimate is None else np.array(initial_estimate, dtype=float)
        if initial.shape != (p,):
            raise ValueError(f"initial_estimate: expected shape ({p},), got {initial.shape}")

        self.n_states, self.n_inputs, self.n_disturbances = n, m, p
        self.selection, self.gain, self.observer_input = selection, float(gain), observer_input
        self._gain_selection = self.gain * selection      # h(x) = d rho / dx = l P
        self._initial_estimate = initial
        self.disturbance_estimate = np.zeros(p)
        # the selection form's floats go in with one struct write (numpy's assignment from a list
        # inspects each element first)
        self._estimate_memory = memoryview(self.disturbance_estimate)
        self._pack_estimate = struct.Struct(f"{p}d").pack_into
        self.compensation = np.zeros(m)
        self._eta = np.zeros(p)
        # cached at the previous state: G_d d_hat + F / 2 and G_u (see Notes)
        self._carried = np.zeros(n)
        # G_u at the previous and the current state as the two halves of one block, so that G_u u at
        # both ends of the step is one product; ``_input_half`` is the current one
        self._input_pair = np.zeros((2 * n, m))
        self._input_halves = (self._input_pair[:n], self._input_pair[n:])
        self._input_products = np.zeros(2 * n)
        self._product_halves = (self._input_products[:n], self._input_products[n:])
        self._input_half = 0
        self._bracket, self._half_drift = np.zeros(n), np.zeros(n)
        self._drift_buf = np.zeros(n)
        self._p_buf = np.zeros(p)
        self.signal_sizes = {"disturbance_estimate": p, "compensation": m}
        form = _selection_form(selection, self._disturbance)
        self._rows = None if form is None else form[0]
        if form is not None:
            # the selection form (Notes): per picked row r_i, l P[i, r_i] and the entry of G_d[r_i]
            self._disturbance_entries = form[1]
            self._row_gains = tuple(float(self._gain_selection[i, r]) for i, r in enumerate(self._rows))
            self._initial_list = initial.tolist()
            # per current half: where the picked rows of G_u u sit at the step's start and end
            self._product_rows = (tuple((n + r, r) for r in self._rows), tuple((r, n + r) for r in self._rows))
        self.reset()

    def reset(self) -> None:
        """Forget the past: the next ``update`` starts again from ``initial_estimate``."""
        self.time = 0.0
        self._started = False
        self.disturbance_estimate[:] = self._initial_estimate
        self.compensation.fill(0.0)

    def _drift_at(self, x: np.ndarray) -> np.ndarray:
        if self._drift_fn is not None:
            return self._drift_fn(x)
        return dot(self._drift_matrix, x, out=self._drift_buf)

    def _beta_at(self, x: np.ndarray, g_u: np.ndarray, g_d: np.ndarray) -> np.ndarray:
        if self._beta_fn is not None:
            return self._beta_fn(x)
        if self._beta is not None:
            return self._beta
        return compensation_gain(g_u, g_d)

    def _current_input(self, x: np.ndarray) -> np.ndarray:
        """G_u(x), copied into the block's other half, which becomes the current one."""
        half = self._input_half = 1 - self._input_half
        current = self._input_halves[half]
        current[:] = self._input if self._input_fn is None else self._input_fn(x)
        return current

    def update(self, x: np.ndarray, u_applied: np.ndarray | None, h: float | None) -> np.ndarray:
        """Advance over the step that just ended and estimate d at the state now.

        Parameters
        ----------
        x : ndarray, shape (n,)
            The state now, at the end of the step.
        u_applied : ndarray, shape (m,), or None
            The input actually held over the step (all of it: u_r + u_d, after saturation).
            Ignored on the first call after ``reset`` and with ``observer_input="compensation_only"``.
        h : float or None
            Length of the step [s], > 0; ignored on the first call after ``reset``.

        Returns
        -------
        ndarray, shape (p,)
            d_hat, the ``disturbance_estimate`` buffer. ``compensation`` holds u_d = beta(x) d_hat.
        """
        x, u_applied = checked_step(x, u_applied, h, self.n_states, self.n_inputs, self._started,
                                    needs_input=self.observer_input == "full")
        return self.advance(x, u_applied, h)

    def advance(self, x: np.ndarray, u_applied: np.ndarray | None, h: float | None) -> np.ndarray:
        """``update`` without argument checks, for per-step loops whose arguments are known good.

        Parameters
        ----------
        x : ndarray of float, shape (n,)
        u_applied : ndarray of float, shape (m,), or None (as in ``update``)
        h : float > 0, or None on the first call after ``reset``

        Returns
        -------
        ndarray, shape (p,)
            d_hat, as ``update``.
        """
        if not self._started:
            u = None
        elif self.observer_input == "full":
            u = u_applied
        else:
            u = self.compensation    # (33) as printed: only u_d, computed at the step's start
        if self._rows is not None:
            self._update_selected(x, u, h)
        else:
            self._update_matrix(x, u, h)
        return self.disturbance_estimate

    def _update_selected(self, x: np.ndarray, u: np.ndarray | None, h: float | None) -> None:
        """``update`` in the selection form (Notes): the p picked rows in Python floats."""
        xs = x.tolist()
        drift = self._drift_at(x).tolist()
        g_u = self._current_input(x)
        eta, estimate = [], []
        if u is not None:
            # eta' = -l P [G_d d_hat + F + G_u u] on the picked rows, in the order of
            # ``_update_matrix``; G_u u at both ends by the same BLAS product, so the same rounding
            products = dot(self._input_pair, u, out=self._input_products).tolist()
            for (before, now), r, gain, carried, eta_r in zip(self._product_rows[self._input_half], self._rows,
                                                              self._row_gains, self._carried_rows, self._eta_list):
                eta_r -= gain * (((products[before] + products[now]) * 0.5 + carried) + 0.5 * drift[r]) * h
                eta.append(eta_r)
                estimate.append(gain * xs[r] + eta_r)
            self.time += h
        else:
            # choose eta so that d_hat = initial_estimate at the first state
            for r, gain, initial in zip(self._rows, self._row_gains, self._initial_list):
                eta.append(initial - gain * xs[r])
                estimate.append(initial)
            self._started = True
        self._eta_list = eta
        self._pack_estimate(self._estimate_memory, 0, *estimate)
        dot(self._beta_at(x, g_u, self._disturbance), self.disturbance_estimate, out=self.compensation)
        # G_d d_hat + F / 2 on the picked rows: at most one entry of G_d per row, so exact as a product
        self._carried_rows = [0.5 * drift[r] + (0.0 if k is None else entry * estimate[k])
                              for r, (k, entry) in zip(self._rows, self._disturbance_entries)]

    def _update_matrix(self, x: np.ndarray, u: np.ndarray | None, h: float | None) -> None:
        """``update`` for any P and G_d, in numpy."""
        half_drift = np.multiply(self._drift_at(x), 0.5, out=self._half_drift)
        g_u = self._current_input(x)
        g_d = self._disturbance if self._disturbance_fn is None else self._disturbance_fn(x)
        estimate = self.disturbance_estimate
        if u is not None:
            # eta' = -l P [G_d d_hat + F + G_u u], F and G_u u by the trapezoid over the step
            dot(self._input_pair, u, out=self._input_products)
            half = self._input_half
            bracket = np.add(self._product_halves[1 - half], self._product_halves[half], out=self._bracket)
            bracket *= 0.5
            bracket += self._carried
            bracket += half_drift
            dot(self._gain_selection, bracket, out=self._p_buf)
            self._p_buf *= h
            self._eta -= self._p_buf
            self.time += h
            dot(self._gain_selection, x, out=estimate)
            estimate += self._eta
        else:
            # choose eta so that d_hat = initial_estimate at the first state
            np.subtract(self._initial_estimate, self._gain_selection @ x, out=self._eta)
            estimate[:] = self._initial_estimate
            self._started = True
        dot(self._beta_at(x, g_u, g_d), estimate, out=self.compensation)
        dot(g_d, estimate, out=self._carried)
        self._carried += half_drift

    def write_signals(self, out: np.ndarray) -> None:
        """Write d_hat then u_d (the ``signal_sizes`` order) into ``out``."""
        p = self.n_disturbances
        out[:p] = self.disturbance_estimate
        out[p:p + self.n_inputs] = self.compensation
