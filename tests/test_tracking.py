"""The tracking layer (eqs 5-16 with a look-ahead point) checked against a simulated analytic-plant run."""

import math

import numpy as np
import pytest

from controllers.wmr.along_run import coordinates_along_run, lumped_disturbance_along_run
from controllers.wmr.tracking import (SINGULARITY_HANDLINGS, VELOCITY_SOURCES, LumpedInputDisturbance, NominalModel,
                                      TrackingLayer)
from wmr_mj.disturbances import PaperSinusoid
from wmr_mj.params import RobotParams, wheel_dynamics
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.trajectories import PaperCurve

PARAMS = RobotParams()
MODEL = NominalModel.from_dynamics(PARAMS.wheel_radius, PARAMS.half_track, wheel_dynamics(PARAMS, "derived"))
DT = 0.001




@pytest.fixture(scope="module")
def open_loop_run():
    """3 s of a smooth open-loop torque profile from the paper's pose: the target (38) starts
    behind the robot and passes the axle line (det kappa = 0) during the run."""
    disturbance = PaperSinusoid()
    plant = AnalyticPlant(PARAMS, "derived", dt=DT, torque_limit=math.inf, input_disturbance=disturbance)
    trajectory = PaperCurve()
    obs = plant.reset(np.array([0.75, 1.0, 0.0]))
    n = 3000
    rec = {name: np.empty((n, width)) for name, width in
           (("pose", 3), ("velocity", 3), ("wheel_rate", 2), ("ref_position", 2), ("ref_velocity", 2),
            ("ref_acceleration", 2), ("torque", 2), ("tau_d", 2))}
    for k in range(n):
        t = k * DT
        ref = trajectory.sample(t)
        torque = np.array([2.0 + math.sin(3.0 * t), 1.5 * math.cos(2.0 * t)])
        for name, value in (("pose", obs.sensed.pose), ("velocity", obs.sensed.velocity),
                            ("wheel_rate", obs.sensed.wheel_rate), ("ref_position", ref.position),
                            ("ref_velocity", ref.velocity), ("ref_acceleration", ref.acceleration),
                            ("torque", torque), ("tau_d", disturbance(t))):
            rec[name][k] = value
        obs = plant.step(torque)
    rec["time"] = np.arange(n) * DT
    return rec


def test_update_rewrites_the_same_arrays_in_place(open_loop_run):
    """Callers keep references to zeta, Z, E, ... between updates (the controller does)."""
    layer = TrackingLayer(MODEL, look_ahead=0.2, lam=2.0)
    names = ("zeta", "e", "e_dot", "xi1", "kappa", "kappa_inv", "z", "z_inv", "e_matrix")
    held = {name: getattr(layer, name) for name in names}
    per_sample(layer, open_loop_run, 10)
    first = {name: held[name].copy() for name in names}
    per_sample(layer, open_loop_run, 2000)
    for name in names:
        assert getattr(layer, name) is held[name]
        assert not np.array_equal(held[name], first[name]), name
    zeta = layer.zeta
    np.testing.assert_array_equal(zeta[:2], layer.e)
    np.testing.assert_array_equal(zeta[2:], layer.e_dot + layer.lam * layer.e)
    np.testing.assert_allclose(layer.kappa_inv @ layer.kappa, np.eye(2), atol=1e-9)


def per_sample(layer, rec, k):
    layer.update(rec["pose"][k], rec["velocity"][k], rec["wheel_rate"][k], rec["ref_position"][k],
                 rec["ref_velocity"][k])


@pytest.mark.parametrize("look_ahead", [0.0, 0.2])
def test_determinant_and_geometry(look_ahead):
    rng = np.random.default_rng(1)
    layer = TrackingLayer(MODEL, look_ahead=look_ahead, lam=2.0)
    r, b = PARAMS.wheel_radius, PARAMS.half_track
    for _ in range(20):
        pose = rng.uniform(-2, 2, 3)
        target = rng.uniform(-2, 2, 2)
        layer.update(pose, rng.normal(size=3), rng.normal(size=2), target, rng.normal(size=2))
        e1 = layer.e[0]
        assert layer.kappa_det == pytest.approx(-r**2 * (e1 + look_ahead) / (2 * b), rel=1e-12, abs=1e-15)
        assert np.linalg.det(layer.kappa) == pytest.approx(layer.kappa_det, rel=1e-9, abs=1e-15)
        point = pose[:2] + look_ahead * np.array([math.cos(pose[2]), math.sin(pose[2])])
        assert np.linalg.norm(layer.e) == pytest.approx(np.linalg.norm(target - point), rel=1e-12)


