"""The off-policy least-squares critic on problems with known answers (issue 8, item 3).

The linearised zeta-system of the WMR (``controllers.wmr.lqr_reference``) is the learner's own
problem with the nonlinearity removed: its ARE weights are the reference weights of every WMR
scenario. The learner knows G only; the plant is an exact zero-order hold at 1 ms.
"""

from functools import lru_cache

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov
from scipy.signal import cont2discrete

from controllers.basis import QuadraticBasis, full_error_basis, paper_basis
from controllers.irl import IRLActorCritic
from controllers.least_squares import OffPolicyGram
from controllers.probing import MultiSineProbe
from controllers.supervision import LEARNED, HandOverSupervisor
from controllers.wmr.lqr_reference import linearised_zeta_system, lqr_solution, reference_weights, relative_distance
from controllers.wmr.tracking import NominalModel
from wmr_mj.params import RobotParams, wheel_dynamics

STEP = 1e-3
SCALE = 0.01            # the learner works on zeta / s0 with G / s0 and R / s0^2, as on the robot
PARAMS = RobotParams()
MODEL = NominalModel.from_dynamics(PARAMS.wheel_radius, PARAMS.half_track, wheel_dynamics(PARAMS, "derived"))
A, B = linearised_zeta_system(MODEL, 0.3, 2.0)
ANSWER = reference_weights(lqr_solution(MODEL, 0.3, 2.0), paper_basis())
DRIVE_TURN = [[1.0, 1.0], [1.0, -1.0]]


AD, BD, *_ = cont2discrete((A, B, np.eye(4), np.zeros((4, 2))), STEP, method="zoh")


def zeta_learner(basis=None, critic=None, actor=None, seed=0, **options):
    basis = paper_basis() if basis is None else basis
    probe = MultiSineProbe(2, (0.1, 0.3), frequency_band=(1.0, 10.0), seed=seed, mixing=DRIVE_TURN)
    actor = np.random.default_rng(seed).random(basis.n_terms) if actor is None else actor
    critic = np.ones(basis.n_terms) if critic is None else critic
    settings = dict(window=0.2, critic_gain=1.0, actor_gain=5.0, critic_law="least_squares")
    settings.update(options)
    return IRLActorCritic(basis, B / SCALE, np.eye(4), np.eye(2) / SCALE**2, critic_weights=critic,
                          actor_weights=actor, probe=probe, **settings)


def run_zeta(learner, duration, unseen_rms=0.0, noise=0.0, seed=0, every=1000):
    """Closed loop on the linearised zeta-system; returns the weights and the accepted evaluations
    every ``every`` steps."""
    rng = np.random.default_rng(seed + 1000)
    unseen = MultiSineProbe(2, unseen_rms, frequency_band=(1.0, 10.0), seed=seed + 100)
    zeta = np.array([0.0, 0.0, 0.5, 0.2])
    command = learner.update(zeta / SCALE, None, None)
    history = []
    for k in range(int(round(duration / STEP))):
        applied = command.copy()
        zeta = AD @ zeta + BD @ (applied + unseen(k * STEP))
        measured = zeta + noise * rng.standard_normal(4) if noise else zeta
        command = learner.update(measured / SCALE, applied, STEP)
        if (k + 1) % every == 0:
            history.append((learner.critic_weights.copy(), learner.actor_weights.copy(), learner.accepted_evaluations))
    return history


B_Z_INV = np.linalg.inv(B[2:])


def behaviour_policy(c1=0.0, c2=1.0):
    """u = -Z0^-1 (c1 zeta1 + c2 zeta2) on the learner's x = zeta / s0: it needs the input map only."""
    out = np.empty(2)

    def behaviour(x):
        return np.dot(B_Z_INV, -SCALE * (c1 * x[:2] + c2 * x[2:]), out=out)

    return behaviour


def tracking_error(x):
    return SCALE * float(np.hypot(x[0], x[1]))


@lru_cache(maxsize=None)
def learned_from_the_paper_start():
    learner = zeta_learner()
    return learner, run_zeta(learner, 15.0)


def test_linear_zeta_system_is_learned_from_the_paper_initial_weights():
    """W1 = ones(9), W2 = rand(9) (seed 0), only G known: both within 1e-3 of the ARE weights at 15 s."""
    learner, _ = learned_from_the_paper_start()
    assert relative_distance(np.ones(9), ANSWER) > 0.8
    assert relative_distance(learner.critic_weights, ANSWER) <= 1e-3
    assert relative_distance(learner.actor_weights, ANSWER) <= 1e-3


