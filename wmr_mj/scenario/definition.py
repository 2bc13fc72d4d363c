"""Scenario files: what to run, read with PyYAML's safe loader (``limits.parse_yaml``) into frozen, fully typed dataclasses.

A scenario names its plants, robot, terrain, disturbance, reference, initial pose, controller and
the bounds its run must meet (``expect``). Sections with a ``type`` key (trajectory, disturbance,
controller, slip) pick an entry of a catalog; the other keys of the section are that entry's
parameters. Every problem found is reported as one line ``FILE: field.path: what (expected ...)``.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin, get_type_hints

import yaml

from wmr_mj.checks import limits
from wmr_mj.scenario import catalogs
from wmr_mj.scenario.registry import Params
from wmr_mj.checks.schema import Selection
from wmr_mj.params import RobotParams
from wmr_mj.plants.base import DEFAULT_TORQUE_LIMIT
from wmr_mj.resources import scenario_dir
from wmr_mj.scenario.run_sections import MAX_STEPS, DivergenceLimits, RecordingRates, step_count
from wmr_mj.checks.schema import (attribute_docs, build, check_fields, describe, public_fields, resolve_paths,
                                    to_plain)
from wmr_mj.plants.terrain import Terrain
from wmr_mj.plants.payload import Payload
from wmr_mj.sensing.actuation import Actuation
from wmr_mj.sensing.section import Sensing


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


Cause = Literal["singular", "non_finite", "position_error", "saturation"]


@dataclass(frozen=True)
class Diverges:
    """The expected failure of a scenario that documents one: cause and the time window it happens in.

    Attributes
    ----------
    cause : why the run must stop: ``singular`` (the controller's kappa), ``non_finite`` (NaN/inf state
        or torque), ``position_error`` (beyond ``limits.max_position_error``), ``saturation``; or a
        list of them, any of which will do (a sliding robot that is lost may first hit either limit).
    between : [earliest, latest] time of the stop [s].
    """

    cause: Cause | tuple[Cause, ...]
    between: tuple[float, float]

    @property
    def causes(self) -> tuple[str, ...]:
        """The accepted causes."""
        return self.cause if isinstance(self.cause, tuple) else (self.cause,)

    def __post_init__(self) -> None:
        check_fields([("between", 0 <= self.between[0] <= self.between[1],
                       f"got {list(self.between)} (expected [earliest, latest] with 0 <= earliest <= latest)")])


@dataclass(frozen=True)
class Bounds:
    """Bounds a run must meet (each None = not checked). Errors are of the tracked point.

    Attributes
    ----------
    after : start of the window over which error, gap and cost bounds apply [s].
    rms_error : bound on the RMS position error over [after, end] [m].
    max_error : bound on the largest position error over [after, end] [m].
    min_rms_error : the run must NOT track: its RMS error over [after, end] is at least this [m]
        (a documented failure that neither diverges nor tracks).
    max_saturated_fraction : bound on the fraction of steps with a wheel torque at the limit.
    max_torque : bound on the largest |applied torque| over the whole run [N m].
    cost : bound on the accumulated cost of eq (19) over [after, end].
    max_gap_to_mujoco : bound on the largest distance between M of this run and M of the MuJoCo
        run of the same scenario over [after, end] [m] (analytic plant only).
    max_weight_distance : bound on the relative distance of the final actor weights from the LQR
        reference weights (a learning IRL+DO controller).
    max_weight_distance_to_fixed_point : bound on their distance from the batch least-squares fixed
        point of the run's own recorded windows, over the norm of the reference weights.
    diverges : the run must diverge with this cause inside this window (and then the other bounds
        are not checked); absent = the run must complete.
    estimation_rms_error : bound on the RMS distance of the estimated M from the true M over
        [after, end] (runs under ``sensing``) [m].
    max_drift_per_metre : bound on the final estimation error per metre travelled.
    min_drift_per_metre : the estimate must drift at least this much per metre (a documented failure).
    """

    after: float | None = None
    rms_error: float | None = None
    max_error: float | None = None
    min_rms_error: float | None = None
    max_saturated_fraction: float | None = None
    max_torque: float | None = None
    cost: float | None = None
    max_gap_to_mujoco: float | None = None
    max_weight_distance: float | None = None
    max_weight_distance_to_fixed_point: float | None = None
    diverges: Diverges | None = None
    estimation_rms_error: float | None = None
    max_drift_per_metre: float | None = None
    min_drift_per_metre: float | None = None

    def __post_init__(self) -> None:
        check_fields([
            (f.name, getattr(self, f.name) is None or getattr(self, f.name) >= 0,
             f"got {getattr(self, f.name)} (expected a number >= 0)")
            for f in dataclasses.fields(Bounds) if f.name != "diverges"
        ])


@dataclass(frozen=True)
class Expect(Bounds):
    """Bounds every plant's run must meet; ``mujoco`` / ``analytic`` add to or override them for one plant.

    Attributes
    ----------
    after : start of the window over which error, gap and cost bounds apply [s].
    mujoco : bounds for the MuJoCo run: each field given here replaces the shared one (e.g. a slip
        failure that the no-slip analytic plant does not have: ``diverges``).
    analytic : bounds for the analytic run, likewise.
    """

    after: float = 0.0
    mujoco: Bounds | None = None
    analytic: Bounds | None = None

    def for_plant(self, plant: str) -> Bounds:
        """The bounds that apply to ``plant``'s run: the shared ones with the plant's own on top."""
        shared = {f.name: getattr(self, f.name) for f in dataclasses.fields(Bounds)}
        own = getattr(self, plant)
        if own is not None:
            shared.update({f.name: getattr(own, f.name) for f in dataclasses.fields(Bounds)
                           if getattr(own, f.name) is not None})
        return Bounds(**shared)


@dataclass(frozen=True)
class GymReward:
    """Reward of ``wmr_mj.gym.TrackingEnv``: minus the integral over each control step of
    e^T e + torque_weight tau^T tau, e the error of the point ``look_ahead`` ahead of M.

    Attributes
    ----------
    look_ahead : L [m] of the point whose error e = p_T - p_P is rewarded (and watched by the
        divergence limits); 0.3 as the completed IRL+DO controller.
    torque_weight : rho [m^2 / (N m)^2]: weight of the applied wheel torques against the error
        (0.01: 1 N m on one wheel costs as much as 0.1 m of error).
    """

    look_ahead: float = 0.3
    torque_weight: float = 0.01

    def __post_init__(self) -> None:
        check_fields([(name, getattr(self, name) >= 0, f"got {getattr(self, name)} (expected a number >= 0)")
                      for name in ("look_ahead", "torque_weight")])


@dataclass(frozen=True)
class Scenario:
    """One study, fully resolved (every default filled in).

    Attributes
    ----------
    name : identifier (default: the file name without .yaml), shown in the recording and the summary; a
        run names its output files after the scenario file (a shipped name: after the name).
    description : what the scenario studies, first line shown by ``wmr-mj list``.
    duration : simulated time [s].
    dt : physics step of both plants [s] (MuJoCo needs dt <= half the contact time constant, 2 ms).
    control_period : physics steps per controller call (the torque is held in between).
    plants : plants to run, each an independent closed loop with the same controller and seed.
    seed : seed of every random draw (controller probing, noise disturbance).
    torque_limit : symmetric saturation of each wheel torque [N m].
    initial_pose : x, y [m], theta [rad] of M at t = 0 (default: the paper's q(0), section 4.1).
    trajectory : the reference of the target point (eq 38 by default).
    disturbance : the input disturbance (the paper's sinusoid of section 4.1 by default).
    controller : the controller and its settings.
    slip : slip signals of the analytic plant (MuJoCo's slip comes from contact).
    gym : the reward of ``wmr_mj.gym.TrackingEnv`` (unused by ``run`` and ``check``).
    sensing : the robot's sensors and what its controller reads (docs/sensing.md; off: the truth).
    actuation : motor torque lag and command delay between the controller and both plants.
    recording : rates of the time series and 3D frames kept and logged (metrics use every step).
    payload : a mass added on the platform during the run, in both plants (the controller's nominal
        model keeps Table 1).
    """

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
    gym: GymReward = field(default_factory=GymReward)
    sensing: Sensing = field(default_factory=Sensing)
    actuation: Actuation = field(default_factory=Actuation)
    recording: RecordingRates = field(default_factory=RecordingRates)
    payload: Payload = field(default_factory=Payload)
    # The folder relative paths were resolved against (the scenario file's); not a scenario key.
    _folder: str = field(default="", compare=False, repr=False)

    def __post_init__(self) -> None:
        check_fields([
            ("name", re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", self.name) is not None,
             f"got {self.name!r} (expected letters, digits, '_', '-', '.'; it names the recording)"),
            ("seed", self.seed >= 0, f"got {self.seed} (expected a whole number >= 0)"),
            ("duration", self.duration > 0 and _whole_steps(self.duration, self.dt),
             f"got {self.duration} (expected > 0 s, a whole multiple of dt = {self.dt} s, at most "
             f"{MAX_STEPS} steps)"),
            ("dt", 0 < self.dt <= 0.01, f"got {self.dt} (expected 0 < dt <= 0.01 s)"),
            ("control_period", self.control_period >= 1, f"got {self.control_period} (expected a whole number >= 1)"),
            ("plants", bool(self.plants) and len(set(self.plants)) == len(self.plants),
             f"got {list(self.plants)} (expected a non-empty list of mujoco, analytic without repeats)"),
            ("torque_limit", self.torque_limit > 0, f"got {self.torque_limit} (expected > 0 N m)"),
            *((f"expect.{prefix}after", not self.duration > 0 or (bounds.after or 0.0) < self.duration,
               f"got {bounds.after} (expected a start time before the duration {self.duration} s: a shorter "
               f"duration needs expect.{prefix}after set too, e.g. --set expect.{prefix}after={self.duration / 2:g})")
              for prefix, bounds in (("", self.expect), ("mujoco.", self.expect.mujoco),
                                     ("analytic.", self.expect.analytic)) if bounds is not None),
        ])

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data (what a file with every default written out holds)."""
        return to_plain(self)


def _whole_steps(duration: float, dt: float) -> bool:
    try:
        step_count(duration, dt)
    except ValueError:
        return False
    return True


def parse(data: Any, source: str = "<scenario>", folder: Path | None = None,
          command_line: tuple[str, ...] = (), command_line_label: str | None = None) -> Scenario:
    """Validate plain data (as from ``yaml.safe_load``) into a ``Scenario``.

    Relative file paths in it are made absolute against ``folder`` (the scenario file's folder; the
    working directory when None), those set by the dotted keys in ``command_line`` (``--set``)
    against the working directory: a relative path means a file beside where it was written.
    With ``command_line_label`` (``--set``), a problem in a field those keys set is reported as
    theirs, ``--set KEY: ...``, not as the file's.

    Raises
    ------
    ScenarioError
        With one line per problem, each ``SOURCE: field.path: message (expected ...)``.
    """
    problems: list[tuple[str, str]] = limits.range_problems(data) if isinstance(data, dict) else []
    if problems:  # nothing is built from an extreme value; the rest is still checked for its own problems
        removed = [path for path, _ in problems]
        rest: list[tuple[str, str]] = []
        build(Scenario, limits.without(data, removed), "", rest)
        problems += [p for p in rest if not any(p[0].startswith(r.split("[")[0]) for r in removed)]
        scenario = None
    else:
        scenario = build(Scenario, data, "", problems)
    if scenario is not None:
        problems.extend(catalogs.cross_check(scenario))
    if problems:
        seen: set[tuple[str, str]] = set()
        unique = [p for p in problems if not (p in seen or seen.add(p))]
        raise ScenarioError([_problem_line(source, path, msg, command_line if command_line_label else (),
                                           command_line_label) for path, msg in unique])
    here = Path.cwd()
    base = (folder or here).resolve()

    def typed_on_the_command_line(path: str) -> Path | None:
        return here if any(path == key or path.startswith(key + ".") for key in command_line) else None

    resolved = resolve_paths(_shared_with_learning_stage(scenario, data, command_line), base, typed_on_the_command_line)
    return dataclasses.replace(resolved, _folder=str(base))


# Overrides of a run that are not passed on to the scenario it learns its initial weights with: its
# controller and bounds are its own, its seed and plant are the run's.
_NOT_SHARED = frozenset({"controller", "expect", "name", "description", "seed", "plants"})


def _shared_with_learning_stage(scenario: Scenario, data: dict, command_line: tuple[str, ...]) -> Scenario:
    """``scenario`` with the overrides of ``command_line`` (their values as set in ``data``) added to
    ``controller.initial_weights_overrides`` when its weights are learned by another scenario."""
    params = scenario.controller.params
    if getattr(params, "initial_weights_from", None) is None:
        return scenario
    shared = {}
    for key in command_line:
        parts = split_field_path(key)
        if parts[0] in _NOT_SHARED:
            continue
        node: Any = data
        for part in parts:
            node = node[part]
        shared[key] = node
    if not shared:
        return scenario
    merged = Params({**params.initial_weights_overrides.to_plain(), **shared})
    section = dataclasses.replace(scenario.controller, params=dataclasses.replace(params, initial_weights_overrides=merged))
    return dataclasses.replace(scenario, controller=section)


def _problem_line(source: str, path: str, message: str, typed: tuple[str, ...], label: str | None) -> str:
    """``SOURCE: path: message``, or ``LABEL KEY: [path: ]message`` for a field an override KEY set."""
    key = next((k for k in typed if path == k or path.startswith((k + ".", k + "["))), None)
    if key is None:
        return f"{source}: {path}: {message}"
    return f"{label} {key}: {message}" if path == key else f"{label} {key}: {path}: {message}"


def resolve_path(name_or_path: str) -> Path:
    """A scenario file path from a path or the name of a shipped scenario (``paper_curve``)."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.exists():
        return candidate
    return scenario_dir() / f"{name_or_path}.yaml"


SUMMARY_KEYS = frozenset({"scenario", "runs", "provenance"})  # the top-level keys of a summary JSON


def read_data(name_or_path: str) -> tuple[dict[str, Any], Path]:
    """The plain data of a scenario file (or shipped scenario name), before validation, and its path.

    A summary JSON of ``wmr-mj run`` (keys ``scenario``, ``runs``, ``provenance``) stands for its
    ``scenario``: the resolved scenario, which runs to the same numbers.

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not YAML, repeats a key or is not a mapping.
    """
    path = resolve_path(name_or_path)
    if path.parent == scenario_dir() and Path(name_or_path).suffix == "" and not path.exists():
        raise ScenarioError([f"{name_or_path}: (file): neither a file nor a shipped scenario (expected a path to a "
                             "YAML file or one of the names that `wmr-mj list` prints)"])
    data = read_mapping(path, "a mapping of scenario fields")
    if SUMMARY_KEYS <= set(data) and isinstance(data["scenario"], dict):
        return dict(data["scenario"]), path  # a run's summary: its resolved scenario runs again
    return data, path


def read_mapping(path: Path, expected: str) -> dict[str, Any]:
    """A YAML file that must hold a mapping (``expected`` says of what), read with ``limits.parse_yaml``
    (``yaml.SafeLoader``, as ``yaml.safe_load``, plus YAML 1.2 floats and the structure and repeated-key checks).

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not UTF-8 YAML, repeats a key or is not a mapping.
    """
    source = str(path)
    try:
        data, repeated = limits.parse_yaml(limits.read_text(path))
    except limits.InputError as err:
        raise ScenarioError([f"{source}: {err}"]) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "(file)"
        raise ScenarioError([f"{source}: {where}: not valid YAML ({getattr(err, 'problem', err)})"]) from None
    if repeated:
        raise ScenarioError([f"{source}: line {line}: {key}: given twice (expected each key once; YAML would keep "
                             "the last silently)" for line, key in repeated])
    if not isinstance(data, dict):
        kind = "an empty file" if data is None else f"a {type(data).__name__}"
        raise ScenarioError([f"{source}: (top level): got {kind} (expected {expected})"])
    return data


def load(name_or_path: str, overrides: dict[str, Any] | None = None, overrides_label: str = "--set") -> Scenario:
    """Read, validate and resolve a scenario file (or shipped scenario name).

    Parameters
    ----------
    name_or_path : a path to a YAML file, or the name of a shipped scenario.
    overrides : field paths to values (as from ``--set a.b=value``; list items indexed,
        ``terrain.patches[0].friction``), applied before validation.
    overrides_label : how a problem in an override names its source (``--set terrain.friction: ...``).

    Raises
    ------
    ScenarioError
        With one line per problem.
    """
    data, path = read_data(name_or_path)
    problems = []
    for dotted, value in (overrides or {}).items():
        try:
            set_field(data, dotted, value)
        except ValueError as err:
            problems.append(f"{overrides_label} {dotted}: {err}")
    if problems:
        raise ScenarioError(problems)
    if "name" not in data:
        data = {"name": path.stem, **data}
    return parse(data, str(path), path.parent, tuple(overrides or ()), overrides_label)


_PATH_PART = re.compile(r"([^.\[\]]+)((?:\[\d+\])*)")


def split_field_path(dotted: str) -> list[str | int]:
    """``terrain.patches[0].friction`` -> ``["terrain", "patches", 0, "friction"]``; ValueError if malformed."""
    keys: list[str | int] = []
    for part in dotted.split("."):
        match = _PATH_PART.fullmatch(part)
        if match is None:
            raise ValueError("not a field path (expected names joined by '.', list items as name[index])")
        keys.append(match.group(1))
        keys.extend(int(index) for index in re.findall(r"\d+", match.group(2)))
    return keys


def set_field(data: dict, dotted: str, value: Any) -> None:
    """Set field path ``dotted`` of plain scenario data to ``value`` (missing mappings are created).

    Raises
    ------
    ValueError
        If the path is malformed, or indexes a list item that ``data`` does not have.
    """
    keys = split_field_path(dotted)
    node: Any = data
    for depth, key in enumerate(keys[:-1]):
        following = keys[depth + 1]
        if isinstance(key, int):
            if not (isinstance(node, list) and key < len(node)):
                raise ValueError(f"no item [{key}] here (expected an index below the {len(node) if isinstance(node, list) else 0} items given)")
            child = node[key]
        else:
            child = node.get(key)
            if child is None or (not isinstance(child, (dict, list))):
                child = [] if isinstance(following, int) else {}
                node[key] = child
        if isinstance(following, int) and not isinstance(child, list):
            raise ValueError(f"{key} is not a list (expected an index only on a list field)")
        node = child
    last = keys[-1]
    if isinstance(last, int):
        if not last < len(node):
            raise ValueError(f"no item [{last}] here (expected an index below the {len(node)} items given)")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise ValueError("sets a key inside a list item that is not a mapping (expected a mapping there)")
        node[last] = value


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``field.path=value`` of ``--set``; the value is read as a YAML scalar or flow list."""
    if "=" not in text:
        raise ScenarioError([f"--set {text}: expected field.path=value"])
    key, _, raw = text.partition("=")
    try:
        value, _ = limits.parse_yaml(raw)
    except limits.InputError as err:
        raise ScenarioError([f"--set {text[:80]}: {err.message}"]) from None
    except yaml.YAMLError:
        raise ScenarioError([f"--set {text[:80]}: the value is not valid YAML"]) from None
    try:
        keys = split_field_path(key)
    except ValueError:
        keys = None
    if keys is None or len(keys) > limits.MAX_DEPTH:
        raise ScenarioError([f"--set {text[:80]}: expected a dotted field path before '='"])
    return key, value


def reference_table() -> str:
    """Markdown table of every scenario field: path, what it expects, default, meaning (the README's reference)."""
    rows = ["| field | expects | default | meaning |", "|---|---|---|---|"]

    def fmt(value: Any) -> str:
        if value is dataclasses.MISSING:
            return "required"
        if value == "preset":
            return "from `preset`"
        text = yaml.safe_dump(to_plain(value), default_flow_style=True, width=1000).strip()
        return "`" + text.removesuffix("...").strip() + "`"

    def row(path: str, hint: Any, default: Any, meaning: str) -> None:
        rows.append(f"| `{path}` | {describe(hint)} | {fmt(default)} | {meaning.replace('|', '&#124;')} |")

    def walk(cls: type, prefix: str) -> None:
        hints = get_type_hints(cls, include_extras=True)
        docs = attribute_docs(cls)
        for f in public_fields(cls):
            path, hint, default = f"{prefix}{f.name}", hints[f.name], _default(f)
            if get_origin(hint) is Annotated:
                catalog = hint.__metadata__[0]
                choices = ", ".join(f"`{k}`" for k in catalog.entries)
                rows.append(f"| `{path}.type` | one of {choices} | `{catalog.default}` | {docs.get(f.name, '')} |")
                if catalog.common is not None:
                    walk(catalog.common, f"{path}.")
                for kind in catalog.entries:
                    try:
                        entry = catalog.entries[kind]
                    except ValueError as err:  # an installed plug-in that cannot be loaded
                        rows.append(f"| `{path}` (`{kind}`) | - | - | cannot be loaded: {err} |")
                        continue
                    entry_docs, entry_hints = attribute_docs(entry), get_type_hints(entry)
                    for g in public_fields(entry):
                        if g.name in catalog.fixed:
                            continue
                        default = _default(g)
                        meaning = entry_docs.get(g.name, "")
                        if default is None and kind in ("irl_do", "reference") and g.name in catalogs.PRESET_FIELDS:
                            default, meaning = "preset", f"{meaning} Absent: the preset's value."
                        row(f"{path}.{g.name}", entry_hints[g.name], default, f"(`{kind}`) {meaning}".strip())
                        if dataclasses.is_dataclass(entry_hints[g.name]):
                            walk(entry_hints[g.name], f"{path}.{g.name}.")
                continue
            if dataclasses.is_dataclass(hint) and default is not dataclasses.MISSING:
                walk(hint, f"{path}.")
                continue
            row(path, hint, default, docs.get(f.name, ""))
            inner = [a for a in (*get_args(hint), *(get_args(a) for a in get_args(hint))) if dataclasses.is_dataclass(a)]
            for section in inner:
                walk(section, f"{path}[]." if get_origin(hint) is tuple else f"{path}.")

    walk(Scenario, "")
    return "\n".join(rows)


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING
