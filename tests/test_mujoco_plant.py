"""Acceptance tests of the MuJoCo plant: friction rule, slip, contact, patches, slope frame,
disturbance, saturation, Table 1 overrides and argument checks (issue 2, items 2, 3, 5)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from wmr_mj.params import RobotParams, wheel_dynamics
from wmr_mj.plants.mujoco import MujocoPlant
from wmr_mj.plants.terrain import FrictionPatch, Slope, Terrain

GRAVITY = 9.81
# The notes' open-loop profile (shared/notes/paper.md): straight, spin turn, coast.
PROFILE = ((2.0, (2.0, 2.0)), (1.0, (2.0, -2.0)), (2.0, (0.0, 0.0)))


def drive(plant, phases, pose=(0.0, 0.0, 0.0), every_step=None):
    """Run ``phases`` of (duration, (tau_R, tau_L)); return the stacked observations as arrays."""
    obs = plant.reset(np.array(pose))
    log = {k: [] for k in ("t", "pose", "velocity", "slip", "lateral", "normal", "contact", "rate", "applied")}
    for duration, torque in phases:
        torque = np.array(torque, dtype=float)
        for _ in range(int(round(duration / plant.dt))):
            obs = plant.step(torque)
            s, t = obs.sensed, obs.truth
            log["t"].append(s.time)
            log["pose"].append(s.pose.copy())
            log["velocity"].append(s.velocity.copy())
            log["rate"].append(s.wheel_rate.copy())
            log["applied"].append(s.applied_torque.copy())
            log["slip"].append(t.slip_longitudinal.copy())
            log["lateral"].append(t.slip_lateral)
            log["normal"].append(t.normal_force.copy())
            log["contact"].append(t.wheel_contact.copy())
            if every_step is not None:
                every_step(plant, obs)
    return {k: np.array(v) for k, v in log.items()}


def static_wheel_load(params: RobotParams, caster_ahead: float = 0.45) -> float:
    """Normal force on each wheel at rest on level ground: moments about the caster."""
    com_ahead = params.m_platform * params.com_offset / params.total_mass
    return params.total_mass * GRAVITY * (1.0 - com_ahead / caster_ahead) / 2.0


# ------------------------------------------------------------------ friction and slip


def test_friction_one_driving_straight_slip_below_1_cm_per_s():
    log = drive(MujocoPlant(), [(2.0, (2.0, 2.0))])
    after_start = log["t"] > 0.05  # the torque step at t = 0 is the start transient
    assert log["velocity"][-1, 0] > 2.0  # it really drives (2.3 m/s at 2 s)
    assert np.abs(log["slip"][after_start]).max() < 0.01
    assert np.abs(log["lateral"][after_start]).max() < 0.01


@pytest.mark.parametrize("mu", [0.2, 0.05])
def test_low_friction_turn_slides_with_friction_over_normal_equal_mu(mu):
    ratios = []

    def coulomb_ratio(plant, obs):
        forces = plant.wheel_contact_forces()
        for wheel in range(2):
            normal = forces[wheel, 0]
            sliding = abs(obs.truth.slip_longitudinal[wheel]) > 0.05
            if sliding and obs.truth.wheel_contact[wheel] and normal > 1.0:
                ratios.append(math.hypot(forces[wheel, 1], forces[wheel, 2]) / normal)

    log = drive(MujocoPlant(Terrain(floor_friction=mu)), PROFILE[:2], every_step=coulomb_ratio)
    turning = log["t"] > 2.0
    assert np.abs(log["slip"][turning]).max() > 0.1
    assert len(ratios) > 500  # most of the turn slides
    assert np.allclose(ratios, mu, rtol=0.02)


def test_hopping_of_sliding_wheels_is_reported_and_small(record_property):
    """Measure the airborne fraction and the peak normal force per friction level (notes: sliding
    wheels hop, 56-90 % of steps airborne, 0.4-4.5 kN spikes, with the usual solimp)."""
    params = RobotParams()
    report = {}
    for mu in (1.0, 0.5, 0.2, 0.05):
        log = drive(MujocoPlant(Terrain(floor_friction=mu)), PROFILE)
        report[mu] = {
            "airborne_fraction": float(1.0 - log["contact"].mean()),
            "peak_normal_force": float(log["normal"].max()),
            "mean_abs_slip": float(np.abs(log["slip"]).mean()),
        }
    record_property("hopping", report)
    print("\nhopping (notes' profile):", report)
    assert report[0.05]["mean_abs_slip"] > 1.0  # the low friction levels really slide
    for mu, row in report.items():
        assert row["airborne_fraction"] < 0.01, mu
        assert row["peak_normal_force"] < 2.0 * static_wheel_load(params), mu


@pytest.mark.parametrize("slippery, yaw_sign", [(0, -1.0), (1, 1.0)])
def test_one_wheel_on_ice_under_equal_torques_yaws(slippery, yaw_sign):
    wheel_friction = [1.0, 1.0]
    wheel_friction[slippery] = 0.05
    split = drive(MujocoPlant(Terrain(wheel_friction=tuple(wheel_friction))), [(2.0, (3.0, 3.0))])
    even = drive(MujocoPlant(), [(2.0, (3.0, 3.0))])
    assert abs(even["pose"][-1, 2]) < 1e-6
    # The wheel with grip pushes, the one on ice spins: the robot turns towards the ice side.
    assert yaw_sign * split["pose"][-1, 2] > 0.3
    assert np.abs(split["slip"][:, slippery]).max() > 1.0


def test_low_friction_patch_raises_slip_only_while_a_wheel_is_on_it():
    patch = FrictionPatch(x_range=(1.0, 1.6), y_range=(-2.0, 2.0), friction=0.05)
    log = drive(MujocoPlant(Terrain(patches=(patch,))), [(2.0, (3.0, 3.0))])
    x, slip, t = log["pose"][:, 0], np.abs(log["slip"]).max(axis=1), log["t"]
    before = (t > 0.05) & (x < 1.0)
    on = (x >= 1.0) & (x <= 1.6)
    t_off = t[x > 1.6][0]
    after = t > t_off + 0.2  # a spinning wheel back on grip is stopped within ~0.1 s
    assert before.sum() > 100 and on.sum() > 50 and after.sum() > 100
    assert slip[before].max() < 0.01
    assert slip[on].max() > 0.1
    assert slip[after].max() < 0.01


def test_wheel_crossing_a_patch_edge_has_one_contact_with_the_rule_friction():
    terrain = Terrain(floor_friction=0.9, wheel_friction=(0.8, 1.0),
                      patches=(FrictionPatch(x_range=(0.5, 3.0), y_range=(-3.0, 3.0), friction=0.3),))
    plant = MujocoPlant(terrain)
    b = plant.params.half_track
    wheel_geoms = [plant.model.geom(name).id for name in ("wheel_right", "wheel_left")]
    previous = {"pose": np.array([0.0, 0.0, 0.3])}  # the state each step starts from
    seen = {0: set(), 1: set()}

    def one_contact_with_rule_friction(plant, obs):
        x, y, theta = previous["pose"]
        contact = plant.data.contact
        for wheel, geom in enumerate(wheel_geoms):
            side = -1.0 if wheel == 0 else 1.0
            ground = (x - side * b * math.sin(theta), y + side * b * math.cos(theta))
            expected = terrain.pair_friction(wheel, *ground)
            mine = np.flatnonzero((contact.geom[:, 0] == geom) | (contact.geom[:, 1] == geom))
            assert mine.size == 1
            assert contact.friction[mine[0], 0] == pytest.approx(expected, abs=1e-12)
            seen[wheel].add(expected)
        previous["pose"] = obs.sensed.pose.copy()

    # Heading 0.3 rad: the two wheels reach the edge x = 0.5 at different steps.
    drive(plant, [(1.2, (2.0, 2.0))], pose=tuple(previous["pose"]), every_step=one_contact_with_rule_friction)
    assert seen[0] == {0.8, 0.3} and seen[1] == {0.9, 0.3}  # both wheels crossed the edge


def test_wheel_contact_and_normal_force_report_an_airborne_wheel():
    plant = MujocoPlant()
    obs = plant.reset(np.zeros(3))
    assert np.allclose(obs.truth.normal_force, static_wheel_load(plant.params), rtol=0.01)
    plant.data.qpos[2] += 0.02  # lift the robot 2 cm: it falls ~64 ms before touching again
    log = drive_from_current(plant, 0.2)
    airborne_steps = np.flatnonzero(log["contact"].sum(axis=1) == 0)
    assert 50 < airborne_steps.size < 80
    assert np.all(log["normal"][airborne_steps] == 0.0)
    assert np.all(log["contact"][-10:] == 1.0)


def drive_from_current(plant, duration):
    normal, contact = [], []
    for _ in range(int(round(duration / plant.dt))):
        obs = plant.step(np.zeros(2))
        normal.append(obs.truth.normal_force.copy())
        contact.append(obs.truth.wheel_contact.copy())
    return {"normal": np.array(normal), "contact": np.array(contact)}


# ------------------------------------------------------------------ frame, slope, heading


def test_slope_rolls_downhill_in_floor_plane_coordinates():
    slope = Slope(angle=0.1, downhill_heading=0.7)
    log = drive(MujocoPlant(Terrain(slope=slope)), [(1.0, (0.0, 0.0))], pose=(0.0, 0.0, 0.7))
    velocity = log["velocity"][-1]
    assert math.atan2(velocity[1], velocity[0]) == pytest.approx(slope.downhill_heading, abs=1e-6)
    assert log["pose"][-1, 2] == pytest.approx(0.7, abs=1e-6)  # heading straight downhill: no yaw


def test_yaw_rate_is_the_derivative_of_the_reported_heading_on_a_slope():
    plant = MujocoPlant(Terrain(slope=Slope(angle=0.2, downhill_heading=0.0)))
    log = drive(plant, [(4.0, (2.0, -2.0))], pose=(0.0, 0.0, 1.0))
    theta, yaw_rate = log["pose"][:, 2], log["velocity"][:, 2]
    finite_difference = np.diff(theta) / plant.dt
    midpoint_rate = 0.5 * (yaw_rate[1:] + yaw_rate[:-1])
    assert np.allclose(finite_difference, midpoint_rate, atol=1e-3 * np.abs(yaw_rate).max())
    assert theta[-1] > 1.0 + math.pi  # turned more than half a revolution: no wrap to (-pi, pi]


# ------------------------------------------------------------------ torque path


def test_disturbance_equal_to_the_command_cancels_it():
    command = (1.5, -0.5)
    plant = MujocoPlant(input_disturbance=lambda t: np.array(command))
    log = drive(plant, [(1.0, command)])
    undisturbed = drive(MujocoPlant(), [(1.0, command)])
    assert np.abs(undisturbed["rate"][-1]).max() > 1.0
    assert np.abs(log["rate"][-1]).max() < 1e-6
    assert np.allclose(log["applied"], command)  # tau_d is not part of the applied torque


def test_disturbance_sign_follows_eq_4():
    # M nu' + tau_d = tau: a tau_d of minus the command doubles the acceleration from rest.
    command = (1.0, 1.0)
    doubled = drive(MujocoPlant(input_disturbance=lambda t: -np.array(command)), [(0.01, command)])
    reference = drive(MujocoPlant(), [(0.01, (2.0, 2.0))])
    assert np.allclose(doubled["rate"], reference["rate"], rtol=1e-9, atol=1e-12)


def test_saturation_clips_and_is_reported_as_applied_torque():
    plant = MujocoPlant(torque_limit=5.0)
    assert np.allclose(plant.model.actuator_ctrlrange, [[-5.0, 5.0], [-5.0, 5.0]])
    clipped = drive(plant, [(0.5, (25.0, -7.0))])
    assert np.allclose(clipped["applied"], (5.0, -5.0))
    at_limit = drive(MujocoPlant(torque_limit=5.0), [(0.5, (5.0, -5.0))])
    assert np.array_equal(clipped["pose"], at_limit["pose"])


def test_reset_and_step_return_the_same_observation_object():
    plant = MujocoPlant()
    first = plant.reset(np.array([1.0, -2.0, 0.5]))
    assert plant.step(np.zeros(2)) is first
    assert first.sensed.time == pytest.approx(plant.dt)
    assert np.allclose(first.sensed.pose, (1.0, -2.0, 0.5), atol=1e-6)


# ------------------------------------------------------------------ Table 1 overrides


def projected_mass_matrix(plant) -> np.ndarray:
    """MuJoCo's mass matrix seen through the no-slip map from wheel rates to qvel (heading 0)."""
    model, data = plant.model, plant.data
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    r, b = plant.params.wheel_radius, plant.params.half_track
    jacobian = np.zeros((model.nv, 2))
    jacobian[0] = (r / 2, r / 2)  # xdot of M
    jacobian[5] = (r / (2 * b), -r / (2 * b))  # yaw rate (body z = world z at rest)
    jacobian[6, 0] = jacobian[7, 1] = 1.0
    return jacobian.T @ full @ jacobian


