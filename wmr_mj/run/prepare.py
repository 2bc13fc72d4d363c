"""A scenario made safe to run: read, its plants and controller built once and called once, within the memory budget.

``prepared`` is what the CLI runs; ``checked`` is what a sweep applies to each cell (the wiring itself
is ``wmr_mj.compose.build``).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from controllers.interface import Controller
from wmr_mj.checks.schema import Problems, locate_error
from wmr_mj.compose import build
from wmr_mj.params import RobotParams
from wmr_mj.plants.base import LAYOUT, Observation
from wmr_mj.plants.terrain import Terrain
from wmr_mj.run import memory
from wmr_mj.run.result import describe_error
from wmr_mj.run.runner import torque_problem
from wmr_mj.scenario.definition import Scenario, ScenarioError, load, resolve_path
from wmr_mj.scenario.registry import CONTROLLERS
from wmr_mj.trajectories import sample_views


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
            build.plant(scenario, name, mujoco_result=None)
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
            built = build.controller(scenario, name)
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
        stage = build.learning_stage(scenario, plant)
        checked(stage, str(resolve_path(scenario.controller.params.initial_weights_from)))
    except ScenarioError as err:
        return [(where, f"{scenario.controller.params.initial_weights_from!r}: {line}") for line in err.lines]
    if stage.controller.type != "irl_do" or getattr(stage.controller.params, "initial_weights_from", None):
        return [(where, f"{stage.name} has a {stage.controller.type} controller"
                 + (" whose weights are learned by another scenario" if stage.controller.type == "irl_do" else "")
                 + " (expected an irl_do scenario that learns from its own start)")]
    try:
        learner = build.controller(stage, plant)
        build.controller(scenario, plant, getattr(learner, "inner", learner).weight_set())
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
    (``wmr_mj.checks.limits``), the fields are typed and checked (``definition.load``), the plants
    and the controller are built once (``checked``: a numerical library's error becomes a line
    naming the section), and the memory the run needs (``wmr_mj.run.memory.estimate_run_bytes``)
    is compared with ``memory_budget`` (default: ``WMR_MJ_MEMORY_BUDGET`` or 4 GiB) before
    anything proportional to the run is allocated.

    Raises
    ------
    ScenarioError
        With one line per problem, each naming the file and the field.
    """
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


def dry_call_problem(scenario: Scenario, built: Controller) -> str:
    """What is wrong with one call of ``built`` at the scenario's start ("" if nothing): it must give a
    finite torque of shape (2,) and write its signals. The controller is reset before and after."""
    observation = Observation()
    observation.values[LAYOUT["pose"]] = scenario.initial_pose
    buffer = np.zeros(6)
    build.trajectory(scenario).sample_into(0.0, buffer)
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
