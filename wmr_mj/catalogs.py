"""The catalogs that scenario sections choose from by their ``type`` key, and checks across sections."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable, Literal

from controllers.interface import Controller
from controllers.kanayama import KanayamaController
from controllers.tracking import NominalModel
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


def _controller_entry(cls: type, name: str) -> tuple[type, Callable[[NominalModel, Any], Controller]]:
    """A controller's settings schema (its constructor's keyword parameters) and its factory."""
    settings = signature_dataclass(cls.__init__, frozenset({"model"}), name)

    def make(model: NominalModel, params: Any) -> Controller:
        return cls(model, **{f.name: getattr(params, f.name) for f in dataclasses.fields(params)})

    return settings, make


_CONTROLLERS = {
    "kanayama": _controller_entry(KanayamaController, "KanayamaSettings"),
}
CONTROLLER = Catalog({name: entry[0] for name, entry in _CONTROLLERS.items()}, default="kanayama")
CONTROLLER_FACTORIES = {name: entry[1] for name, entry in _CONTROLLERS.items()}


def cross_check(scenario: Any) -> Problems:
    """Problems that involve more than one section (each as a (field path, message) pair)."""
    problems: Problems = []
    if scenario.slip.type == "replay" and "mujoco" not in scenario.plants:
        problems.append(("slip.type", "replay needs the MuJoCo run (expected plants to include mujoco)"))
    if scenario.slip.type != "none" and "analytic" not in scenario.plants:
        problems.append(("slip.type", f"{scenario.slip.type} slip drives the analytic plant only "
                                      "(expected plants to include analytic, or slip: none)"))
    return problems
