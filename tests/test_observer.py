"""The nonlinear disturbance observer (32)-(33) and the compensation (34)-(37) on a nonlinear
4-state system shaped like the paper's error system (16): z1' = z2 - lam z1,
z2' = E(z) (z2 - lam z1) + Z(z) u + d, G_u = [0; Z], G_d = [0; I], observer selection P = [0 I]."""

import numpy as np
import pytest

from controllers.observer import DisturbanceObserver, compensation_gain

STEP = 1e-3
LAMBDA = 1.0
DISTURBANCE_MAP = np.vstack([np.zeros((2, 2)), np.eye(2)])
SELECTION = DISTURBANCE_MAP.T


def e_matrix(z):
    return np.array([[-0.5, 0.3 * np.sin(z[0])], [-0.3 * np.sin(z[0]), -0.2]])


def z_matrix(z):
    return np.array([[1.0 + 0.2 * np.cos(z[1]), 0.3], [-0.2, 0.8]])


def drift(z):
    w = z[2:] - LAMBDA * z[:2]
    return np.concatenate([w, e_matrix(z) @ w])


def input_matrix(z):
    return np.vstack([np.zeros((2, 2)), z_matrix(z)])


def inverse_z_gain(z):
    return -np.linalg.inv(z_matrix(z))      # beta of (36), cheaper than the general default


def simulate(gain, disturbance, duration, control, observer_input="full", compensate=False):
    """RK4 with the input held over each step; returns times, d(t) - d_hat(t), d_hat, final state, u_r."""
    observer = DisturbanceObserver(drift, input_matrix, DISTURBANCE_MAP, SELECTION, gain,
                                   observer_input=observer_input, compensation_gain=inverse_z_gain)
    z, t = np.array([0.5, -0.3, 0.2, 0.1]), 0.0
    observer.update(z, None, None)

    def rate(x, s, u):
        return drift(x) + input_matrix(x) @ u + DISTURBANCE_MAP @ disturbance(s)
    steps = int(round(duration / STEP))
    times, errors, estimates = np.empty(steps), np.empty((steps, 2)), np.empty((steps, 2))
    for k in range(steps):
        u_r = control(t, z)
        u = u_r + observer.compensation if compensate else u_r
        k1 = rate(z, t, u)
        k2 = rate(z + 0.5 * STEP * k1, t + 0.5 * STEP, u)
        k3 = rate(z + 0.5 * STEP * k2, t + 0.5 * STEP, u)
        k4 = rate(z + STEP * k3, t + STEP, u)
        z, t = z + STEP / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), t + STEP
        observer.update(z, u, STEP)
        times[k], estimates[k] = t, observer.disturbance_estimate
        errors[k] = disturbance(t) - observer.disturbance_estimate
    return times, errors, estimates, z, u_r


def probing_control(t, z):
    return np.array([np.sin(t), np.cos(2.0 * t)])


@pytest.mark.parametrize("gain", [2.0, 10.0])
def test_constant_disturbance_error_decays_at_rate_l(gain):
    times, errors, _, _, _ = simulate(gain, lambda t: np.array([1.0, -0.5]), 12.0 / gain, probing_control)
    size = np.linalg.norm(errors, axis=1)
    fitted = (size < 0.5 * size[0]) & (size > 1e-5 * size[0])   # clear of the start and the floor
    rate = -np.polyfit(times[fitted], np.log(size[fitted]), 1)[0]
    assert abs(rate - gain) <= 0.2 * gain


@pytest.mark.parametrize("gain", [2.0, 10.0])
def test_slowly_varying_disturbance_is_tracked_within_its_slope_over_l(gain):
    def disturbance(t):
        return np.array([1.0 + np.sin(0.2 * t), 1.0 + np.cos(0.2 * t)])
    # the steady error is 0.2 / sqrt(l^2 + 0.04) times cos or sin of 0.2 t: [6, 24] s holds the
    # peaks of both components, 12 time constants after the start for l = 2
    times, errors, _, _, _ = simulate(gain, disturbance, 24.0, probing_control)
    steady = times >= 6.0
    assert np.abs(errors[steady]).max() <= 1.5 * 0.2 / gain


def test_printed_compensation_only_input_estimates_d_plus_z_times_the_other_control():
    """(33) with u_d only: d_hat -> d + Z u_r, so u_d = -Z^-1 d_hat cancels u_r as well as d."""
    d = np.array([1.0, -0.5])
    u_bias = np.array([0.5, -0.3])

    def control(t, z):
        return u_bias

    _, full_errors, _, _, _ = simulate(10.0, lambda t: d, 5.0, control, compensate=True)
    _, _, estimates, z_end, _ = simulate(10.0, lambda t: d, 5.0, control, observer_input="compensation_only",
                                         compensate=True)
    offset = z_matrix(z_end) @ u_bias
    assert np.abs(full_errors[-1]).max() <= 1e-3 * np.abs(d).max()
    np.testing.assert_allclose(estimates[-1], d + offset, atol=1e-2 * np.abs(offset).max())


def test_compensation_cancels_a_matched_disturbance_in_closed_loop():
    """Pendulum x1'' = -sin x1 - x1'/2 + u + d with u = -x1 - x1' + u_d: the offset d leaves."""
    def pendulum_drift(x):
        return np.array([x[1], -np.sin(x[0]) - 0.5 * x[1]])
    g = np.array([[0.0], [1.0]])
    d = np.array([0.8])
    offsets = {}
    for compensate in (False, True):
        observer = DisturbanceObserver(pendulum_drift, g, g, g.T, 20.0)
        x = np.array([0.3, 0.0])
        observer.update(x, None, None)
        for _ in range(10000):
            u = np.array([-x[0] - x[1]]) + (observer.compensation if compensate else 0.0)
            x = x + STEP * (pendulum_drift(x) + g @ (u + d))
            observer.update(x, u, STEP)
        offsets[compensate] = abs(x[0])
    assert offsets[False] >= 0.3
    assert offsets[True] <= 1e-3 * offsets[False]


