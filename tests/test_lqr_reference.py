"""The LQR reference: the linearised zeta-system, its Riccati solution in the paper's basis, and the
reference mode run from the paper's initial pose (issue 4 acceptance)."""

import math

import numpy as np
import pytest

from controllers.basis import QuadraticBasis, paper_basis
from controllers.wmr.irl_do import IrlDoSettings
from controllers.wmr.lqr_reference import (linearised_zeta_system, lqr_solution, reference_controller, reference_weights,
                                       relative_distance)
from controllers.wmr.tracking import NominalModel
from wmr_mj.run import metrics
from wmr_mj.disturbances import PaperSinusoid
from wmr_mj.params import RobotParams, wheel_dynamics
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.run.runner import simulate
from wmr_mj.trajectories import PaperCurve

PARAMS = RobotParams()
MODEL = NominalModel.from_dynamics(PARAMS.wheel_radius, PARAMS.half_track, wheel_dynamics(PARAMS, "derived"))
PAPER_POSE = np.array([0.75, 1.0, 0.0])




def test_riccati_solution_is_stabilising_and_solves_the_are():
    solution = lqr_solution(MODEL, look_ahead=0.3, lam=2.0)
    a, b, p = solution.a, solution.b, solution.p
    residual = a.T @ p + p @ a - p @ b @ b.T @ p + np.eye(4)
    assert np.abs(residual).max() < 1e-9 * np.abs(p).max()
    assert np.all(solution.closed_loop_poles.real < 0)
    assert np.all(np.linalg.eigvalsh(p) > 0)


def test_zero_yaw_rate_decouples_the_channels_so_the_paper_basis_holds_p():
    solution = lqr_solution(MODEL, look_ahead=0.3, lam=2.0)
    p = solution.p
    for i, j in ((0, 1), (0, 3), (1, 2), (2, 3)):           # longitudinal x lateral entries
        assert abs(p[i, j]) < 1e-12 * np.abs(p).max()
    basis = paper_basis()
    weights = reference_weights(solution, basis)
    assert np.allclose(basis.weights_to_matrix(weights), p, atol=1e-12 * np.abs(p).max())
    # a turning linearisation couples them: the 9-term basis then cannot hold P
    turning = lqr_solution(MODEL, look_ahead=0.3, lam=2.0, yaw_rate=0.5)
    assert abs(turning.p[0, 1]) > 1e-3
    with pytest.raises(ValueError):
        reference_weights(turning, basis)
    full = QuadraticBasis(4)
    assert np.allclose(full.weights_to_matrix(reference_weights(turning, full)), turning.p)


def test_actor_with_reference_weights_is_the_lqr_gain_at_zero_error():
    """Eq (30) with W2 = the reference weights and G = [0; Z0] is u = -K zeta."""
    model = MODEL
    solution = lqr_solution(model, look_ahead=0.3, lam=2.0)
    basis = paper_basis()
    weights = reference_weights(solution, basis)
    rng = np.random.default_rng(3)
    for _ in range(5):
        zeta = rng.normal(size=4)
        actor = -0.5 * solution.b.T @ basis.gradient(zeta).T @ weights
        assert np.allclose(actor, -solution.gain @ zeta, rtol=1e-10, atol=1e-12)


def test_look_ahead_zero_has_no_solution_and_bad_costs_raise():
    model = MODEL
    with pytest.raises(ValueError, match="look_ahead"):
        linearised_zeta_system(model, look_ahead=0.0, lam=1.0)
    with pytest.raises(ValueError, match="lam"):
        lqr_solution(model, look_ahead=0.3, lam=-1.0)
    with pytest.raises(ValueError, match="state_cost"):
        lqr_solution(model, look_ahead=0.3, lam=1.0, state_cost=-np.eye(4))
    with pytest.raises(ValueError, match="input_cost"):
        lqr_solution(model, look_ahead=0.3, lam=1.0, input_cost=np.zeros((2, 2)))


def test_relative_distance():
    assert relative_distance(np.array([1.1, 0.0]), np.array([1.0, 0.0])) == pytest.approx(0.1)


def test_reference_mode_from_the_paper_pose_tracks_within_a_centimetre():
    """Issue 4: reference mode, L > 0, paper pose (crosses e1 = -L), analytic derived plant, paper
    disturbance as tau_d, 60 s: RMS over the last half <= 1 cm; nothing non-finite, torque bounded."""
    model = MODEL
    settings = IrlDoSettings()
    controller = reference_controller(model, settings)
    plant = AnalyticPlant(PARAMS, "derived", torque_limit=math.inf, input_disturbance=PaperSinusoid())
    result = simulate(plant, controller, PaperCurve(), PAPER_POSE, 60.0)
    summary = metrics.compute(result, after=30.0)
    det = result.signals["kappa_det"][:-1, 0]                # no controller call at the last row
    assert det[0] > 0 > det[-1], "the run should cross the singular line e1 = -L"
    assert result.signals["near_singular_steps"][-2, 0] > 0
    assert summary.status == "completed"
    assert summary.rms_error <= 0.01
    assert summary.max_torque <= settings.torque_limit
    assert np.all(np.isfinite(result.inputs[:-1]))
    # the weights stayed frozen at the reference
    assert np.all(result.signals["actor_weights"][:-1] == result.signals["actor_weights"][0])
