"""The IRL actor-critic on problems with known answers (Riccati, converse HJB) and its options.

Every learning run starts 50% or more away from the answer (or at the paper's ones()); the plants
are simulated with the input held over each step (exact zero-order hold for linear systems, RK4
for the nonlinear one) at h = 1 ms.
"""

from functools import lru_cache

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm, solve_continuous_are

from controllers.basis import QuadraticBasis
from controllers.irl import IRLActorCritic
from controllers.probing import MultiSineProbe

STEP = 1e-3

# A textbook-sized unstable plant (eigenvalues 0.28 and -1.78) whose input reaches one state;
# W(0) = ones() stabilises it and is 51% away from the ARE solution.
UNSTABLE_A = np.array([[-0.5, 1.0], [1.0, -1.0]])
UNSTABLE_B = np.array([[0.0], [1.0]])
# gains of the linear known-answer runs: T [s], alpha1, alpha2, probe RMS, seed
LINEAR_SETTINGS = dict(window=0.1, critic_gain=1000.0, actor_gain=1.0)
LINEAR_PROBE_RMS, LINEAR_SEED, LINEAR_TIME = 1.0, 0, 40.0


def zero_order_hold(a, b, h):
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    transition = expm(block * h)
    return transition[:n, :n], transition[:n, n:]