def test_compensation_gain_inverts_z_when_invertible():
    z = z_matrix(np.array([0.1, 0.2, 0.0, 0.0]))
    g_u = DISTURBANCE_MAP @ z
    beta = compensation_gain(g_u, DISTURBANCE_MAP)
    np.testing.assert_allclose(beta, -np.linalg.inv(z), rtol=1e-12)
    d_hat = np.array([0.7, -1.1])
    np.testing.assert_allclose(g_u @ beta @ d_hat + DISTURBANCE_MAP @ d_hat, 0.0, atol=1e-12)


def test_compensation_gain_of_a_singular_z_is_finite_and_damping_bounds_it():
    z = np.array([[1.0, 1.0], [1.0, 1.0]])               # rank one, like kappa at e1 = -L
    g_u = DISTURBANCE_MAP @ z
    beta = compensation_gain(g_u, DISTURBANCE_MAP)
    assert np.all(np.isfinite(beta))
    np.testing.assert_allclose(z @ beta @ z, -z, atol=1e-12)   # a generalised inverse
    nearly = z + np.diag([1e-9, 0.0])
    for damping in (0.1, 0.01):
        damped = compensation_gain(DISTURBANCE_MAP @ nearly, DISTURBANCE_MAP, damping=damping)
        assert np.linalg.norm(damped, 2) <= 1.0 / (2.0 * damping) * (1 + 1e-9)


def test_estimate_starts_at_the_initial_estimate_and_reset_restores_it():
    observer = DisturbanceObserver(drift, input_matrix, DISTURBANCE_MAP, SELECTION, 5.0,
                                   initial_estimate=[0.2, -0.1])
    z = np.array([0.5, -0.3, 0.2, 0.1])
    np.testing.assert_array_equal(observer.update(z, None, None), [0.2, -0.1])
    observer.update(z + 0.01, np.zeros(2), STEP)
    observer.reset()
    np.testing.assert_array_equal(observer.update(z, None, None), [0.2, -0.1])
    out = np.empty(4)
    observer.write_signals(out)
    np.testing.assert_array_equal(out, np.concatenate([observer.disturbance_estimate, observer.compensation]))


def estimate_history(disturbance_matrix, **options):
    """d_hat and u_d over 2000 steps of seeded random states and inputs."""
    arguments = dict(drift=drift, input_matrix=input_matrix, compensation_gain=inverse_z_gain)
    arguments.update(options)
    observer = DisturbanceObserver(arguments.pop("drift"), arguments.pop("input_matrix"), disturbance_matrix,
                                   SELECTION, 10.0, **arguments)
    rng = np.random.default_rng(3)
    z = np.array([0.5, -0.3, 0.2, 0.1])
    observer.update(z, None, None)
    history = np.empty((2000, 4))
    for k in range(2000):
        z = z + 1e-3 * rng.standard_normal(4)
        observer.update(z, rng.standard_normal(2), STEP)
        observer.write_signals(history[k])
    return history


@pytest.mark.parametrize("options", [
    dict(), dict(observer_input="compensation_only"), dict(compensation_gain=None),
    dict(drift=np.arange(16.0).reshape(4, 4) / 10.0), dict(input_matrix=input_matrix(np.zeros(4))),
], ids=["full", "compensation_only", "default_beta", "drift_matrix", "constant_input_matrix"])
def test_selection_form_is_the_matrix_form_bit_for_bit(options):
    """P = [0 I] with a constant G_d = [0; I] takes the selection form; the same G_d handed over as a
    function of the state takes the general matrix form."""
    selection_form = estimate_history(DISTURBANCE_MAP, **options)
    matrix_form = estimate_history(lambda z: DISTURBANCE_MAP, **options)
    assert np.abs(selection_form).max() > 0.1
    np.testing.assert_array_equal(selection_form, matrix_form)


def test_advance_is_update_without_the_checks():
    checked, unchecked = (DisturbanceObserver(drift, input_matrix, DISTURBANCE_MAP, SELECTION, 5.0)
                          for _ in range(2))
    z = np.array([0.5, -0.3, 0.2, 0.1])
    for k in range(50):
        u, h = (None, None) if k == 0 else (np.array([np.sin(k), 0.5]), STEP)
        np.testing.assert_array_equal(unchecked.advance(z, u, h), checked.update(z, u, h))
        np.testing.assert_array_equal(unchecked.compensation, checked.compensation)
        z = z + 0.01 * np.array([1.0, -0.5, 0.3, 0.2])
    with pytest.raises(ValueError, match="u_applied"):
        checked.update(z, np.zeros(3), STEP)


@pytest.mark.parametrize("change, message", [
    (dict(gain=0.0), "gain"),
    (dict(selection=np.ones(4)), "selection"),
    (dict(disturbance_matrix=np.ones((4, 3))), "disturbance_matrix"),
    (dict(input_matrix=np.ones((3, 2))), "input_matrix"),
    (dict(drift=np.eye(3)), "drift"),
    (dict(observer_input="u_d"), "observer_input"),
    (dict(compensation_gain=np.ones((2, 3))), "compensation_gain"),
    (dict(initial_estimate=np.ones(3)), "initial_estimate"),
])
def test_bad_arguments_raise_value_error_naming_them(change, message):
    arguments = dict(drift=drift, input_matrix=input_matrix, disturbance_matrix=DISTURBANCE_MAP,
                     selection=SELECTION, gain=5.0)
    arguments.update(change)
    with pytest.raises(ValueError, match=message):
        DisturbanceObserver(**arguments)