def test_error_derivative_matches_kappa_nu_plus_xi1(open_loop_run):
    rec = open_loop_run
    layer = TrackingLayer(MODEL, look_ahead=0.2, lam=2.0)
    n = rec["time"].size
    e, predicted, dets = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    for k in range(n):
        per_sample(layer, rec, k)
        e[k] = layer.e
        predicted[k] = layer.kappa @ rec["wheel_rate"][k] + layer.xi1
        dets[k] = layer.kappa_det
        assert np.allclose(layer.e_dot, predicted[k], atol=1e-12)   # "pose" source = eq (6) without slip
    assert dets.min() < 0.0 < dets.max(), "the run should cross the singular line e1 = -L"
    finite_difference = np.gradient(e, rec["time"], axis=0)[2:-2]
    scale = np.abs(predicted).max()
    assert np.abs(finite_difference - predicted[2:-2]).max() < 1e-5 * scale


def test_zeta2_dynamics_close_eq15(open_loop_run):
    """FD of zeta2 against E zeta2 - lambda E zeta1 + Z tau + d, d from (14) with tau_d, the
    singular crossing included (d is the one that closes (15) for the damped E)."""
    rec = open_loop_run
    layer = TrackingLayer(MODEL, look_ahead=0.2, lam=2.0)
    n = rec["time"].size
    zeta2, rhs, d = np.empty((n, 2)), np.empty((n, 2)), np.empty(2)
    for k in range(n):
        per_sample(layer, rec, k)
        layer.model_disturbance(rec["ref_acceleration"][k], rec["tau_d"][k], d)
        zeta2[k] = layer.zeta[2:]
        rhs[k] = (layer.e_matrix @ (layer.zeta[2:] - layer.lam * layer.zeta[:2])
                  + layer.z @ rec["torque"][k] + d)
    assert layer.near_singular_steps > 0
    finite_difference = np.gradient(zeta2, rec["time"], axis=0)[2:-2]
    assert np.abs(finite_difference - rhs[2:-2]).max() < 1e-4 * np.abs(rhs).max()


def test_lumped_disturbance_along_run_equals_eq14(open_loop_run):
    rec = open_loop_run
    layer = TrackingLayer(MODEL, look_ahead=0.2, lam=2.0)
    measured = lumped_disturbance_along_run(layer, rec["time"], rec["pose"], rec["velocity"], rec["wheel_rate"],
                                            rec["ref_position"], rec["ref_velocity"], rec["torque"])
    n = rec["time"].size
    model = np.empty((n, 2))
    for k in range(n):
        per_sample(layer, rec, k)
        layer.model_disturbance(rec["ref_acceleration"][k], rec["tau_d"][k], model[k])
    midpoint = 0.5 * (model[1:] + model[:-1])
    assert np.abs(measured[:-1] - midpoint).max() < 1e-5 * np.abs(model).max()


def test_wheel_and_pose_velocity_sources_agree_without_slip(open_loop_run):
    rec = open_loop_run
    pose_layer = TrackingLayer(MODEL, look_ahead=0.1, lam=1.0, velocity_source="pose")
    wheel_layer = TrackingLayer(MODEL, look_ahead=0.1, lam=1.0, velocity_source="wheels")
    args = (rec["pose"], rec["velocity"], rec["wheel_rate"], rec["ref_position"], rec["ref_velocity"])
    a, b = coordinates_along_run(pose_layer, *args), coordinates_along_run(wheel_layer, *args)
    assert np.allclose(a.zeta, b.zeta, atol=1e-10)


