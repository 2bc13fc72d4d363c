"""The IRL library over a leading cell axis: probe, hand-over supervisor and the learner
(``controllers.irl.IRLActorCritic`` with the gradient law (29) or the off-policy least-squares critic), for N cells.

Each is built from N configured per-robot objects and reproduces them cell by cell, bit for bit
(tests/test_batch_controllers.py): the per-robot products that go through BLAS (``np.dot``, ``@``)
are the same BLAS calls here, one per cell through a stacked ``np.matmul`` (for ``@`` it is the very
same kernel; for ``np.dot`` the test holds them equal); ``eigvalsh`` and ``solve`` over stacked
matrices call LAPACK once per matrix, as the per-robot calls do; the step sums reduce over the
steps of one cell, never across cells. The window structure (T in steps, the batch of 128 steps
summed at once) is common to the batch; every number (gains, R, Q, the gate, the forgetting, the
supervisor's thresholds, the probe's tones and amplitudes) is per cell.
"""

from __future__ import annotations

import functools
import math
from typing import Sequence

import numpy as np

from controllers import compiled
from controllers.basis import QuadraticBasis
from controllers.irl import _BATCH, IRLActorCritic, record_row
from controllers.probing import MultiSineProbe, TonePhasors
from controllers.supervision import FALLBACK, LEARNED, HandOverSupervisor


