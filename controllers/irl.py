"""Online integral-reinforcement-learning actor-critic (paper eqs 19-31) for xdot = f(x) + G(x) u.

The learner knows the input map G(x), the cost r(x, u) = Q(x) + u^T R u (19) and a basis phi
(``controllers.basis``); it never evaluates the drift f. Its caller steps it once per control
period with the state it measured and the input that was actually applied over the period that
just ended, and applies what it returns::

    u = learner.update(x, None, None)          # first call after reset: starts the record
    for k in range(n_steps):
        u_applied = saturate(u)                # whatever the caller does to the input...
        x = plant_step(x, u_applied, h)
        u = learner.update(x, u_applied, h)    # ...it reports what was applied

What is learned, per step (the consistent completed form; see the options for the printed one):

* the window [t - T, t] slides one step at a time: (29) is a continuous-time law written for every
  t, and a residual per step (rather than one per window, accumulate-and-reset) gives it T/h times
  as many equations and no learning delay of up to T. The record is a ring buffer of T/h rows of
  phi and cumulative integrals, so a window's integrals are one subtraction;
* sigma = phi(x(t)) - phi(x(t-T)) - int_{t-T}^t grad(phi) G (u_applied - u_actor) dt and
  rho = int_{t-T}^t Q(x) + u_actor^T R u_actor dt. The value of the actor's policy satisfies
  V(x(t)) - V(x(t-T)) = -rho + int grad(V) G (u_applied - u_actor), so the residual
  e = rho + W1^T sigma (27-28) vanishes at the answer whatever is added to the actor's input
  (probing, saturation by the caller, the one-step hold of the input);
* critic (29): W1' = -alpha1 sigma / (1 + sigma^T sigma)^2 * e, normalised gradient descent on e^2/2;
* actor (30): u_actor = -1/2 R^-1 G^T grad(phi)^T W2, tuned by W2' = -alpha2 F2 (W2 - W1).

Integrals over each step are trapezoidal (input held over the step, state at both ends). The
critic law is integrated exactly over the step with sigma and rho held (it is linear in W1 with
a rank-one matrix: the residual decays by exp(-alpha1 h s / (1 + s)^2), s = sigma^T sigma), so
it is stable at any gain; forward Euler, an option, needs alpha1 h s / (1 + s)^2 < 2, which holds
for every s only if alpha1 h < 8. The actor law is forward Euler, after the critic step, with the
new W1 (stable for alpha2 h |eig(F2)| < 2).

``critic_law="least_squares"`` replaces (29) by off-policy batch least squares
(``controllers.least_squares``): the step integrals of grad(phi) G u_applied,
grad(phi) G R^-1 G^T grad(phi)^T and Q(x) are summed over non-overlapping windows of length T;
each closed window enters one Gram, and the current actor is evaluated from all of it once per
window. The evaluation replaces W1 only when it passes the conditioning gate and P(W1) > 0, and
the actor law runs only once a first evaluation was accepted: before that no weight moves.
``improvement="value_iteration"`` replaces the evaluation by value-iteration steps on the same
Gram (Bian & Jiang 2016, ``OffPolicyGram.value_iteration``): no positive-definite evaluation of
the current actor is needed.

Behaviour input (least-squares critic only): with ``behaviour``, a policy x -> u that the caller
supplies (a stabilising one that needs no more than the learner knows), the learner returns
behaviour(x) + probe instead of u_actor + probe; its windows record the applied input as always, so
the target policy (30) is evaluated and improved off-policy meanwhile. A ``supervisor``
(``controllers.supervision.HandOverSupervisor``) hands the plant to u_actor once the learning has
settled and back to the behaviour if the error grows; without one the behaviour drives throughout.
"""

from __future__ import annotations

import math
import struct
from typing import Callable, Literal

import numpy as np

from controllers.basis import PolynomialBasis
from controllers.least_squares import OffPolicyGram
from controllers.probing import MultiSineProbe
from controllers.stepping import checked_step, dot
from controllers.supervision import HandOverSupervisor

# steps of least-squares window terms summed per batched product (IRLActorCritic._sum_batch)
_BATCH = 128

BellmanForm = Literal["consistent", "printed"]
ActorLaw = Literal["pull_to_critic", "paper_31"]
CriticIntegrator = Literal["exponential", "euler"]
CriticLaw = Literal["gradient", "least_squares"]
CRITIC_LAWS: tuple[str, ...] = ("gradient", "least_squares")
Improvement = Literal["policy_iteration", "value_iteration"]
IMPROVEMENTS: tuple[str, ...] = ("policy_iteration", "value_iteration")
BELLMAN_FORMS: tuple[str, ...] = ("consistent", "printed")
ACTOR_LAWS: tuple[str, ...] = ("pull_to_critic", "paper_31")
CRITIC_INTEGRATORS: tuple[str, ...] = ("exponential", "euler")

MatrixOrFunction = np.ndarray | Callable[[np.ndarray], np.ndarray]


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ValueError(f"{name}: expected one of {allowed}, got {value!r}")
    return value


def _positive_definite(name: str, matrix: np.ndarray, size: int) -> np.ndarray:
    matrix = np.atleast_2d(np.asarray(matrix, dtype=float))
    if matrix.shape == (1, 1) and size > 1:
        matrix = matrix[0, 0] * np.eye(size)
    if matrix.shape != (size, size):
        raise ValueError(f"{name}: expected a scalar or a ({size}, {size}) matrix, got shape {matrix.shape}")
    if not np.allclose(matrix, matrix.T) or np.linalg.eigvalsh(0.5 * (matrix + matrix.T)).min() <= 0:
        raise ValueError(f"{name}: expected a symmetric positive-definite matrix")
    return matrix


