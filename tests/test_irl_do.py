"""The composite tau = u_r + u_d (eq 17) on the WMR: the actor it applies, saturation and what the
learner and observer are told, faults, the observer against the true lumped d, weights saved and
reloaded, and the learning study (issue 4 acceptance)."""

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from controllers.basis import paper_basis
from controllers.interface import ReferenceSample
from controllers.wmr.irl_do import (IrlDoController, IrlDoSettings, learning_gradient_settings, learning_settings,
                                    paper_settings, scale_to_limit, scaled_to_limit)
from controllers.wmr.lqr_reference import lqr_solution, reference_controller, reference_weights, relative_distance
from controllers.wmr.along_run import lumped_disturbance_along_run
from controllers.wmr.batch import batch_of
from controllers.wmr.tracking import NominalModel, TrackingLayer
from controllers.weights_io import load_weights, save_weights
from wmr_mj.run import metrics
from wmr_mj.disturbances import PaperSinusoid
from wmr_mj.params import RobotParams, wheel_dynamics
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.batching import batch_plant
from wmr_mj.run.batch import simulate_batch
from wmr_mj.run.runner import simulate
from wmr_mj.trajectories import Circle, PaperCurve

PARAMS = RobotParams()
MODEL = NominalModel.from_dynamics(PARAMS.wheel_radius, PARAMS.half_track, wheel_dynamics(PARAMS, "derived"))
PAPER_POSE = np.array([0.75, 1.0, 0.0])


def sensed(pose, velocity=(0.0, 0.0, 0.0), wheel_rate=(0.0, 0.0), applied=(0.0, 0.0)):
    return SimpleNamespace(time=0.0, pose=np.array(pose, float), velocity=np.array(velocity, float),
                           wheel_angle=np.zeros(2), wheel_rate=np.array(wheel_rate, float),
                           applied_torque=np.array(applied, float))


def paper_plant(plant_limit=math.inf):
    return AnalyticPlant(PARAMS, "derived", torque_limit=plant_limit, input_disturbance=PaperSinusoid())


def paper_run(controller, duration=60.0, plant_limit=math.inf, pose=PAPER_POSE):
    return simulate(paper_plant(plant_limit), controller, PaperCurve(), pose, duration)


def aligned_pose(look_ahead):
    """M on the reference at t = 0 with the target L ahead, heading along the reference velocity."""
    start = PaperCurve().sample(0.0)
    heading = math.atan2(start.velocity[1], start.velocity[0])
    return np.array([start.position[0] - look_ahead * math.cos(heading),
                     start.position[1] - look_ahead * math.sin(heading), heading])


def final(series):
    """The last row a controller wrote (the runner records no controller call at the final instant)."""
    return series[np.all(np.isfinite(series), axis=1)][-1]


def expected_actor(controller, weights):
    """-1/2 R^-1 G^T grad(phi)^T W2 of (30) with G = [0; Z] at the controller's last state."""
    layer = controller.layer
    g = np.vstack((np.zeros((2, 2)), layer.z))
    return -0.5 / controller.settings.input_cost * g.T @ paper_basis().gradient(layer.zeta).T @ weights


@pytest.mark.parametrize("settings", [IrlDoSettings(learning=False),
                                      IrlDoSettings(learning=True, learner_state_scale=0.01, critic_gain=0.0,
                                                    actor_gain=0.0, input_cost=2.0)])
def test_u_r_is_the_actor_of_eq30_in_both_paths(settings):
    """The frozen fast path and the library learner (here on zeta / 0.01) apply the same (30)."""
    rng = np.random.default_rng(5)
    weights = rng.uniform(0.5, 2.0, 9)
    controller = IrlDoController(MODEL, replace(settings, disturbance_observer=False), weights, weights)
    reference = ReferenceSample(np.array([1.0, 1.2]), np.array([1.0, 0.4]), np.zeros(2))
    controller(0.0, sensed([0.3, 0.9, 0.2], (0.8, 0.1, 0.3), (6.0, 5.0)), reference)
    assert np.allclose(controller.u_r, expected_actor(controller, weights), rtol=1e-10, atol=1e-12)
    controller(0.001, sensed([0.301, 0.9, 0.2], (0.8, 0.1, 0.3), (6.0, 5.0), controller.torque.copy()), reference)
    assert np.allclose(controller.u_r, expected_actor(controller, weights), rtol=1e-10, atol=1e-12)


