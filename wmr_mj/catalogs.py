"""The catalogs that scenario sections choose from by their ``type`` key, and checks across sections."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal, get_type_hints

from controllers.basis import paper_basis
from controllers.interface import Controller
from controllers.irl_do import IrlDoController, IrlDoSettings, learning_settings, paper_settings
from controllers.kanayama import KanayamaController
from controllers.lqr_reference import reference_controller
from controllers.tracking import NominalModel
from controllers.weights_io import load_weights
from wmr_mj.disturbances import DISTURBANCES
from wmr_mj.schema import Catalog, Problems, signature_dataclass
from wmr_mj.slip import NoSlip, PrescribedSlip
from wmr_mj.trajectories import TRAJECTORIES


@dataclass(frozen=True)
class DisturbanceSection:
    """Keys of the ``disturbance`` section shared by every disturbance type.

    Attributes
    ----------
    injection : where the paper's d enters: ``tau_d`` as the input disturbance of eq (4) (default),
        or ``lumped`` as the d of eq (15) (converted to the torque that produces it).
    """

    injection: Literal["tau_d", "lumped"] = "tau_d"


TRAJECTORY = Catalog(TRAJECTORIES, default="paper_curve")
DISTURBANCE = Catalog(DISTURBANCES, default="paper_sinusoid", common=DisturbanceSection,
                      fixed=frozenset({"seed", "duration"}))


@dataclass(frozen=True)
class ReplaySlip:
    """Slip section ``type: replay``: the analytic plant replays the slip measured in the MuJoCo run."""


SLIP = Catalog({"none": NoSlip, "prescribed": PrescribedSlip, "replay": ReplaySlip}, default="none")


def _kanayama_entry() -> tuple[type, Callable[..., Controller]]:
    """Kanayama's settings schema (its constructor's keyword parameters, less the model and the
    torque limit, which come from the scenario) and its factory."""
    settings = signature_dataclass(KanayamaController.__init__, frozenset({"model", "torque_limit"}),
                                   "KanayamaSettings")
    settings.__doc__ = KanayamaController.__doc__.replace("Parameters\n    ----------", "Attributes\n    ----------")

    def make(model: NominalModel, params: Any, torque_limit: float) -> Controller:
        return KanayamaController(model, torque_limit=torque_limit,
                                  **{f.name: getattr(params, f.name) for f in dataclasses.fields(params)})

    return settings, make


PRESETS = {"completed": IrlDoSettings(), "paper": paper_settings(), "learning": learning_settings()}
_SCENARIO_SET = frozenset({"torque_limit"})  # IrlDoSettings fields that come from the scenario


def _irl_do_section() -> type:
    """The ``controller`` section of the IRL+DO types: a preset, overrides of any of its
    ``IrlDoSettings`` fields, and weight files. Absent fields take the preset's value, so the
    resolved section lists every setting."""
    hints = get_type_hints(IrlDoSettings)
    specs: list = [
        ("preset", Literal["completed", "paper", "learning"], field(default="completed")),
        ("initial_weights", str | None, field(default=None)),
        ("save_weights", str | None, field(default=None)),
    ]
    for f in dataclasses.fields(IrlDoSettings):
        if f.name not in _SCENARIO_SET:
            specs.append((f.name, hints[f.name] | None, field(default=None, metadata={"allow_infinite": True})))

    def __post_init__(self) -> None:
        preset = PRESETS[self.preset]
        for f in dataclasses.fields(IrlDoSettings):
            if f.name not in _SCENARIO_SET and getattr(self, f.name) is None:
                object.__setattr__(self, f.name, getattr(preset, f.name))
        self.settings(preset.torque_limit)  # IrlDoSettings checks the ranges

    def settings(self, torque_limit: float) -> IrlDoSettings:
        return IrlDoSettings(torque_limit=torque_limit, **{f.name: getattr(self, f.name)
                                                           for f in dataclasses.fields(IrlDoSettings)
                                                           if f.name not in _SCENARIO_SET})

    section = dataclasses.make_dataclass("IrlDoSection", specs, frozen=True,
                                         namespace={"__post_init__": __post_init__, "settings": settings})
    section.__module__ = __name__
    section.__doc__ = ("The IRL+DO controller (controllers.irl_do) with its settings.\n\n"
                       "    Attributes\n    ----------\n"
                       "    preset : base settings: ``completed`` (the consistent, singularity-free forms, the default),\n"
                       "        ``paper`` (everything as printed where computable: L = 0, plain inverse, (31), (33)),\n"
                       "        ``learning`` (the online-learning study configuration); other keys override it.\n"
                       "    initial_weights : .npz file of W1, W2 (``save_weights`` of an earlier run) to start from;\n"
                       "        with ``learning: false`` they stay frozen.\n"
                       "    save_weights : .npz path to write the final weights to (``_<plant>`` is added to its stem).\n"
                       + IrlDoSettings.__doc__.split("----------\n", 1)[1])
    return section


IrlDoSection = _irl_do_section()


def _irl_do(model: NominalModel, params: Any, torque_limit: float) -> Controller:
    settings = params.settings(torque_limit)
    if params.initial_weights is None:
        return IrlDoController(model, settings)
    if not Path(params.initial_weights).is_file():
        raise ValueError(f"initial_weights = {params.initial_weights!r}: no such file (expected an .npz "
                         "written by save_weights)")
    weights = load_weights(params.initial_weights, paper_basis().labels)
    return IrlDoController(model, settings, weights.critic, weights.actor)


def _reference(model: NominalModel, params: Any, torque_limit: float) -> Controller:
    return reference_controller(model, params.settings(torque_limit))


_KANAYAMA = _kanayama_entry()
CONTROLLER = Catalog({"irl_do": IrlDoSection, "reference": IrlDoSection, "kanayama": _KANAYAMA[0]},
                     default="irl_do")
CONTROLLER_FACTORIES: dict[str, Callable[[NominalModel, Any, float], Controller]] = {
    "irl_do": _irl_do, "reference": _reference, "kanayama": _KANAYAMA[1],
}


def cross_check(scenario: Any) -> Problems:
    """Problems that involve more than one section (each as a (field path, message) pair)."""
    problems: Problems = []
    if scenario.slip.type == "replay" and "mujoco" not in scenario.plants:
        problems.append(("slip.type", "replay needs the MuJoCo run (expected plants to include mujoco)"))
    if scenario.slip.type != "none" and "analytic" not in scenario.plants:
        problems.append(("slip.type", f"{scenario.slip.type} slip drives the analytic plant only "
                                      "(expected plants to include analytic, or slip: none)"))
    return problems
