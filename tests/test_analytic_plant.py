"""The analytic plant: integrator accuracy, energy balance, slip terms, disturbance, saturation,
slope, observation and argument checks."""

import math

import numpy as np
import pytest

from wmr_mj.disturbances import ConstantDisturbance
from wmr_mj.params import RobotParams, wheel_dynamics
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.slip import PrescribedSlip, RateProfile, SlipSample
from wmr_mj.plants.terrain import Slope

PARAMS = RobotParams()


def switching_profile(t: float) -> tuple[float, float]:
    """Forward, then a turn, then an asymmetric push: switch times are whole multiples of every dt used."""
    if t < 1.0:
        return 2.0, 2.0
    if t < 1.5:
        return 2.0, -2.0
    return 0.5, -1.0


def final_state(dt: float, duration: float = 2.0, **plant_args) -> np.ndarray:
    plant = AnalyticPlant(dt=dt, **plant_args)
    obs = plant.reset(np.array([0.1, -0.2, 0.3]))
    for k in range(round(duration / dt)):
        obs = plant.step(np.array(switching_profile(k * dt)))
    return np.concatenate([obs.sensed.pose, obs.sensed.wheel_angle, obs.sensed.wheel_rate])


def test_rk4_at_1ms_agrees_with_a_ten_times_finer_step():
    # Forward Euler differs by ~1e-3 here and a second-order method by ~1e-7.
    assert np.max(np.abs(final_state(1e-3) - final_state(1e-4))) < 1e-10


def test_integrator_converges_at_fourth_order():
    reference = final_state(0.0025)
    coarse = np.max(np.abs(final_state(0.02) - reference))
    fine = np.max(np.abs(final_state(0.01) - reference))
    assert 12.0 < coarse / fine < 20.0  # 2^4 = 16


def seeded_torques(seed: int, blocks: int, scale: float = 4.0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-scale, scale, size=(blocks, 2))


def energy_run(plant: AnalyticPlant, torques: np.ndarray, steps_per_block: int, pose=(0.0, 0.0, 0.0)):
    """Kinetic energy, potential energy of the slope and work of the torques after every step."""
    m_inertia = plant.dynamics.inertia
    gravity = plant.slope.downhill_acceleration()
    p = plant.params

    def potential(pose):
        # In-plane gravity acting at G (platform) and at the wheel centres (mean position M).
        centre = p.total_mass * pose[:2] + p.m_platform * p.com_offset * np.array([math.cos(pose[2]), math.sin(pose[2])])
        return -float(gravity @ centre)

    obs = plant.reset(np.array(pose, dtype=float))
    kinetic, potentials, work = [0.0], [potential(obs.sensed.pose)], [0.0]
    angle = obs.sensed.wheel_angle.copy()
    for torque in torques:
        for _ in range(steps_per_block):
            obs = plant.step(torque)
            nu = obs.sensed.wheel_rate
            kinetic.append(0.5 * nu @ m_inertia @ nu)
            potentials.append(potential(obs.sensed.pose))
            # With the torque held over a step its work is exactly tau . (change of wheel angle).
            work.append(work[-1] + float(obs.sensed.applied_torque @ (obs.sensed.wheel_angle - angle)))
            angle = obs.sensed.wheel_angle.copy()
    return np.array(kinetic), np.array(potentials), np.array(work)


@pytest.mark.parametrize("variant", ["derived", "printed"])
def test_kinetic_energy_change_equals_the_work_of_the_torques(variant):
    kinetic, _, work = energy_run(AnalyticPlant(variant=variant), seeded_torques(1, 30), steps_per_block=100)
    assert np.max(np.abs(kinetic - work)) < 1e-9 * np.max(np.abs(work))
    assert np.max(kinetic) > 1.0  # the run moved