def _per_cell(values) -> np.ndarray:
    return np.array([float(v) for v in values])


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-cell a_i . b_i of (N, k) rows: the BLAS dot of each pair, as ``np.dot`` of two vectors."""
    return np.matmul(a[:, None, :], b[:, :, None])[:, 0, 0]


@compiled.kernel
def _one_term_map_product_kernel(columns, coefficients, linear_map, x, out):
    # out_i = M x_i for M with at most one non-zero per row (the Jacobian map of quadratic terms: 1 or
    # 2 at one column): with x_i finite every other term of the BLAS sum is an exact zero, so the sum is
    # that one product whatever its order; a non-finite x_i takes the whole sum (NaN from 0 x inf).
    for i in range(x.shape[0]):
        finite = True
        for col in range(x.shape[1]):
            finite = finite and math.isfinite(x[i, col])
        for row in range(columns.shape[0]):
            if finite:
                out[i, row] = coefficients[row] * x[i, columns[row]]
            else:
                total = 0.0
                for col in range(x.shape[1]):
                    total += linear_map[row, col] * x[i, col]
                out[i, row] = total


@compiled.kernel
def _actor_input_and_cost_kernel(neg_half_rinv, actor_products, state_cost_scalar, x, u_actor, state_cost):
    for i in range(x.shape[0]):
        for j in range(u_actor.shape[1]):
            u_actor[i, j] = neg_half_rinv[i, j] * actor_products[i, j, 0]
        total = 0.0
        for col in range(x.shape[1]):
            total += x[i, col] * x[i, col]
        state_cost[i] = state_cost_scalar[i] * total


@compiled.kernel
def _probe_signal_kernel(products, t, stop, signal):
    for i in range(signal.shape[0]):
        stopped = t >= stop[i]
        for j in range(signal.shape[1]):
            signal[i, j] = 0.0 if stopped else products[i, j, 0]


@compiled.kernel
def _observe_kernel(error, window_error, mode, fallback_error, fallback_count, held):
    for i in range(error.shape[0]):
        e = error[i]
        if not e <= window_error[i]:   # NaN counts as the largest
            window_error[i] = e
        if mode[i] == LEARNED and not e <= fallback_error[i]:
            mode[i] = FALLBACK
            fallback_count[i] += 1
            held[i] = 0


@compiled.kernel
def _record_step_kernel(pair, u_applied, half_h, state_cost, state_cost_prev, window_cost, batch_pairs,
                        batch_held, step):
    m = u_applied.shape[1]
    for i in range(pair.shape[0]):
        for row in range(pair.shape[1]):
            for col in range(pair.shape[2]):
                batch_pairs[i, step, row, col] = pair[i, row, col]
        for j in range(m):
            held = u_applied[i, j] * half_h
            batch_held[i, step, 0, j] = held
            batch_held[i, step, 0, m + j] = held
        window_cost[i] += half_h * (state_cost_prev[i] + state_cost[i])
        state_cost_prev[i] = state_cost[i]


@compiled.kernel
def _pull_actor_kernel(actor_on, actor_gain, metric, h, critic, actor):
    for i in range(actor.shape[0]):
        if actor_on[i] and actor_gain[i] > 0.0:
            decay = -math.expm1(-actor_gain[i] * metric[i] * h)
            for j in range(actor.shape[1]):
                actor[i, j] = actor[i, j] - (actor[i, j] - critic[i, j]) * decay


def _add_window_d(window_d: np.ndarray, pairs: np.ndarray, rinv_pair: np.ndarray, half_h: list[float],
                  terms: np.ndarray) -> None:
    """D += sum over the steps of ((grad(phi) G)^T pair) (R^-1 pair h/2) (``IRLActorCritic._sum_batch``): the
    stacked BLAS products of each step, ``terms`` (N, steps + 1, K, K) the buffer of the step sum."""
    n = pairs.shape[1]
    weighted = np.matmul(rinv_pair[:, None] * np.array(half_h).reshape(1, n, 1, 1), pairs)
    terms[:, 0] = window_d
    np.matmul(pairs.transpose(0, 1, 3, 2), weighted, out=terms[:, 1:n + 1])
    np.add.reduce(terms[:, :n + 1], axis=1, out=window_d)


_fma = compiled.fused_multiply_add


def _input_products(input_matrix: np.ndarray, grad: np.ndarray, out: np.ndarray) -> None:
    """(grad(phi) G)^T = G^T grad(phi)^T of each cell, the stacked BLAS product."""
    np.matmul(input_matrix.transpose(0, 2, 1), grad.transpose(0, 2, 1), out=out)


@compiled.kernel
def _input_products_kernel(input_matrix, grad, out):
    # the sums of a dgemm (``_add_window_d_kernel``; ``_gemm_sums_reproduced`` checks)
    for i in range(grad.shape[0]):
        for row in range(input_matrix.shape[2]):
            for col in range(grad.shape[1]):
                total = 0.0
                for inner in range(grad.shape[2]):
                    total = _fma(input_matrix[i, inner, row], grad[i, col, inner], total)
                out[i, row, col] = total


@compiled.kernel
def _add_window_d_kernel(window_d, pairs, rinv_pair, half_h):
    # each product's sums as OpenBLAS's dgemm microkernel takes them: one fused multiply-add per term
    # in index order from 0 (``_gemm_sums_reproduced`` checks it before the kernel is chosen); the
    # step sum in step order, as numpy's reduce over that (outer) axis
    two_m, k = pairs.shape[2], pairs.shape[3]
    scaled = np.empty((two_m, two_m))
    weighted = np.empty((two_m, k))
    for i in range(pairs.shape[0]):
        for step in range(pairs.shape[1]):
            h = half_h[step]
            for row in range(two_m):
                for col in range(two_m):
                    scaled[row, col] = rinv_pair[i, row, col] * h
            for row in range(two_m):
                for col in range(k):
                    total = 0.0
                    for inner in range(two_m):
                        total = _fma(scaled[row, inner], pairs[i, step, inner, col], total)
                    weighted[row, col] = total
            for row in range(k):
                for col in range(k):
                    total = 0.0
                    for inner in range(two_m):
                        total = _fma(pairs[i, step, inner, row], weighted[inner, col], total)
                    window_d[i, row, col] += total


@functools.cache
def _dot_sums_reproduced(n_states: int) -> bool:
    """Whether ``_actor_input_and_cost_kernel``'s x.x, one unfused sum from 0 in index order (OpenBLAS's
    ddot below 16 terms here), gives ``_dot``'s bits on this machine's BLAS for n states (random draws)."""
    rng = np.random.default_rng(0)
    cells = 4096
    x = rng.normal(size=(cells, n_states)) * 10.0 ** rng.integers(-3, 4, (cells, n_states))
    ones = np.ones(cells)
    u_actor, state_cost = np.zeros((cells, 1)), np.zeros(cells)
    _actor_input_and_cost_kernel(np.ones((cells, 1)), np.ones((cells, 1, 1)), ones, x, u_actor, state_cost)
    return bool(np.array_equal(state_cost, ones * _dot(x, x)))


@functools.cache
def _gemm_sums_reproduced(n_states: int, m: int, k: int) -> bool:
    """Whether the kernels that take over BLAS dgemm products (``_input_products_kernel``,
    ``_add_window_d_kernel``) give their bits on this machine's BLAS, for n states, m inputs and K
    terms (random draws; the order of a BLAS kernel's sums depends on the shapes and the CPU, not on
    the values)."""
    rng = np.random.default_rng(0)
    input_matrix = rng.normal(size=(_BATCH, n_states, m))
    grad = rng.normal(size=(_BATCH, k, n_states))
    products, kernel_products = np.zeros((2, _BATCH, 2 * m, k))   # into the current half of a pair
    _input_products(input_matrix, grad, products[:, m:])
    _input_products_kernel(input_matrix, grad, kernel_products[:, m:])
    cells = 4
    pairs = rng.normal(size=(cells, _BATCH, 2 * m, k)) * 10.0 ** rng.integers(-3, 4, (cells, _BATCH, 2 * m, k))
    rinv_pair = rng.uniform(0.1, 10.0, (cells, 2 * m, 2 * m))
    half_h = rng.uniform(1e-4, 1e-2, _BATCH).tolist()
    start = rng.normal(size=(cells, k, k))
    window_d, kernel_window_d = start.copy(), start.copy()
    _add_window_d(window_d, pairs, rinv_pair, half_h, np.zeros((cells, _BATCH + 1, k, k)))
    _add_window_d_kernel(kernel_window_d, pairs, rinv_pair, np.array(half_h))
    return bool(np.array_equal(products, kernel_products) and np.array_equal(window_d, kernel_window_d))


def _lowest_eigenvalue(matrices: np.ndarray) -> np.ndarray:
    """The smallest eigenvalue of each symmetric matrix (NaN where LAPACK fails on one: that cell's, alone)."""
    try:
        return np.linalg.eigvalsh(matrices)[:, 0]
    except np.linalg.LinAlgError:
        return np.array([_eigenvalues_or_nan(m)[0] for m in matrices])


def _eigenvalues_or_nan(matrix: np.ndarray) -> np.ndarray:
    try:
        return np.linalg.eigvalsh(matrix)
    except np.linalg.LinAlgError:
        return np.full(matrix.shape[-1], math.nan)


def _solve_or_nan(matrices: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``np.linalg.solve`` of each system; a system LAPACK finds singular gives NaN (that cell's
    evaluation is then refused), not an exception for the batch."""
    try:
        return np.linalg.solve(matrices, rhs)
    except np.linalg.LinAlgError:
        solved = np.full(rhs.shape, math.nan)
        for i, (matrix, b) in enumerate(zip(matrices, rhs)):
            try:
                solved[i] = np.linalg.solve(matrix, b)
            except np.linalg.LinAlgError:
                pass
        return solved


class BatchProbe:
    """``MultiSineProbe`` for N cells (tones, amplitudes, mixing and stop time per cell).

    Parameters
    ----------
    probes : per-robot probes with equal n_inputs, n_modes and n_tones.
    """

    def __init__(self, probes: Sequence[MultiSineProbe]):
        self.probes = list(probes)
        first = self.probes[0]
        if any((p.n_inputs, p.n_modes, p.n_tones) != (first.n_inputs, first.n_modes, first.n_tones)
               for p in self.probes):
            raise ValueError("probes: expected one n_inputs, n_modes and n_tones for the batch")
        n = len(self.probes)
        self._gains = np.array([p._tone_gains for p in self.probes])            # (N, m, modes x tones)
        self._stop = _per_cell(p.stop_time for p in self.probes)
        self.signal = np.zeros((n, first.n_inputs))
        self._sines = np.zeros((n, first.n_modes * first.n_tones, 1))
        self._out = np.zeros((n, first.n_inputs, 1))
        self._kernel = compiled.chosen(_probe_signal_kernel)

    def reset(self) -> None:
        """Take each cell's frequencies and phases from its probe (reset by the caller, from its seed)."""
        self._tones = TonePhasors(np.array([p.tones.rates for p in self.probes]),
                                  np.array([p.tones.offsets for p in self.probes]))
        self.signal.fill(0.0)

    def __call__(self, t: float) -> np.ndarray:
        """``MultiSineProbe.__call__(t)`` per cell, (N, m), written into ``signal``."""
        self._sines[:, :, 0] = self._tones.sines(t)   # contiguous: the BLAS product the per-robot dot makes
        np.matmul(self._gains, self._sines, out=self._out)
        if self._kernel is not None:
            self._kernel(self._out, t, self._stop, self.signal)
            return self.signal
        self.signal[:] = self._out[:, :, 0]
        stopped = t >= self._stop
        if np.count_nonzero(stopped):
            self.signal[stopped] = 0.0
        return self.signal


class BatchSupervisor:
    """``HandOverSupervisor`` for N cells (thresholds per cell; the number of windows common).

    Parameters
    ----------
    supervisors : per-robot supervisors with equal ``windows``.
    n_terms : K, the size of the actor weights it keeps.
    """

    def __init__(self, supervisors: Sequence[HandOverSupervisor], n_terms: int):
        first = supervisors[0]
        if any(s.windows != first.windows for s in supervisors):
            raise ValueError("supervisors: expected one number of hand-over windows for the batch")
        n, self.windows = len(supervisors), first.windows
        self._tolerance = _per_cell(s.actor_tolerance for s in supervisors)
        self._handover_error = _per_cell(s.handover_error for s in supervisors)
        self._fallback_error = _per_cell(s.fallback_error for s in supervisors)
        # the last windows + 1 closed windows, oldest first: (accepted, largest error, actor weights)
        depth = self.windows + 1
        self._accepted = np.zeros((n, depth), dtype=bool)
        self._errors = np.zeros((n, depth))
        self._weights = np.zeros((n, depth, n_terms))
        self._held = np.zeros(n, dtype=np.int64)
        self.mode = np.zeros(n, dtype=np.int64)
        self.handover_time = np.zeros(n)
        self.fallback_count = np.zeros(n, dtype=np.int64)
        self._window_error = np.zeros(n)
        self._kernel = compiled.chosen(_observe_kernel)
        self.reset()

    def reset(self) -> None:
        """Every cell back to the behaviour policy, no history."""
        self.mode.fill(0)
        self.handover_time.fill(math.nan)
        self.fallback_count.fill(0)
        self._held.fill(0)
        self._window_error.fill(0.0)

    @property
    def learned(self) -> np.ndarray:
        """(N,) whether the learned policy drives."""
        return self.mode == LEARNED

    def observe(self, error: np.ndarray) -> None:
        """``HandOverSupervisor.observe`` with each cell's tracking error (N,)."""
        if self._kernel is not None:
            self._kernel(error, self._window_error, self.mode, self._fallback_error, self.fallback_count, self._held)
            return
        np.copyto(self._window_error, error, where=~(error <= self._window_error))   # NaN counts as the largest
        falls = (self.mode == LEARNED) & ~(error <= self._fallback_error)
        if np.count_nonzero(falls):
            self.mode[falls] = FALLBACK
            self.fallback_count[falls] += 1
            self._held[falls] = 0

    def window_closed(self, time: float, accepted: np.ndarray, actor_weights: np.ndarray,
                      positive_definite: np.ndarray) -> None:
        """``HandOverSupervisor.window_closed`` for every cell (a window closes in all of them at once)."""
        for history in (self._accepted, self._errors, self._weights):
            history[:, :-1] = history[:, 1:]
        self._accepted[:, -1] = accepted
        self._errors[:, -1] = self._window_error
        self._weights[:, -1] = actor_weights
        np.minimum(self._held + 1, self.windows + 1, out=self._held)
        self._window_error.fill(0.0)
        candidates = (self.mode != LEARNED) & (self._held > self.windows) & positive_definite
        if not np.count_nonzero(candidates):
            return
        recent = (self._accepted[:, 1:] & (self._errors[:, 1:] < self._handover_error[:, None])).all(axis=1)
        newest, oldest = self._weights[:, -1], self._weights[:, 0]
        change = newest - oldest
        settled = np.sqrt(_dot(change, change)) < self._tolerance * np.sqrt(_dot(newest, newest))
        hands = candidates & recent & settled
        self.mode[hands] = LEARNED
        np.copyto(self.handover_time, time, where=hands & np.isnan(self.handover_time))


def batch_learner_problem(learner: IRLActorCritic) -> str | None:
    """Why ``learner`` has no batched form (None if ``batch_learner`` takes it)."""
    if not isinstance(learner.basis, QuadraticBasis):
        return "basis: a polynomial basis runs per cell"
    if learner._state_cost_scalar is None or learner._neg_half_rinv_diagonal is None:
        return "state_cost, input_cost: only Q = q I and a diagonal R are batched"
    if not (isinstance(learner.actor_metric, float) and isinstance(learner.actor_drive, float)):
        return "actor_metric, actor_drive: only scalar F2, F1 are batched"
    if learner._input_matrix_fn is None:
        return "input_matrix: only a state-dependent G (a function) is batched"
    return None


def learner_batch_key(learner: IRLActorCritic) -> tuple:
    """What the learners of one batch share: the basis, the window T (when its windows close or its
    record slides: in steps, equal), the law and its forms, whether there is a probe (its modes and
    tones), a behaviour policy and a supervisor (its number of windows)."""
    probe, supervisor = learner.probe, learner.supervisor
    return (learner.basis.labels, learner.window, learner.critic_law, learner.improvement,
            learner.value_iteration_sweeps if learner.improvement == "value_iteration" else None,
            learner.bellman_form, learner.actor_law, learner.critic_integrator, learner.probe_correction,
            None if probe is None else (probe.n_modes, probe.n_tones), learner.behaviour is not None,
            None if supervisor is None else supervisor.windows)


def batch_learner(learners: Sequence[IRLActorCritic]):
    """The batched learner of ``learners`` (equal ``learner_batch_key``): least squares or the gradient law."""
    cls = BatchLeastSquaresLearner if learners[0].critic_law == "least_squares" else BatchGradientLearner
    return cls(learners)


class _BatchLearner:
    """What the batched learners share: the actor's input (30) and the state cost at x, the probe."""

    def __init__(self, learners: Sequence[IRLActorCritic]):
        self.learners = list(learners)
        first = self.learners[0]
        for learner in self.learners:
            problem = batch_learner_problem(learner)
            if problem is not None:
                raise ValueError(f"learners: {problem}")
            if learner_batch_key(learner) != learner_batch_key(first):
                raise ValueError("learners: expected one basis, window, law and set of options for the batch "
                                 "(controllers.batch_irl.learner_batch_key)")
        n, k, m = len(self.learners), first.n_terms, first.n_inputs
        self.size, self.n_terms, self.n_inputs, self.n_states = n, k, m, first.n_states
        self.window = first.window
        self.behaviour = first.behaviour is not None
        self._jacobian_map = first.basis._jacobian_map
        self._state_cost = _per_cell(lr._state_cost_scalar for lr in self.learners)
        self._neg_half_rinv = np.array([lr._neg_half_rinv_diagonal for lr in self.learners])      # (N, m)
        self._metric = _per_cell(lr.actor_metric for lr in self.learners)
        self.probe = None if first.probe is None else BatchProbe([lr.probe for lr in self.learners])
        self.supervisor = None
        self.weights = np.zeros((n, 2 * k))
        self.critic_weights, self.actor_weights = self.weights[:, :k], self.weights[:, k:]
        self.critic_gain, self.actor_gain = np.zeros(n), np.zeros(n)
        self.probe_signal = np.zeros((n, m)) if self.probe is None else self.probe.signal
        self._grad = np.zeros((n, k * self.n_states, 1))
        self._pair = np.zeros((n, 2 * m, k))              # (grad(phi) G)^T at the previous | current state
        self._actor_input = np.zeros((n, 2, m))
        self._phi = np.zeros((n, k, 1))
        self._actor_products = np.zeros((n, m, 1))
        self.bellman_residual = np.zeros(n)
        self.command = np.zeros((n, m))
        one_term_rows = np.count_nonzero(self._jacobian_map, axis=1).max() <= 1
        self._gradient_kernel = compiled.chosen(_one_term_map_product_kernel) if one_term_rows else None
        self._gradient_columns = np.argmax(self._jacobian_map != 0.0, axis=1)
        self._gradient_coefficients = self._jacobian_map[np.arange(len(self._jacobian_map)), self._gradient_columns]
        self._actor_kernel = (compiled.chosen(_actor_input_and_cost_kernel)
                              if compiled.active() and _dot_sums_reproduced(self.n_states) else None)
        self._state_cost_now = np.zeros(n)
        self._gemm_kernels = compiled.active() and _gemm_sums_reproduced(self.n_states, m, k)
        self._products_kernel = compiled.chosen(_input_products_kernel) if self._gemm_kernels else None

    def reset(self) -> None:
        """Take W1(0), W2(0), the gains and the probe's draws from the per-robot learners (reset by the
        caller, from their seeds) and clear the record."""
        self.weights[:] = [lr.weights for lr in self.learners]
        self.critic_gain[:] = [lr.critic_gain for lr in self.learners]
        self.actor_gain[:] = [lr.actor_gain for lr in self.learners]
        if self.probe is not None:
            self.probe.reset()
        self.time = 0.0
        self.bellman_residual.fill(0.0)
        self._actor_input.fill(0.0)
        self._half = 0
        self._started = False

    def hand_back(self, cells) -> None:
        """Write the learning state of ``cells`` (indices) into their per-robot learners: W1, W2 (what
        ``weights`` and a ``controllers.weights_io.WeightSet`` of the cell read), as its run alone leaves them."""
        for i in cells:
            self.learners[i].weights[:] = self.weights[i]

    def _features(self, x: np.ndarray, input_matrix: np.ndarray):
        """grad(phi) at x, (grad(phi) G)^T into the current half of the pair, u_actor (30) and the
        state cost: the opening of ``IRLActorCritic.advance``; returns (grad, grad_g_t, u_actor, state_cost)."""
        m = self.n_inputs
        half = self._half = 1 - self._half if self._started else 0
        if self._gradient_kernel is None:
            np.matmul(self._jacobian_map, x[:, :, None], out=self._grad)
        else:
            self._gradient_kernel(self._gradient_columns, self._gradient_coefficients, self._jacobian_map, x,
                                  self._grad[:, :, 0])
        grad = self._grad.reshape(self.size, self.n_terms, -1)
        grad_g_t = self._pair[:, half * m:(half + 1) * m]
        (self._products_kernel or _input_products)(input_matrix, grad, grad_g_t)
        # eq (30): u = -1/2 R^-1 G^T grad(phi)^T W2 (G^T grad(phi)^T W2 kept in _actor_products)
        u_actor = self._actor_input[:, half]
        np.matmul(grad_g_t, self.actor_weights[:, :, None], out=self._actor_products)
        if self._actor_kernel is None:
            np.multiply(self._neg_half_rinv, self._actor_products[:, :, 0], out=u_actor)
            return grad, grad_g_t, u_actor, self._state_cost * _dot(x, x)
        # a buffer of its own each step: the least-squares learner keeps the previous step's
        state_cost = self._state_cost_now
        self._actor_kernel(self._neg_half_rinv, self._actor_products, self._state_cost, x, u_actor, state_cost)
        return grad, grad_g_t, u_actor, state_cost

    def _fill_value(self, x: np.ndarray, grad: np.ndarray) -> None:
        """phi = grad(phi) x / 2 (``QuadraticBasis.fill_value``)."""
        np.matmul(grad, x[:, :, None], out=self._phi)
        self._phi *= 0.5

    def _probed(self, command: np.ndarray) -> np.ndarray:
        if self.probe is not None:
            command += self.probe(self.time)
        return command


class BatchGradientLearner(_BatchLearner):
    """``IRLActorCritic`` with the normalised gradient law (29) (either Bellman form, either integrator,
    either actor law, the probe correction on or off), for N cells.

    Parameters
    ----------
    learners : per-robot learners with equal ``learner_batch_key``.

    Attributes
    ----------
    weights : (N, 2K) W1 then W2; bellman_residual : (N,) e of the last step; probe_signal : (N, m).
    """

    def __init__(self, learners: Sequence[IRLActorCritic]):
        super().__init__(learners)
        first = self.learners[0]
        self._drive = _per_cell(lr.actor_drive for lr in self.learners)
        self._printed = first.bellman_form == "printed"
        self._exponential = first.critic_integrator == "exponential"
        self._paper_31 = first.actor_law == "paper_31"
        self._probe_correction = first.probe_correction
        k = self.n_terms
        self._current = np.zeros((self.size, 2 * k + 1))   # [phi | cumulative correction | cumulative cost]
        self.sigma = np.zeros((self.size, k))

    def reset(self) -> None:
        super().reset()
        self.sigma.fill(0.0)
        self._current.fill(0.0)
        self._cost_rate_prev = np.zeros(self.size)
        self._ring = np.empty((16, self.size, self._current.shape[1]))
        self._ring_times = [0.0] * 16
        self._head = self._count = 0

    def advance(self, x: np.ndarray, input_matrix: np.ndarray, u_applied: np.ndarray | None, h: float | None,
                behaviour: np.ndarray | None = None, tracking_error: np.ndarray | None = None) -> np.ndarray:
        """``IRLActorCritic.advance`` (gradient law) for every cell; as ``BatchLeastSquaresLearner.advance``
        (``behaviour`` and ``tracking_error`` unused)."""
        k = self.n_terms
        grad, grad_g_t, u_actor, state_cost = self._features(x, input_matrix)
        self._fill_value(x, grad)
        self._current[:, :k] = self._phi[:, :, 0]
        # u^T R u = -1/2 u^T (G^T grad(phi)^T W2) for u of (30)
        cost_rate = state_cost - 0.5 * _dot(u_actor, self._actor_products[:, :, 0])
        if self._started:
            self.time += h
            if self._probe_correction:
                # trapezoid of grad(phi) G (u_applied - u_actor(x(t))) over the step, input held
                deviation = self._actor_input - u_applied[:, None, :]
                deviation *= -0.5 * h
                self._current[:, k:2 * k] += np.matmul(deviation.reshape(self.size, 1, -1), self._pair)[:, 0]
            self._current[:, -1] += 0.5 * h * (self._cost_rate_prev + cost_rate)
        start = self._record()
        if start is not None:
            self._learn(start, h, grad_g_t, u_actor)
        self._started = True
        self._cost_rate_prev = cost_rate
        self.command[:] = u_actor
        return self._probed(self.command)

    def _record(self) -> int | None:
        """``IRLActorCritic._record``: ring rows (time first) hold every cell's record row."""
        self._ring, self._ring_times, self._head, self._count, start = record_row(
            self._ring, self._ring_times, self._head, self._count, self._current, self.time, self.window)
        return start

    def _learn(self, start: int, h: float, grad_g_t: np.ndarray, u_actor: np.ndarray) -> None:
        """``IRLActorCritic._learn`` for every cell: the residual, the critic law (29), the actor law."""
        k = self.n_terms
        window_diff = self._current - self._ring[start]
        sigma = self.sigma
        if self._probe_correction:
            np.subtract(window_diff[:, :k], window_diff[:, k:2 * k], out=sigma)
        else:
            sigma[:] = window_diff[:, :k]
        rho = window_diff[:, -1]
        # the critic's regressor: sigma (consistent), or (25)'s phi(t-T) - phi(t) = -sigma (printed)
        regressor = -sigma if self._printed else sigma
        critic = self.critic_weights
        s = _dot(regressor, regressor)
        residual = rho + _dot(critic, regressor)
        self.bellman_residual[:] = residual
        moving = (s > 0.0) & (self.critic_gain > 0.0)
        if np.count_nonzero(moving):
            normalised_gain = self.critic_gain / ((1.0 + s) * (1.0 + s))
            if self._exponential:
                # exact solution over the step of W1' = -a v (v^T W1 + rho) / (1+s)^2, v and rho held
                step = residual * -np.expm1(-h * normalised_gain * s) / s
            else:
                step = h * normalised_gain * residual
            np.subtract(critic, regressor * step[:, None], out=critic, where=moving[:, None])
        acting = self.actor_gain > 0.0
        if np.count_nonzero(acting):
            self._actor_step(h, s, grad_g_t, u_actor, acting)

    def _actor_step(self, h: float, s: np.ndarray, grad_g_t: np.ndarray, u_actor: np.ndarray,
                    acting: np.ndarray) -> None:
        actor, critic = self.actor_weights, self.critic_weights
        if not self._paper_31:
            # W2' = -alpha2 F2 (W2 - W1)
            step = actor - critic
            step *= self._metric[:, None]
        else:
            # (31) with (25)'s dphi = -sigma; D1 W2 = -2 grad(phi) G u_actor (``IRLActorCritic._actor_step``)
            step = actor * self._metric[:, None]
            step -= critic * self._drive[:, None]
            paper_dphi_w1 = -_dot(self.sigma, critic)
            drive = np.matmul(u_actor[:, None, :], grad_g_t)[:, 0]
            drive *= (-0.5 * paper_dphi_w1 / ((1.0 + s) * (1.0 + s)))[:, None]
            step += drive
        step *= (h * self.actor_gain)[:, None]
        np.subtract(actor, step, out=actor, where=acting[:, None])


class BatchLeastSquaresLearner(_BatchLearner):
    """``IRLActorCritic`` with the off-policy least-squares critic (policy or value iteration), for N cells.

    Parameters
    ----------
    learners : per-robot learners with equal ``learner_batch_key``.

    Attributes
    ----------
    weights : (N, 2K) W1 then W2 of each cell.
    bellman_residual : (N,) e of the last closed window.
    probe_signal : (N, m).
    least_squares_signals : (N, 5) critic_conditioning (2), critic_gate, critic_evaluations (2).
    supervisor : ``BatchSupervisor`` or None.
    """

    def __init__(self, learners: Sequence[IRLActorCritic]):
        super().__init__(learners)
        first = self.learners[0]
        n, k, m = self.size, self.n_terms, self.n_inputs
        self._rinv_pair = np.array([lr._rinv_pair for lr in self.learners])                      # (N, 2m, 2m)
        grams = [lr._gram for lr in self.learners]
        self._forgetting = _per_cell(g.forgetting for g in grams)
        self._gate = _per_cell(g.gate for g in grams)
        self._pd_check = np.array([g._to_matrix is not None for g in grams])
        g0 = grams[0]
        self._rows, self._cols, self._cost_index = g0._rows, g0._cols, g0._cost_index
        self._m_rows, self._m_cols, self._m_partner = g0._m_rows, g0._m_cols, g0._m_partner
        self._pair_weight = 0.25 * g0._pair_multiplicity
        size = g0.size
        basis = first.basis
        self._pair_i, self._pair_j = basis._i, basis._j
        self._half_weight = np.where(basis._i == basis._j, 1.0, 0.5)
        self._diagonal = basis._i == basis._j
        self.supervisor = (None if first.supervisor is None
                           else BatchSupervisor([lr.supervisor for lr in self.learners], k))
        self._window_start_phi = np.zeros((n, k))
        self._window_input = np.zeros((n, k))
        self._window_d = np.zeros((n, k, k))
        self._batch_pairs = np.zeros((n, _BATCH, 2 * m, k))
        self._batch_held = np.zeros((n, _BATCH, 1, 2 * m))
        self._batch_input = np.zeros((n, _BATCH + 1, 1, k))
        self._batch_d = np.zeros((n, _BATCH + 1, k, k))
        self.gram = np.zeros((n, size, size))
        self._map = np.zeros((n, k, size))
        self._map[:, :, :k] = np.eye(k)
        self._cost_map = np.zeros((n, size))
        self._cost_map[:, self._cost_index] = 1.0
        self._r = np.zeros((n, size))
        self.least_squares_signals = np.zeros((n, 5))
        self._value_iteration = first.improvement == "value_iteration"
        self._value_iteration_step = _per_cell(lr.value_iteration_step for lr in self.learners)
        self._sweeps = first.value_iteration_sweeps
        self._phi_prev = np.zeros((n, k))
        self._window_phi_integral = np.zeros((n, k))
        self._window_cost = np.zeros(n)
        self._state_cost_prev = np.zeros(n)
        self._record_kernel = compiled.chosen(_record_step_kernel)
        self._window_d_kernel = compiled.chosen(_add_window_d_kernel) if self._gemm_kernels else None
        self._pull_kernel = compiled.chosen(_pull_actor_kernel)

    def reset(self) -> None:
        super().reset()
        if self.supervisor is not None:
            self.supervisor.reset()
        self.gram.fill(0.0)
        self._windows = 0
        self._accepted = np.zeros(self.size, dtype=np.int64)
        self._rejected = np.zeros(self.size, dtype=np.int64)
        self._eigenvalues = np.full((self.size, 2), math.nan)
        self._actor_on = np.zeros(self.size, dtype=bool)
        self._critic_gate = np.zeros(self.size)
        self._publish()

    def hand_back(self, cells) -> None:
        """W1, W2 and the Gram of every recorded window with its counts into the per-robot learners of
        ``cells``: what ``IRLActorCritic.least_squares_fixed_point`` reads, as the run alone leaves them."""
        super().hand_back(cells)
        for i in cells:
            gram = self.learners[i]._gram
            gram.gram[:] = self.gram[i]
            gram.windows, gram.accepted, gram.rejected = self._windows, int(self._accepted[i]), int(self._rejected[i])
            gram.eigenvalues[:] = self._eigenvalues[i]

    def _publish(self) -> None:
        block = self.least_squares_signals
        block[:, 0:2] = self._eigenvalues
        block[:, 2], block[:, 3], block[:, 4] = self._critic_gate, self._accepted, self._rejected

    def _clear_window(self, state_cost: np.ndarray) -> None:
        self._window_start_phi[:] = self._phi[:, :, 0]
        self._phi_prev[:] = self._phi[:, :, 0]
        self._window_phi_integral.fill(0.0)
        self._window_input.fill(0.0)
        self._window_d.fill(0.0)
        self._steps = 0
        self._half_h: list[float] = []
        self._window_cost.fill(0.0)
        self._window_elapsed = 0.0
        self._state_cost_prev[:] = state_cost

    def advance(self, x: np.ndarray, input_matrix: np.ndarray, u_applied: np.ndarray | None, h: float | None,
                behaviour: np.ndarray | None = None, tracking_error: np.ndarray | None = None) -> np.ndarray:
        """``IRLActorCritic.advance`` for every cell.

        Parameters
        ----------
        x : (N, n) states; input_matrix : (N, n, m) G(x); u_applied : (N, m) or None (first call);
        h : the step [s] (common), None on the first call.
        behaviour : (N, m) the behaviour policy's input at x (with a behaviour policy).
        tracking_error : (N,) the supervisor's error at x (with a supervisor).

        Returns
        -------
        (N, m) what to apply over the next step (an internal buffer).
        """
        grad, grad_g_t, u_actor, state_cost = self._features(x, input_matrix)
        if self._value_iteration:
            self._fill_value(x, grad)   # phi every step, for int phi dt
        if self.supervisor is not None:
            self.supervisor.observe(tracking_error)
        self._least_squares_step(x, grad, u_applied, h, state_cost)
        command = self.command
        if self.behaviour:
            if self.supervisor is None:
                command[:] = behaviour
            else:
                np.copyto(command, behaviour)
                np.copyto(command, u_actor, where=self.supervisor.learned[:, None])
        else:
            command[:] = u_actor
        return self._probed(command)

    def _least_squares_step(self, x: np.ndarray, grad: np.ndarray, u_applied: np.ndarray | None, h: float | None,
                            state_cost: np.ndarray) -> None:
        if not self._started:
            self._started = True
            self._fill_value(x, grad)
            self._clear_window(state_cost)
            return
        self.time += h
        half_h = 0.5 * h
        n, m = self._steps, self.n_inputs
        if self._record_kernel is None:
            self._batch_pairs[:, n] = self._pair
            held = u_applied * half_h
            self._batch_held[:, n, 0, :m] = held
            self._batch_held[:, n, 0, m:] = held
            self._window_cost += half_h * (self._state_cost_prev + state_cost)
            self._state_cost_prev[:] = state_cost
        else:
            self._record_kernel(self._pair, u_applied, half_h, state_cost, self._state_cost_prev, self._window_cost,
                                self._batch_pairs, self._batch_held, n)
        self._half_h.append(half_h)
        self._steps = n + 1
        if n + 1 == _BATCH:
            self._sum_batch()
        if self._value_iteration:
            # int phi dt by the trapezoid, as the other sums
            trapezoid = self._phi_prev + self._phi[:, :, 0]
            trapezoid *= half_h
            self._window_phi_integral += trapezoid
            self._phi_prev[:] = self._phi[:, :, 0]
        self._window_elapsed += h
        if self._window_elapsed >= self.window * (1.0 - 1e-9):
            self._fill_value(x, grad)
            self._close_window(state_cost)
        if self._pull_kernel is not None:
            self._pull_kernel(self._actor_on, self.actor_gain, self._metric, h, self.critic_weights, self.actor_weights)
            return
        pulling = self._actor_on & (self.actor_gain > 0.0)
        if np.count_nonzero(pulling):
            # W2' = -alpha2 F2 (W2 - W1) solved exactly over the step (W1 is held between windows)
            decay = -np.expm1(-self.actor_gain * self._metric * h)
            pull = self.actor_weights - self.critic_weights
            pull *= decay[:, None]
            np.subtract(self.actor_weights, pull, out=self.actor_weights, where=pulling[:, None])

    def _sum_batch(self) -> None:
        """``IRLActorCritic._sum_batch`` for every cell: the steps' terms added in step order."""
        n = self._steps
        if n == 0:
            return
        pairs = self._batch_pairs[:, :n]
        terms = self._batch_input
        terms[:, 0, 0] = self._window_input
        np.matmul(self._batch_held[:, :n], pairs, out=terms[:, 1:n + 1])
        np.add.reduce(terms[:, :n + 1], axis=1, out=self._window_input[:, None, :])
        if self._window_d_kernel is None:
            _add_window_d(self._window_d, pairs, self._rinv_pair, self._half_h, self._batch_d)
        else:
            self._window_d_kernel(self._window_d, pairs, self._rinv_pair, np.array(self._half_h))
        self._steps = 0
        self._half_h = []

    def _build_maps(self) -> None:
        actor = self.actor_weights
        self._map[:, self._m_rows, self._m_cols] = -0.5 * actor[:, self._m_partner]
        self._cost_map[:, self.n_terms:self._cost_index] = self._pair_weight * actor[:, self._rows] * actor[:, self._cols]

    def _close_window(self, state_cost: np.ndarray) -> None:
        """``IRLActorCritic._close_window`` with ``OffPolicyGram`` for every cell."""
        k, end = self.n_terms, self._cost_index
        self._sum_batch()
        a = self._phi[:, :, 0] - self._window_start_phi
        a -= self._window_input
        r = self._r
        r[:, :k] = a
        r[:, k:end] = self._window_d[:, self._rows, self._cols]
        r[:, end] = self._window_cost
        if self._value_iteration:
            r[:, end + 1:] = self._window_phi_integral
        self._build_maps()
        sigma = np.matmul(self._map, r[:, :, None])[:, :, 0]
        self.bellman_residual[:] = _dot(self._cost_map, r) + _dot(self.critic_weights, sigma)
        # (1 + a^T a) ** 2 as the per-robot learner rounds it: Python's float power (libm's pow), which
        # differs in the last bit from the product x x (numpy's square and power) on ~0.1% of arguments
        weight = 1.0 / np.array([(1.0 + dot) ** 2 for dot in _dot(a, a).tolist()])
        self.gram *= self._forgetting[:, None, None]
        self.gram += weight[:, None, None] * (r[:, :, None] * r[:, None, :])
        self._windows += 1
        evaluating = self.critic_gain > 0.0
        accepted = np.zeros(self.size, dtype=bool)
        if np.count_nonzero(evaluating):
            critic, accepted, eigenvalues = self._evaluate()
            np.copyto(self._eigenvalues, eigenvalues, where=evaluating[:, None])
            accepted &= evaluating
            self._accepted += accepted
            self._rejected += evaluating & ~accepted
            np.copyto(self._critic_gate, accepted.astype(float), where=evaluating)
            np.copyto(self.critic_weights, critic, where=accepted[:, None])
            self._actor_on |= accepted
        if self.supervisor is not None:
            positive = _lowest_eigenvalue(self._to_matrix(self.actor_weights)) > 0.0
            self.supervisor.window_closed(self.time, accepted, self.actor_weights, positive)
        self._publish()
        self._clear_window(state_cost)

    def _to_matrix(self, weights: np.ndarray) -> np.ndarray:
        """``QuadraticBasis.weights_to_matrix`` for each row of ``weights`` (rows, K)."""
        n = self.n_states
        matrix = np.zeros((len(weights), n, n))
        half = self._half_weight * weights
        matrix[:, self._pair_i, self._pair_j] += half
        matrix[:, self._pair_j, self._pair_i] += np.where(self._diagonal, 0.0, half)
        return matrix

    def _gated(self, normal: np.ndarray, eigenvalues: np.ndarray):
        """``OffPolicyGram._gated`` for every cell's normal matrix (N, K, K): (cells that pass, their scale
        and unit-diagonal form); the extreme eigenvalues go to ``eigenvalues`` (NaN where the diagonal is
        not positive or the matrix not finite)."""
        diagonal = np.diagonal(normal, axis1=1, axis2=2)
        regular = (diagonal > 0.0).all(axis=1) & np.isfinite(normal).all(axis=(1, 2))
        eigenvalues.fill(math.nan)
        if not np.count_nonzero(regular):
            return np.zeros(0, dtype=np.int64), None, None
        scale = 1.0 / np.sqrt(diagonal[regular])
        equilibrated = normal[regular] * (scale[:, :, None] * scale[:, None, :])
        try:
            spectrum = np.linalg.eigvalsh(equilibrated)
        except np.linalg.LinAlgError:
            spectrum = np.array([_eigenvalues_or_nan(e) for e in equilibrated])
        eigenvalues[regular] = spectrum[:, [0, -1]]
        gated = spectrum[:, 0] > self._gate[regular] * spectrum[:, -1]
        return np.flatnonzero(regular)[gated], scale[gated], equilibrated[gated]

    def _admissible(self, weights: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """``OffPolicyGram._admissible`` of each row of ``weights`` (the cells ``cells``)."""
        admissible = np.isfinite(weights).all(axis=1)
        checked = admissible & self._pd_check[cells]
        if np.count_nonzero(checked):
            admissible[checked] = _lowest_eigenvalue(self._to_matrix(weights[checked])) > 0.0
        return admissible

    def _evaluate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``OffPolicyGram.solve`` of the current actor for every cell, or with value iteration
        ``OffPolicyGram.value_iteration`` from W1: critic (N, K), accepted (N,) and the equilibrated
        normal matrix's extreme eigenvalues (N, 2)."""
        critic = np.full((self.size, self.n_terms), math.nan)
        accepted = np.zeros(self.size, dtype=bool)
        eigenvalues = np.full((self.size, 2), math.nan)
        if self._value_iteration:
            cells, solved = self._value_iterate(eigenvalues)
        else:
            gram_map = np.matmul(self.gram, self._map.transpose(0, 2, 1))
            s = np.matmul(self._map, gram_map)
            c = np.matmul(gram_map.transpose(0, 2, 1), self._cost_map[:, :, None])[:, :, 0]
            cells, scale, equilibrated = self._gated(s, eigenvalues)
            if len(cells):
                rhs = (scale * c[cells])[:, :, None]
                solved = -scale * _solve_or_nan(equilibrated, rhs)[:, :, 0]
        if len(cells):
            critic[cells] = solved
            accepted[cells] = self._admissible(solved, cells)
        return critic, accepted, eigenvalues

    def _value_iterate(self, eigenvalues: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """``OffPolicyGram._value_iteration_steps`` for every cell: (the cells whose fit of c passed the
        gate, their weights after the sweeps)."""
        k, end = self.n_terms, self._cost_index
        phi_rows = self.gram[:, end + 1:]                     # Phi Gamma, (N, K, size)
        cells, scale, equilibrated = self._gated(phi_rows[:, :, end + 1:], eigenvalues)
        if not len(cells):
            return cells, None
        # c(W) = (Phi Gamma Phi^T)^-1 Phi Gamma m_h(W): the projection once, then a product per sweep
        projection = scale[:, :, None] * _solve_or_nan(equilibrated, scale[:, :, None] * phi_rows[cells])
        on_a, on_d, on_q = projection[:, :, :k], projection[:, :, k:end], projection[:, :, end]
        rows, cols, multiplicity = self._rows, self._cols, -self._pair_weight   # -1/4 of the pair multiplicity
        weights = self.critic_weights[cells].copy()
        step = self._value_iteration_step[cells][:, None]
        for _ in range(self._sweeps):
            quadratic = multiplicity * weights[:, rows] * weights[:, cols]
            residual = np.matmul(on_a, weights[:, :, None])[:, :, 0] + np.matmul(on_d, quadratic[:, :, None])[:, :, 0]
            residual += on_q
            weights += step * residual
        return cells, weights
