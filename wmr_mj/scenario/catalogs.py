"""The catalogs that scenario sections choose from by their ``type`` key, and checks across sections."""

from __future__ import annotations

import dataclasses
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Callable, Literal, get_type_hints

from controllers.interface import Controller, ControllerContext
from controllers.wmr.batch import batch_factory
from controllers.wmr.irl_do import (IrlDoController, IrlDoSettings, learning_direct_settings,
                                    learning_gradient_settings, learning_settings, paper_settings, value_basis)
from controllers.wmr.kanayama import KanayamaController
from controllers.wmr.lqr_reference import reference_controller
from controllers.weights_io import load_weights
from wmr_mj.disturbances import DISTURBANCES
from wmr_mj.plants.friction import DEFAULT_CASTER_AHEAD, DEFAULT_CREEP_SPEED
from wmr_mj.scenario.registry import CONTROLLERS, Params, ParamsSection, PythonSection, python_factory
from wmr_mj.checks.schema import Catalog, Problems, absolute_path, path_field, signature_dataclass
from wmr_mj.plants.slip import NoSlip, PrescribedSlip
from wmr_mj.trajectories import TRAJECTORIES


@dataclass(frozen=True)
class DisturbanceSection:
    """Keys of the ``disturbance`` section shared by every disturbance type.

    Attributes
    ----------
    injection : where the paper's d enters: ``tau_d`` as the input disturbance of eq (4) (default),
        or ``lumped`` as the d of eq (14) (converted to the torque that produces it).
    """

    injection: Literal["tau_d", "lumped"] = "tau_d"


TRAJECTORY = Catalog(TRAJECTORIES, default="paper_curve")
DISTURBANCE = Catalog(DISTURBANCES, default="paper_sinusoid", common=DisturbanceSection,
                      fixed=frozenset({"seed", "duration"}))


@dataclass(frozen=True)
class ReplaySlip:
    """Slip section ``type: replay``: the analytic plant replays the slip measured in the MuJoCo run."""


@dataclass(frozen=True)
class FrictionSlip:
    """Slip section ``type: friction``: the analytic plant's slip follows from friction
    (``wmr_mj.plants.friction.FrictionPlant``, regularised Coulomb law, same friction rule as MuJoCo).

    Attributes
    ----------
    creep_speed : v_c of the law (F = -mu N tanh(|slip| / v_c) along the slip) [m/s].
    caster_ahead : caster distance ahead of M for the static loads [m] (models/wmr.xml: 0.45).
    load_transfer : wheel loads from the pitch and roll balances (false: static loads).
    """

    creep_speed: float = DEFAULT_CREEP_SPEED
    caster_ahead: float = DEFAULT_CASTER_AHEAD
    load_transfer: bool = True


SLIP = Catalog({"none": NoSlip, "prescribed": PrescribedSlip, "replay": ReplaySlip, "friction": FrictionSlip},
               default="none")


def _kanayama_entry() -> tuple[type, Callable[..., Controller]]:
    """Kanayama's settings schema (its constructor's keyword parameters, less the model and the
    torque limit, which come from the scenario) and its factory."""
    settings = signature_dataclass(KanayamaController.__init__, frozenset({"model", "torque_limit"}),
                                   "KanayamaSettings")
    settings.__doc__ = KanayamaController.__doc__.replace("Parameters\n    ----------", "Attributes\n    ----------")

    def make(context: ControllerContext) -> Controller:
        params = context.params
        return KanayamaController(context.model, torque_limit=context.torque_limit,
                                  **{f.name: getattr(params, f.name) for f in dataclasses.fields(params)})

    return settings, make


PRESETS = {"completed": IrlDoSettings(), "paper": paper_settings(), "learning": learning_settings(),
           "learning_direct": learning_direct_settings(), "learning_gradient": learning_gradient_settings()}