def relative(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


def linear_problem(a, b):
    basis = QuadraticBasis(a.shape[0])
    riccati = solve_continuous_are(a, b, np.eye(a.shape[0]), np.eye(b.shape[1]))
    return basis, basis.matrix_to_weights(riccati)


def run_linear(a, b, x0, duration, initial, probe_rms, seed, limit=np.inf, tell="applied",
               record_every=0, probe_band=(0.1, 10.0), **options):
    """Simulate the learner on xdot = a x + b u; returns (learner, weight history or None)."""
    basis, _ = linear_problem(a, b)
    probe = MultiSineProbe(b.shape[1], probe_rms, frequency_band=probe_band, seed=seed)
    learner = IRLActorCritic(basis, b, np.eye(a.shape[0]), np.eye(b.shape[1]),
                             critic_weights=initial, probe=probe, **options)
    ad, bd = zero_order_hold(a, b, STEP)
    x = np.array(x0, dtype=float)
    command = learner.update(x, None, None)
    steps = int(round(duration / STEP))
    history = np.empty((steps // record_every, 2 * basis.n_terms)) if record_every else None
    for k in range(steps):
        applied = np.clip(command, -limit, limit)
        told = applied if tell == "applied" else command.copy()
        x = ad @ x + bd @ applied
        command = learner.update(x, told, STEP)
        if record_every and (k + 1) % record_every == 0:
            history[(k + 1) // record_every - 1] = np.concatenate([learner.critic_weights, learner.actor_weights])
    return learner, history


@lru_cache(maxsize=None)
def linear_run(probe_correction):
    _, answer = linear_problem(UNSTABLE_A, UNSTABLE_B)
    learner, _ = run_linear(UNSTABLE_A, UNSTABLE_B, [1.0, -1.0], LINEAR_TIME, np.ones(3), LINEAR_PROBE_RMS,
                            LINEAR_SEED, probe_correction=probe_correction, **LINEAR_SETTINGS)
    return learner, answer


def test_linear_critic_reaches_riccati_solution_and_actor_follows():
    learner, answer = linear_run(True)
    assert relative(np.ones(3), answer) >= 0.5
    assert relative(learner.critic_weights, answer) <= 0.02
    assert relative(learner.actor_weights, learner.critic_weights) <= 0.02
    learned_p = learner.basis.weights_to_matrix(learner.critic_weights)
    riccati = solve_continuous_are(UNSTABLE_A, UNSTABLE_B, np.eye(2), np.eye(1))
    assert np.linalg.norm(learned_p - riccati) / np.linalg.norm(riccati) <= 0.02


def test_uncorrected_probing_biases_the_critic_five_times_more():
    corrected, answer = linear_run(True)
    uncorrected, _ = linear_run(False)
    assert relative(uncorrected.critic_weights, answer) >= 5 * relative(corrected.critic_weights, answer)


def test_residual_vanishes_at_the_answer_whatever_is_added_to_the_input():
    """Frozen at the ARE weights, with probing and with saturation by the caller, e stays ~0."""
    basis, answer = linear_problem(UNSTABLE_A, UNSTABLE_B)
    probe = MultiSineProbe(1, 1.0, seed=4)
    learner = IRLActorCritic(basis, UNSTABLE_B, np.eye(2), 1.0, 0.1, 0.0, 0.0, answer, probe=probe)
    ad, bd = zero_order_hold(UNSTABLE_A, UNSTABLE_B, STEP)
    x = np.array([1.0, -1.0])
    command = learner.update(x, None, None)
    residuals, costs, saturated = [], [], 0
    for _ in range(5000):
        applied = np.clip(command, -0.7, 0.7)
        saturated += applied[0] != command[0]
        x = ad @ x + bd @ applied
        command = learner.update(x, applied, STEP)
        residuals.append(abs(learner.bellman_residual))
        costs.append(learner.bellman_residual - learner.critic_weights @ learner.sigma)  # rho
    assert saturated > 500
    assert max(residuals) <= 1e-5 * max(costs)


def test_saturated_input_told_to_the_learner_keeps_it_unbiased():
    _, answer = linear_problem(UNSTABLE_A, UNSTABLE_B)
    runs = {tell: run_linear(UNSTABLE_A, UNSTABLE_B, [1.0, -1.0], LINEAR_TIME, np.ones(3), LINEAR_PROBE_RMS,
                             LINEAR_SEED, limit=1.0, tell=tell, **LINEAR_SETTINGS)[0]
            for tell in ("applied", "command")}
    assert relative(runs["applied"].critic_weights, answer) <= 0.02
    assert relative(runs["command"].critic_weights, answer) >= 0.05


def test_same_seed_gives_bit_identical_weight_histories():
    def history(seed):
        return run_linear(UNSTABLE_A, UNSTABLE_B, [1.0, -1.0], 3.0, np.ones(3), 1.0, seed, record_every=10,
                          **LINEAR_SETTINGS)[1]

    first, again, other = history(7), history(7), history(8)
    assert np.array_equal(first, again)
    assert not np.array_equal(first, other)


def test_printed_bellman_sign_learns_the_negated_value():
    """(24)/(25)'s Delta phi = phi(t - T) - phi(t) in (29): the critic converges to -W*."""
    _, answer = linear_problem(UNSTABLE_A, UNSTABLE_B)
    learner, _ = run_linear(UNSTABLE_A, UNSTABLE_B, [1.0, -1.0], 30.0, np.ones(3), 1.0, 0,
                            window=0.1, critic_gain=1000.0, actor_gain=0.0, actor_weights=answer,
                            bellman_form="printed")
    assert relative(learner.critic_weights, -answer) <= 0.05


# --- the Vamvoudakis-Lewis (2010) converse-HJB example -------------------------------------------
# f = [-x1 + x2; -x1/2 - x2/2 (1 - (cos 2x1 + 2)^2)], g = [0; cos 2x1 + 2], Q = I, R = 1:
# V* = x1^2/2 + x2^2 solves the HJB, u* = -(cos 2x1 + 2) x2.
VL_ANSWER = np.array([0.5, 0.0, 1.0])     # weights of x1^2, x1 x2, x2^2


def vl_rate(x, u):
    c = np.cos(2.0 * x[0]) + 2.0
    return np.array([-x[0] + x[1], -0.5 * x[0] - 0.5 * x[1] * (1.0 - c * c) + c * u])


def vl_input_matrix():
    g = np.zeros((2, 1))

    def input_matrix(x):
        g[1, 0] = np.cos(2.0 * x[0]) + 2.0
        return g
    return input_matrix


def run_vl(duration, seed, **options):
    learner = IRLActorCritic(QuadraticBasis(2), vl_input_matrix(), np.eye(2), 1.0,
                             critic_weights=np.ones(3), probe=MultiSineProbe(1, 1.0, seed=seed), **options)
    x = np.array([1.0, -1.0])
    command = learner.update(x, None, None)
    for _ in range(int(round(duration / STEP))):
        u = float(command[0])
        k1 = vl_rate(x, u)
        k2 = vl_rate(x + 0.5 * STEP * k1, u)
        k3 = vl_rate(x + 0.5 * STEP * k2, u)
        k4 = vl_rate(x + STEP * k3, u)
        applied = command.copy()
        x = x + STEP / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        command = learner.update(x, applied, STEP)
    return learner


def test_nonlinear_converse_hjb_example_is_learned():
    assert relative(np.ones(3), VL_ANSWER) >= 0.5
    learner = run_vl(60.0, seed=0, window=0.1, critic_gain=1000.0, actor_gain=1.0)
    assert relative(learner.critic_weights, VL_ANSWER) <= 0.05
    assert relative(learner.actor_weights, VL_ANSWER) <= 0.05


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_least_squares_critic_learns_the_converse_hjb_example_within_1e_3_at_10_s(seed):
    """Issue 8: the off-policy least-squares critic (controllers.least_squares) where the gradient
    law above needs 27 s for 5%."""
    learner = run_vl(10.0, seed=seed, window=0.1, critic_gain=1.0, actor_gain=5.0, critic_law="least_squares")
    assert relative(learner.critic_weights, VL_ANSWER) <= 1e-3
    assert relative(learner.actor_weights, VL_ANSWER) <= 1e-3


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning", "ignore:invalid value:RuntimeWarning")
def test_forward_euler_critic_diverges_above_its_step_limit_where_the_exact_step_learns():
    """Euler needs alpha1 h s / (1 + s)^2 < 2, at most alpha1 h / 4: alpha1 = 9000 at 1 ms breaks it."""
    euler = run_vl(20.0, seed=0, window=0.1, critic_gain=9000.0, actor_gain=1.0, critic_integrator="euler")
    exact = run_vl(40.0, seed=0, window=0.1, critic_gain=9000.0, actor_gain=1.0)
    assert not np.all(np.isfinite(euler.critic_weights)) or relative(euler.critic_weights, VL_ANSWER) > 1.0
    assert relative(exact.critic_weights, VL_ANSWER) <= 0.05


@pytest.mark.slow
def test_multisine_probe_excites_a_chain_the_input_reaches_at_one_end():
    """x1 <- x2 <- x3 <- u: six weights, the input touching one state; ones() is 97% away."""
    a = np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]])
    b = np.array([[0.0], [0.0], [1.0]])
    _, answer = linear_problem(a, b)
    assert relative(np.ones(6), answer) >= 0.5
    learner, _ = run_linear(a, b, [1.0, -1.0, 1.0], 200.0, np.ones(6), 3.0, 0, probe_band=(0.05, 3.0),
                            **LINEAR_SETTINGS)
    assert relative(learner.critic_weights, answer) <= 0.02
    assert relative(learner.actor_weights, learner.critic_weights) <= 0.02


# --- single-step checks of the laws -------------------------------------------------------------

def stepped_learner(**options):
    """A learner on the VL example after 0.2 s of probed motion, ready for one more step."""
    learner = IRLActorCritic(QuadraticBasis(2), vl_input_matrix(), np.eye(2), np.array([[2.0]]), 0.1,
                             critic_gain=options.pop("critic_gain", 500.0),
                             actor_gain=options.pop("actor_gain", 2.0),
                             critic_weights=[1.0, 0.5, 2.0], actor_weights=[1.5, -0.2, 1.0],
                             probe=MultiSineProbe(1, 1.0, seed=2), **options)
    x = np.array([0.8, -0.4])
    command = learner.update(x, None, None)
    for _ in range(200):
        applied = command.copy()
        x = x + STEP * vl_rate(x, float(applied[0]))
        command = learner.update(x, applied, STEP)
    return learner, x, command.copy()


def one_more_step(learner, x, command):
    before = learner.critic_weights.copy(), learner.actor_weights.copy()
    x_next = x + STEP * vl_rate(x, float(command[0]))
    learner.update(x_next, command, STEP)
    return before, x_next


@pytest.mark.parametrize("integrator", ["exponential", "euler"])
def test_critic_step_integrates_the_normalised_gradient_law(integrator):
    learner, x, command = stepped_learner(critic_gain=3.0e4, critic_integrator=integrator)
    (critic_before, _), _ = one_more_step(learner, x, command)
    sigma, gain = learner.sigma.copy(), learner.critic_gain
    rho = learner.bellman_residual - critic_before @ sigma
    s = sigma @ sigma

    def law(_, w):  # (29) in the consistent form, sigma and rho held over the step
        return -gain * sigma / (1.0 + s) ** 2 * (rho + sigma @ w)
    if integrator == "exponential":
        expected = solve_ivp(law, (0.0, STEP), critic_before, rtol=1e-12, atol=1e-14).y[:, -1]
    else:
        expected = critic_before + STEP * law(0.0, critic_before)
    assert gain * STEP * s / (1 + s) ** 2 > 0.05     # a step where Euler and exact differ visibly
    np.testing.assert_allclose(learner.critic_weights, expected, rtol=1e-9, atol=1e-12)


def test_paper_31_actor_step_uses_dbar_of_vamvoudakis_lewis():
    learner, x, command = stepped_learner(actor_law="paper_31", actor_metric=3.0, actor_drive=2.0)
    (_, actor_before), x_now = one_more_step(learner, x, command)
    critic, sigma = learner.critic_weights, learner.sigma
    grad = learner.basis.gradient(x_now)
    g = vl_input_matrix()(x_now)
    dbar = grad @ g @ np.linalg.inv(np.array([[2.0]])) @ g.T @ grad.T
    paper_dphi = -sigma
    rate = (-learner.actor_gain * (3.0 * actor_before - 2.0 * critic)
            - learner.actor_gain / 4.0 * dbar @ actor_before * (paper_dphi @ critic) / (1 + sigma @ sigma) ** 2)
    np.testing.assert_allclose(learner.actor_weights, actor_before + STEP * rate, rtol=1e-12, atol=1e-14)


def test_pull_to_critic_actor_step():
    learner, x, command = stepped_learner()
    (_, actor_before), _ = one_more_step(learner, x, command)
    expected = actor_before - STEP * learner.actor_gain * (actor_before - learner.critic_weights)
    np.testing.assert_allclose(learner.actor_weights, expected, rtol=1e-12)


def test_actor_input_is_eq_30_and_control_matches_update():
    learner, x, command = stepped_learner(actor_gain=0.0)
    grad, g = learner.basis.gradient(x), vl_input_matrix()(x)
    expected = -0.5 * np.linalg.inv(np.array([[2.0]])) @ g.T @ grad.T @ learner.actor_weights
    np.testing.assert_allclose(learner.actor_input, expected, rtol=1e-12)
    np.testing.assert_allclose(command - learner.probe_signal, expected, rtol=1e-12)
    np.testing.assert_allclose(learner.control(x), expected, rtol=1e-12)


def test_reset_with_a_seed_replays_the_run_of_a_fresh_learner_with_that_seed():
    def weights_after(learner, seconds=1.5):
        ad, bd = zero_order_hold(UNSTABLE_A, UNSTABLE_B, STEP)
        x = np.array([1.0, -1.0])
        command = learner.update(x, None, None)
        for _ in range(int(round(seconds / STEP))):
            applied = command.copy()
            x = ad @ x + bd @ applied
            command = learner.update(x, applied, STEP)
        return np.concatenate([learner.critic_weights, learner.actor_weights])

    def make(seed):
        return IRLActorCritic(QuadraticBasis(2), UNSTABLE_B, np.eye(2), 1.0, critic_weights=np.ones(3),
                              probe=MultiSineProbe(1, 1.0, seed=seed), **LINEAR_SETTINGS)
    reused = make(1)
    weights_after(reused)
    reused.reset(seed=5)
    assert np.array_equal(weights_after(reused), weights_after(make(5)))


def test_multisine_probe_has_the_asked_rms_and_one_tone_per_log_band_bin():
    probe = MultiSineProbe(2, [1.0, 0.5], n_tones=12, frequency_band=(0.1, 10.0), seed=3)
    times = np.arange(0.0, 2000.0, 0.01)
    samples = np.array([probe(t).copy() for t in times])
    np.testing.assert_allclose(np.sqrt(np.mean(samples ** 2, axis=0)), [1.0, 0.5], rtol=0.1)
    edges = np.geomspace(0.1, 10.0, 13)
    for channel in probe.frequencies:
        assert np.array_equal(np.searchsorted(edges, np.sort(channel)) - 1, np.arange(12))


@pytest.mark.parametrize("arguments, message", [
    (dict(n_inputs=0, amplitude=1.0), "n_inputs"),
    (dict(n_inputs=1, amplitude=-1.0), "amplitude"),
    (dict(n_inputs=1, amplitude=1.0, n_tones=0), "n_tones"),
    (dict(n_inputs=1, amplitude=1.0, frequency_band=(1.0, 0.5)), "frequency_band"),
    (dict(n_inputs=1, amplitude=1.0, stop_time=-1.0), "stop_time"),
])
def test_bad_probe_arguments_raise_value_error_naming_them(arguments, message):
    with pytest.raises(ValueError, match=message):
        MultiSineProbe(**arguments)


def test_probe_stops_at_its_stop_time():
    probe = MultiSineProbe(2, [1.0, 0.5], stop_time=2.0, seed=1)
    assert np.all(probe(1.999) != 0.0)
    assert np.all(probe(2.0) == 0.0)


def test_write_signals_follows_signal_sizes():
    learner, _, _ = stepped_learner()
    out = np.full(sum(learner.signal_sizes.values()), np.nan)
    learner.write_signals(out)
    expected = np.concatenate([learner.critic_weights, learner.actor_weights, [learner.bellman_residual],
                               learner.actor_input, learner.probe_signal])
    assert list(learner.signal_sizes) == ["critic_weights", "actor_weights", "bellman_residual",
                                          "actor_input", "probe_signal"]
    np.testing.assert_array_equal(out, expected)


def test_advance_is_update_without_the_checks():
    checked, x, command = stepped_learner()
    unchecked, _, _ = stepped_learner()
    for _ in range(60):
        applied = command
        x = x + STEP * vl_rate(x, float(applied[0]))
        command = checked.update(x, applied, STEP).copy()
        np.testing.assert_array_equal(unchecked.advance(x, applied, STEP), command)
    np.testing.assert_array_equal(unchecked.weights, checked.weights)
    assert unchecked.bellman_residual == checked.bellman_residual


def test_weights_view_holds_critic_then_actor():
    learner, x, command = stepped_learner()
    one_more_step(learner, x, command)
    np.testing.assert_array_equal(learner.weights, np.concatenate([learner.critic_weights, learner.actor_weights]))
    learner.critic_weights[0] = 7.0
    assert learner.weights[0] == 7.0


def test_reset_restores_initial_weights_and_time():
    learner, _, _ = stepped_learner()
    learner.reset(seed=2)
    np.testing.assert_array_equal(learner.critic_weights, [1.0, 0.5, 2.0])
    np.testing.assert_array_equal(learner.actor_weights, [1.5, -0.2, 1.0])
    assert learner.time == 0.0


@pytest.mark.parametrize("change, message", [
    (dict(window=0.0), "window"),
    (dict(critic_gain=-1.0), "critic_gain"),
    (dict(input_cost=np.array([[-1.0]])), "input_cost"),
    (dict(state_cost=np.ones((3, 3))), "state_cost"),
    (dict(critic_weights=np.ones(4)), "critic_weights"),
    (dict(actor_law="vl2010"), "actor_law"),
    (dict(bellman_form="signs"), "bellman_form"),
    (dict(critic_integrator="rk4"), "critic_integrator"),
    (dict(input_matrix=np.ones((3, 1))), "input_matrix"),
    (dict(actor_metric=np.eye(2)), "actor_metric"),
    (dict(probe=MultiSineProbe(2, 1.0)), "probe"),
])
def test_bad_arguments_raise_value_error_naming_them(change, message):
    arguments = dict(basis=QuadraticBasis(2), input_matrix=UNSTABLE_B, state_cost=np.eye(2), input_cost=1.0,
                     window=0.1, critic_gain=1.0, actor_gain=1.0, critic_weights=np.ones(3))
    arguments.update(change)
    with pytest.raises(ValueError, match=message):
        IRLActorCritic(**arguments)


def test_bad_step_arguments_raise_value_error():
    learner = IRLActorCritic(QuadraticBasis(2), UNSTABLE_B, np.eye(2), 1.0, 0.1, 1.0, 1.0, np.ones(3))
    with pytest.raises(ValueError, match="x"):
        learner.update(np.zeros(3), None, None)
    learner.update(np.zeros(2), None, None)
    with pytest.raises(ValueError, match="h"):
        learner.update(np.zeros(2), np.zeros(1), 0.0)
    with pytest.raises(ValueError, match="u_applied"):
        learner.update(np.zeros(2), np.zeros(2), STEP)