def test_table_1_overrides_are_written_into_the_compiled_model():
    params = RobotParams(m_platform=25.0, i_platform=6.0, m_wheel=3.0, i_wheel_spin=0.2,
                         i_wheel_diameter=0.12, half_track=0.35, com_offset=0.25, wheel_radius=0.2)
    plant = MujocoPlant(params=params)
    model = plant.model
    base, right, left = (model.body(n).id for n in ("base", "wheel_right", "wheel_left"))
    assert model.body_mass[base] == pytest.approx(25.0)
    assert np.allclose(model.body_ipos[base], (0.25, 0.0, 0.0))
    assert model.body_inertia[base, 2] == pytest.approx(6.0)
    assert np.allclose(model.body_pos[right], (0.0, -0.35, 0.0))
    assert np.allclose(model.body_pos[left], (0.0, 0.35, 0.0))
    for wheel in (right, left):
        assert model.body_mass[wheel] == pytest.approx(3.0)
        assert np.allclose(model.body_inertia[wheel], (0.12, 0.2, 0.12))
    # the collision sphere is r plus half the settled sag: the wheel rolls on r under its static load
    sphere = float(model.geom_size[model.geom("wheel_right").id, 0])
    assert sphere - 0.5 * (sphere - plant._settled_height) == pytest.approx(0.2, abs=1e-7)
    assert model.geom_size[model.geom("wheel_right_visual").id, 0] == pytest.approx(0.2)
    # The whole model is Table 1 + overrides: its projected mass matrix is the derived M of eq (4).
    plant.reset(np.zeros(3))
    expected = wheel_dynamics(params).inertia
    assert np.allclose(projected_mass_matrix(plant), expected, rtol=1e-6, atol=0.0)
    # and it stands on its wheels and caster with the static loads of the heavier platform.
    obs = plant.reset(np.zeros(3))
    assert obs.truth.normal_force == pytest.approx([static_wheel_load(params)] * 2, rel=0.01)


