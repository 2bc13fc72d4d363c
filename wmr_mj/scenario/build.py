"""From a resolved ``Scenario`` to the objects of one closed loop: plant, controller, reference, disturbance."""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from controllers.interface import Controller, ControllerContext
from controllers.weights_io import WeightSet, save_weights
from controllers.wmr.lqr_reference import lqr_weights
from controllers.wmr.tracking import LumpedInputDisturbance, NominalModel
from wmr_mj.params import RobotParams, wheel_dynamics
from wmr_mj.plants.base import LAYOUT, Observation, Plant
from wmr_mj.scenario.registry import CONTROLLERS, call_factory, protocol_problem
from wmr_mj.run.result import Result, describe_error
from wmr_mj.run.runner import torque_problem
from wmr_mj.scenario.schema import Problems, locate_error
from wmr_mj.scenario.definition import Scenario, ScenarioError, load, resolve_path
from wmr_mj.plants.terrain import Terrain
from wmr_mj.plants.payload import PayloadSchedule
from wmr_mj.plants.slip import NoSlip, ReplayedSlip, SlipSource
from wmr_mj.sensing.actuation import ActuatedPlant
from wmr_mj.trajectories import Trajectory, sample_views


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


def dry_call_problem(scenario: Scenario, built: Controller) -> str:
    """What is wrong with one call of ``built`` at the scenario's start ("" if nothing): it must give a
    finite torque of shape (2,) and write its signals. The controller is reset before and after."""
    observation = Observation()
    observation.values[LAYOUT["pose"]] = scenario.initial_pose
    buffer = np.zeros(6)
    trajectory(scenario).sample_into(0.0, buffer)
    signals = np.full(sum(built.signal_sizes.values()), np.nan)
    try:
        built.reset(scenario.seed)
        torque = built(0.0, observation.sensed, sample_views(buffer))
        built.write_signals(signals)
        built.reset(scenario.seed)
    except (Exception, SystemExit) as err:  # noqa: BLE001 - the controller's own failure (sys.exit too), one line
        return f"a call at t = 0 raised {describe_error(err)} (expected a torque of shape (2,))"
    problem = torque_problem(torque)
    if problem:
        return f"a call at t = 0 returned {problem}"
    if not np.all(np.isfinite(torque)):
        return f"a call at t = 0 returned {np.asarray(torque).tolist()} (expected a finite torque of shape (2,))"
    return ""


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


def slip_source(scenario: Scenario, mujoco_result: Result | None) -> SlipSource:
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


def plant(scenario: Scenario, name: str, mujoco_result: Result | None = None) -> Plant:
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


def checked(scenario: Scenario, source: str) -> Scenario:
    """``scenario`` if its plants and controller can be built from it; else ScenarioError, one line per problem.

    The schema checks each field alone; the plants and the controller check what depends on
    several (a time step against MuJoCo's contact time constant, Table 1 values against the
    model's support polygon, controller gains against the nominal model). They are built here
    once so that such a problem is bad input (exit 2), not a crash in the middle of a run.
    """
    problems: Problems = []
    for name in scenario.plants:
        try:
            plant(scenario, name, mujoco_result=None)
        except ValueError as err:
            if scenario.slip.type == "replay" and name == "analytic":
                continue  # its slip comes from the MuJoCo run; nothing else of it depends on that
            problems.append(_locate(err, f"plants ({name})"))
        except NUMERICAL_ERRORS as err:
            problems.append((f"plants ({name})", _numerical(err, "a plant")))
    kind = scenario.controller.type
    # Failures of someone else's code are one line naming where the scenario names that code.
    code_field = "controller.factory" if kind == "python" else "controller.type"
    own_code = kind == "python" or CONTROLLERS.entry(kind).origin != "built-in"
    for index, name in enumerate(scenario.plants):   # each plant's run may read its own weights file
        try:
            built = controller(scenario, name)
        except np.linalg.LinAlgError as err:  # a ValueError whose text is the library's, naming no field
            found = (code_field if own_code else "controller", _numerical(err, "a controller"))
        except ValueError as err:
            found = (code_field, str(err)) if own_code else locate_error(type(scenario.controller.params), err,
                                                                          "controller")
        except NUMERICAL_ERRORS as err:
            found = (code_field if own_code else "controller", _numerical(err, "a controller"))
        else:
            found = None
        if found is not None:
            if found not in problems:   # the same fault on every plant is one problem
                problems.append(found)
            continue
        problem = dry_call_problem(scenario, built) if index == 0 else ""
        if problem:
            problems.append((code_field, problem))
        elif index == 0 and getattr(scenario.controller.params, "initial_weights_from", None) is not None:
            problems.extend(_learning_stage_problems(scenario, name))
    if problems:
        raise ScenarioError([f"{source}: {path}: {msg}" for path, msg in problems])
    return scenario


