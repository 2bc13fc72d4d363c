"""Scenario files: what to run, read with ``yaml.safe_load`` into frozen, fully typed dataclasses.

A scenario names its plants, robot, terrain, disturbance, reference, initial pose, controller and
the bounds its run must meet (``expect``). Sections with a ``type`` key (trajectory, disturbance,
controller, slip) pick an entry of a catalog; the other keys of the section are that entry's
parameters. Every problem found is reported as one line ``FILE: field.path: what (expected ...)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml

from wmr_mj import catalogs
from wmr_mj.schema import Selection
from wmr_mj.params import RobotParams
from wmr_mj.plants.base import DEFAULT_TORQUE_LIMIT
from wmr_mj.resources import scenario_dir
from wmr_mj.runner import DivergenceLimits
from wmr_mj.schema import build, check_fields, to_plain
from wmr_mj.terrain import Terrain


class ScenarioError(Exception):
    """A scenario that cannot be used; ``lines`` holds one message per problem."""

    def __init__(self, lines: list[str]):
        super().__init__("\n".join(lines))
        self.lines = lines
@dataclass(frozen=True)
class Robot:
    """Robot section: Table 1 overrides and the model variant of each place a model is used.

    Attributes
    ----------
    table1 : overrides of Table 1 (``RobotParams`` fields); the MuJoCo model is built from them too.
    analytic_model : eq (4) variant integrated by the analytic plant.
    controller_model : eq (4) variant the controller uses as its nominal model (mismatch studies).
    """

    table1: RobotParams = field(default_factory=RobotParams)
    analytic_model: Literal["derived", "printed"] = "derived"
    controller_model: Literal["derived", "printed"] = "derived"


@dataclass(frozen=True)
class Diverges:
    """The expected failure of a scenario that documents one: cause and the time window it happens in."""

    cause: Literal["singular", "non_finite", "position_error", "saturation"]
    between: tuple[float, float]

    def __post_init__(self) -> None:
        check_fields([("between", 0 <= self.between[0] <= self.between[1],
                       f"got {list(self.between)} (expected [earliest, latest] with 0 <= earliest <= latest)")])


@dataclass(frozen=True)
class Expect:
    """Bounds a run must meet (each None = not checked). Errors are of the tracked point.

    Attributes
    ----------
    after : start of the window over which error and cost bounds apply [s].
    rms_error, max_error : position error bounds over [after, end] [m].
    max_torque : bound on the largest |applied torque| over the whole run [N m].
    cost : bound on the accumulated cost of eq (19) over [after, end].
    diverges : the run must diverge with this cause inside this window (and then the other bounds
        are not checked); absent = the run must complete.
    """

    after: float = 0.0
    rms_error: float | None = None
    max_error: float | None = None
    max_torque: float | None = None
    cost: float | None = None
    diverges: Diverges | None = None

    def __post_init__(self) -> None:
        check_fields([
            (name, getattr(self, name) is None or getattr(self, name) >= 0,
             f"got {getattr(self, name)} (expected a number >= 0)")
            for name in ("after", "rms_error", "max_error", "max_torque", "cost")
        ])


@dataclass(frozen=True)
class Scenario:
    """One study, fully resolved (every default filled in)."""

    name: str
    description: str = ""
    duration: float = 60.0
    dt: float = 0.001
    control_period: int = 1
    plants: tuple[Literal["mujoco", "analytic"], ...] = ("mujoco", "analytic")
    seed: int = 0
    robot: Robot = field(default_factory=Robot)
    terrain: Terrain = field(default_factory=Terrain)
    torque_limit: float = DEFAULT_TORQUE_LIMIT
    initial_pose: tuple[float, float, float] = (0.75, 1.0, 0.0)
    limits: DivergenceLimits = field(default_factory=DivergenceLimits)
    expect: Expect = field(default_factory=Expect)
    trajectory: Annotated[Selection, catalogs.TRAJECTORY] = field(default_factory=catalogs.TRAJECTORY.default_selection)
    disturbance: Annotated[Selection, catalogs.DISTURBANCE] = field(default_factory=catalogs.DISTURBANCE.default_selection)
    controller: Annotated[Selection, catalogs.CONTROLLER] = field(default_factory=catalogs.CONTROLLER.default_selection)
    slip: Annotated[Selection, catalogs.SLIP] = field(default_factory=catalogs.SLIP.default_selection)

    def __post_init__(self) -> None:
        check_fields([
            ("name", bool(self.name.strip()), "empty (expected a short identifier)"),
            ("duration", self.duration > 0, f"got {self.duration} (expected > 0 s)"),
            ("dt", 0 < self.dt <= 0.01, f"got {self.dt} (expected 0 < dt <= 0.01 s)"),
            ("control_period", self.control_period >= 1, f"got {self.control_period} (expected a whole number >= 1)"),
            ("plants", bool(self.plants) and len(set(self.plants)) == len(self.plants),
             f"got {list(self.plants)} (expected a non-empty list of mujoco, analytic without repeats)"),
            ("torque_limit", self.torque_limit > 0, f"got {self.torque_limit} (expected > 0 N m)"),
            ("expect.after", not self.duration > 0 or self.expect.after < self.duration,
             f"got {self.expect.after} (expected a start time before the duration {self.duration} s)"),
        ])

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data (what a file with every default written out holds)."""
        return to_plain(self)


