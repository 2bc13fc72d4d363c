"""A payload added on the platform during a run (issue 14): both plants take it, the controller does not."""

from __future__ import annotations

import numpy as np
import pytest

from wmr_mj.audit import projected_inertia
from wmr_mj.params import RobotParams, wheel_dynamics
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.friction import FrictionPlant, static_wheel_load
from wmr_mj.plants.mujoco import MujocoPlant
from wmr_mj.plants.payload import Payload, PayloadSchedule, combined_platform
from wmr_mj.compose import build
from wmr_mj.run import prepare
from wmr_mj.scenario.definition import ScenarioError, parse

PAYLOAD = Payload(mass=5.0, time=0.01, position=(0.3, 0.0), yaw_inertia=0.2)


def test_combined_platform_is_the_parallel_axis_sum():
    p = combined_platform(RobotParams(), PAYLOAD)
    assert p.m_platform == 15.0
    assert p.com_offset == pytest.approx((10 * 0.2 + 5 * 0.3) / 15)
    g = p.com_offset
    assert p.i_platform == pytest.approx(4.0 + 10 * (0.2 - g) ** 2 + 0.2 + 5 * (0.3 - g) ** 2)


def test_both_plants_have_the_same_heavier_robot():
    mujoco_plant, analytic = MujocoPlant(), AnalyticPlant()
    mujoco_plant.add_payload(PAYLOAD)
    analytic.add_payload(PAYLOAD)
    expected = wheel_dynamics(combined_platform(RobotParams(), PAYLOAD)).inertia
    assert np.allclose(analytic.dynamics.inertia, expected)
    for theta in (0.0, 1.1):
        assert np.allclose(projected_inertia(mujoco_plant.model, RobotParams(), theta), expected, rtol=1e-9)
    assert mujoco_plant.model.body_subtreemass[mujoco_plant.model.body("base").id] == pytest.approx(19.0)
    mujoco_plant.remove_payload()
    assert np.allclose(projected_inertia(mujoco_plant.model, RobotParams(), 0.0), wheel_dynamics(RobotParams()).inertia)


def test_schedule_adds_it_at_its_time_and_reset_removes_it():
    plant = PayloadSchedule(MujocoPlant(), PAYLOAD)
    base = plant.plant.model.body("base").id
    plant.reset(np.zeros(3))
    for _ in range(10):  # steps starting at 0 .. 9 ms
        plant.step((1.0, 1.0))
    assert plant.plant.model.body_mass[base] == 10.0
    plant.step((1.0, 1.0))  # starts at 10 ms
    assert plant.plant.model.body_mass[base] == 15.0
    assert np.all(np.isfinite(plant.step((1.0, 1.0)).sensed.pose))
    plant.reset(np.zeros(3))
    assert plant.plant.model.body_mass[base] == 10.0


def test_friction_plant_carries_the_payload_on_its_wheels():
    plant = FrictionPlant()
    plant.add_payload(Payload(mass=5.0))
    assert plant.wheel_load == pytest.approx(static_wheel_load(combined_platform(RobotParams(), Payload(mass=5.0)),
                                                               0.45, 9.81))
    assert plant.wheel_load > 46.87 + 0.5 * 5.0 * 9.81 * (1 - 0.2 / 0.45) - 1e-9


def test_scenario_payload_wraps_both_plants_and_checks_its_position():
    base = {"name": "t", "duration": 1.0, "payload": {"mass": 5.0, "time": 0.5}}
    scenario = prepare.checked(parse(base), "t")
    assert all(isinstance(build.plant(scenario, name), PayloadSchedule) for name in ("mujoco", "analytic"))
    with pytest.raises(ScenarioError, match="payload"):
        parse({**base, "payload": {"mass": 5.0, "time": 0.5, "position": [0.2, 0.1]}})