def test_until_hand_over_u_r_is_the_behaviour_input_through_the_damped_inverse():
    """learning_settings(): u_r = -Z^-1 (c1 zeta1 + c2 zeta2) + probe while the mode is behaviour."""
    controller = IrlDoController(MODEL, learning_settings(disturbance_observer=False))
    reference = ReferenceSample(np.array([1.0, 1.2]), np.array([1.0, 0.4]), np.zeros(2))
    controller(0.0, sensed([0.3, 0.9, 0.2], (0.8, 0.1, 0.3), (6.0, 5.0)), reference)
    controller(0.001, sensed([0.301, 0.9, 0.2], (0.8, 0.1, 0.3), (6.0, 5.0), controller.torque.copy()), reference)
    layer, s = controller.layer, controller.settings
    behaviour = -layer.z_inv @ (s.behaviour_position_gain * layer.zeta[:2] + s.behaviour_velocity_gain * layer.zeta[2:])
    assert np.allclose(controller.u_r, behaviour + controller.learner.probe_signal, rtol=1e-10, atol=1e-12)
    assert not np.allclose(controller.u_r, controller.learner.actor_input + controller.learner.probe_signal)
    row = np.zeros(sum(controller.signal_sizes.values()))
    controller.write_signals(row)
    tail = row[-3:]
    assert list(controller.signal_sizes)[-3:] == ["mode", "handover_time", "fallback_count"]
    assert tail[0] == 0 and math.isnan(tail[1]) and tail[2] == 0


def test_saturation_keeps_the_direction_and_the_exact_limit():
    torque = np.array([9.0, -3.0])
    assert scale_to_limit(torque, 5.0)
    assert torque[0] == 5.0 and torque[1] == pytest.approx(-5.0 / 3.0)
    small = np.array([1.0, 2.0])
    assert not scale_to_limit(small, 5.0) and np.all(small == [1.0, 2.0])
    right, left = scaled_to_limit(-3.0, 9.0, 5.0)
    assert left == 5.0 and right == pytest.approx(-5.0 / 3.0)
    assert scaled_to_limit(1.0, -2.0, 5.0) == (1.0, -2.0)


def test_observer_is_told_the_applied_torque_when_the_plant_clips():
    """With the plant clipping at 2 N m below the controller's 5 N m, the observer still estimates
    the lumped d of the torque that acted (a command-fed observer would be off by Z (tau - sat tau))."""
    controller = reference_controller(MODEL, IrlDoSettings())
    result = paper_run(controller, duration=10.0, plant_limit=2.0)
    clipped = np.any(np.abs(result.commanded) > 2.0 + 1e-12, axis=1)
    assert clipped.mean() > 0.2
    layer = TrackingLayer(MODEL, look_ahead=controller.settings.look_ahead, lam=controller.settings.lam)
    d_true = lumped_disturbance_along_run(layer, result.time, result.pose, result.velocity, result.states[:, 5:7],
                                          result.reference[:, :2], result.reference[:, 2:4], result.inputs)
    d_hat = result.signals["d_hat"]
    # d_true is at interval midpoints, d_hat at the samples: compare over the middle of the run
    window = slice(1000, -1)
    error = np.sqrt(np.mean((d_hat[window] - d_true[window]) ** 2))
    assert error < 0.1 * np.sqrt(np.mean(d_true[window] ** 2))


def test_paper_settings_at_l_zero_end_the_run_as_singular_with_its_time():
    """Issue 4: L = 0, paper settings: the run is reported singular/diverged with the time, no NaN."""
    controller = IrlDoController(MODEL, paper_settings())
    result = paper_run(controller, duration=20.0)
    assert result.status == "diverged"
    assert result.cause == "singular"
    assert 0.0 < result.end_time < 20.0
    # it stopped where |det kappa| = r^2 |e1| / (2b) fell below the threshold: e1 ~ 0, the goal itself
    assert abs(result.signals["kappa_det"][-1, 0]) < controller.settings.det_threshold
    assert abs(result.signals["zeta"][-1, 0]) < 0.06
    # the runner leaves NaN only where nothing was recorded: the applied torque after the last row
    for series in (result.states, result.inputs[:-1], result.signals["u_d"], result.signals["d_hat"]):
        assert np.all(np.isfinite(series))


def test_observer_estimates_the_lumped_d_and_is_needed():
    """Issue 4: over the last half, RMS(d_hat - d) < 10% RMS(d); without the observer, tracking RMS
    is at least twice as large or the run diverges."""
    settings = IrlDoSettings()
    with_observer = paper_run(reference_controller(MODEL, settings))
    layer = TrackingLayer(MODEL, look_ahead=settings.look_ahead, lam=settings.lam)
    d_true = lumped_disturbance_along_run(layer, with_observer.time, with_observer.pose, with_observer.velocity,
                                          with_observer.states[:, 5:7], with_observer.reference[:, :2],
                                          with_observer.reference[:, 2:4], with_observer.inputs)
    last_half = slice(30000, -1)
    d_hat = with_observer.signals["d_hat"][last_half]
    assert np.sqrt(np.mean((d_hat - d_true[last_half]) ** 2)) < 0.1 * np.sqrt(np.mean(d_true[last_half] ** 2))
    rms_with = metrics.compute(with_observer, after=30.0).rms_error
    without = paper_run(reference_controller(MODEL, replace(settings, disturbance_observer=False)))
    assert without.status == "diverged" or metrics.compute(without, after=30.0).rms_error >= 2.0 * rms_with


def test_known_terms_observer_estimates_the_same_lumped_d():
    settings = IrlDoSettings(observer_model="known_terms")
    result = paper_run(reference_controller(MODEL, settings))
    layer = TrackingLayer(MODEL, look_ahead=settings.look_ahead, lam=settings.lam)
    d_true = lumped_disturbance_along_run(layer, result.time, result.pose, result.velocity, result.states[:, 5:7],
                                          result.reference[:, :2], result.reference[:, 2:4], result.inputs)
    last_half = slice(30000, -1)
    error = np.sqrt(np.mean((result.signals["d_hat"][last_half] - d_true[last_half]) ** 2))
    assert error < 0.1 * np.sqrt(np.mean(d_true[last_half] ** 2))
    assert metrics.compute(result, after=30.0).rms_error < 0.01


def test_reset_reproduces_a_run_and_draws_the_paper_actor_from_the_seed():
    settings = IrlDoSettings(probe_amplitude=0.1, learner_state_scale=0.01, critic_gain=100.0)
    controller = IrlDoController(MODEL, settings)
    first = paper_run(controller, duration=2.0)
    second = paper_run(controller, duration=2.0)
    for name in ("actor_weights", "critic_weights", "torque", "probe"):
        assert np.array_equal(first.signals[name], second.signals[name], equal_nan=True)
    w2 = first.signals["actor_weights"][0]
    assert np.array_equal(w2, np.random.default_rng(0).random(9))        # the paper's rand(9), seed 0
    assert np.array_equal(first.signals["critic_weights"][0], np.ones(9))  # the paper's ones(9)
    controller.reset(1)
    assert not np.array_equal(controller.learner.actor_weights, w2)


def test_weights_saved_after_a_run_load_as_frozen_weights_elsewhere(tmp_path):
    """Learn on the paper curve, save, evaluate frozen on a circle: the loaded weights are applied unchanged."""
    settings = learning_gradient_settings()
    learner = IrlDoController(MODEL, settings)
    paper_run(learner, duration=3.0)
    path = save_weights(tmp_path / "learned", learner.weight_set())
    loaded = load_weights(path, paper_basis().labels)
    assert np.array_equal(loaded.actor, learner.learner.actor_weights)
    assert loaded.metadata["look_ahead"] == settings.look_ahead
    frozen = IrlDoController(MODEL, replace(settings, learning=False), loaded.critic, loaded.actor)
    circle = Circle(radius=2.0, speed=0.5)
    plant = AnalyticPlant(PARAMS, "derived", torque_limit=math.inf)
    result = simulate(plant, frozen, circle, np.array([0.0, -2.0 - settings.look_ahead, 0.0]), 5.0)
    assert np.all(result.signals["actor_weights"][:-1] == loaded.actor)    # no controller call at the last row
    with pytest.raises(ValueError, match="basis"):
        load_weights(path, ("a",) * 9)


@pytest.mark.parametrize("kwargs, word", [
    ({"look_ahead": -0.1}, "look_ahead"), ({"observer_gain": 0.0}, "observer_gain"),
    ({"observer_model": "oracle"}, "observer_model"), ({"torque_limit": -1.0}, "torque_limit"),
    ({"observer_input": "compensation_only", "observer_model": "known_terms"}, "compensation_only"),
    ({"probe_band": (2.0, 1.0)}, "probe_band"), ({"critic_gain": -1.0}, "critic_gain"),
    ({"behaviour_input": True}, "least_squares"), ({"improvement": "newton"}, "improvement"),
    ({"critic_law": "least_squares", "handover_error": 0.5}, "handover_error"),
    ({"critic_law": "least_squares", "handover_windows": 0}, "handover_windows"),
    ({"critic_law": "least_squares", "behaviour_velocity_gain": 0.0}, "behaviour_velocity_gain"),
])
def test_bad_settings_raise_value_error(kwargs, word):
    with pytest.raises(ValueError, match=word):
        IrlDoController(MODEL, IrlDoSettings(**kwargs))