def test_default_model_is_table_1():
    plant = MujocoPlant()
    plant.reset(np.zeros(3))
    assert np.allclose(projected_mass_matrix(plant), wheel_dynamics(RobotParams()).inertia, rtol=1e-6, atol=0.0)


# ------------------------------------------------------------------ argument checks


@pytest.mark.parametrize(
    "build, name",
    [
        (lambda: Terrain(floor_friction=-0.1), "floor_friction"),
        (lambda: Terrain(wheel_friction=(1.0, -1.0)), "wheel_friction"),
        (lambda: FrictionPatch(x_range=(2.0, 1.0), y_range=(0.0, 1.0), friction=0.5), "x_range"),
        (lambda: FrictionPatch(x_range=(0.0, 1.0), y_range=(0.0, 1.0), friction=-0.5), "friction"),
        (lambda: Slope(angle=2.0), "angle"),
        (lambda: MujocoPlant(dt=0.01), "dt"),
        (lambda: MujocoPlant(dt=0.0), "dt"),
        (lambda: MujocoPlant(torque_limit=0.0), "torque_limit"),
        (lambda: MujocoPlant(terrain="ice"), "terrain"),
        (lambda: MujocoPlant(input_disturbance=3.0), "input_disturbance"),
        (lambda: MujocoPlant(model_path="/nonexistent/scene.xml"), "model_path"),
        (lambda: MujocoPlant(params=RobotParams(com_offset=1.0)), "com_offset"),
        (lambda: MujocoPlant(params=RobotParams(i_wheel_diameter=0.01)), "i_wheel_diameter"),
        (lambda: MujocoPlant().step(np.array([np.nan, 0.0])), "torque"),
        (lambda: MujocoPlant().reset(np.array([0.0, np.inf, 0.0])), "pose"),
        (lambda: MujocoPlant().reset(np.array([0.0, 1.0])), "pose"),
    ],
)
def test_bad_arguments_raise_value_error_naming_the_argument(build, name):
    with pytest.raises(ValueError, match=name):
        build()


def test_largest_valid_timestep_is_half_the_contact_time_constant():
    assert MujocoPlant(dt=0.002).dt == 0.002
    with pytest.raises(ValueError, match="dt"):
        MujocoPlant(dt=0.0021)
