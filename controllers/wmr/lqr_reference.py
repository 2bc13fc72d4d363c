"""The LQR solution of the zeta-system (15) linearised at zero error: what the structure can achieve.

At e = 0 and yaw rate w, with the observer cancelling d, (15) is linear:

    zeta' = A zeta + B u_r,   A = [[-lambda I, I], [-lambda E0, E0]],   B = [0; Z0],
    Z0 = kappa0 M^-1,  E0 = -kappa0 M^-1 B(w) kappa0^-1,
    kappa0 = kappa(e = 0) = [[-r/2, -r/2], [-L r/(2b), L r/(2b)]].

The cost (19) with Q(zeta) = zeta^T Q zeta gives V* = zeta^T P zeta with P the solution of the
algebraic Riccati equation; in a quadratic basis its weights are the ones the critic and the actor
(30) should learn. At zero yaw rate (the default: the paper's curve turns both ways around zero)
E0 = 0, Z0 Z0^T is diagonal for a symmetric M with m11 = m22, so the longitudinal and lateral
channels decouple and P has no zeta1a*zeta1b, zeta1a*zeta2b, zeta1b*zeta2a or zeta2a*zeta2b terms:
the paper's 9-term basis holds it exactly.

With L = 0, kappa0 is singular (det = -r^2 e1/(2b) = 0), B loses rank and no solution exists: the
functions here raise ValueError then.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from controllers.wmr.irl_do import IrlDoController, IrlDoSettings, value_basis
from controllers.wmr.tracking import NominalModel


@dataclass(frozen=True)
class LqrSolution:
    """The Riccati solution of the linearised zeta-system.

    Attributes
    ----------
    a, b : (4, 4), (4, 2) the linearised system.
    p : (4, 4) ARE solution, V*(zeta) = zeta^T P zeta.
    gain : (2, 4) K with u_r = -K zeta, K = R^-1 B^T P.
    closed_loop_poles : (4,) eigenvalues of A - B K.
    """

    a: np.ndarray
    b: np.ndarray
    p: np.ndarray
    gain: np.ndarray
    closed_loop_poles: np.ndarray


def linearised_zeta_system(model: NominalModel, look_ahead: float, lam: float,
                           yaw_rate: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A, B of (15) at e = 0 and yaw rate ``yaw_rate`` (see the module docstring).

    Raises
    ------
    ValueError
        If ``look_ahead`` <= 0 (kappa is singular at e = 0) or ``lam`` <= 0.
    """
    if not (math.isfinite(look_ahead) and look_ahead > 0.0):
        raise ValueError(f"look_ahead = {look_ahead!r}: expected L > 0; at L = 0 kappa is singular at e = 0 "
                         "(det = -r^2 e1/(2b)) and the linearised system has no LQR solution")
    if not (math.isfinite(lam) and lam > 0.0):
        raise ValueError(f"lam = {lam!r}: expected a positive finite number")
    if not math.isfinite(yaw_rate):
        raise ValueError(f"yaw_rate = {yaw_rate!r}: expected a finite number")
    r, b = model.wheel_radius, model.half_track
    m = model.inertia_matrix
    kappa0 = np.array([[-r / 2, -r / 2], [-look_ahead * r / (2 * b), look_ahead * r / (2 * b)]])
    m_inv = np.linalg.inv(m)
    coriolis = model.coriolis_coefficient * yaw_rate * np.array([[0.0, 1.0], [-1.0, 0.0]])
    z0 = kappa0 @ m_inv
    e0 = -kappa0 @ m_inv @ coriolis @ np.linalg.inv(kappa0)
    eye = np.eye(2)
    a = np.block([[-lam * eye, eye], [-lam * e0, e0]])
    b_mat = np.vstack((np.zeros((2, 2)), z0))
    return a, b_mat


def lqr_solution(model: NominalModel, look_ahead: float, lam: float, state_cost: np.ndarray | None = None,
                 input_cost: np.ndarray | None = None, yaw_rate: float = 0.0) -> LqrSolution:
    """Solve the ARE of the linearised zeta-system (scipy).

    Parameters
    ----------
    model : nominal model.
    look_ahead : L > 0 [m].
    lam : lambda of zeta2 [1/s].
    state_cost : Q (4, 4), default the paper's eye(4).
    input_cost : R (2, 2), default the paper's eye(2).
    yaw_rate : linearisation yaw rate [rad/s], default 0.
    """
    a, b = linearised_zeta_system(model, look_ahead, lam, yaw_rate)
    q = np.eye(4) if state_cost is None else np.asarray(state_cost, dtype=float)
    r = np.eye(2) if input_cost is None else np.asarray(input_cost, dtype=float)
    if q.shape != (4, 4) or not np.allclose(q, q.T) or np.linalg.eigvalsh(q).min() < 0.0:
        raise ValueError(f"state_cost: expected a symmetric positive semi-definite (4, 4) matrix, got {q!r}")
    if r.shape != (2, 2) or not np.allclose(r, r.T) or np.linalg.eigvalsh(r).min() <= 0.0:
        raise ValueError(f"input_cost: expected a symmetric positive definite (2, 2) matrix, got {r!r}")
    p = _are_solution(a, b, q, r)
    gain = np.linalg.solve(r, b.T @ p)
    return LqrSolution(a=a, b=b, p=p, gain=gain, closed_loop_poles=np.linalg.eigvals(a - b @ gain))