def test_damped_inverse_is_exact_outside_the_band_bounded_inside_and_counted():
    layer = TrackingLayer(MODEL, look_ahead=0.2, lam=1.0, det_threshold=2e-3, damping=1e-4)
    zero3, zero2 = np.zeros(3), np.zeros(2)
    norms = []
    offsets = np.linspace(-0.2, 0.2, 401)        # target x relative to M: e1 + L
    for x_rel in offsets:
        layer.update(zero3, zero3, np.array([1.0, 0.5]), np.array([x_rel, 0.05]), zero2)
        assert np.all(np.isfinite(layer.kappa_inv)) and np.all(np.isfinite(layer.e_matrix))
        if not layer.near_singular:
            assert np.allclose(layer.kappa_inv @ layer.kappa, np.eye(2), atol=1e-9)
            assert np.allclose(layer.z_inv @ layer.z, np.eye(2), atol=1e-9)
        norms.append(np.abs(layer.kappa_inv).max())
    threshold_offset = 2e-3 * 2 * PARAMS.half_track / PARAMS.wheel_radius**2
    inside = np.abs(offsets) < threshold_offset
    assert layer.near_singular_steps == inside.sum() > 0
    # bounded by the damping (1 / (2 delta) for the small singular value), continuous at the band edge
    assert max(norms) < 1.0 / math.sqrt(1e-4)
    edge = np.argmax(inside)
    assert norms[edge] == pytest.approx(norms[edge - 1], rel=0.1)
    assert layer.fault is None


def test_paper_plain_inverse_faults_at_the_singular_line_without_non_finite_values():
    layer = TrackingLayer(MODEL, look_ahead=0.0, lam=1.0, singularity="none")
    zero3, zero2 = np.zeros(3), np.zeros(2)
    layer.update(zero3, zero3, np.array([1.0, 0.5]), np.array([0.5, 0.1]), zero2)
    assert layer.fault is None
    layer.update(zero3, zero3, np.array([1.0, 0.5]), np.array([0.0, 0.1]), zero2)   # e1 = 0: det = 0
    assert layer.kappa_det == 0.0
    assert layer.fault == "singular"
    assert np.all(np.isfinite(layer.kappa_inv)) and np.all(np.isfinite(layer.e_matrix))
    layer.reset()
    assert layer.fault is None and layer.near_singular_steps == 0


@pytest.mark.parametrize("kwargs, word", [
    ({"look_ahead": -0.1}, "look_ahead"), ({"lam": 0.0}, "lam"), ({"det_threshold": 0.0}, "det_threshold"),
    ({"damping": -1.0}, "damping"), ({"singularity": "pinv"}, "singularity"),
    ({"velocity_source": "imu"}, "velocity_source"),
])
def test_bad_arguments_raise_value_error(kwargs, word):
    with pytest.raises(ValueError, match=word):
        TrackingLayer(MODEL, **kwargs)


def test_nominal_model_validation():
    with pytest.raises(ValueError, match="inertia"):
        NominalModel(0.15, 0.3, ((1.0, 2.0), (2.0, 1.0)), 0.0)      # not positive definite
    with pytest.raises(ValueError, match="wheel_radius"):
        NominalModel(0.0, 0.3, ((1.0, 0.0), (0.0, 1.0)), 0.0)
    with pytest.raises(ValueError, match="shape"):
        lumped_disturbance_along_run(TrackingLayer(MODEL), np.arange(3.0), np.zeros((3, 3)),
                                     np.zeros((3, 3)), np.zeros((3, 2)), np.zeros((2, 2)), np.zeros((3, 2)),
                                     np.zeros((3, 2)))