def test_no_weight_moves_before_the_gate_opens():
    _, history = learned_from_the_paper_start()
    opened = next(i for i, (_, _, accepted) in enumerate(history) if accepted > 0)
    assert opened >= 2, "the gate was open within the first 2 s"
    initial_actor = np.random.default_rng(0).random(9)
    for critic, actor, _ in history[:opened]:
        assert np.array_equal(critic, np.ones(9))
        assert np.array_equal(actor, initial_actor)


@pytest.mark.parametrize("policy", ["decoupled_slow", "decoupled_fast", "coupled"])
def test_recorded_windows_evaluate_another_policy_to_its_lyapunov_value(policy):
    """Off-policy identity: 20 s recorded under one policy plus the probe, learning off, evaluate
    another stabilising policy B to the solution of its Lyapunov equation (full 10-term basis)."""
    basis = full_error_basis()
    recording = zeta_learner(basis, actor=basis.matrix_to_weights(lqr_solution(MODEL, 0.3, 2.0).p), critic_gain=0.0,
                             actor_gain=0.0)
    run_zeta(recording, 20.0, every=20000)
    p_b = {"decoupled_slow": np.diag([0.3, 0.3, 2.0, 5.0]),
           "decoupled_fast": np.diag([0.2, 0.2, 4.0, 10.0]),
           "coupled": np.array([[0.3, 0.0, 0.05, 0.1], [0.0, 0.3, -0.1, 0.02],
                                [0.05, -0.1, 3.0, -1.0], [0.1, 0.02, -1.0, 9.0]])}[policy]
    gain = B.T @ p_b                                   # u = -R^-1 B^T P_B zeta, eq (30), R = I
    closed_loop = A - B @ gain
    assert np.linalg.eigvals(closed_loop).real.max() < 0
    value = solve_continuous_lyapunov(closed_loop.T, -(np.eye(4) + gain.T @ gain))
    evaluated = recording.evaluate_policy(basis.matrix_to_weights(p_b))
    assert evaluated is not None
    assert relative_distance(evaluated, basis.matrix_to_weights(0.5 * (value + value.T))) <= 1e-6


def test_an_evaluation_that_is_not_positive_definite_is_rejected():
    """A Gram poisoned so that its least-squares answer is P = diag(1, -1) is refused, and counted."""
    gram = OffPolicyGram(3, 1.0, 1e-9, QuadraticBasis(2).weights_to_matrix)
    rng = np.random.default_rng(0)
    poisoned = np.array([1.0, 0.0, -1.0])
    for _ in range(40):
        a = rng.standard_normal(3)
        d = np.zeros((3, 3))                      # the policy of W2 = 0 applies no input
        gram.add(gram.window_sums(a, d, -float(poisoned @ a)), 1.0)
    assert gram.solve(np.zeros(3), np.empty(2)) is None
    assert gram.evaluate(np.zeros(3)) is None and gram.rejected == 1 and gram.accepted == 0
    answer = np.array([0.5, 0.0, 1.0])
    healthy = OffPolicyGram(3, 1.0, 1e-9, QuadraticBasis(2).weights_to_matrix)
    for _ in range(40):
        a = rng.standard_normal(3)
        healthy.add(healthy.window_sums(a, np.zeros((3, 3)), -float(answer @ a)), 1.0)
    assert relative_distance(healthy.evaluate(np.zeros(3)), answer) <= 1e-12 and healthy.accepted == 1


def test_an_ill_conditioned_gram_keeps_the_gate_closed():
    gram = OffPolicyGram(3, 1.0, 1e-6)
    a = np.array([1.0, 2.0, 3.0])
    for scale in (1.0, 2.0, 3.0):                 # every window along one direction: rank one
        gram.add(gram.window_sums(scale * a, np.zeros((3, 3)), -scale), 1.0)
    assert gram.evaluate(np.zeros(3)) is None
    assert gram.eigenvalues[0] <= 1e-6 * gram.eigenvalues[1]


@pytest.mark.slow
def test_unseen_input_and_measurement_noise_leave_the_weights_close():
    """An input the learner does not see (3% of the probe) and 10 um noise on zeta: <= 10% at 30 s, 5% at 60 s."""
    learner = zeta_learner()
    history = run_zeta(learner, 60.0, unseen_rms=0.003, noise=1e-5, every=30000)
    at_30, at_60 = history
    assert relative_distance(at_30[1], ANSWER) <= 0.10
    assert relative_distance(at_60[1], ANSWER) <= 0.05