def test_slope_torques_derive_from_the_gravity_potential():
    plant = AnalyticPlant(slope=Slope(angle=0.1, downhill_heading=0.4))
    kinetic, potential, work = energy_run(plant, seeded_torques(2, 30), steps_per_block=100, pose=(0.3, -0.2, 2.0))
    total = kinetic + potential - work
    assert np.max(np.abs(total - total[0])) < 1e-9 * np.max(np.abs(potential - potential[0]))


def test_slope_rolls_the_robot_downhill_at_the_energy_rate():
    slope = Slope(angle=0.05, downhill_heading=0.7)
    plant = AnalyticPlant(slope=slope)
    obs = plant.reset(np.array([0.0, 0.0, 0.7]))
    duration = 2.0
    for _ in range(round(duration / plant.dt)):
        obs = plant.step(np.zeros(2))
    # Energy: (m + 2 IW / r^2) v^2 / 2 gains m g sin(angle) per metre downhill.
    m, iw, r = 10.0 + 2 * 2.0, 0.1, 0.15
    acceleration = m * 9.81 * math.sin(0.05) / (m + 2 * iw / r**2)
    downhill = np.array([math.cos(0.7), math.sin(0.7)])
    assert obs.sensed.pose[:2] @ downhill == pytest.approx(0.5 * acceleration * duration**2, rel=1e-9)
    assert obs.sensed.pose[2] == pytest.approx(0.7, abs=1e-12)  # aligned with the slope: no yaw


def test_slope_across_the_heading_turns_the_front_downhill():
    # Downhill towards the robot's right (-y of the robot frame): G, ahead of M, swings right.
    plant = AnalyticPlant(slope=Slope(angle=0.05, downhill_heading=-math.pi / 2))
    obs = plant.reset(np.zeros(3))
    for _ in range(500):
        obs = plant.step(np.zeros(2))
    assert obs.sensed.velocity[2] < -1e-3


def run_constant(plant: AnalyticPlant, torque, duration: float, pose=(0.0, 0.0, 0.0)):
    obs = plant.reset(np.array(pose, dtype=float))
    for _ in range(round(duration / plant.dt)):
        obs = plant.step(np.asarray(torque, dtype=float))
    return obs


def test_lateral_slip_moves_m_sideways_as_eq1_says():
    rate, heading, duration = 0.05, 0.6, 2.0
    slip = PrescribedSlip(lateral=RateProfile(mean=rate))
    sideways = np.array([-math.sin(heading), math.cos(heading)])
    derived = run_constant(AnalyticPlant(slip=slip), (0, 0), duration, (0, 0, heading))
    np.testing.assert_allclose(derived.sensed.pose[:2], rate * duration * sideways, atol=1e-12)
    np.testing.assert_allclose(derived.sensed.wheel_rate, 0.0, atol=1e-12)
    # Printed first row: x' = beta cos - delta sin (delta, not delta'), so x grows like t^2.
    printed = run_constant(AnalyticPlant(variant="printed", slip=slip), (0, 0), duration, (0, 0, heading))
    expected = np.array([-math.sin(heading) * rate * duration**2 / 2, math.cos(heading) * rate * duration])
    np.testing.assert_allclose(printed.sensed.pose[:2], expected, atol=1e-12)