# The ARE solutions solved in this process, by (A, B, Q, R): the cells of a sweep share the nominal
# model, and each builds the solution at least twice (its controller, and in a batch again from its
# context; a learning cell's distances at its end) at ~20 ms of scipy each
_ARE_SOLUTIONS: dict[bytes, np.ndarray] = {}
_ARE_KEPT = 64


def _are_solution(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The symmetrised solution P of the continuous ARE (scipy), each (A, B, Q, R) solved once (a copy)."""
    key = b"".join(np.ascontiguousarray(m, dtype=float).tobytes() for m in (a, b, q, r))
    if key not in _ARE_SOLUTIONS:
        import scipy.linalg  # on first use: `wmr-mj list` and the scenario catalogs never need it

        if len(_ARE_SOLUTIONS) >= _ARE_KEPT:
            _ARE_SOLUTIONS.clear()
        p = scipy.linalg.solve_continuous_are(a, b, q, r)
        _ARE_SOLUTIONS[key] = 0.5 * (p + p.T)
    return _ARE_SOLUTIONS[key].copy()


def reference_weights(solution: LqrSolution, basis) -> np.ndarray:
    """The weights of V* = zeta^T P zeta in a quadratic ``basis`` (``controllers.basis.QuadraticBasis``).

    Entries of P below 1e-12 of its largest (the decoupled blocks at zero yaw rate are zero up to
    round-off) are set to zero first, so that a basis without those pairs can hold P.
    """
    p = solution.p.copy()
    p[np.abs(p) < 1e-12 * np.abs(p).max()] = 0.0
    return basis.matrix_to_weights(p)


def relative_distance(weights: np.ndarray, reference: np.ndarray) -> float:
    """||weights - reference|| / ||reference||, the learning-convergence measure of issue 4."""
    reference = np.asarray(reference, dtype=float)
    return float(np.linalg.norm(np.asarray(weights, dtype=float) - reference) / np.linalg.norm(reference))


def reference_controller(model: NominalModel, settings: IrlDoSettings = IrlDoSettings(),
                         yaw_rate: float = 0.0) -> IrlDoController:
    """The reference mode: the composite (17) with W1 = W2 frozen at the LQR solution in the paper's basis.

    ``settings`` supplies L, lambda, Q, R, the observer and the saturation; its learning switches
    are overridden (``learning=False``).
    """
    frozen = replace(settings, learning=False)
    basis = value_basis(frozen)
    weights = lqr_weights(model, frozen, yaw_rate, basis)
    return IrlDoController(model, frozen, weights, weights, basis=basis, name="reference")


def lqr_weights(model: NominalModel, settings: IrlDoSettings = IrlDoSettings(), yaw_rate: float = 0.0,
                basis=None) -> np.ndarray:
    """W* of the LQR solution for ``settings``' L, lambda, Q, R in ``basis`` (default: the settings'
    value basis): the weights of the reference mode, and those a learning run should converge to."""
    solution = lqr_solution(model, settings.look_ahead, settings.lam, settings.state_cost * np.eye(4),
                            settings.input_cost * np.eye(2), yaw_rate)
    return reference_weights(solution, value_basis(settings) if basis is None else basis)


def learning_distances(controller: IrlDoController) -> dict[str, float]:
    """How far a learning run's weights ended from the answers, as relative distances (NaN where undefined).

    * ``weight_distance``: final actor weights from the reference weights (``lqr_weights`` for the
      controller's nominal model and settings, in its basis);
    * ``fixed_point_distance``: the batch least-squares fixed point of the run's own recorded
      windows (least-squares critic only) from the reference weights;
    * ``weight_distance_to_fixed_point``: final actor weights from that fixed point, over the
      norm of the reference weights (so that it reads in the same percentage points).
    """
    s = controller.settings
    if not s.look_ahead > 0.0:  # L = 0 (the paper's printed setting): no LQR solution, no reference weights
        return dict.fromkeys(("weight_distance", "fixed_point_distance", "weight_distance_to_fixed_point"), math.nan)
    reference = lqr_weights(controller.layer.model, s, basis=controller.basis)
    actor = controller.learner.actor_weights
    fixed_point = controller.learner.least_squares_fixed_point()
    scale = float(np.linalg.norm(reference))
    return {
        "weight_distance": relative_distance(actor, reference),
        "fixed_point_distance": math.nan if fixed_point is None else relative_distance(fixed_point, reference),
        "weight_distance_to_fixed_point": (math.nan if fixed_point is None
                                           else float(np.linalg.norm(actor - fixed_point)) / scale),
    }
