"""The MuJoCo contact under hard sliding (issues 14, 23): no eruption, Coulomb friction, capped reference,
a sliding wheel near the rolling depth, landings below five times the load, tips told from hops.

Before the issue 14 fix (linear soft-onset solimp, uncapped friction reference) the two stress runs
below erupted: 22.6 % and 25.9 % of wheel-steps airborne, normal-force peaks of 100x and 133x the
static wheel load (``benchmarks/contact_study.py``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from wmr_mj.params import disc_wheels
from wmr_mj.plants.base import HOPPING, ON_FLOOR, TIPPING
from wmr_mj.plants.mujoco import SLIP_REFERENCE_CAP, MujocoPlant
from wmr_mj.plants.terrain import Terrain

STRESS_LIMIT = 10.0  # [N m]
HOLD = 200  # steps each random torque pair is held (0.2 s)


def stress_torques(seed: int, steps: int) -> np.ndarray:
    """The stress test's commands: uniform in +-10 N m, a new pair every 0.2 s."""
    draws = np.random.default_rng(seed).uniform(-STRESS_LIMIT, STRESS_LIMIT, (steps // HOLD, 2))
    return np.repeat(draws, HOLD, axis=0)


def plant_at(mu: float, params=None) -> MujocoPlant:
    terrain = Terrain(floor_friction=mu, wheel_friction=(mu, mu))
    return MujocoPlant(terrain, torque_limit=STRESS_LIMIT) if params is None else MujocoPlant(
        terrain, params=params, torque_limit=STRESS_LIMIT)


@pytest.mark.parametrize("seed", [4, 9])
def test_stress_runs_that_erupted_stay_on_the_floor(seed):
    plant = plant_at(0.5)
    static = float(plant.reset(np.zeros(3)).truth.normal_force.mean())
    normal, contact = [], []
    for torque in stress_torques(seed, 4000):
        obs = plant.step(torque)
        normal.append(obs.truth.normal_force.copy())
        contact.append(obs.truth.wheel_contact.copy())
    normal, contact = np.array(normal), np.array(contact)
    airborne = ((contact <= 0.0) | (normal <= 0.0)).mean()
    assert airborne <= 0.01
    assert normal.max() <= 5.0 * static


def test_sliding_friction_is_coulomb_and_along_the_slip():
    # Spin both wheels on ice: the contact slides far faster than the cap, so the friction rows see
    # the capped slip; the force must still be mu N, against the true slip direction.
    mu = 0.2
    plant = plant_at(mu)
    plant.reset(np.zeros(3))
    ratios, alignment = [], []
    for k in range(1500):
        torque = (8.0, 3.0) if k < 1000 else (-8.0, 6.0)
        before = plant.observation.truth
        slip, lateral = before.slip_longitudinal.copy(), before.slip_lateral
        theta = plant.observation.sensed.pose[2]
        obs = plant.step(torque)
        forces = plant.wheel_contact_forces()
        # contact frame rows: normal, tangent 1, tangent 2 (world); the same for every floor contact
        tangents = plant.data.contact[0].frame.reshape(3, 3)[1:, :2]
        heading, across = np.array([math.cos(theta), math.sin(theta)]), np.array([-math.sin(theta), math.cos(theta)])
        for wheel in range(2):
            velocity = slip[wheel] * heading + lateral * across
            if np.hypot(slip[wheel], lateral) > 2.0 * SLIP_REFERENCE_CAP and obs.truth.normal_force[wheel] > 1.0:
                tangent = forces[wheel, 1:] @ tangents  # friction on the wheel, floor plane
                ratios.append(np.hypot(*tangent) / forces[wheel, 0])
                alignment.append(float(tangent @ velocity) / (np.hypot(*tangent) * np.linalg.norm(velocity)))
    assert len(ratios) > 500
    assert np.abs(np.array(ratios) / mu - 1.0).max() < 0.02
    # The friction lies on the slip line (the capped reference keeps the slip's direction), with one
    # orientation throughout (the contact sensor reports the force on the floor: along the slip).
    alignment = np.array(alignment)
    assert np.min(alignment) > 0.999


def test_a_payload_keeps_the_friction_reference_cap_on():
    # mj_setConst (the payload's mass change) recomputes flg_surfacevel from the geoms' surface
    # velocities: zero on a rolling robot, which switched the cap off for the rest of the run.
    from wmr_mj.plants.payload import Payload

    plant = plant_at(0.05)
    plant.reset(np.zeros(3))
    plant.add_payload(Payload(mass=5.0, time=0.0))
    assert plant.model.flg_surfacevel


def test_surface_velocity_only_while_faster_than_the_cap():
    plant = plant_at(0.05)
    plant.reset(np.zeros(3))
    wheels = [plant.model.geom(name).id for name in ("wheel_right", "wheel_left")]
    for _ in range(300):
        plant.step((5.0, 5.0))  # spins both wheels on ice
    assert np.all(np.abs(plant.observation.truth.slip_longitudinal) > SLIP_REFERENCE_CAP)
    assert np.all(np.linalg.norm(plant.model.geom_surfacevel[wheels, :3], axis=1) > 0.0)
    plant.reset(np.zeros(3))
    assert np.all(plant.model.geom_surfacevel[wheels] == 0.0)


def test_sliding_wheels_ride_near_the_rolling_depth():
    # Issue 23: on the issue 14 contact (a soft-onset impedance ramp) a sliding wheel rode at a third of
    # its rolling depth (the cone's push holding the load), where the impedance climbs steeply: a stiff
    # spring under every landing. On the flat impedance of the wheel-floor pairs the push is a small
    # bias on the same linear spring: a sliding wheel sinks as a rolling wheel under its load would.
    plant = plant_at(0.5)
    static = float(plant.reset(np.zeros(3)).truth.normal_force.mean())
    sphere = float(plant.model.geom_size[plant.model.geom("wheel_right").id, 0])
    sag = sphere - float(plant.data.qpos[2])
    depths, loads = [], []
    for k in range(1000):
        obs = plant.step((10.0, 10.0))  # both wheels spin up and slide at 1-6 m/s (and the robot wheelies)
        if k >= 500:
            depths.append(sphere - float(plant.data.qpos[2]))
            loads.append(float(obs.truth.normal_force.mean()))
    assert np.all(np.abs(obs.truth.slip_longitudinal) > SLIP_REFERENCE_CAP)
    rolling_depth = sag * np.mean(loads) / static  # the pairs' spring is linear in the penetration
    assert abs(np.mean(depths) - rolling_depth) < 0.2 * sag  # issue 14 contact: two thirds of the sag higher


def test_the_wheel_floor_contact_is_the_pairs_tyre_law():
    # models/scene.xml: explicit wheel-floor pairs, a 15 Hz spring-damper with a 0.50 mm static sag;
    # the friction rule writes the pairs' friction (both tangent directions).
    plant = MujocoPlant(Terrain(floor_friction=0.3, wheel_friction=(1.0, 0.2)))
    model = plant.model
    assert model.npair == 2
    assert model.pair_friction[:, 0:2].tolist() == [[0.3, 0.3], [0.2, 0.2]]
    assert plant.wheel_friction() == (0.3, 0.2)
    sphere = float(model.geom_size[model.geom("wheel_right").id, 0])
    sag = sphere - float(plant.data.qpos[2])
    assert sag == pytest.approx(0.503e-3, abs=0.005e-3)
    # the sphere is r + sag / 2: a wheel under its static load rolls on Table 1's r (contact point mid-penetration)
    assert sphere - 0.5 * sag == pytest.approx(plant.params.wheel_radius, abs=1e-7)
    plant.reset(np.zeros(3))
    plant.step((0.0, 0.0))
    assert plant.observation.truth.normal_force == pytest.approx([46.87, 46.87], abs=0.01)
    wheels = {model.geom(name).id for name in ("wheel_right", "wheel_left")}
    contacts = [c for c in plant.data.contact[:plant.data.ncon] if {c.geom1, c.geom2} & wheels]
    assert len(contacts) == 2 and [c.friction[0] for c in contacts] == [0.3, 0.2]


def test_roll_moment_is_gyroscopic_plus_lateral_friction_times_the_axle_height():
    # at the state the step started from, the one its contact forces were solved at: the wheels' spin
    # IW (phi_R' + phi_L') times the base's body-frame yaw rate, its lateral axis
    plant = plant_at(1.0)
    plant.reset(np.zeros(3))
    model, data = plant.model, plant.data
    wrench = np.empty(6)
    for k in range(600):
        spin, yaw_rate = plant.params.i_wheel_spin * data.qvel[6:8].sum(), float(data.qvel[5])
        plant.step((8.0, -2.0) if k < 300 else (-6.0, 9.0))
        lateral_axis = data.xmat[model.body("base").id].reshape(3, 3)[:, 1]  # the step's start state
        friction = 0.0
        for i, contact in enumerate(data.contact[:data.ncon]):
            if model.geom(contact.geom2).name.startswith("wheel"):
                mujoco.mj_contactForce(model, data, i, wrench)
                friction += float((contact.frame.reshape(3, 3)[1:3].T @ wrench[1:3]) @ lateral_axis)  # the tangent part
        assert plant.roll_moment == pytest.approx(spin * yaw_rate + plant.params.wheel_radius * friction, abs=1e-9)
    assert plant.tipping_moment == pytest.approx(23.4, abs=0.05)


def test_the_support_lines_pass_through_mujoco_s_contact_points_and_c_s_distance_from_them_is_the_weight_s_lever():
    # a stress run with the chassis rolling and pitching on its tyres: each step's lines (kept from the state
    # the step started from) against the step's contacts (MuJoCo's points, at that state) and the robot's centre
    # of mass there (subtree_com); the level geometry's lever is off by up to tenths of a millimetre
    plant = plant_at(0.2)
    plant.reset(np.zeros(3))
    model, data = plant.model, plant.data
    geoms = [model.geom(name).id for name in ("wheel_right", "wheel_left", "caster")]
    level = plant.tipping_moment / plant._weight
    checked, tilted = 0, 0.0
    for torque in stress_torques(9, 4000)[:3440]:
        line = plant._support
        plant.step(torque)
        points = {c.geom2 if c.geom2 in geoms else c.geom1: c.pos[:2].copy() for c in data.contact[:data.ncon]}
        if len(points) < 3:
            continue
        centre = data.subtree_com[plant._base][:2]
        caster = points[geoms[2]]
        for k, other in ((0, geoms[1]), (7, geoms[0])):
            direction = (caster - points[other]) / np.linalg.norm(caster - points[other])
            offset = centre - points[other]
            distance = abs(direction[0] * offset[1] - direction[1] * offset[0])
            assert line[k + 5] == pytest.approx(distance, abs=1e-9)
            assert abs(line[k] * direction[0] + line[k + 1] * direction[1]) == pytest.approx(1.0, abs=1e-12)
            tilted = max(tilted, abs(distance - level))
        checked += 1
    assert checked > 3000 and tilted > 1e-5


def test_a_loaded_lift_closes_the_moment_balance_about_its_support_line_and_is_a_tip():
    # table1 friction 0.2 seed 9: the right wheel leaves the floor for 14 steps with the left wheel and the
    # caster loaded, the chassis turning about their line. Nothing acts on the lifted wheel, so the moment
    # about the line and the chassis' rotation are m d (g + a) (less the turn's share) to the estimators'
    # error: 0.024 N m short with the level geometry at the step's end state (a hop), 1e-4 N m now
    plant = plant_at(0.2)
    plant.reset(np.zeros(3))
    lifts, gaps = [], []
    for torque in stress_torques(9, 4000)[:3440]:
        lift = plant.step(torque).truth.lift.copy()
        lifts.append(lift)
        if lift[0] != ON_FLOOR:
            assert lift[1] == ON_FLOOR and plant.rotation_moments[0] > 0.0
            gaps.append(plant.lifting_moments[0] + plant.rotation_moments[0] - plant.tipping_thresholds[0])
    lifts = np.array(lifts)
    assert len(gaps) == 14 and np.abs(gaps).max() < 2e-4
    assert np.all(lifts[lifts[:, 0] != ON_FLOOR, 0] == TIPPING)


def test_a_stress_run_that_rolls_the_robot_onto_one_wheel_is_tipping_not_hopping():
    # Table 1's wheel inertia, friction 1, seed 4: the yawing wheels' gyroscopic moment passes the
    # tipping moment and lifts one wheel (benchmarks/contact_study.py).
    plant = plant_at(1.0)
    plant.reset(np.zeros(3))
    lifts, moments = [], []
    for torque in stress_torques(4, 4000):
        obs = plant.step(torque)
        lifts.append(obs.truth.lift.copy())
        moments.append(plant.roll_moment)
    lifts = np.array(lifts)
    assert np.count_nonzero(lifts == TIPPING) > 20
    assert not np.any(lifts == HOPPING)
    assert max(np.abs(moments)) > plant.tipping_moment


def test_a_robot_dropped_onto_the_floor_hops_and_its_tilt_is_reported():
    plant = plant_at(1.0, disc_wheels())
    obs = plant.reset(np.zeros(3))
    # at rest the chassis pitches 0.8 mrad nose up: the wheels sag 0.50 mm, the caster 0.15 mm, 0.45 m ahead
    assert np.all(obs.truth.lift == ON_FLOOR) and np.abs(obs.truth.tilt).max() < 1e-3
    plant.data.qpos[2] += 0.002  # 2 mm up, level, no moment anywhere: its wheels leave the floor unexplained
    lifts, rebounds = [], []
    for _ in range(300):
        lifts.append(plant.step((0.0, 0.0)).truth.lift.copy())
        rebounds.append(list(plant.rebounding))
    lifts = np.array(lifts)
    assert np.all(lifts[0] == HOPPING)
    assert np.all(lifts[-1] == ON_FLOOR)
    # neither the chassis' rotation (it falls level) nor the rebound rule (no tip before) explains a lift
    assert not np.any(lifts == TIPPING) and not np.any(rebounds)


def test_a_chassis_turning_about_a_wheel_caster_line_lifts_the_other_wheel_as_a_tip():
    # No torque, no friction moment: only the chassis' own rotation explains the lift (issue 23)
    plant = plant_at(1.0)
    plant.reset(np.zeros(3))
    along, across = plant._rest_support[9:11]  # the right wheel-caster line at rest, (ahead, b) / |.|
    plant.data.qvel[3:5] = (0.3 * along, 0.3 * across)  # 0.3 rad/s about it: the left wheel rises
    lifts, moments = [], []
    for _ in range(120):
        lifts.append(plant.step((0.0, 0.0)).truth.lift.copy())
        moments.append(plant.lifting_moments[1] + plant.rotation_moments[1])
    lifts, moments = np.array(lifts), np.array(moments)
    off = lifts[:, 1] != ON_FLOOR
    assert np.count_nonzero(off) > 30 and np.all(lifts[:, 0] == ON_FLOOR)
    # the first step sees the set rate of turn as a jump from rest; from then on the lift is a tip
    assert np.all(lifts[1:][off[1:], 1] == TIPPING)
    # in flight the d'Alembert moment of the rotation is what the weight's moment about the line is
    assert np.median(moments[off]) == pytest.approx(plant.tipping_moment, rel=0.05)


def test_the_free_joint_velocity_is_the_base_origin_s_and_c_s_is_corrected_from_it():
    # MuJoCo's free-joint qvel[0:3] is the velocity of the base body's origin M, not of the robot's centre
    # of mass C (0.143 m ahead of M): centre_rise_rate must give C's, here MuJoCo's subtree_linvel
    from wmr_mj.plants.mujoco import centre_rise_rate

    plant = plant_at(1.0)
    plant.reset(np.zeros(3))
    model, data = plant.model, plant.data
    rng = np.random.default_rng(3)
    for _ in range(5):
        data.qpos[3:7] = rng.normal(size=4)
        data.qpos[3:7] /= np.linalg.norm(data.qpos[3:7])
        data.qvel[:] = rng.normal(size=model.nv)
        mujoco.mj_forward(model, data)
        mujoco.mj_subtreeVel(model, data)
        (_, _, r20), (_, _, r21), (_, _, r22) = data.xmat[plant._base].reshape(3, 3).T
        vz, (bx, by, bz) = data.qvel[2], data.qvel[3:6]
        rise = centre_rise_rate(vz, bx, by, bz, r20, r21, r22, plant._centre)
        assert rise == pytest.approx(data.subtree_linvel[plant._base][2], abs=1e-12)
        assert abs(rise - vz) > 1e-3  # the origin's vertical velocity is not C's


def test_a_robot_thrown_off_the_floor_hops_its_threshold_the_tipping_moment():
    # Nothing carries load in flight: C falls at g, so m d (g + a) would be ~0 and every lift a "tip";
    # the heave enters the threshold only with the other wheel and the caster loaded
    plant = plant_at(1.0)
    plant.reset(np.zeros(3))
    plant.data.qvel[2] = 0.3  # thrown up, level: all three contacts leave the floor
    lifts, thresholds, rises = [], [], []
    for _ in range(40):
        lifts.append(plant.step((0.0, 0.0)).truth.lift.copy())
        thresholds.append(plant.tipping_thresholds)
        rises.append(plant._previous_rise_rate)
    lifts, thresholds = np.array(lifts), np.array(thresholds)
    flight = np.all(lifts != ON_FLOOR, axis=1)
    assert np.count_nonzero(flight) > 30
    assert np.all(lifts[flight] == HOPPING)
    assert np.all(thresholds[flight] == plant.tipping_moment)
    fall = np.diff(rises)[flight[1:]] / plant.dt  # C's vertical acceleration in flight: free fall
    assert fall == pytest.approx(-9.81, abs=1e-6)


def test_the_heave_moves_the_tipping_threshold_only_while_the_other_wheel_and_the_caster_carry_load():
    # Pushed down onto its tyres, the robot heaves with all three contacts loaded: each wheel's threshold
    # is m d (g + a) less the turn's share; a chassis turning about the right wheel-caster line keeps
    # the tipping moment for the right wheel (the other, left, is off the floor) while the left's moves
    plant = plant_at(1.0)
    plant.reset(np.zeros(3))
    plant.data.qvel[2] = -0.05
    heave = []
    for _ in range(60):
        lift = plant.step((0.0, 0.0)).truth.lift
        assert np.all(lift == ON_FLOOR)
        heave.append(np.array(plant.tipping_thresholds) - plant.tipping_moment)
    heave = np.array(heave)
    assert np.abs(heave).max() > 0.1 * plant.tipping_moment  # the tyres' rebound: C accelerating at > 1 m/s^2
    plant.reset(np.zeros(3))
    along, across = plant._rest_support[9:11]
    plant.data.qvel[3:5] = (0.3 * along, 0.3 * across)
    moved, kept = [], []
    for _ in range(120):
        lift = plant.step((0.0, 0.0)).truth.lift
        if lift[1] != ON_FLOOR and lift[0] == ON_FLOOR:
            kept.append(plant.tipping_thresholds[0])
            moved.append(plant.tipping_thresholds[1])
    assert len(moved) > 30 and np.all(np.array(kept) == plant.tipping_moment)
    assert np.count_nonzero(np.array(moved) != plant.tipping_moment) == len(moved)
    # a turn about the support line: C's fall is the turn's, its heave beyond it small
    assert np.median(moved) == pytest.approx(plant.tipping_moment, rel=0.02)


def test_the_batch_plant_takes_the_single_plant_s_tipping_thresholds_and_lifts_bit_for_bit():
    # stress runs with loaded lifts (table1 friction 0.2 seed 9: the robot heaving on its tyres; friction 1
    # seed 4: a gyroscopic tip), held equal to the single plants in a batch of the code over cells
    from wmr_mj.plants.mujoco_batch import MujocoBatchPlant

    runs = [(0.2, 9), (1.0, 4)]
    steps = 3440
    torques = np.stack([stress_torques(seed, 4000)[:steps] for _, seed in runs], axis=1)  # (steps, cells, 2)
    singles = [plant_at(mu) for mu, _ in runs]
    batch = MujocoBatchPlant([plant_at(mu) for mu, _ in runs])
    for plant in singles:
        plant.reset(np.zeros(3))
    values = batch.reset(np.zeros((len(runs), 3)))
    ids = np.arange(len(runs))
    loaded_lifts = 0
    for k in range(steps):
        batch.step(torques[k], ids)
        for i, plant in enumerate(singles):
            observation = plant.step(torques[k, i])
            assert np.array_equal(values[i], observation.values), (k, i)
            assert tuple(batch.tipping_thresholds[i]) == plant.tipping_thresholds, (k, i)
            loaded_lifts += int(np.any(np.array(plant.tipping_thresholds) != plant.tipping_moment)
                                and np.any(observation.truth.lift != ON_FLOOR))
    assert loaded_lifts > 20


def _lift_classes(plant: MujocoPlant, steps: list[tuple[bool, float]]) -> list[tuple[float, bool]]:
    """``_classify_lift`` of the left wheel over ``steps`` = (airborne, lifting moment / tipping moment) in
    turn, with the right wheel and the caster on the floor: (class, rebounding) per step."""
    plant.reset(np.zeros(3))
    out = []
    for k, (airborne, moment) in enumerate(steps, start=1):
        plant._steps = k
        out.append((plant._classify_lift(1, airborne, moment * plant.tipping_moment, plant.tipping_moment),
                    plant.rebounding[1]))
    return out


@pytest.mark.parametrize("gap, expected", [(20, (TIPPING, True)), (76, (TIPPING, True)), (77, (HOPPING, False))])
def test_a_wheel_leaving_the_floor_within_76_ms_of_landing_from_a_tip_rebounds(gap, expected):
    plant = plant_at(1.0)
    tip = [(True, 1.0)] + [(True, 0.5)] * 59  # steps 1-60: a tip, the moment at the tipping moment at step 1
    landed = [(False, 0.5)] * gap  # on the floor from step 61
    again = [(True, 0.5)] * 5  # off again, the moment well below the tipping moment
    classes = _lift_classes(plant, tip + landed + again)
    assert classes[0] == (TIPPING, False) and classes[59] == (TIPPING, False) and classes[60] == (ON_FLOOR, False)
    assert classes[60 + gap:] == [expected] * 5
    # a hop's landing is no tip's: the same lift after a hop stays a hop
    hop = [(True, 0.5)] * 60
    assert _lift_classes(plant, hop + landed + again)[60 + gap:] == [(HOPPING, False)] * 5
    # the batched plant's twin (wmr_mj/plants/mujoco_batch.py) classes both wheels of a cell the same
    from wmr_mj.plants.mujoco_batch import MujocoBatchPlant, classify_lifts

    batch = MujocoBatchPlant([plant])
    batch.reset(np.zeros((1, 3)))
    twin = []
    for k, (airborne, moment) in enumerate(tip + landed + again, start=1):
        batch._steps[:] = k
        lift = classify_lifts(batch, np.array([[False], [airborne]]), np.array([[0.0], [moment * plant.tipping_moment]]),
                              np.full((2, 1), plant.tipping_moment))
        twin.append((float(lift[1, 0]), bool(batch.rebounding[1, 0])))
        assert lift[0, 0] == ON_FLOOR
    assert twin == classes


# Stress runs of benchmarks/contact_study.py (mujoco 4.2.0): the three whose chassis stayed level while
# a wheel peaked at 5.4-5.7x the static load with the issue 14 contact (a landing after a wheelie,
# the caster's impact lifting the axle), and three tips (a wheel rolled off the floor by the moment
# about the other wheel's contact: Table 1's wheel inertia, and the disc wheel at friction 0.5).
# Issue 23's tyre-like pairs add the two tip landings that peaked at 8.1x and 13.6x with the widened
# ramp (table1, friction 1, seeds 20 and 37; chassis within 1.7 deg) and a disc-wheel run whose two
# sliding wheels rocked the chassis in roll at 37 Hz, unloading a wheel 7 steps at a time (seed 15).
LEVEL_LANDINGS = [("table1", 0.2, 0), ("disc", 0.5, 0), ("disc", 0.2, 0), ("disc", 1.0, 15)]
TIP_LANDINGS = [("table1", 1.0, 20), ("table1", 1.0, 37)]
TIPS = [("table1", 1.0, 4), ("table1", 0.5, 15), ("disc", 0.5, 15)]


@pytest.mark.slow
@pytest.mark.parametrize("robot, mu, seed", LEVEL_LANDINGS + TIPS + TIP_LANDINGS)
def test_stress_runs_land_below_five_times_the_load_and_their_lifts_are_tips(robot, mu, seed):
    plant = plant_at(mu, disc_wheels() if robot == "disc" else None)
    static = float(plant.reset(np.zeros(3)).truth.normal_force.mean())
    normal, lifts, tilt, moments = [], [], [], []
    for torque in stress_torques(seed, 4000):
        obs = plant.step(torque)
        normal.append(obs.truth.normal_force.max())
        lifts.append(obs.truth.lift.copy())
        tilt.append(np.abs(obs.truth.tilt).max())
        moments.append(max(plant.lifting_moments))
    lifts = np.array(lifts)
    assert max(tilt) < math.radians(5.0)
    assert max(normal) < 5.0 * static  # issue 14's contact: 5.4-5.7x in LEVEL_LANDINGS, 13.1x and 16.4x in TIP_LANDINGS
    assert not np.any(lifts == HOPPING)  # seed 37's tip lands and rebounds 27 ms later: a rebound, tipping
    if (robot, mu, seed) in TIPS + TIP_LANDINGS:
        assert np.count_nonzero(lifts == TIPPING) > 10
        assert max(moments) >= plant.tipping_moment


def _models_without_pairs(folder, pair_solref=None):
    """A copy of the shipped models whose wheels collide by contype/conaffinity (the issue 14 layout), or,
    with ``pair_solref``, keep the pairs with that solref."""
    from wmr_mj.resources import model_path

    shipped = model_path().parent
    robot = (shipped / "wmr.xml").read_text()
    scene = (shipped / "scene.xml").read_text()
    if pair_solref is None:
        robot = robot.replace(' contype="0" conaffinity="0"/>', '/>')
        scene = scene[:scene.index("  <contact>")] + "</mujoco>\n"
    else:
        scene = scene.replace('solref="-9000 -95"', f'solref="{pair_solref}"')
    (folder / "wmr.xml").write_text(robot)
    (folder / "scene.xml").write_text(scene)
    return folder / "scene.xml"


def test_a_model_without_wheel_pairs_takes_the_friction_on_the_wheel_geoms(tmp_path):
    plant = MujocoPlant(Terrain(floor_friction=0.3, wheel_friction=(1.0, 0.2)), model_path=_models_without_pairs(tmp_path))
    model, data = plant.model, plant.data
    assert model.npair == 0
    wheels = [model.geom(name).id for name in ("wheel_right", "wheel_left")]
    assert model.geom_friction[wheels, 0].tolist() == [0.3, 0.2]
    plant.reset(np.zeros(3))
    plant.step((0.0, 0.0))
    contacts = {c.geom2 if c.geom2 in wheels else c.geom1: c.friction[0] for c in data.contact[:data.ncon]}
    assert [contacts[w] for w in wheels] == [0.3, 0.2]


def test_the_time_step_check_reads_the_pairs_time_constants(tmp_path):
    # the shipped pairs' direct-form solref has no time constant: the caster's 4 ms allows dt = 2 ms
    MujocoPlant(dt=0.002)
    path = _models_without_pairs(tmp_path, pair_solref="0.003 1")
    MujocoPlant(model_path=path, dt=0.0015)
    with pytest.raises(ValueError, match="dt = 0.002"):
        MujocoPlant(model_path=path, dt=0.002)


def test_a_wheel_under_its_static_load_rolls_on_the_table1_radius():
    # Straight at (2, 2) N m on friction 1: the wheels' longitudinal slip, v - r phi', is the rolling
    # radius' error times the speed: -0.17 % of it on a sphere of radius r sunk 0.50 mm (issue 23 before
    # the radius r + sag / 2), -0.05 % with the issue 14 contact's 0.15 mm.
    plant = plant_at(1.0)
    obs = plant.reset(np.zeros(3))
    for _ in range(1500):
        obs = plant.step((2.0, 2.0))
    speed = plant.params.wheel_radius * obs.sensed.wheel_rate
    assert np.all(speed > 1.0)
    # accelerating, the motors' reaction puts 51.3 N on each wheel, 0.05 mm deeper: -0.025 %
    assert np.all(np.abs(obs.truth.slip_longitudinal / speed) < 5e-4)
