"""From a resolved ``Scenario`` to the objects of one closed loop: plant, controller, reference, disturbance."""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from controllers.interface import Controller, ControllerContext
from controllers.weights_io import WeightSet, save_weights
from controllers.wmr.lqr_reference import lqr_weights
from controllers.wmr.tracking import LumpedInputDisturbance, NominalModel
from wmr_mj.params import wheel_dynamics
from wmr_mj.plants.base import Plant
from wmr_mj.scenario.registry import CONTROLLERS, call_factory, protocol_problem
from wmr_mj.scenario.definition import Scenario, load
from wmr_mj.plants.payload import PayloadSchedule
from wmr_mj.plants.slip import NoSlip, ReplayedSlip, SlipSource
from wmr_mj.sensing.actuation import ActuatedPlant
from wmr_mj.trajectories import Trajectory


class SlipTrace(Protocol):
    """The MuJoCo run the analytic plant's replayed slip reads: a full-rate ``wmr_mj.run.result.Result``
    or ``wmr_mj.run.experiment.FullRateTrace`` (the wiring names neither: both sit in the loop above it)."""

    time: np.ndarray
    slip_longitudinal: np.ndarray
    slip_lateral: np.ndarray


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
    """A fresh disturbance signal d(t) (seeded noise takes the scenario's seed and duration)."""
    params = scenario.disturbance.params
    if {"seed", "duration"} <= {f.name for f in dataclasses.fields(params)}:
        return dataclasses.replace(params, seed=scenario.seed, duration=scenario.duration)
    return dataclasses.replace(params)


def true_model(scenario: Scenario, plant_name: str) -> NominalModel:
    """The model a plant really follows: the analytic plant's variant, or the derived one for MuJoCo
    (the audit shows MuJoCo is the derived model to 1e-15)."""
    params = scenario.robot.table1
    variant = scenario.robot.analytic_model if plant_name == "analytic" else "derived"
    dynamics = wheel_dynamics(params, variant)
    return NominalModel.from_arrays(params.wheel_radius, params.half_track, dynamics.inertia,
                                    dynamics.coriolis_coefficient)


def controller_context(scenario: Scenario, plant: str | None = None) -> ControllerContext:
    """What the scenario's controller factory is handed for the run on ``plant``: a ``{plant}`` in its
    ``initial_weights`` names that plant's file (``save_weights`` writes one per plant)."""
    params = scenario.controller.params
    weights = getattr(params, "initial_weights", None)
    if weights is not None and "{plant}" in weights:
        if plant is None:
            raise ValueError(f"initial_weights = {weights!r}: a {{plant}} placeholder needs the plant the run is for")
        params = dataclasses.replace(params, initial_weights=weights.replace("{plant}", plant))
    return ControllerContext(model=nominal_model(scenario), params=params,
                             torque_limit=scenario.torque_limit, dt=scenario.dt,
                             control_period=scenario.control_period, folder=Path(scenario._folder or "."))


def learning_stage(scenario: Scenario, plant: str) -> Scenario | None:
    """The scenario whose final weights start the run on ``plant`` (``controller.initial_weights_from``),
    on that plant alone, with the run's seed and ``controller.initial_weights_overrides`` and no
    bounds (``run_scenario`` writes nothing of it); None when the weights do not come from another
    scenario.

    Raises ScenarioError if it cannot be loaded.
    """
    params = scenario.controller.params
    source = getattr(params, "initial_weights_from", None)
    if source is None:
        return None
    overrides = {**params.initial_weights_overrides.to_plain(), "plants": [plant], "seed": scenario.seed,
                 "expect": {}}
    return load(source, overrides, "controller.initial_weights_overrides")


def controller(scenario: Scenario, plant: str | None = None, weights: WeightSet | None = None) -> Controller:
    """The scenario's controller on its nominal model for the run on ``plant``, from its registered
    type's factory (see ``controller_context``); behind its sensors and estimator when ``sensing``
    is on (``wmr_mj.sensing.loop.SensingController``). ``weights`` (those a learning stage ended
    with, ``learning_stage``) are its initial weights.

    Raises ValueError (one line) if it cannot be built or is not a ``Controller``.
    """
    if weights is not None:
        # Handed to the factory as the file it reads (checked as any weights file), outside the
        # scenario's and the installation's folders.
        with tempfile.TemporaryDirectory(prefix="wmr-mj-learned-") as folder:
            path = save_weights(Path(folder) / "learned.npz", weights)
            params = dataclasses.replace(scenario.controller.params, initial_weights=str(path),
                                         initial_weights_from=None)
            return controller(dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller,
                                                                                           params=params)), plant)
    kind = scenario.controller.type
    entry = CONTROLLERS.entry(kind)
    context = controller_context(scenario, plant)
    if entry.settings is None:  # registered without a settings class: the factory reads the params mapping
        context = dataclasses.replace(context, params=scenario.controller.params.params)
    if entry.origin != "built-in":  # a plug-in's failures are reported as its type's
        return _behind_sensing(scenario, call_factory(entry.factory, context, f"type = {kind!r}: its factory"))
    built = entry.factory(context)
    problem = protocol_problem(built)
    if problem:
        raise ValueError(f"type = {kind!r}: its factory returned {type(built).__name__} {problem}")
    return _behind_sensing(scenario, built)