def perturbed_reference(settings, fraction, seed):
    reference = reference_weights(lqr_solution(MODEL, settings.look_ahead, settings.lam), paper_basis())
    direction = np.random.default_rng(seed).uniform(-1.0, 1.0, reference.size)
    start = reference + fraction * np.linalg.norm(reference) * direction / np.linalg.norm(direction)
    return reference, start


def learning_run(fraction, seed):
    settings = learning_gradient_settings()
    reference, start = perturbed_reference(settings, fraction, seed)
    controller = IrlDoController(MODEL, settings, start, start)
    result = paper_run(controller, pose=aligned_pose(settings.look_ahead))
    distance = relative_distance(final(result.signals["actor_weights"]), reference)
    return result, distance


def test_learning_returns_weights_started_20_percent_away():
    """Issue 4 (local convergence), study configuration ``learning_gradient_settings()``: W2 started 20% from
    the reference (seed 1) ends within 10% of it after 60 s and the run tracks within 2 cm."""
    result, distance = learning_run(0.2, seed=1)
    assert result.status == "completed"
    assert distance <= 0.10
    assert metrics.compute(result, after=30.0).rms_error <= 0.02


@pytest.mark.slow
def test_learning_sweep_of_starts_20_to_50_percent_away():
    """Local convergence over 12 starts (20/35/50% away, seeds 0-3). Measured: 7 of 12 end within
    10% on all nine weights and 11 of 12 on the seven that set the control (docs/wmr_controllers.md);
    every run tracks within 2 cm. Held with a margin of one start each, as a regression guard."""
    control = [i for i, label in enumerate(paper_basis().labels) if "z2" in label]  # terms with a zeta2 gradient
    settings = learning_gradient_settings()
    starts = [perturbed_reference(settings, fraction, seed) for fraction in (0.2, 0.35, 0.5) for seed in range(4)]
    pose = aligned_pose(settings.look_ahead)
    controllers = [IrlDoController(MODEL, settings, start, start) for _, start in starts]
    # the 12 runs in one batch; no other test holds this configuration's 60 s in a batch to its run
    # alone (tests/test_batch_learning.py replays the gradient law for 1500 steps): the first start here
    n = len(starts)
    results = simulate_batch(batch_plant([paper_plant() for _ in starts]), batch_of(controllers), [PaperCurve()] * n,
                             np.array([pose] * n), [60.0] * n)
    alone = paper_run(IrlDoController(MODEL, settings, starts[0][1], starts[0][1]), pose=pose)
    assert np.array_equal(results[0].states, alone.states)
    assert np.array_equal(results[0].signals["actor_weights"], alone.signals["actor_weights"], equal_nan=True)
    within_all, within_control = 0, 0
    for (reference, _), result in zip(starts, results):
        assert result.status == "completed"
        assert metrics.compute(result, after=30.0).rms_error <= 0.02
        w2 = final(result.signals["actor_weights"])
        within_all += relative_distance(w2, reference) <= 0.10
        within_control += relative_distance(w2[control], reference[control]) <= 0.10
    assert within_all >= 6, within_all
    assert within_control >= 10, within_control


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="online learning from the paper's W(0) does not reach the reference (docs/wmr_controllers.md)")
@pytest.mark.parametrize("pose", ["paper", "aligned"])
def test_learning_from_the_paper_initial_weights(pose):
    """Issue 4 item 6: from W1 = ones(9), W2 = rand(9), 60 s: W2 within 10% and RMS <= 2 cm."""
    settings = learning_gradient_settings()
    reference = reference_weights(lqr_solution(MODEL, settings.look_ahead, settings.lam), paper_basis())
    result = paper_run(IrlDoController(MODEL, settings), pose=PAPER_POSE if pose == "paper" else aligned_pose(settings.look_ahead))
    distance = relative_distance(final(result.signals["actor_weights"]), reference)
    rms = metrics.compute(result, after=30.0).rms_error
    assert result.status == "completed" and distance <= 0.10 and rms <= 0.02, (
        f"{result.status} at {result.end_time:.1f} s; W2 {distance:.3f} from the reference; RMS {rms * 1e3:.0f} mm")
