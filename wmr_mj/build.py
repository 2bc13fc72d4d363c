"""From a resolved ``Scenario`` to the objects of one closed loop: plant, controller, reference, disturbance."""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from controllers.interface import Controller
from controllers.tracking import NominalModel
from wmr_mj import catalogs
from wmr_mj.params import wheel_dynamics
from wmr_mj.plants.base import Plant
from wmr_mj.result import Result
from wmr_mj.scenario import Scenario
from wmr_mj.slip import NoSlip, ReplayedSlip, SlipSource
from wmr_mj.trajectories import Trajectory


def nominal_model(scenario: Scenario) -> NominalModel:
    """The controller's model: Table 1 (with overrides) in the scenario's ``robot.controller_model`` variant."""
    params = scenario.robot.table1
    dynamics = wheel_dynamics(params, scenario.robot.controller_model)
    return NominalModel.from_arrays(params.wheel_radius, params.half_track, dynamics.inertia,
                                    dynamics.coriolis_coefficient)


def trajectory(scenario: Scenario) -> Trajectory:
    """The reference trajectory of the scenario."""
    return scenario.trajectory.params


def disturbance(scenario: Scenario) -> Callable[[float], np.ndarray]:
    """A fresh input-disturbance callable (seeded noise takes the scenario's seed and duration)."""
    params = scenario.disturbance.params
    if {"seed", "duration"} <= {f.name for f in dataclasses.fields(params)}:
        return dataclasses.replace(params, seed=scenario.seed, duration=scenario.duration)
    return dataclasses.replace(params)


def controller(scenario: Scenario) -> Controller:
    """The scenario's controller on its nominal model."""
    entry = catalogs.CONTROLLER_FACTORIES[scenario.controller.type]
    return entry(nominal_model(scenario), scenario.controller.params)


def slip_source(scenario: Scenario, mujoco_result: Result | None) -> SlipSource:
    """The analytic plant's slip: none, the prescribed profile, or MuJoCo's measured slip replayed."""
    kind = scenario.slip.type
    if kind == "none":
        return NoSlip()
    if kind == "prescribed":
        return scenario.slip.params
    if mujoco_result is None:
        raise ValueError("slip.type = replay needs the MuJoCo run first (plants must include mujoco)")
    return ReplayedSlip(mujoco_result.time, mujoco_result.slip_longitudinal, mujoco_result.slip_lateral)


def plant(scenario: Scenario, name: str, mujoco_result: Result | None = None) -> Plant:
    """Plant ``name`` ("mujoco" or "analytic") of the scenario, with its own disturbance instance."""
    params = scenario.robot.table1
    if name == "mujoco":
        from wmr_mj.plants.mujoco import MujocoPlant

        return MujocoPlant(terrain=scenario.terrain, params=params, dt=scenario.dt,
                           torque_limit=scenario.torque_limit, input_disturbance=disturbance(scenario))
    if name == "analytic":
        from wmr_mj.plants.analytic import AnalyticPlant

        return AnalyticPlant(params=params, variant=scenario.robot.analytic_model, dt=scenario.dt,
                             torque_limit=scenario.torque_limit, input_disturbance=disturbance(scenario),
                             slip=slip_source(scenario, mujoco_result), slope=scenario.terrain.slope)
    raise ValueError(f"plant {name!r}: expected mujoco or analytic")