def test_lumped_reading_of_the_disturbance_appears_additively_in_zeta2():
    """The injector's torque makes the lumped d of (14) equal the no-disturbance d plus d_p(t)."""
    trajectory = PaperCurve()
    paper = PaperSinusoid()
    injector = LumpedInputDisturbance(MODEL, paper, trajectory.sample)
    plant = AnalyticPlant(PARAMS, "derived", dt=DT, torque_limit=math.inf, input_disturbance=injector)
    obs = plant.reset(np.array([-1.0, 1.0, 0.6]))     # target ahead and faster: kappa stays regular
    injector.bind(obs.sensed)
    layer = TrackingLayer(MODEL, look_ahead=0.2, lam=2.0)
    n = 600      # 0.6 s: the injected torque (-Z^-1 d_p, 3-5 N m here) soon drives the robot off
    rec = {name: np.empty((n, w)) for name, w in (("pose", 3), ("velocity", 3), ("wheel_rate", 2),
                                                   ("ref_position", 2), ("ref_velocity", 2), ("torque", 2))}
    without_tau_d, expected = np.empty((n, 2)), np.empty((n, 2))
    for k in range(n):
        t = k * DT
        ref = trajectory.sample(t)
        torque = np.array([0.5 + 0.5 * math.sin(2.0 * t), 0.5])
        for name, value in (("pose", obs.sensed.pose), ("velocity", obs.sensed.velocity),
                            ("wheel_rate", obs.sensed.wheel_rate), ("ref_position", ref.position),
                            ("ref_velocity", ref.velocity), ("torque", torque)):
            rec[name][k] = value
        per_sample(layer, {key: val for key, val in rec.items()}, k)
        assert not layer.near_singular
        layer.model_disturbance(ref.acceleration, np.zeros(2), without_tau_d[k])
        expected[k] = paper(t)
        obs = plant.step(torque)
    measured = lumped_disturbance_along_run(layer, np.arange(n) * DT, rec["pose"], rec["velocity"], rec["wheel_rate"],
                                            rec["ref_position"], rec["ref_velocity"], rec["torque"])
    injected = measured[:-1] - 0.5 * (without_tau_d[1:] + without_tau_d[:-1])
    # tau_d is held over a step from its start: compare with d_p at the step start
    assert np.abs(injected - expected[:-1]).max() < 0.02 * np.abs(expected).max()
    with pytest.raises(ValueError, match="bind"):
        LumpedInputDisturbance(MODEL, paper, trajectory.sample)(0.0)


def _sample_by_sample(layer: TrackingLayer, run: dict, part: slice) -> dict:
    """The oracle of ``coordinates_along_run``: ``layer.update`` on each sample in turn."""
    out = {name: [] for name in ("zeta", "e_matrix", "z", "kappa", "kappa_det")}
    for k in range(*part.indices(len(run["time"]))):
        layer.update(run["pose"][k], run["velocity"][k], run["wheel_rate"][k], run["ref_position"][k],
                     run["ref_velocity"][k])
        for name in out:
            out[name].append(np.copy(getattr(layer, name)))
    return {name: np.array(values) for name, values in out.items()}


@pytest.mark.parametrize("singularity", SINGULARITY_HANDLINGS)
@pytest.mark.parametrize("velocity_source", VELOCITY_SOURCES)
def test_coordinates_along_a_run_are_the_sample_by_sample_updates_bit_for_bit(open_loop_run, singularity,
                                                                               velocity_source):
    """All samples at once (one BatchTrackingLayer over the samples) or, where a near-singular sample
    needs the last regular inverse (singularity "none"), one by one: the numbers of ``update`` on each
    sample in turn, in two parts as a run's chunks come (the second goes on from the first), and the
    layer left as they leave it. The run passes the axle line, so both paths are taken."""
    options = {"look_ahead": 0.3, "singularity": singularity, "velocity_source": velocity_source}
    along, oracle = TrackingLayer(MODEL, **options), TrackingLayer(MODEL, **options)
    names = ("pose", "velocity", "wheel_rate", "ref_position", "ref_velocity")
    for part, reset in ((slice(0, 1700), True), (slice(1699, None), False)):
        got = coordinates_along_run(along, *(open_loop_run[name][part] for name in names), reset=reset)
        expected = _sample_by_sample(oracle, open_loop_run, part)
        for name, values in expected.items():
            assert np.array_equal(getattr(got, name), values), (part, name)
        assert np.array_equal(along.values, oracle.values) and along._inv == oracle._inv
        assert (along.near_singular_steps, along.fault) == (oracle.near_singular_steps, oracle.fault)
    assert oracle.near_singular_steps > 0  # the run crossed the band of the singular line
