"""Off-policy least-squares policy evaluation for the IRL critic: one Gram of every recorded window.

For xdot = f(x) + G(x) u with the value basis phi, the target policy of actor weights W2,
u_pi = -1/2 R^-1 G^T grad(phi)^T W2 (eq 30), and ANY input u actually applied, the value
V_pi = W1^T phi satisfies over a window [t - T, t] (the off-policy form of the Bellman
equation (23); Jiang & Jiang 2012, paper ref [28], with G known):

    e(W1; W2) = q + 1/4 W2^T D W2 + W1^T (a - 1/2 D W2) = 0,
    a = phi(x(t)) - phi(x(t - T)) - int grad(phi) G u dt,
    D = int grad(phi) G R^-1 G^T grad(phi)^T dt   (K x K, symmetric),   q = int Q(x) dt.

e is linear in the window sums r = [a; vech D; q] (K + K(K+1)/2 + 1 numbers) for every W2: a
window recorded under one actor evaluates every later one. So the whole record is one Gram
Gamma = sum_j w_j r_j r_j^T (optionally with forgetting; the caller chooses w_j), and the evaluation of the current
actor is the weighted least-squares solution

    sigma_j = M(W2) r_j = a_j - 1/2 D_j W2,   rho_j = m(W2)^T r_j = q_j + 1/4 W2^T D_j W2,
    S = M Gamma M^T,  c = M Gamma m,  W1 = -S^-1 c                                   (Vrabie 2009, ref [23])

which replaces the gradient law (29). It is accepted only when S is well conditioned (the gate:
the smallest over the largest eigenvalue of S equilibrated to a unit diagonal, so that the
test measures collinearity of the regressors and not the units of the basis terms) and, for a
quadratic basis, when W1 is a positive-definite P: a spurious non-PD fixed point is rejected.

Value iteration (Bian & Jiang, Automatica 71:348-360, 2016), for a target policy whose evaluation
is not positive definite (it needs no admissible policy, only the same rank condition on the
data): with Phi_j = int phi dt added to the window sums, the integral of the HJB residual of the
value W^T phi over window j is linear in r_j too,

    h_j(W) = q_j + W^T a_j - 1/4 W^T D_j W   (= int [grad V f + Q - 1/4 grad V G R^-1 G^T grad V^T] dt),

and its least-squares fit on the basis, c(W) = argmin sum_j w_j (h_j(W) - c^T Phi_j)^2, is the
residual's weights; W <- W + eps c(W) is an Euler step of the Riccati flow P' = A^T P + P A + Q -
P B R^-1 B^T P in the linear case, which converges from any P(0) >= 0 to the stabilising solution.
"""

from __future__ import annotations

import math

import numpy as np