_SCENARIO_SET = frozenset({"torque_limit"})  # IrlDoSettings fields that come from the scenario
# The controller-section fields whose absence means "the preset's value".
PRESET_FIELDS = frozenset(f.name for f in dataclasses.fields(IrlDoSettings)) - _SCENARIO_SET
# What the reference mode does not use: its weights are the LQR solution and never learn.
_LEARNING_ONLY = frozenset({"initial_weights", "initial_weights_from", "initial_weights_overrides", "learning", "learn_after", "window", "critic_law", "critic_gain",
                            "actor_gain", "actor_metric", "actor_law", "bellman_form", "learner_state_scale",
                            "forgetting_time", "conditioning_gate", "positive_definite_check", "improvement",
                            "value_iteration_step", "value_iteration_sweeps", "behaviour_input",
                            "behaviour_position_gain", "behaviour_velocity_gain", "handover_windows",
                            "handover_actor_tolerance", "handover_error", "fallback_error",
                            "probe_amplitude", "probe_mode", "probe_differential_amplitude", "probe_band",
                            "probe_stop"})
_SECTION_DOC = """{title}

    Attributes
    ----------
    preset : base settings: ``completed`` (the consistent, singularity-free forms, the default),
        ``paper`` (everything as printed where computable: L = 0, plain inverse, (31), (33)),
        ``learning`` (online learning with the least-squares critic, a behaviour input driving until
        the hand-over), ``learning_direct`` (the same with the actor driving from t = 0: learns from a
        start on the curve, not from the paper's pose), ``learning_gradient`` (the earlier study
        configuration on the gradient law (29)); the other keys override it.
    initial_weights : .npz file of W1, W2 (``save_weights`` of an earlier run) to start from;
        with ``learning: false`` they stay frozen. Relative to the scenario file's folder. A
        ``{{plant}}`` in the name is replaced by the plant of the run (``weights_{{plant}}.npz``
        reads what ``save_weights: weights.npz`` wrote for that plant).
    initial_weights_from : a scenario (a shipped name, or a file relative to this one's folder)
        whose final weights this run starts from, instead of a file: before each plant's run it is
        run in process on that plant, with this scenario's seed and ``initial_weights_overrides``,
        and nothing of it is written (so a scenario that evaluates learned weights checks on its
        own, from any folder). It must learn from its own start (no ``initial_weights_from``).
    initial_weights_overrides : field paths to values applied to that scenario (as ``--set``); a
        ``--set`` of this run outside ``controller``, ``expect``, ``name``, ``description``,
        ``seed`` and ``plants`` is added here, so both stages run on the same plant and terrain.
    save_weights : .npz path the final weights are written to after each plant's run (``_<plant>``
        is added to its stem). Relative to the scenario file's folder.
"""


def _scenario_reference(value: str, folder: Path) -> str:
    """A scenario file made absolute against ``folder``; the name of a shipped scenario as it is."""
    return absolute_path(value, folder) if value.endswith((".yaml", ".yml", ".json")) or "/" in value else value


def _irl_do_section(name: str, title: str, omit: frozenset[str] = frozenset()) -> type:
    """A ``controller`` section of the IRL+DO types: a preset, overrides of its ``IrlDoSettings``
    fields (less ``omit``), and weight files. Absent fields take the preset's value, so the
    resolved section lists every setting. Infinity is accepted where the preset's value is one."""
    hints = get_type_hints(IrlDoSettings)
    specs: list = [
        ("preset", Literal["completed", "paper", "learning", "learning_direct", "learning_gradient"],
         field(default="completed")),
        ("initial_weights", str | None, path_field()),
        ("initial_weights_from", str | None, path_field(resolve=_scenario_reference)),
        ("initial_weights_overrides", Annotated[Params, ParamsSection()], field(default_factory=lambda: Params({}))),
        ("save_weights", str | None, path_field()),
    ]
    specs = [spec for spec in specs if spec[0] not in omit]
    for f in dataclasses.fields(IrlDoSettings):
        if f.name not in _SCENARIO_SET | omit:
            infinite = f.name == "learn_after" or any(
                isinstance(getattr(p, f.name), float) and math.isinf(getattr(p, f.name)) for p in PRESETS.values())
            specs.append((f.name, hints[f.name] | None, field(default=None, metadata={"allow_infinite": infinite})))
    given = [spec[0] for spec in specs if spec[0] in {f.name for f in dataclasses.fields(IrlDoSettings)}]

    def __post_init__(self) -> None:
        if getattr(self, "initial_weights", None) is not None and getattr(self, "initial_weights_from", None):
            raise ValueError(f"initial_weights_from = {self.initial_weights_from!r}: initial_weights names a file "
                             "too (expected one of the two)")
        preset = PRESETS[self.preset]
        for key in given:
            if getattr(self, key) is None:
                object.__setattr__(self, key, getattr(preset, key))
        self.settings(preset.torque_limit)  # IrlDoSettings checks the ranges

    def settings(self, torque_limit: float) -> IrlDoSettings:
        return dataclasses.replace(PRESETS[self.preset], torque_limit=torque_limit,
                                   **{key: getattr(self, key) for key in given})

    section = dataclasses.make_dataclass(name, specs, frozen=True,
                                         namespace={"__post_init__": __post_init__, "settings": settings})
    section.__module__ = __name__
    kept_lines, dropping = [], False
    for line in _SECTION_DOC.format(title=title).splitlines():
        if " : " in line and not line.startswith("        "):  # an attribute's first line
            dropping = any(line.strip().startswith(f"{key} :") for key in omit)
        if not dropping:
            kept_lines.append(line)
    kept = "\n".join(kept_lines)
    section.__doc__ = kept + "\n" + IrlDoSettings.__doc__.split("----------\n", 1)[1]
    return section


