"""The analytic plant with friction-limited slip (``slip: {type: friction}``, issue 14)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr_mj.audit import FRICTION_GAP_AIM, friction_gaps, open_loop_positions, open_loop_torques
from wmr_mj.params import RobotParams
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.friction import FrictionPlant, static_wheel_load
from wmr_mj.plants.terrain import FrictionPatch, Terrain
from wmr_mj.resources import model_path
from wmr_mj.compose import build
from wmr_mj.run import prepare
from wmr_mj.scenario.definition import ScenarioError, parse

PARAMS = RobotParams()


def ice(mu: float) -> Terrain:
    return Terrain(floor_friction=mu, wheel_friction=(mu, mu))


def test_static_loads_are_those_of_the_mujoco_model():
    # docs/mujoco_plant.md: 46.87 N per wheel with the caster 0.45 m ahead
    assert static_wheel_load(PARAMS, 0.45, 9.81) == pytest.approx(46.87, abs=0.01)


def test_with_grip_it_is_the_no_slip_model():
    torques = open_loop_torques(0.001)
    rolling = open_loop_positions(AnalyticPlant(torque_limit=math.inf), torques)
    gripping = open_loop_positions(FrictionPlant(Terrain(), torque_limit=math.inf), torques)
    # the creep of the regularised law (mm/s) is the only difference
    assert np.hypot(*(gripping - rolling).T).max() < 0.01


def test_a_sliding_wheel_gets_exactly_mu_n():
    mu, torque = 0.2, 5.0
    plant = FrictionPlant(ice(mu), torque_limit=10.0, load_transfer=False)
    plant.reset(np.zeros(3))
    for _ in range(300):
        obs = plant.step((torque, torque))
    slip = obs.truth.slip_longitudinal.copy()
    assert np.all(np.abs(slip) > 10 * plant.creep_speed)  # sliding, far beyond the creep
    before = obs.sensed.wheel_rate.copy()
    after = plant.step((torque, torque)).sensed.wheel_rate
    # IW phi'' = tau - r mu N while the contact slides (tanh saturated)
    expected = (torque - PARAMS.wheel_radius * mu * plant.wheel_load) / PARAMS.i_wheel_spin
    assert (after - before) / plant.dt == pytest.approx([expected, expected], rel=1e-4)


def test_pitch_load_transfer_is_the_net_motor_torque():
    plant = FrictionPlant(Terrain(), torque_limit=10.0)
    plant.reset(np.zeros(3))
    loads = plant.step((2.0, 2.0)).truth.normal_force
    # moments about the ground under M: the caster unloads by (tau_R + tau_L) / 0.45 m
    assert loads.sum() == pytest.approx(2 * plant.wheel_load + 4.0 / 0.45, rel=1e-9)


def test_friction_of_a_patch_applies_only_under_the_wheel():
    patch = FrictionPatch((1.0, 2.0), (-1.0, 0.0), 0.05)  # under the right wheel only (y < 0)
    plant = FrictionPlant(Terrain(patches=(patch,)))
    plant.reset([1.5, 0.0, 0.0])
    assert plant.friction() == (0.05, 1.0)
    plant.reset([0.5, 0.0, 0.0])
    assert plant.friction() == (1.0, 1.0)


def test_too_stiff_a_creep_is_rejected():
    with pytest.raises(ValueError, match="creep_speed"):
        FrictionPlant(Terrain(), creep_speed=1e-4)


def test_audit_gap_to_mujoco_within_the_aim_with_load_transfer():
    gaps = friction_gaps(PARAMS, model_path(), open_loop_torques(0.001))
    for case, (transfer, static) in gaps.items():
        assert transfer <= FRICTION_GAP_AIM, case
        # without load transfer the gap is larger: the wheels' loads are what differs
        assert static > transfer, case


def test_scenario_builds_the_friction_plant_and_rejects_the_printed_model():
    base = {"name": "t", "duration": 1.0, "plants": ["mujoco", "analytic"], "slip": {"type": "friction"}}
    plant = build.plant(prepare.checked(parse(base), "t"), "analytic")
    assert isinstance(plant, FrictionPlant)
    with pytest.raises(ScenarioError, match="slip.type"):
        prepare.checked(parse({**base, "robot": {"analytic_model": "printed"}}), "t")