class OffPolicyGram:
    """The Gram of off-policy window sums and the policy evaluation it gives.

    Parameters
    ----------
    n_terms : int
        K, the basis size.
    forgetting : float
        Factor in (0, 1] applied to the Gram before each new window (1: keep everything).
    gate : float
        Smallest accepted ratio lambda_min / lambda_max of the equilibrated S, in (0, 1).
    to_matrix : callable W -> (n, n) ndarray, optional
        The basis's map from weights to P (V = x^T P x); given, an evaluation is accepted only if P
        is positive definite.
    value_iteration : bool, default False
        Also keep Phi_j = int phi dt of each window (K more sums) for ``value_iteration``.

    Attributes
    ----------
    windows : int
        Windows added since ``reset``.
    eigenvalues : ndarray, shape (2,)
        Smallest and largest eigenvalue of the equilibrated S at the last evaluation (NaN before).
    accepted, rejected : int
        Evaluations that passed or failed the gate and the positive-definiteness check.
    """

    def __init__(self, n_terms: int, forgetting: float, gate: float, to_matrix=None, value_iteration: bool = False):
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting: expected a factor in (0, 1], got {forgetting}")
        if not 0.0 < gate < 1.0:
            raise ValueError(f"gate: expected a ratio in (0, 1), got {gate}")
        k = self.n_terms = int(n_terms)
        self.forgetting, self.gate, self._to_matrix = float(forgetting), float(gate), to_matrix
        rows, cols = np.triu_indices(k)
        self._pairs = len(rows)
        # r = [a; vech D; q] (+ Phi with value iteration): the Phi sums sit at the end, where the
        # policy-evaluation maps have zeros
        self._value_iteration = bool(value_iteration)
        self._cost_index = k + self._pairs
        size = self.size = k + self._pairs + 1 + (k if self._value_iteration else 0)
        self._rows, self._cols = rows, cols
        # vech(D) holds D_ij once (i <= j): the rows of D W2 that use it, and the W2 entry each needs
        off_diagonal = rows != cols
        pair_index = np.arange(self._pairs)
        self._m_rows = np.concatenate((rows, cols[off_diagonal]))
        self._m_cols = k + np.concatenate((pair_index, pair_index[off_diagonal]))
        self._m_partner = np.concatenate((cols, rows[off_diagonal]))
        # W2^T D W2 = sum_ij W2_i W2_j D_ij: off-diagonal pairs count twice
        self._pair_multiplicity = np.where(off_diagonal, 2.0, 1.0)
        self.gram = np.zeros((size, size))
        self._map = np.zeros((k, size))
        self._map[:, :k] = np.eye(k)
        self._cost_map = np.zeros(size)
        self._cost_map[self._cost_index] = 1.0
        self._r = np.zeros(size)
        self.eigenvalues = np.full(2, math.nan)
        self.reset()

    def reset(self) -> None:
        """Forget every window and the counts."""
        self.gram.fill(0.0)
        self.windows = self.accepted = self.rejected = 0
        self.eigenvalues.fill(math.nan)

    def window_sums(self, a: np.ndarray, d: np.ndarray, q: float, phi_integral: np.ndarray | None = None) -> np.ndarray:
        """r = [a; vech D; q] of one window (+ ``phi_integral``, Phi = int phi dt, with value
        iteration; an internal buffer)."""
        k, end = self.n_terms, self._cost_index
        r = self._r
        r[:k] = a
        r[k:end] = d[self._rows, self._cols]
        r[end] = q
        if self._value_iteration:
            if phi_integral is None:
                raise ValueError("phi_integral: expected int phi dt of the window (value_iteration = True)")
            r[end + 1:] = phi_integral
        return r

    def add(self, r: np.ndarray, weight: float) -> None:
        """Gamma <- forgetting * Gamma + weight r r^T."""
        if self.forgetting < 1.0:
            self.gram *= self.forgetting
        self.gram += weight * np.outer(r, r)
        self.windows += 1

    def residual(self, r: np.ndarray, critic: np.ndarray, actor: np.ndarray, sigma: np.ndarray) -> float:
        """e(W1; W2) of the window sums ``r`` (zero at the value of the actor's policy); its regressor
        sigma(W2) = M(W2) r is written into ``sigma``."""
        self._build_maps(actor)
        np.dot(self._map, r, out=sigma)
        return float(self._cost_map @ r + critic @ sigma)

    def _build_maps(self, actor: np.ndarray) -> None:
        self._map[self._m_rows, self._m_cols] = -0.5 * actor[self._m_partner]
        k = self.n_terms
        self._cost_map[k:self._cost_index] = 0.25 * self._pair_multiplicity * actor[self._rows] * actor[self._cols]

    def evaluate(self, actor: np.ndarray) -> np.ndarray | None:
        """The critic weights of the actor's policy, or None if the gate or the PD check rejects them.

        Updates ``eigenvalues`` and the counts.
        """
        critic = self.solve(actor, self.eigenvalues)
        if critic is None:
            self.rejected += 1
        else:
            self.accepted += 1
        return critic

    def fixed_point(self, actor: np.ndarray, iterations: int = 100, tolerance: float = 1e-12) -> np.ndarray | None:
        """Policy iteration on the Gram as it stands, from ``actor``: the weights W with W = evaluate(W).

        This is where the learner heads with the data it has (the batch least-squares fixed point);
        None if an evaluation on the way is rejected or it does not settle in ``iterations``.
        """
        scratch = np.empty(2)
        return _settled(lambda weights: self.solve(weights, scratch), actor, iterations, tolerance)

    def solve(self, actor: np.ndarray, eigenvalues: np.ndarray) -> np.ndarray | None:
        """``evaluate`` without the counts: the equilibrated S's extreme eigenvalues go to ``eigenvalues``."""
        self._build_maps(actor)
        gram_map = self.gram @ self._map.T               # Gamma M^T, (size, K)
        s = self._map @ gram_map
        c = gram_map.T @ self._cost_map
        gated = self._gated(s, eigenvalues)
        if gated is None:
            return None
        scale, equilibrated = gated
        # the equilibrated system is the well-scaled one to solve
        critic = -scale * np.linalg.solve(equilibrated, scale * c)
        return critic if self._admissible(critic) else None

    def _gated(self, normal: np.ndarray, eigenvalues: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The scale and the unit-diagonal form of a normal matrix if it passes the gate, else None;
        its extreme eigenvalues go to ``eigenvalues`` (NaN if it has a non-positive diagonal)."""
        diagonal = np.diag(normal)
        if not np.all(diagonal > 0.0) or not np.all(np.isfinite(normal)):
            eigenvalues.fill(math.nan)
            return None
        scale = 1.0 / np.sqrt(diagonal)
        equilibrated = normal * np.outer(scale, scale)
        spectrum = np.linalg.eigvalsh(equilibrated)
        eigenvalues[:] = spectrum[0], spectrum[-1]
        if not spectrum[0] > self.gate * spectrum[-1]:
            return None
        return scale, equilibrated

    def _admissible(self, weights: np.ndarray) -> bool:
        """Finite, and (with ``to_matrix``) a positive-definite P."""
        return bool(np.all(np.isfinite(weights))) and (
            self._to_matrix is None or np.linalg.eigvalsh(self._to_matrix(weights))[0] > 0.0)

    def value_iteration(self, critic: np.ndarray, step: float, sweeps: int) -> np.ndarray | None:
        """``sweeps`` steps W <- W + step c(W) of value iteration (module docstring) from ``critic``.

        Returns the new weights, or None if the fit of c is not well conditioned (the same gate on
        the equilibrated normal matrix of Phi, whose extreme eigenvalues go to ``eigenvalues``), the
        iteration leaves the finite numbers, or (with ``to_matrix``) its P is not positive definite. Counted in ``accepted`` / ``rejected`` as an
        evaluation.
        """
        weights = self._value_iteration_steps(critic, step, sweeps, self.eigenvalues)
        if weights is None:
            self.rejected += 1
        else:
            self.accepted += 1
        return weights

    def _value_iteration_steps(self, critic: np.ndarray, step: float, sweeps: int,
                               eigenvalues: np.ndarray) -> np.ndarray | None:
        if not self._value_iteration:
            raise ValueError("value_iteration: the Gram was made without value_iteration = True")
        k, end = self.n_terms, self._cost_index
        phi_rows = self.gram[end + 1:]                     # Phi Gamma, (K, size)
        gated = self._gated(phi_rows[:, end + 1:], eigenvalues)   # Phi Gamma Phi^T
        if gated is None:
            return None
        scale, equilibrated = gated
        # c(W) = (Phi Gamma Phi^T)^-1 Phi Gamma m_h(W): the projection once, then a product per sweep
        projection = scale[:, None] * np.linalg.solve(equilibrated, scale[:, None] * phi_rows)
        on_a, on_d, on_q = projection[:, :k], projection[:, k:end], projection[:, end]
        rows, cols, multiplicity = self._rows, self._cols, -0.25 * self._pair_multiplicity
        weights = np.array(critic, dtype=float)
        with np.errstate(over="ignore", invalid="ignore"):   # a diverging iteration is refused below
            for _ in range(int(sweeps)):
                residual = on_a @ weights + on_d @ (multiplicity * weights[rows] * weights[cols]) + on_q
                weights += step * residual
        # from P >= 0 the Riccati flow stays positive definite; with too few windows the fitted
        # residual can run it off to a finite escape (measured: 1e30 on 3 of 8 EKF seeds at 3-6 s)
        return weights if self._admissible(weights) else None

    def value_iteration_fixed_point(self, critic: np.ndarray, step: float, sweeps: int = 100,
                                    rounds: int = 200, tolerance: float = 1e-12) -> np.ndarray | None:
        """Value iteration on the Gram as it stands, from ``critic``, until W settles: the weights
        with c(W) = 0 (value iteration's batch least-squares fixed point, which with inexact data is
        not policy iteration's ``fixed_point``); None if it is refused or does not settle in
        ``rounds`` rounds of ``sweeps`` steps."""
        scratch = np.empty(2)
        return _settled(lambda weights: self._value_iteration_steps(weights, step, sweeps, scratch), critic, rounds,
                        tolerance)


def _settled(iterate, start: np.ndarray, iterations: int, tolerance: float) -> np.ndarray | None:
    """W <- iterate(W) from ``start`` until a step moves W by at most ``tolerance`` of its norm; None if
    ``iterate`` refuses (returns None) or W has not settled after ``iterations`` steps."""
    weights = np.array(start, dtype=float)
    for _ in range(iterations):
        updated = iterate(weights)
        if updated is None:
            return None
        change = float(np.linalg.norm(updated - weights))
        weights = updated
        if change <= tolerance * float(np.linalg.norm(weights)):
            return weights
    return None