IrlDoSection = _irl_do_section("IrlDoSection", "The IRL+DO controller (controllers.wmr.irl_do) with its settings.")
ReferenceSection = _irl_do_section(
    "ReferenceSection", "The reference mode: IRL+DO with W1 = W2 frozen at the LQR solution (controllers.wmr.lqr_reference).",
    _LEARNING_ONLY)


def _irl_do(context: ControllerContext) -> Controller:
    params, model = context.params, context.model
    settings = params.settings(context.torque_limit)
    if params.initial_weights is None:
        return IrlDoController(model, settings)
    try:
        weights = load_weights(params.initial_weights, value_basis(settings).labels)
    except ValueError as err:  # load_weights says what is wrong and what was expected
        reason = str(err).split(": ", 1)[-1]
        raise ValueError(f"initial_weights = {params.initial_weights!r}: {reason}") from None
    except (OSError, KeyError, zipfile.BadZipFile) as err:
        raise ValueError(f"initial_weights = {params.initial_weights!r}: cannot be used ({err}; expected an .npz "
                         "written by save_weights for this controller's value basis)") from None
    return IrlDoController(model, settings, weights.critic, weights.actor)


def _reference(context: ControllerContext) -> Controller:
    return reference_controller(context.model, context.params.settings(context.torque_limit))


_KANAYAMA = _kanayama_entry()
# The built-in types are registrations like any plug-in's (wmr_mj.scenario.registry).
# Their batch_factory: the per-robot controllers of a batch's cells over the cell axis
# (controllers.wmr.batch.batch_of: vectorised where the structure allows, else cell by cell).
CONTROLLERS.register("irl_do", _irl_do, IrlDoSection, "the paper's IRL actor-critic + disturbance observer (eqs 17-37)",
                     batch_factory=batch_factory(_irl_do))
CONTROLLERS.register("reference", _reference, ReferenceSection, "IRL+DO with the weights frozen at the LQR solution",
                     batch_factory=batch_factory(_reference))
CONTROLLERS.register("kanayama", _KANAYAMA[1], _KANAYAMA[0], "Kanayama kinematic tracking + computed-torque PI",
                     batch_factory=batch_factory(_KANAYAMA[1]))
CONTROLLERS.register("python", python_factory, PythonSection,
                     "your own factory(context) -> Controller, from a module or a file (docs/own_controller.md)")
CONTROLLER = Catalog(CONTROLLERS, default="irl_do")


def cross_check(scenario: Any) -> Problems:
    """Problems that involve more than one section (each as a (field path, message) pair)."""
    problems: Problems = []
    if scenario.slip.type == "replay" and "mujoco" not in scenario.plants:
        problems.append(("slip.type", "replay needs the MuJoCo run (expected plants to include mujoco)"))
    if scenario.slip.type == "friction" and scenario.robot.analytic_model != "derived":
        problems.append(("slip.type", "friction slip is the derived rigid-body model (expected "
                                      "robot.analytic_model: derived)"))
    if scenario.slip.type != "none" and "analytic" not in scenario.plants:
        problems.append(("slip.type", f"{scenario.slip.type} slip drives the analytic plant only "
                                      "(expected plants to include analytic, or slip: none)"))
    problems.extend(scenario.sensing.problems(scenario.duration, scenario.dt * scenario.control_period))
    problems.extend(scenario.actuation.problems(round(scenario.duration / scenario.dt)))
    return problems