def test_longitudinal_slip_moves_the_robot_with_the_wheels_still():
    rate, duration = 0.1, 1.5
    forward = run_constant(AnalyticPlant(slip=PrescribedSlip(RateProfile(rate), RateProfile(rate))), (0, 0), duration)
    np.testing.assert_allclose(forward.sensed.pose, [rate * duration, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(forward.sensed.wheel_rate, 0.0, atol=1e-12)


def test_opposite_longitudinal_slip_yaws_the_robot_as_eq3_says():
    rate = 0.1
    plant = AnalyticPlant(slip=PrescribedSlip(RateProfile(rate), RateProfile(-rate)))
    obs = plant.reset(np.zeros(3))
    assert obs.sensed.velocity[2] == pytest.approx(rate / PARAMS.half_track, rel=1e-14)
    # Spinning about M swings G (a ahead) round: the centripetal force mG a w^2 must come from the
    # wheels, so with zero torque they spin up forward (the slip Coriolis term of the derivation).
    obs = run_constant(plant, (0, 0), 0.5)
    assert np.all(obs.sensed.wheel_rate > 0.0)


def newton_euler_residual(variant: str, seed: int) -> float:
    """Largest residual of the body equations (forward force, yaw moment about M) at a random state.

    Written from the rigid-body balance, not from the collected M, B, Q, C, G: the ground forces
    follow from each wheel's spin equation, F = (tau - IW phi'') / r.
    """
    rng = np.random.default_rng(seed)
    plant = AnalyticPlant(variant=variant)
    p = PARAMS
    r, b, a = p.wheel_radius, p.half_track, p.com_offset
    theta = rng.uniform(-math.pi, math.pi)
    nu, torque = rng.uniform(-10, 10, 2), rng.uniform(-5, 5, 2)
    slip = SlipSample(*rng.uniform(-0.5, 0.5, 3), *rng.uniform(-2, 2, 3), 0.0)
    nu_dot = plant.wheel_acceleration(theta, nu, torque, slip)
    mu_rate, delta_rate = np.array(slip[0:2]), slip[2]
    mu_acc, delta_acc = np.array(slip[3:5]), slip[5]
    wheel_speed, wheel_acc = r * nu + mu_rate, r * nu_dot + mu_acc  # forward speed of each wheel centre
    v, w = wheel_speed.sum() / 2, (wheel_speed[0] - wheel_speed[1]) / (2 * b)
    v_dot, w_dot = wheel_acc.sum() / 2, (wheel_acc[0] - wheel_acc[1]) / (2 * b)
    force = (torque - p.i_wheel_spin * nu_dot) / r
    forward = force.sum() - (p.total_mass * (v_dot - w * delta_rate) - p.m_platform * a * w**2)
    yaw = b * (force[0] - force[1]) - (p.yaw_inertia_about_m * w_dot + p.m_platform * a * (delta_acc + v * w))
    return max(abs(forward), abs(yaw))


@pytest.mark.parametrize("seed", range(5))
def test_derived_slip_terms_satisfy_newton_euler(seed):
    assert newton_euler_residual("derived", seed) < 1e-10


def test_printed_slip_terms_violate_newton_euler():
    assert min(newton_euler_residual("printed", seed) for seed in range(5)) > 1e-2


def test_observation_reports_the_slip_signals_as_truth():
    slip = PrescribedSlip(RateProfile(0.1, 0.05, 2.0), RateProfile(-0.02), RateProfile(0.03, 0.01, 1.0, 0.5))
    plant = AnalyticPlant(slip=slip)
    plant.reset(np.zeros(3))
    for _ in range(123):
        obs = plant.step(np.array([1.0, 0.5]))
    t = obs.sensed.time
    sample = slip.sample(t)
    np.testing.assert_allclose(obs.truth.slip_longitudinal, sample[0:2], rtol=1e-15)
    assert obs.truth.slip_lateral == pytest.approx(sample[2], rel=1e-15)
    assert np.all(np.isnan(obs.truth.normal_force))
    np.testing.assert_array_equal(obs.truth.wheel_contact, [1.0, 1.0])


def test_input_disturbance_opposes_the_torque():
    disturbed = run_constant(AnalyticPlant(input_disturbance=ConstantDisturbance((1.0, 0.4))), (0, 0), 1.0)
    pulled = run_constant(AnalyticPlant(), (-1.0, -0.4), 1.0)
    np.testing.assert_array_equal(disturbed.sensed.pose, pulled.sensed.pose)
    assert disturbed.sensed.pose[0] < -0.1
    np.testing.assert_array_equal(disturbed.sensed.applied_torque, [0.0, 0.0])  # tau_d is not the motor's


def test_torque_saturates_and_reports_the_applied_torque():
    clipped = run_constant(AnalyticPlant(torque_limit=3.0), (50.0, -7.0), 0.5)
    limited = run_constant(AnalyticPlant(torque_limit=3.0), (3.0, -3.0), 0.5)
    np.testing.assert_array_equal(clipped.sensed.applied_torque, [3.0, -3.0])
    np.testing.assert_array_equal(clipped.sensed.pose, limited.sensed.pose)
    free = run_constant(AnalyticPlant(torque_limit=math.inf), (50.0, -7.0), 0.01)
    np.testing.assert_array_equal(free.sensed.applied_torque, [50.0, -7.0])


def test_observation_is_one_object_updated_in_place_and_time_counts_steps():
    plant = AnalyticPlant(dt=0.001)
    first = plant.reset(np.array([1.0, 2.0, 0.5]))
    kept = first.copy()
    for _ in range(2000):
        obs = plant.step(np.array([1.0, 1.0]))
    assert obs is first
    assert obs.sensed.time == 2.0  # counted, not accumulated
    np.testing.assert_array_equal(kept.sensed.pose, [1.0, 2.0, 0.5])
    assert obs.sensed.pose[0] > 1.0
    again = plant.reset(np.array([0.0, 0.0, 0.0]))
    assert again.sensed.time == 0.0
    np.testing.assert_array_equal(again.sensed.wheel_rate, [0.0, 0.0])
    np.testing.assert_array_equal(again.sensed.applied_torque, [0.0, 0.0])


def test_velocity_is_eq1_at_the_reported_state():
    plant = AnalyticPlant()
    obs = run_constant(plant, (2.0, 1.0), 1.0, (0, 0, 0.3))
    r, b = PARAMS.wheel_radius, PARAMS.half_track
    nu, theta = obs.sensed.wheel_rate, obs.sensed.pose[2]
    v, w = r * nu.sum() / 2, r * (nu[0] - nu[1]) / (2 * b)
    np.testing.assert_allclose(obs.sensed.velocity, [v * math.cos(theta), v * math.sin(theta), w], rtol=1e-14)


def test_variants_use_their_own_dynamics():
    assert AnalyticPlant().dynamics.coriolis_coefficient == wheel_dynamics(PARAMS).coriolis_coefficient
    printed = AnalyticPlant(variant="printed")
    np.testing.assert_array_equal(printed.dynamics.inertia, wheel_dynamics(PARAMS, "printed").inertia)
    a = run_constant(AnalyticPlant(), (2.0, -1.0), 1.0)
    b = run_constant(printed, (2.0, -1.0), 1.0)
    assert np.max(np.abs(a.sensed.pose - b.sensed.pose)) > 1e-3


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"dt": 0.0}, "dt"), ({"dt": -1e-3}, "dt"), ({"dt": math.nan}, "dt"), ({"dt": math.inf}, "dt"),
        ({"dt": "fast"}, "dt"), ({"torque_limit": 0.0}, "torque_limit"), ({"torque_limit": math.nan}, "torque_limit"),
        ({"variant": "exact"}, "variant"), ({"params": {"m_platform": 10}}, "params"),
        ({"slip": 0.1}, "slip"), ({"input_disturbance": (1.0, 1.0)}, "input_disturbance"),
        ({"slope": 0.1}, "slope"),
    ],
)
def test_bad_constructor_arguments_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        AnalyticPlant(**kwargs)


@pytest.mark.parametrize("torque", [np.zeros(3), np.array([1.0]), np.array([math.nan, 0.0]), "ab", 1.0])
def test_bad_torque_raises(torque):
    with pytest.raises(ValueError, match="torque"):
        AnalyticPlant().step(torque)


@pytest.mark.parametrize("pose", [np.zeros(2), np.array([0.0, math.inf, 0.0]), None])
def test_bad_pose_raises(pose):
    with pytest.raises(ValueError, match="pose"):
        AnalyticPlant().reset(pose)