def _diagonal(matrix: np.ndarray | None) -> np.ndarray | None:
    """The diagonal of ``matrix`` if nothing is off it, else None.

    A diagonal matrix times a vector is the elementwise product, to the bit (each row of the
    matrix product has one non-zero term), for one cheaper numpy call.
    """
    if matrix is None or np.any(matrix - np.diag(np.diag(matrix))):
        return None
    return np.diag(matrix).copy()


def _gain_matrix(name: str, value, size: int) -> np.ndarray | float:
    """A scalar stays a scalar (cheaper per step); a matrix must be (size, size)."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        if not array > 0:
            raise ValueError(f"{name}: expected a positive scalar or a ({size}, {size}) matrix, got {value}")
        return float(array)
    if array.shape != (size, size):
        raise ValueError(f"{name}: expected a positive scalar or a ({size}, {size}) matrix, got shape {array.shape}")
    return array


def record_row(ring: np.ndarray, times: list[float], head: int, count: int, row: np.ndarray, now: float,
               window: float) -> tuple[np.ndarray, list[float], int, int, int | None]:
    """Append ``row`` (recorded at ``now``) to the ring of a window sliding one step at a time.

    The window start is the latest recorded instant at least ``window`` before now; older rows are
    dropped as the window slides. The ring's rows are ``ring[i]`` (any trailing shape: one learner's
    record row, or a batch's rows of all its cells), their times ``times[i]``; it grows (doubles) if a
    smaller step ever needs more rows per window.

    Returns
    -------
    ring, times : the ring (a new one if it grew), head (the next row to write), count (rows held,
        the oldest at (head - count) mod capacity), and the window start row, None if not yet full.
    """
    capacity = len(times)
    if count == capacity:
        oldest = (head - count) % capacity
        ring = np.concatenate([np.roll(ring, -oldest, axis=0), np.empty_like(ring)])
        times = times[oldest:] + times[:oldest] + [0.0] * capacity
        head, capacity = count, 2 * capacity
    ring[head] = row
    times[head] = now
    head = (head + 1) % capacity
    count += 1
    # tolerance against the round-off of summed steps, far below any step
    horizon = now - window + 1e-9 * window
    oldest = (head - count) % capacity
    while count > 1 and times[(oldest + 1) % capacity] <= horizon:
        oldest = (oldest + 1) % capacity
        count -= 1
    return ring, times, head, count, (oldest if times[oldest] <= horizon else None)


class IRLActorCritic:
    """Online IRL actor-critic for a control-affine system with unknown drift.

    Parameters
    ----------
    basis : PolynomialBasis
        phi(x) and its Jacobian (``controllers.basis``); its size K sets the weights.
    input_matrix : ndarray, shape (n, m), or callable x -> ndarray (n, m)
        G(x). A callable may return the same array each call (it is read, not kept).
    state_cost : ndarray, shape (n, n), or callable x -> float
        Q(x) of (19): a positive-definite matrix (Q(x) = x^T Q x) or a function.
    input_cost : float or ndarray, shape (m, m)
        R of (19), symmetric positive definite.
    window : float
        T [s], the integral-reinforcement interval of (23)-(29).
    critic_gain : float
        alpha1 of (29), >= 0 (0 freezes the critic).
    actor_gain : float
        alpha2 of (31), >= 0 (0 freezes the actor).
    critic_weights : array_like, shape (K,)
        W1(0).
    actor_weights : array_like, shape (K,), optional
        W2(0); default a copy of ``critic_weights``.
    actor_law : {"pull_to_critic", "paper_31"}, default "pull_to_critic"
        "pull_to_critic": W2' = -alpha2 F2 (W2 - W1), the form public implementations of
        Vamvoudakis-Lewis 2010 use. "paper_31": (31) with the sizes made to fit, see Notes.
    actor_metric : float or ndarray (K, K), default 1.0
        F2 of (31).
    actor_drive : float or ndarray (K, K), optional
        F1 of (31), used by "paper_31" only; default equal to F2.
    bellman_form : {"consistent", "printed"}, default "consistent"
        Sign convention of the residual, see Notes.
    probe : MultiSineProbe, optional
        Probing signal added to the actor's input (persistence of excitation); its
        ``stop_time`` switches it off. ``reset(seed)`` reseeds it.
    probe_correction : bool, default True
        Subtract int grad(phi) G (u_applied - u_actor) from sigma. False is the ablation: the
        learner then treats the applied input as if it were its own policy's.
    critic_integrator : {"exponential", "euler"}, default "exponential"
        Exact step of (29) with sigma and rho held over the step, or forward Euler.
    critic_law : {"gradient", "least_squares"}, default "gradient"
        "gradient": the normalised law (29), the paper's. "least_squares": off-policy batch least
        squares over non-overlapping windows of length ``window`` (module docstring); it needs
        ``actor_law="pull_to_critic"``, ``bellman_form="consistent"`` and the probe correction,
        and ignores ``critic_gain`` (the evaluation is a solve, not a rate) except that 0 freezes it.
    forgetting_time : float, default inf
        least_squares: time constant tau [s] of the Gram's forgetting, factor exp(-T / tau) per
        window (inf keeps every window: the all-data Gram).
    conditioning_gate : float, default 1e-6
        least_squares: an evaluation is accepted only if lambda_min / lambda_max of its normal
        matrix, equilibrated to a unit diagonal, exceeds this.
    positive_definite_check : bool, default True
        least_squares, quadratic bases: accept an evaluation only if its P is positive definite.
    improvement : {"policy_iteration", "value_iteration"}, default "policy_iteration"
        least_squares: W1 is the evaluation of the current actor (policy iteration, with the actor
        law as the improvement), or ``value_iteration_sweeps`` steps of value iteration of size
        ``value_iteration_step`` per window from the current W1 (module docstring).
    value_iteration_step, value_iteration_sweeps : float > 0, int >= 1, defaults 0.1, 100
        eps of W <- W + eps c(W) (in the units of the learner's time: an Euler step of the
        Riccati flow) and the steps per window.
    behaviour : callable x -> ndarray (m,), optional
        least_squares: the behaviour policy that drives until hand-over (module docstring). It
        may return the same buffer each call.
    supervisor : HandOverSupervisor, optional
        Decides when u_actor takes over from ``behaviour`` (needs ``behaviour``).

    Attributes
    ----------
    critic_weights, actor_weights : ndarray, shape (K,)
        W1 and W2, updated in place.
    weights : ndarray, shape (2K,)
        W1 then W2: a view of the same memory, for copying both at once.
    bellman_residual : float
        e of the last step (0 until the first full window).
    sigma : ndarray, shape (K,)
        The regressor of the last update (corrected phi difference, see Notes).
    actor_input : ndarray, shape (m,)
        u_actor (30) at the last state.
    probe_signal : ndarray, shape (m,)
        The probe added to it at the last state (zeros without a probe).
    time : float
        Sum of the steps ``h`` since reset [s].
    signal_sizes : dict of str to int
        Names and lengths of the signals ``write_signals`` writes, in order.

    Notes
    -----
    Printed vs consistent forms (equation numbers are the paper's):

    * ``bellman_form``. (24) and (27) read int_t^{t+T} r + W^T phi(x(t)) - W^T phi(x(t+T)); with
      the true value V(t) - V(t+T) = int r, so that residual is 2 int r, not 0, and (25)'s
      reversed limits of p do not agree with (24). (29) integrates over the causal window
      [t-T, t] with (25)'s Delta phi = phi(start) - phi(end) = -(phi(t) - phi(t-T)).
      "consistent" uses v = sigma (phi(t) - phi(t-T), corrected), residual rho + W1^T sigma,
      zero at the answer. "printed" uses v = -sigma as (25) and (29) print it: gradient
      descent then drives W1 toward minus the value (a negative-definite "value").
    * ``actor_law="paper_31"``: (31) is W2' = -alpha2 (F2 W2 - F1 Delta phi^T W1)
      - alpha2/4 D1 W2 Delta phi^T W1 / (1 + Delta phi^T Delta phi)^2. With the paper's
      F1 = 10 eye(9), F1 Delta phi^T W1 is a 9x9 matrix and cannot be added to F2 W2; the
      product of that size that fits is F1 W1, used here (so F1 = F2 makes the first bracket
      the pull-to-critic law). D1 is not defined in the paper: it is Vamvoudakis-Lewis 2010's
      D1 = grad(phi) G R^-1 G^T grad(phi)^T at the current state. Delta phi is (25)'s sign,
      -sigma, with which the printed -1/4 term has the sign of Vamvoudakis-Lewis 2010.
    """

    def __init__(self, basis: PolynomialBasis, input_matrix: MatrixOrFunction,
                 state_cost: MatrixOrFunction, input_cost, window: float, critic_gain: float,
                 actor_gain: float, critic_weights, actor_weights=None, *,
                 actor_law: ActorLaw = "pull_to_critic", actor_metric=1.0, actor_drive=None,
                 bellman_form: BellmanForm = "consistent", probe: MultiSineProbe | None = None,
                 probe_correction: bool = True, critic_integrator: CriticIntegrator = "exponential",
                 critic_law: CriticLaw = "gradient", forgetting_time: float = math.inf,
                 conditioning_gate: float = 1e-6, positive_definite_check: bool = True,
                 improvement: Improvement = "policy_iteration", value_iteration_step: float = 0.1,
                 value_iteration_sweeps: int = 100, behaviour: Callable[[np.ndarray], np.ndarray] | None = None,
                 supervisor: HandOverSupervisor | None = None):
        if not isinstance(basis, PolynomialBasis):
            raise ValueError(f"basis: expected a controllers.basis basis, got {type(basis).__name__}")
        self.basis = basis
        n, k = basis.n_states, basis.n_terms
        self.n_states, self.n_terms = n, k

        if callable(input_matrix):
            self._input_matrix_fn = input_matrix
            g_sample = np.asarray(input_matrix(np.zeros(n)), dtype=float)
            self._input_matrix = None
        else:
            self._input_matrix_fn = None
            g_sample = self._input_matrix = np.array(input_matrix, dtype=float)
        if g_sample.ndim != 2 or g_sample.shape[0] != n:
            raise ValueError(f"input_matrix: expected shape ({n}, m), got {g_sample.shape}")
        m = self.n_inputs = g_sample.shape[1]

        if callable(state_cost):
            self._state_cost_fn, self._state_cost_matrix = state_cost, None
        else:
            self._state_cost_fn = None
            self._state_cost_matrix = _positive_definite("state_cost", state_cost, n)
        self.input_cost = _positive_definite("input_cost", input_cost, m)
        # u_actor = -1/2 R^-1 (G^T grad(phi)^T W2), eq (30): the constant factor once
        self._neg_half_rinv = -0.5 * np.linalg.inv(self.input_cost)
        self._neg_half_rinv_diagonal = _diagonal(self._neg_half_rinv)
        self._state_cost_diagonal = _diagonal(self._state_cost_matrix)
        # Q = q I (the paper's): x^T Q x = q x.x, one product
        self._state_cost_scalar = (float(self._state_cost_diagonal[0]) if self._state_cost_diagonal is not None
                                   and np.all(self._state_cost_diagonal == self._state_cost_diagonal[0]) else None)

        if not window > 0:
            raise ValueError(f"window: expected T > 0 [s], got {window}")
        if not critic_gain >= 0:
            raise ValueError(f"critic_gain: expected alpha1 >= 0, got {critic_gain}")
        if not actor_gain >= 0:
            raise ValueError(f"actor_gain: expected alpha2 >= 0, got {actor_gain}")
        self.window, self.critic_gain, self.actor_gain = float(window), float(critic_gain), float(actor_gain)

        self.actor_law = _choice("actor_law", actor_law, ACTOR_LAWS)
        self.bellman_form = _choice("bellman_form", bellman_form, BELLMAN_FORMS)
        self.critic_integrator = _choice("critic_integrator", critic_integrator, CRITIC_INTEGRATORS)
        self.actor_metric = _gain_matrix("actor_metric", actor_metric, k)
        self.actor_drive = _gain_matrix("actor_drive", actor_metric if actor_drive is None else actor_drive, k)
        if probe is not None and (not isinstance(probe, MultiSineProbe) or probe.n_inputs != m):
            raise ValueError(f"probe: expected a MultiSineProbe with n_inputs = {m}")
        self.probe = probe
        self.probe_correction = bool(probe_correction)
        self.critic_law = _choice("critic_law", critic_law, CRITIC_LAWS)
        self.improvement = _choice("improvement", improvement, IMPROVEMENTS)
        if not value_iteration_step > 0:
            raise ValueError(f"value_iteration_step: expected eps > 0, got {value_iteration_step}")
        if int(value_iteration_sweeps) != value_iteration_sweeps or value_iteration_sweeps < 1:
            raise ValueError(f"value_iteration_sweeps: expected an integer >= 1, got {value_iteration_sweeps}")
        self.value_iteration_step, self.value_iteration_sweeps = float(value_iteration_step), int(value_iteration_sweeps)
        self._value_iteration = self.improvement == "value_iteration"
        if (behaviour is not None or supervisor is not None or self._value_iteration) and critic_law != "least_squares":
            raise ValueError("behaviour, supervisor and improvement = 'value_iteration' need critic_law = 'least_squares'")
        if behaviour is not None and not callable(behaviour):
            raise ValueError("behaviour: expected a callable x -> u")
        if supervisor is not None and (behaviour is None or not isinstance(supervisor, HandOverSupervisor)):
            raise ValueError("supervisor: expected a HandOverSupervisor, with a behaviour policy to hand over from")
        self.behaviour, self.supervisor = behaviour, supervisor
        self._gram = None
        if self.critic_law == "least_squares":
            self._gram = self._least_squares_gram(forgetting_time, conditioning_gate, positive_definite_check)

        self._initial_critic = self._weights("critic_weights", critic_weights)
        self._initial_actor = (self._initial_critic.copy() if actor_weights is None
                               else self._weights("actor_weights", actor_weights))
        # W1 and W2 as the two rows of one block, so that a signal row takes both with one copy
        self._weight_block = np.array([self._initial_critic, self._initial_actor])
        self.critic_weights, self.actor_weights = self._weight_block
        self.weights = self._weight_block.reshape(-1)

        # Per-step buffers: the update path allocates no arrays of its own.
        # The current record row: [phi (K) | cumulative correction integral (K) | cumulative cost];
        # its time is kept beside it in a plain list (cheaper to scan than array elements)
        self._current = np.zeros(2 * k + 1)
        self._phi, self._cumulative = self._current[:k], self._current[k:2 * k + 1]
        self._correction = self._current[k:2 * k]
        self._grad = np.zeros((k, n))
        self._grad_t = self._grad.T
        # (grad(phi) G)^T at the previous and the current state, as two halves of one block so that
        # the step's correction integral is one product; ``_half`` is the current one
        self._grad_g_t_pair = np.zeros((2 * m, k))
        self._actor_input_pair = np.zeros((2, m))
        self._grad_g_t_halves = (self._grad_g_t_pair[:m], self._grad_g_t_pair[m:])
        self._actor_input_halves = tuple(self._actor_input_pair)
        self._deviation = np.zeros((2, m))
        self._deviation_flat = self._deviation.reshape(-1)
        # with a probe, its own output buffer: the probe writes there, nothing is copied per step
        self.probe_signal = np.zeros(m) if probe is None else probe.signal
        self._command = np.zeros(m)
        self._m_buf, self._n_buf = np.empty(m), np.empty(n)
        self._k_buf, self._k_buf2 = np.empty(k), np.empty(k)
        self.sigma = np.zeros(k)
        self._window_diff = np.empty(2 * k + 1)
        self._diff_phi, self._diff_correction = self._window_diff[:k], self._window_diff[k:2 * k]
        self._control_phi, self._control_grad = np.empty(k), np.zeros((k, n))
        self._control_grad_g_t = np.empty((m, k))
        self._control_out = np.empty(m)
        self.signal_sizes = {"critic_weights": k, "actor_weights": k, "bellman_residual": 1,
                             "actor_input": m, "probe_signal": m}
        if self._gram is not None:
            # the window sums of the least-squares critic: int grad(phi) G u_applied, the D integral,
            # int Q; the step's D increment from both ends of the (previous | current) block
            self._window_start_phi = np.zeros(k)
            self._window_input = np.zeros(k)
            self._window_d = np.zeros((k, k))
            # The step terms of the two matrix sums are batched (_sum_batch): a step stores its
            # (previous | current) block, u_applied h/2 at both ends and h/2; every _BATCH steps
            # and at a window's end each product runs once over the batch, the same BLAS call per
            # step as a product of its own, and the sums add the steps in order: the same bits,
            # five numpy calls fewer per step. Row 0 of the term buffers carries the sum so far.
            self._batch_pairs = np.zeros((_BATCH, 2 * m, k))
            self._batch_held = np.zeros((_BATCH, 1, 2 * m))
            self._batch_half_h: list[float] = []   # one per batched step
            self._batch_scaled_rinv = np.zeros((_BATCH, 2 * m, 2 * m))
            self._batch_weighted = np.zeros((_BATCH, 2 * m, k))
            self._batch_input = np.zeros((_BATCH + 1, 1, k))
            self._batch_d = np.zeros((_BATCH + 1, k, k))
            # u_applied h/2 at both ends of the step, written as floats in one struct write
            self._held_memory = memoryview(self._batch_held.reshape(-1))
            self._held_bytes = 2 * m * self._batch_held.itemsize
            self._pack_held = struct.Struct(f"{2 * m}d").pack_into
            # critic_conditioning, critic_gate, critic_evaluations: they change once per window,
            # so they are kept as one block, copied once into each signal row
            self._least_squares_signals = np.zeros(5)
            self._a = np.zeros(k)
            # value iteration's int phi dt over the window, and phi at the step's start
            self._window_phi_integral = np.zeros(k)
            self._phi_prev = np.zeros(k)
            # R^-1 at both ends of the step (times each step's h/2 in _sum_batch)
            self._rinv_pair = np.kron(np.eye(2), np.linalg.inv(self.input_cost))
            self._actor_decay_step = math.nan
            self.signal_sizes.update({"critic_conditioning": 2, "critic_gate": 1, "critic_evaluations": 2})
        self.reset()

    def _least_squares_gram(self, forgetting_time: float, gate: float, positive_definite_check: bool) -> OffPolicyGram:
        if self.actor_law != "pull_to_critic" or self.bellman_form != "consistent" or not self.probe_correction:
            raise ValueError("critic_law = 'least_squares': expected actor_law = 'pull_to_critic', "
                             "bellman_form = 'consistent' and probe_correction = True")
        if not forgetting_time > 0:
            raise ValueError(f"forgetting_time: expected tau > 0 [s] (inf: no forgetting), got {forgetting_time}")
        if not 0.0 < gate < 1.0:
            raise ValueError(f"conditioning_gate: expected a ratio in (0, 1), got {gate}")
        self._to_matrix = getattr(self.basis, "weights_to_matrix", None)
        to_matrix = self._to_matrix if positive_definite_check else None
        return OffPolicyGram(self.n_terms, math.exp(-self.window / forgetting_time), gate, to_matrix,
                             value_iteration=self._value_iteration)

    def _weights(self, name: str, value) -> np.ndarray:
        weights = np.array(value, dtype=float).reshape(-1)
        if weights.shape != (self.n_terms,) or not np.all(np.isfinite(weights)):
            raise ValueError(f"{name}: expected {self.n_terms} finite weights, got shape {np.shape(value)}")
        return weights

    @property
    def actor_input(self) -> np.ndarray:
        """u_actor (30) at the last state given to ``update``, shape (m,) (a view)."""
        return self._actor_input_pair[self._half]

    def reset(self, seed: int | None = None) -> None:
        """Restore W1(0), W2(0), clear the record and the time.

        Parameters
        ----------
        seed : int, optional
            Redraws the probe from this seed (without it the probe keeps its frequencies and phases).
        """
        self.critic_weights[:] = self._initial_critic
        self.actor_weights[:] = self._initial_actor
        if self.probe is not None and seed is not None:
            self.probe.reset(seed)
        self.time = 0.0
        self.bellman_residual = 0.0
        self.sigma.fill(0.0)
        self.probe_signal.fill(0.0)
        self._current.fill(0.0)
        self._actor_input_pair.fill(0.0)
        self._half = 0
        self._started = False
        self._cost_rate_prev = 0.0
        # ring buffer of record rows; grown if a smaller step ever needs more rows per window
        self._ring = np.empty((16, self._current.size))
        self._ring_times = [0.0] * 16
        self._head = 0      # next row to write
        self._count = 0     # rows held, the oldest at (head - count) mod capacity
        if self._gram is not None:
            self._gram.reset()
            self._clear_window()
            self._actor_on = False
            self.critic_gate = 0.0
            if self.supervisor is not None:
                self.supervisor.reset()
            self._publish_least_squares_signals()

    def _clear_window(self, state_cost: float = 0.0) -> None:
        """Start a new window at the current state (whose state cost is ``state_cost``)."""
        self._window_start_phi[:] = self._phi
        self._phi_prev[:] = self._phi
        self._window_phi_integral.fill(0.0)
        self._window_input.fill(0.0)
        self._window_d.fill(0.0)
        self._batch_half_h.clear()
        self._window_cost = 0.0
        self._window_elapsed = 0.0
        self._state_cost_prev = state_cost

    def _input_matrix_at(self, x: np.ndarray) -> np.ndarray:
        return self._input_matrix if self._input_matrix_fn is None else self._input_matrix_fn(x)

    def _actor(self, grad_g_t: np.ndarray, out: np.ndarray) -> np.ndarray:
        # eq (30): u = -1/2 R^-1 G^T grad(phi)^T W2; keeps G^T grad(phi)^T W2 in _m_buf
        dot(grad_g_t, self.actor_weights, out=self._m_buf)
        if self._neg_half_rinv_diagonal is not None:
            return np.multiply(self._neg_half_rinv_diagonal, self._m_buf, out=out)
        return dot(self._neg_half_rinv, self._m_buf, out=out)

    def _state_cost(self, x: np.ndarray) -> float:
        if self._state_cost_fn is not None:
            return float(self._state_cost_fn(x))
        if self._state_cost_scalar is not None:
            return self._state_cost_scalar * float(dot(x, x))
        if self._state_cost_diagonal is not None:
            return float(dot(x, np.multiply(self._state_cost_diagonal, x, out=self._n_buf)))
        return float(dot(x, dot(self._state_cost_matrix, x, out=self._n_buf)))

    def control(self, x: np.ndarray) -> np.ndarray:
        """The actor's input (30) at ``x``, without probing; changes no state of the learner.

        Returns
        -------
        ndarray, shape (m,)
            An internal buffer, overwritten by the next call.
        """
        x = self._state(x)
        self.basis.fill(x, self._control_phi, self._control_grad)
        dot(self._input_matrix_at(x).T, self._control_grad.T, out=self._control_grad_g_t)
        return self._actor(self._control_grad_g_t, self._control_out)

    def value(self, x: np.ndarray) -> float:
        """The critic's value estimate W1^T phi(x) (26)."""
        self.basis.fill(self._state(x), self._control_phi, self._control_grad)
        return float(self.critic_weights @ self._control_phi)

    def _state(self, x) -> np.ndarray:
        return checked_step(x, None, None, self.n_states, self.n_inputs, started=False)[0]

    def update(self, x: np.ndarray, u_applied: np.ndarray | None, h: float | None) -> np.ndarray:
        """Learn from the step that just ended and return the input for the next one.

        Parameters
        ----------
        x : ndarray, shape (n,)
            The state now, at the end of the step.
        u_applied : ndarray, shape (m,), or None
            The input that was actually held over the step that just ended (after any saturation
            by the caller). Ignored on the first call after ``reset``, which only starts the record.
        h : float or None
            Length of that step [s], > 0. Ignored on the first call after ``reset``.

        Returns
        -------
        ndarray, shape (m,)
            u_actor(x) + probe(t): what to apply over the next step. u_actor is evaluated with
            the actor weights from before this step's learning update (the residual needs it
            before the update). An internal buffer, overwritten by the next call.
        """
        x, u_applied = checked_step(x, u_applied, h, self.n_states, self.n_inputs, self._started)
        return self.advance(x, u_applied, h)

    def advance(self, x: np.ndarray, u_applied: np.ndarray | None, h: float | None) -> np.ndarray:
        """``update`` without argument checks, for per-step loops whose arguments are known good.

        Parameters
        ----------
        x : ndarray of float, shape (n,)
        u_applied : ndarray of float, shape (m,); ignored on the first call after ``reset``
        h : float > 0; ignored on the first call after ``reset``

        Returns
        -------
        ndarray, shape (m,)
            As ``update``.
        """
        half = self._half = 1 - self._half if self._started else 0
        grad_g_t = self._grad_g_t_halves[half]
        if self._gram is None or self._value_iteration:
            self.basis.fill(x, self._phi, self._grad)
        else:
            # phi is read only where a window starts or closes (_least_squares_step), except for
            # value iteration's int phi dt
            self.basis.fill_gradient(x, self._grad)
        dot(self._input_matrix_at(x).T, self._grad_t, out=grad_g_t)
        u_actor = self._actor(grad_g_t, self._actor_input_halves[half])
        state_cost = self._state_cost(x)
        if self._gram is not None:
            supervisor = self.supervisor
            if supervisor is not None:
                supervisor.observe(x)
            self._least_squares_step(x, u_applied, h, state_cost)
            if self.behaviour is not None and (supervisor is None or not supervisor.learned):
                return self._probed(self.behaviour(x))
            return self._probed(u_actor)
        # u^T R u = -1/2 u^T (G^T grad(phi)^T W2) for u of (30)
        cost_rate = state_cost - 0.5 * float(dot(u_actor, self._m_buf))
        if self._started:
            self.time += h
            if self.probe_correction:
                # trapezoid of grad(phi) G (u_applied - u_actor(x(t))) over the step, input held:
                # both ends in one product of the (previous | current) block
                np.subtract(self._actor_input_pair, u_applied, out=self._deviation)
                self._deviation *= -0.5 * h
                self._correction += dot(self._deviation_flat, self._grad_g_t_pair, out=self._k_buf)
            self._cumulative[-1] += 0.5 * h * (self._cost_rate_prev + cost_rate)
        start = self._record()
        if start is not None:
            self._learn(start, h, grad_g_t, u_actor)
        self._started = True
        self._cost_rate_prev = cost_rate
        return self._probed(u_actor)

    def _probed(self, u_actor: np.ndarray) -> np.ndarray:
        if self.probe is None:
            self._command[:] = u_actor
        else:
            self.probe(self.time)   # into probe_signal, its buffer
            np.add(u_actor, self.probe_signal, out=self._command)
        return self._command

    def _least_squares_step(self, x: np.ndarray, u_applied: np.ndarray | None, h: float | None,
                            state_cost: float) -> None:
        """Add the step to the window sums; at the end of a window, evaluate the actor (module docstring)."""
        if not self._started:
            self._started = True
            self.basis.fill_value(x, self._grad, self._phi)
            self._clear_window(state_cost)
            return
        self.time += h
        half_h = 0.5 * h
        n = len(self._batch_half_h)
        self._batch_pairs[n] = self._grad_g_t_pair
        held = [value * half_h for value in u_applied.tolist()]
        self._pack_held(self._held_memory, n * self._held_bytes, *held, *held)
        self._batch_half_h.append(half_h)
        if n + 1 == _BATCH:
            self._sum_batch()
        self._window_cost += half_h * (self._state_cost_prev + state_cost)
        self._state_cost_prev = state_cost
        if self._value_iteration:
            # int phi dt by the trapezoid, as the other sums
            trapezoid = np.add(self._phi_prev, self._phi, out=self._k_buf2)
            trapezoid *= half_h
            self._window_phi_integral += trapezoid
            self._phi_prev[:] = self._phi
        self._window_elapsed += h
        # tolerance against the round-off of summed steps, far below any step
        if self._window_elapsed >= self.window * (1.0 - 1e-9):
            self.basis.fill_value(x, self._grad, self._phi)
            self._close_window(state_cost)
        if self._actor_on and self.actor_gain > 0.0:
            if isinstance(self.actor_metric, float):
                # W2' = -alpha2 F2 (W2 - W1) solved exactly over the step (W1 is held between windows)
                if h != self._actor_decay_step:
                    self._actor_decay = -math.expm1(-self.actor_gain * self.actor_metric * h)
                    self._actor_decay_step = h
                pull = np.subtract(self.actor_weights, self.critic_weights, out=self._k_buf)
                pull *= self._actor_decay
                self.actor_weights -= pull
            else:
                self._actor_step(h, 0.0, self._grad_g_t_halves[self._half], self.actor_input)

    def _sum_batch(self) -> None:
        """Add the batched steps' terms to the window sums, in step order (see ``__init__``)."""
        n = len(self._batch_half_h)
        pairs = self._batch_pairs[:n]
        # trapezoids over each step with the input held: both ends of its (previous | current) block
        terms = self._batch_input
        terms[0] = self._window_input
        np.matmul(self._batch_held[:n], pairs, out=terms[1:n + 1])
        np.add.reduce(terms[:n + 1], axis=0, out=self._window_input.reshape(1, -1))
        half_h = np.array(self._batch_half_h).reshape(n, 1, 1)
        scaled = np.multiply(self._rinv_pair, half_h, out=self._batch_scaled_rinv[:n])
        weighted = np.matmul(scaled, pairs, out=self._batch_weighted[:n])
        terms = self._batch_d
        terms[0] = self._window_d
        np.matmul(pairs.transpose(0, 2, 1), weighted, out=terms[1:n + 1])
        np.add.reduce(terms[:n + 1], axis=0, out=self._window_d)
        self._batch_half_h.clear()

    def _close_window(self, state_cost: float) -> None:
        gram = self._gram
        self._sum_batch()
        a = np.subtract(self._phi, self._window_start_phi, out=self._a)
        a -= self._window_input
        r = (gram.window_sums(a, self._window_d, self._window_cost, self._window_phi_integral) if self._value_iteration
             else gram.window_sums(a, self._window_d, self._window_cost))
        self.bellman_residual = gram.residual(r, self.critic_weights, self.actor_weights, self.sigma)
        # (29)'s normalisation: the residual and its misfit grow like |a|, so far windows (a
        # start-up transient the basis cannot represent) weigh like 1/|a|^2 against near ones
        gram.add(r, 1.0 / (1.0 + float(dot(a, a))) ** 2)
        critic = None
        if gram.windows and self.critic_gain > 0.0:
            if self._value_iteration:
                critic = gram.value_iteration(self.critic_weights, self.value_iteration_step,
                                              self.value_iteration_sweeps)
            else:
                critic = gram.evaluate(self.actor_weights)
            self.critic_gate = 0.0 if critic is None else 1.0
            if critic is not None:
                self.critic_weights[:] = critic
                self._actor_on = True
        if self.supervisor is not None:
            self.supervisor.window_closed(self.time, critic is not None, self.actor_weights,
                                          self._positive_definite(self.actor_weights))
        self._publish_least_squares_signals()
        self._clear_window(state_cost)

    def _positive_definite(self, weights: np.ndarray) -> bool:
        """Whether the P of ``weights`` is positive definite (True for a basis without a P)."""
        return self._to_matrix is None or bool(np.linalg.eigvalsh(self._to_matrix(weights))[0] > 0.0)

    def _publish_least_squares_signals(self) -> None:
        gram, block = self._gram, self._least_squares_signals
        block[0:2] = gram.eigenvalues
        block[2:] = self.critic_gate, gram.accepted, gram.rejected

    def _record(self) -> int | None:
        """Append the current row to the ring; return the window start row (None if not yet full)."""
        self._ring, self._ring_times, self._head, self._count, start = record_row(
            self._ring, self._ring_times, self._head, self._count, self._current, self.time, self.window)
        return start

    def _learn(self, start: int, h: float, grad_g_t: np.ndarray, u_actor: np.ndarray) -> None:
        np.subtract(self._current, self._ring[start], out=self._window_diff)
        if self.probe_correction:
            sigma = np.subtract(self._diff_phi, self._diff_correction, out=self.sigma)
        else:
            sigma = self.sigma
            sigma[:] = self._diff_phi
        rho = self._window_diff[-1]
        # the critic's regressor v: sigma (consistent), or (25)'s phi(t-T) - phi(t) = -sigma (printed)
        regressor = sigma if self.bellman_form == "consistent" else np.negative(sigma, out=self._k_buf2)
        critic = self.critic_weights
        s = float(dot(regressor, regressor))
        residual = rho + float(dot(critic, regressor))
        self.bellman_residual = residual
        if s > 0.0 and self.critic_gain > 0.0:
            normalised_gain = self.critic_gain / ((1.0 + s) * (1.0 + s))  # no OverflowError on divergence
            if self.critic_integrator == "exponential":
                # exact solution over the step of W1' = -a v (v^T W1 + rho) / (1+s)^2, v and rho held
                step = residual * -math.expm1(-h * normalised_gain * s) / s
            else:
                step = h * normalised_gain * residual
            critic -= np.multiply(regressor, step, out=self._k_buf)
        if self.actor_gain > 0.0:
            self._actor_step(h, s, grad_g_t, u_actor)

    def _actor_step(self, h: float, s: float, grad_g_t: np.ndarray, u_actor: np.ndarray) -> None:
        actor, critic, buf = self.actor_weights, self.critic_weights, self._k_buf
        if self.actor_law == "pull_to_critic":
            # W2' = -alpha2 F2 (W2 - W1)
            np.subtract(actor, critic, out=buf)
            self._apply_metric(self.actor_metric, buf)
        else:
            # (31): W2' = -alpha2 (F2 W2 - F1 W1) - alpha2/4 D1 W2 dphi^T W1 / (1 + s)^2 with (25)'s
            # dphi = -sigma; D1 W2 = grad(phi) G R^-1 G^T grad(phi)^T W2 = -2 grad(phi) G u_actor
            buf[:] = actor
            self._apply_metric(self.actor_metric, buf)
            drive = self._k_buf2
            drive[:] = critic
            self._apply_metric(self.actor_drive, drive)
            buf -= drive
            paper_dphi_w1 = -float(dot(self.sigma, critic))
            dot(u_actor, grad_g_t, out=drive)
            drive *= -0.5 * paper_dphi_w1 / ((1.0 + s) * (1.0 + s))
            buf += drive
        buf *= h * self.actor_gain
        actor -= buf

    def _apply_metric(self, metric, vector: np.ndarray) -> None:
        if isinstance(metric, float):
            vector *= metric
        else:
            vector[:] = metric @ vector

    def write_signals(self, out: np.ndarray) -> None:
        """Write the signals of ``signal_sizes``, concatenated in order, into ``out``."""
        k, m = self.n_terms, self.n_inputs
        out[:2 * k] = self.weights
        out[2 * k] = self.bellman_residual
        out[2 * k + 1:2 * k + 1 + m] = self.actor_input
        out[2 * k + 1 + m:2 * k + 1 + 2 * m] = self.probe_signal
        if self._gram is not None:
            self.write_least_squares_signals(out[2 * k + 1 + 2 * m:])

    @property
    def accepted_evaluations(self) -> int:
        """Least-squares critic: evaluations accepted since ``reset`` (0 for the gradient law)."""
        return 0 if self._gram is None else self._gram.accepted

    def evaluate_policy(self, actor_weights) -> np.ndarray | None:
        """Least-squares critic: the value weights of the policy (30) of ``actor_weights``, from every
        window recorded so far (off-policy: whatever input was applied); None if the gate or the
        positive-definiteness check rejects them. Changes no state of the learner."""
        if self._gram is None:
            raise ValueError("evaluate_policy: needs critic_law = 'least_squares'")
        return self._gram.solve(self._weights("actor_weights", actor_weights), np.empty(2))

    def least_squares_fixed_point(self) -> np.ndarray | None:
        """The batch least-squares fixed point of the windows recorded so far, from the current actor:
        policy iteration's (``OffPolicyGram.fixed_point``) or, with value iteration, its own
        (``OffPolicyGram.value_iteration_fixed_point``); None for the gradient law or when it has none."""
        if self._gram is None:
            return None
        if self._value_iteration:
            return self._gram.value_iteration_fixed_point(self.actor_weights, self.value_iteration_step,
                                                          self.value_iteration_sweeps)
        return self._gram.fixed_point(self.actor_weights)

    def write_least_squares_signals(self, out: np.ndarray) -> None:
        """critic_conditioning (2), critic_gate, critic_evaluations (accepted, rejected) into ``out``."""
        out[:5] = self._least_squares_signals