def test_common_and_differential_modes_mix_into_the_wheels():
    probe = MultiSineProbe(2, (0.1, 0.3), seed=3, mixing=DRIVE_TURN)
    times = np.arange(0.0, 200.0, 0.01)
    samples = np.array([probe(t).copy() for t in times])
    drive, turn = 0.5 * (samples[:, 0] + samples[:, 1]), 0.5 * (samples[:, 0] - samples[:, 1])
    assert np.sqrt(np.mean(drive**2)) == pytest.approx(0.1, rel=0.05)
    assert np.sqrt(np.mean(turn**2)) == pytest.approx(0.3, rel=0.05)
    with pytest.raises(ValueError, match="mixing"):
        MultiSineProbe(2, 0.1, mixing=[[1.0, 1.0]])
    with pytest.raises(ValueError, match="amplitude"):
        MultiSineProbe(2, (0.1, 0.2, 0.3), mixing=DRIVE_TURN)



@pytest.mark.parametrize("window", [0.3, 0.256])
def test_batched_window_sums_equal_the_step_by_step_products_bit_for_bit(window):
    # The learner sums its window terms in batches (IRLActorCritic._sum_batch); the shipped
    # results rest on their being the per-step products added in order. 0.256 s closes a window
    # just after a full batch.
    learner = zeta_learner(window=window)
    captured = []
    window_sums = learner._gram.window_sums

    def capture(a, d, q):
        captured.append((learner._window_input.copy(), d.copy()))
        return window_sums(a, d, q)

    learner._gram.window_sums = capture
    rinv_pair = np.kron(np.eye(2), np.linalg.inv(learner.input_cost))
    half_h = 0.5 * STEP
    zeta = np.array([0.0, 0.0, 0.5, 0.2])
    command = learner.update(zeta / SCALE, None, None)
    input_sum, d_sum = np.zeros(learner.n_terms), np.zeros((learner.n_terms,) * 2)
    for _ in range(700):
        applied = command.copy()
        zeta = AD @ zeta + BD @ applied
        closed = len(captured)
        command = learner.update(zeta / SCALE, applied, STEP)
        pair = learner._grad_g_t_pair   # this step's (previous | current) block
        input_sum += np.dot(np.concatenate([applied * half_h] * 2), pair)
        d_sum += np.dot(pair.T, np.dot(rinv_pair * half_h, pair))
        if len(captured) > closed:
            assert np.array_equal(captured[-1][0], input_sum) and np.array_equal(captured[-1][1], d_sum)
            input_sum, d_sum = np.zeros_like(input_sum), np.zeros_like(d_sum)
    assert len(captured) == 700 // round(window / STEP)


def test_an_unstable_initial_policy_is_learned_under_a_stabilising_behaviour_input():
    """Issue 19, item 3: W2(0) = rand(9) of seed 7, whose policy is unstable on the linearised system,
    a behaviour input -Z0^-1 zeta2 driving, value iteration: both weight sets within 1e-3 of the ARE
    weights by 20 s, handed over only once the actor had converged, never fallen back."""
    actor = np.random.default_rng(7).random(9)
    assert np.linalg.eigvals(A - B @ B.T @ paper_basis().weights_to_matrix(actor)).real.max() > 0
    supervisor = HandOverSupervisor(tracking_error)
    learner = zeta_learner(seed=7, behaviour=behaviour_policy(), supervisor=supervisor, improvement="value_iteration")
    history = run_zeta(learner, 20.0, every=200)
    assert relative_distance(learner.critic_weights, ANSWER) <= 1e-3
    assert relative_distance(learner.actor_weights, ANSWER) <= 1e-3
    assert supervisor.mode == LEARNED and supervisor.fallback_count == 0
    at_handover = history[int(round(supervisor.handover_time / 0.2)) - 1]
    assert relative_distance(at_handover[1], ANSWER) <= 1e-3
    before = history[int(round(supervisor.handover_time / 0.2)) - 11]   # 10 windows before
    assert before[2] > 0, "handed over before 10 evaluations were accepted"