def _learning_stage_problems(scenario: Scenario, plant: str) -> Problems:
    """Whether the scenario of ``controller.initial_weights_from`` runs and its final weights fit
    this controller: it is loaded and built (on ``plant``), and this controller is built from the
    weights it starts with."""
    where = "controller.initial_weights_from"
    try:
        stage = learning_stage(scenario, plant)
        checked(stage, str(resolve_path(scenario.controller.params.initial_weights_from)))
    except ScenarioError as err:
        return [(where, f"{scenario.controller.params.initial_weights_from!r}: {line}") for line in err.lines]
    if stage.controller.type != "irl_do" or getattr(stage.controller.params, "initial_weights_from", None):
        return [(where, f"{stage.name} has a {stage.controller.type} controller"
                 + (" whose weights are learned by another scenario" if stage.controller.type == "irl_do" else "")
                 + " (expected an irl_do scenario that learns from its own start)")]
    try:
        learner = controller(stage, plant)
        controller(scenario, plant, getattr(learner, "inner", learner).weight_set())
    except ValueError as err:
        return [(where, f"{stage.name}'s weights do not fit this controller ({err})")]
    return []


# What numpy, scipy and plain arithmetic raise on extreme settings (overflow, a singular matrix, ...).
NUMERICAL_ERRORS = (ArithmeticError, np.linalg.LinAlgError, FloatingPointError, RecursionError, MemoryError)


def _numerical(err: BaseException, what: str) -> str:
    text = " ".join(str(err).split())[:160] or type(err).__name__
    return (f"{what} cannot be built from these settings ({type(err).__name__}: {text}; expected settings for "
            "which its equations have a finite solution, e.g. positive costs and gains of moderate size)")


def prepared(name_or_path: str, overrides: dict | None = None, plants: Sequence[str] | None = None,
             memory_budget: float | None = None, recording: bool = True) -> Scenario:
    """The one place where a scenario becomes safe to run: read, checked, built once, and within the budget.

    In order: the file is read with a size limit and only if it is a regular file, its YAML is
    bounded in depth and width, every number is inside its documented range
    (``wmr_mj.scenario.limits``), the fields are typed and checked (``definition.load``), the plants
    and the controller are built once (``checked``: a numerical library's error becomes a line
    naming the section), and the memory the run needs (``wmr_mj.run.memory.estimate_run_bytes``)
    is compared with ``memory_budget`` (default: ``WMR_MJ_MEMORY_BUDGET`` or 4 GiB) before
    anything proportional to the run is allocated.

    Raises
    ------
    ScenarioError
        With one line per problem, each naming the file and the field.
    """
    from wmr_mj.run import memory

    scenario = checked(load(name_or_path, overrides), str(resolve_path(name_or_path)))
    try:
        budget = memory_budget if memory_budget is not None else memory.budget_from_environment()
    except ValueError as err:
        raise ScenarioError([f"{memory.BUDGET_VARIABLE}: {err}"]) from None
    excess = memory.over_budget(memory.estimate_run_bytes(scenario, plants, recording), budget)
    if excess:
        raise ScenarioError([f"{resolve_path(name_or_path)}: duration: {excess}"])
    return scenario


def _locate(err: ValueError, fallback: str) -> tuple[str, str]:
    """The scenario field a plant's ValueError is about (its message starts with the argument name)."""
    for cls, prefix in ((Scenario, ""), (RobotParams, "robot.table1"), (Terrain, "terrain")):
        path, message = locate_error(cls, err, prefix)
        if path != (prefix or "(top level)"):
            return path, message
    return fallback, str(err)