def parse(data: Any, source: str = "<scenario>") -> Scenario:
    """Validate plain data (as from ``yaml.safe_load``) into a ``Scenario``.

    Raises
    ------
    ScenarioError
        With one line per problem, each ``SOURCE: field.path: message (expected ...)``.
    """
    problems: list[tuple[str, str]] = []
    scenario = build(Scenario, data, "", problems)
    if scenario is not None:
        problems.extend(catalogs.cross_check(scenario))
    if problems:
        seen: set[tuple[str, str]] = set()
        unique = [p for p in problems if not (p in seen or seen.add(p))]
        raise ScenarioError([f"{source}: {path}: {msg}" for path, msg in unique])
    return scenario


def resolve_path(name_or_path: str) -> Path:
    """A scenario file path from a path or the name of a shipped scenario (``paper_curve``)."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.exists():
        return candidate
    return scenario_dir() / f"{name_or_path}.yaml"


def load(name_or_path: str, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read, validate and resolve a scenario file (or shipped scenario name).

    Parameters
    ----------
    name_or_path : a path to a YAML file, or the name of a shipped scenario.
    overrides : dotted field paths to values (as from ``--set a.b=value``), applied before validation.

    Raises
    ------
    ScenarioError
        With one line per problem.
    """
    path = resolve_path(name_or_path)
    source = str(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ScenarioError([f"{source}: (file): cannot read ({err.strerror or err}; expected a readable YAML file)"]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "(file)"
        raise ScenarioError([f"{source}: {where}: not valid YAML ({getattr(err, 'problem', err)})"]) from None
    if overrides:
        if not isinstance(data, dict):
            data = {}
        for dotted, value in overrides.items():
            _set_dotted(data, dotted, value)
    if isinstance(data, dict) and "name" not in data:
        data = {"name": path.stem, **data}
    return parse(data, source)


def _set_dotted(data: dict, dotted: str, value: Any) -> None:
    node = data
    keys = dotted.split(".")
    for key in keys[:-1]:
        child = node.get(key)
        if not isinstance(child, dict):
            child = {}
            node[key] = child
        node = child
    node[keys[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``field.path=value`` of ``--set``; the value is read as a YAML scalar or flow list."""
    if "=" not in text:
        raise ScenarioError([f"--set {text}: expected field.path=value"])
    key, _, raw = text.partition("=")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        raise ScenarioError([f"--set {text}: the value is not valid YAML"]) from None
    if not key or any(not part for part in key.split(".")):
        raise ScenarioError([f"--set {text}: expected a dotted field path before '='"])
    return key, value