def test_policy_iteration_from_the_paper_weights_under_the_behaviour_input():
    """rand(9) of seed 0 (stable) under the behaviour input, policy iteration: within 1e-3 by 20 s."""
    supervisor = HandOverSupervisor(tracking_error)
    learner = zeta_learner(seed=0, behaviour=behaviour_policy(), supervisor=supervisor)
    run_zeta(learner, 20.0, every=20000)
    assert relative_distance(learner.actor_weights, ANSWER) <= 1e-3
    assert supervisor.mode == LEARNED and 0.0 < supervisor.handover_time < 20.0


def test_until_hand_over_the_behaviour_input_is_applied():
    behaviour = behaviour_policy()
    learner = zeta_learner(seed=7, behaviour=behaviour, critic_gain=0.0, actor_gain=0.0)
    x = np.array([0.0, 0.0, 50.0, 20.0])
    learner.update(x, None, None)
    command = learner.update(x, np.zeros(2), STEP).copy()
    assert np.allclose(command, behaviour(x) + learner.probe_signal)
    assert not np.allclose(command, learner.actor_input + learner.probe_signal)


@pytest.mark.parametrize("policy", ["decoupled_slow", "coupled"])
def test_windows_recorded_under_the_behaviour_input_evaluate_the_target_policy(policy):
    """The off-policy identity with the behaviour input applied: 20 s recorded under -Z0^-1 (c1 zeta1 +
    c2 zeta2) plus the probe evaluate another policy to its Lyapunov value within 1e-6."""
    basis = full_error_basis()
    recording = zeta_learner(basis, critic_gain=0.0, actor_gain=0.0, behaviour=behaviour_policy(0.5, 1.0))
    run_zeta(recording, 20.0, every=20000)
    p_b = {"decoupled_slow": np.diag([0.3, 0.3, 2.0, 5.0]),
           "coupled": np.array([[0.3, 0.0, 0.05, 0.1], [0.0, 0.3, -0.1, 0.02],
                                [0.05, -0.1, 3.0, -1.0], [0.1, 0.02, -1.0, 9.0]])}[policy]
    gain = B.T @ p_b
    closed_loop = A - B @ gain
    value = solve_continuous_lyapunov(closed_loop.T, -(np.eye(4) + gain.T @ gain))
    evaluated = recording.evaluate_policy(basis.matrix_to_weights(p_b))
    assert evaluated is not None
    assert relative_distance(evaluated, basis.matrix_to_weights(0.5 * (value + value.T))) <= 1e-6


@pytest.mark.parametrize("start", ["zero", "identity", "random_psd"])
def test_value_iteration_on_exact_data_reaches_the_are_weights(start):
    """Bian & Jiang 2016 on 20 s of windows recorded under the behaviour input: from P0 = 0, I or a
    seeded random positive semi-definite P0, 1000 steps of eps = 0.1 land within 1e-3 of the ARE."""
    basis = full_error_basis()
    recording = zeta_learner(basis, critic_gain=0.0, actor_gain=0.0, behaviour=behaviour_policy(),
                             improvement="value_iteration")
    run_zeta(recording, 20.0, every=20000)
    factor = np.random.default_rng(3).standard_normal((4, 2))
    p0 = {"zero": np.zeros((4, 4)), "identity": np.eye(4), "random_psd": factor @ factor.T}[start]
    answer = reference_weights(lqr_solution(MODEL, 0.3, 2.0), basis)
    assert relative_distance(basis.matrix_to_weights(p0), answer) > 0.5
    learned = recording._gram.value_iteration(basis.matrix_to_weights(p0), 0.1, 1000)
    assert learned is not None
    assert relative_distance(learned, answer) <= 1e-3


def test_value_iteration_settles_where_policy_iteration_does_on_exact_data():
    """Both batch fixed points of 20 s recorded under the behaviour input are the ARE weights (1e-3)."""
    basis = full_error_basis()
    recording = zeta_learner(basis, critic_gain=0.0, actor_gain=0.0, behaviour=behaviour_policy(),
                             improvement="value_iteration")
    run_zeta(recording, 20.0, every=20000)
    answer = reference_weights(lqr_solution(MODEL, 0.3, 2.0), basis)
    start = basis.matrix_to_weights(np.eye(4))
    by_value = recording._gram.value_iteration_fixed_point(start, 0.1)
    by_policy = recording._gram.fixed_point(answer * 1.1)
    assert by_value is not None and by_policy is not None
    assert relative_distance(by_value, answer) <= 1e-3 and relative_distance(by_policy, answer) <= 1e-3