def _behind_sensing(scenario: Scenario, built: Controller) -> Controller:
    """``built`` reading the sensors and estimator of ``scenario.sensing``; itself when sensing is off."""
    if not scenario.sensing.active:
        return built
    from wmr_mj.sensing.loop import SensingController

    model = nominal_model(scenario)
    return SensingController(built, scenario.sensing, model.wheel_radius, model.half_track,
                             scenario.dt * scenario.control_period)


def reference_weights(scenario: Scenario) -> np.ndarray | None:
    """The LQR weights W* (in the settings' value basis) of an IRL+DO scenario on its nominal model, else None.

    None too for L = 0 (the ``paper`` preset): there kappa is singular at e = 0 and the linearised
    zeta-system has no LQR solution (``controllers.wmr.lqr_reference.lqr_solution``)."""
    if scenario.controller.type not in ("irl_do", "reference"):
        return None
    settings = scenario.controller.params.settings(scenario.torque_limit)
    if not settings.look_ahead > 0.0:
        return None
    return lqr_weights(nominal_model(scenario), settings)


def slip_source(scenario: Scenario, mujoco_result: SlipTrace | None) -> SlipSource:
    """The analytic plant's slip: none, the prescribed profile, or MuJoCo's measured slip replayed.

    ``mujoco_result`` holds the MuJoCo run at every step: a full-rate ``Result``, or anything with
    its ``time``, ``slip_longitudinal`` and ``slip_lateral`` (``wmr_mj.run.experiment.FullRateTrace``).
    """
    kind = scenario.slip.type
    if kind == "none":
        return NoSlip()
    if kind == "prescribed":
        return scenario.slip.params
    if mujoco_result is None:
        raise ValueError("slip.type = replay needs the MuJoCo run first (plants must include mujoco)")
    return ReplayedSlip(mujoco_result.time, mujoco_result.slip_longitudinal, mujoco_result.slip_lateral)


def plant(scenario: Scenario, name: str, mujoco_result: SlipTrace | None = None) -> Plant:
    """Plant ``name`` ("mujoco" or "analytic") of the scenario, with its own disturbance instance.

    With ``disturbance.injection: lumped`` the signal is the lumped d of eq (15), turned into the
    input torque -Z^-1 d at the plant's state (``controllers.wmr.tracking.LumpedInputDisturbance``).
    """
    params = scenario.robot.table1
    signal = disturbance(scenario)
    injector = None
    if scenario.disturbance.common.injection == "lumped":
        injector = LumpedInputDisturbance(true_model(scenario, name), signal, trajectory(scenario).sample)
        signal = injector
    if name == "mujoco":
        from wmr_mj.plants.mujoco import MujocoPlant

        built = MujocoPlant(terrain=scenario.terrain, params=params, dt=scenario.dt,
                            torque_limit=scenario.torque_limit, input_disturbance=signal)
    elif name == "analytic" and scenario.slip.type == "friction":
        from wmr_mj.plants.friction import FrictionPlant

        friction = scenario.slip.params
        built = FrictionPlant(terrain=scenario.terrain, params=params, dt=scenario.dt,
                              torque_limit=scenario.torque_limit, input_disturbance=signal,
                              creep_speed=friction.creep_speed, caster_ahead=friction.caster_ahead,
                              load_transfer=friction.load_transfer)
    elif name == "analytic":
        from wmr_mj.plants.analytic import AnalyticPlant

        built = AnalyticPlant(params=params, variant=scenario.robot.analytic_model, dt=scenario.dt,
                              torque_limit=scenario.torque_limit, input_disturbance=signal,
                              slip=slip_source(scenario, mujoco_result), slope=scenario.terrain.slope)
    else:
        raise ValueError(f"plant {name!r}: expected mujoco or analytic")
    if scenario.payload.mass > 0.0:
        built = PayloadSchedule(built, scenario.payload)
    if injector is not None:
        # Plants update one observation in place: the injector reads the state each step starts from.
        injector.bind(built.reset(np.asarray(scenario.initial_pose, dtype=float)).sensed)
    return ActuatedPlant(built, scenario.actuation) if scenario.actuation.active else built
