"""Sweep files: a base scenario, fixed overrides and axes over any field path, expanded into checked cells.

A sweep (``sweeps/*.yaml``, read with the scenarios' safe loader, ``wmr_mj.checks.limits.parse_yaml``)
names a ``base`` scenario, ``set`` overrides applied to every cell, and axes: ``product`` (the full
grid), ``zip`` (aligned lists walked together) and ``samples`` (seeded random draws in linear or log
ranges); the three combine as a product. An axis is a scenario field path as ``--set`` takes it, list items
indexed (``terrain.patches[0].friction``); its values may be whole sections
(``controller: [{type: reference}, {type: kanayama}]``). ``maps`` asks for robustness maps of
the results and ``expect`` for checks on them; ``smoke`` replaces any of these blocks for a
reduced run (CI).

Every cell is resolved into a full scenario, validated and built (plants and controller) before
anything runs: a bad cell is bad input. Problems are reported one line each, ``FILE: where: what
(expected ...)``.

Seed axis: where nothing in a cell draws from the seed (reference and Kanayama controllers, a
deterministic disturbance), the seed instead moves the start by ``START_PERTURBATION`` (1e-9 m)
in a direction drawn from it, so that repeated cells measure the spread a chaotic (sliding) run has.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from wmr_mj.outputs.summary import json_safe
from wmr_mj.run.prepare import checked
from wmr_mj.scenario.definition import (Scenario, ScenarioError, parse, read_data, read_mapping, set_field,
                                        split_field_path)

MAX_CELLS = 100_000  # default limit of a sweep's size (``wmr-mj sweep --max-cells``); each cell is built once
START_PERTURBATION = 1e-9  # [m], length of the seed's start displacement on deterministic cells
_PERTURBATION_STREAM = 0x5EED  # SeedSequence spawn key of that draw (independent of other streams)
_KEYS = ("name", "description", "base", "set", "product", "zip", "samples", "maps", "expect", "smoke")
_REPLACEABLE = ("set", "product", "zip", "samples", "maps", "expect")
_RANGE_KEYS = ("start", "stop", "count", "scale")
_SAMPLE_RANGE_KEYS = ("low", "high", "scale")
# Scenario fields that cannot make a plant or the controller fail to build: cells differing only
# in them are built once.
_NOT_BUILT = frozenset({"name", "description", "seed", "initial_pose", "expect", "duration", "limits"})


@dataclass(frozen=True)
class Axis:
    """One swept field.

    Attributes
    ----------
    path : the scenario field path (``terrain.floor_friction``, ``controller``, ``seed``).
    values : its values in the order the file lists them (for samples: drawn, one per draw).
    block : ``product``, ``zip`` or ``samples``.
    """

    path: str
    values: tuple[Any, ...]
    block: str


@dataclass(frozen=True)
class Cell:
    """One scenario of the sweep.

    Attributes
    ----------
    index : position in the sweep's order (product axes first listed slowest, then zip, then samples).
    values : axis path -> the value this cell takes.
    scenario : the resolved scenario as JSON-safe plain data (what the worker runs).
    key : hash of ``scenario`` (names its summary file; unchanged key = nothing to rerun).
    plants : the scenario's plants.
    """

    index: int
    values: dict[str, Any]
    scenario: dict[str, Any]
    key: str
    plants: tuple[str, ...]


@dataclass(frozen=True)
class Failure:
    """When a cell counts as failed: it did not complete, or a metric is above its bound.

    Attributes
    ----------
    above : metric name -> the bound it must not exceed.
    """

    above: dict[str, float] = field(default_factory=dict)

    def text(self) -> str:
        """As written in ``maps/index.json``: ``status != completed or rms_error > 0.05``."""
        return " or ".join(["status != completed", *(f"{m} > {b:g}" for m, b in self.above.items())])

    def failed(self, row: dict[str, Any]) -> bool:
        """Whether a results row (one cell and plant) fails."""
        if row["status"] != "completed":
            return True
        return any(not (isinstance(row.get(m), (int, float)) and row[m] <= bound) for m, bound in self.above.items())


@dataclass(frozen=True)
class GridMap:
    """A metric (or ``status``) over two axes, the other axes pooled (median, min, max)."""

    metric: str
    x: str
    y: str
    group_by: tuple[str, ...]
    log_x: bool = False
    log_y: bool = False


@dataclass(frozen=True)
class ThresholdMap:
    """Per group, the value of axis ``x`` at which each replicate first fails (scanning x as listed).

    ``aligned`` are the columns that move with x (the other axes of its zip block): not replicates.
    """

    x: str
    failure: Failure
    group_by: tuple[str, ...]
    log_x: bool = False
    aligned: tuple[str, ...] = ()


@dataclass(frozen=True)
class ThresholdExpectation:
    """A check on a threshold map: in the groups matching ``where``, every replicate first fails in
    ``first_failure`` = [low, high], or (``never_fails``) none fails."""

    x: str
    where: dict[str, Any]
    first_failure: tuple[float, float] | None
    never_fails: bool

    def text(self) -> str:
        """Human form of the bound."""
        if self.never_fails:
            return "never fails"
        low, high = self.first_failure
        return f"first failure in [{low:g}, {high:g}]"


@dataclass(frozen=True)
class Sweep:
    """A validated sweep with every cell built.

    Attributes
    ----------
    name : names the sweep (default: the file name).
    description : what it studies.
    source : the sweep file.
    axes : the swept fields.
    cells : every cell, in order.
    columns : the axis columns of the results table (mapping-valued axes flattened to ``axis.key``).
    maps, expect : the robustness maps to write and the checks on them.
    """

    name: str
    description: str
    source: str
    axes: tuple[Axis, ...]
    cells: tuple[Cell, ...]
    columns: tuple[str, ...]
    maps: tuple[GridMap | ThresholdMap, ...]
    expect: tuple[ThresholdExpectation, ...]


def scenario_key(scenario: dict[str, Any]) -> str:
    """A stable hash of a resolved scenario (plain data)."""
    text = json.dumps(scenario, sort_keys=True, allow_nan=False, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def draws_from_seed(scenario: Scenario) -> bool:
    """Whether the scenario's seed changes its run: a noise disturbance, or an IRL+DO controller whose
    W(0) is drawn (no ``initial_weights``) or that probes while learning."""
    if "seed" in getattr(scenario.disturbance.params, "__dataclass_fields__", {}):
        return True
    if scenario.controller.type == "irl_do":
        params = scenario.controller.params
        return params.initial_weights is None or (params.learning and params.probe_amplitude > 0)
    return False


def start_perturbation(seed: int) -> tuple[float, float]:
    """(dx, dy) [m]: ``START_PERTURBATION`` long, its direction drawn from ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_PERTURBATION_STREAM,)))
    angle = 2.0 * math.pi * rng.random()
    return START_PERTURBATION * math.cos(angle), START_PERTURBATION * math.sin(angle)


def flatten(path: str, value: Any) -> dict[str, Any]:
    """The results-table columns of one axis value: a mapping becomes ``path.key`` columns (nested
    mappings recursively), anything else one ``path`` column."""
    if not isinstance(value, dict):
        return {path: value}
    columns: dict[str, Any] = {}
    for key, item in value.items():
        columns.update(flatten(f"{path}.{key}", item))
    return columns


class _Reader:
    """Collects problems as (where, message) while reading one sweep file."""

    def __init__(self, source: str):
        self.source = source
        self.problems: list[str] = []

    def add(self, where: str, message: str) -> None:
        self.problems.append(f"{self.source}: {where}: {message}")

    def mapping(self, value: Any, where: str, keys: tuple[str, ...] | None = None) -> dict:
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.add(where, f"got {value!r} (expected a mapping)")
            return {}
        for key in value:
            if not isinstance(key, str) or (keys is not None and key not in keys):
                self.add(f"{where}.{key}" if where else str(key),
                         f"unknown key (expected one of: {', '.join(keys or ())})")
        return value

    def number(self, value: Any, where: str) -> float | None:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.add(where, f"got {value!r} (expected a finite number)")
            return None
        return float(value)


def load_sweep(path: str | Path, smoke: bool = False, overrides: dict[str, Any] | None = None,
               max_cells: int = MAX_CELLS) -> Sweep:
    """Read, validate and expand a sweep file; every cell is resolved, validated and built.

    Parameters
    ----------
    path : the sweep YAML file.
    smoke : use the file's ``smoke`` block (its keys replace the top-level ones).
    overrides : extra fixed overrides (``--set``), applied after the file's ``set``.
    max_cells : the most cells the sweep may have; its size is counted from the axes' lengths and
        draw counts before any value is expanded or drawn.

    Raises
    ------
    ScenarioError
        With one line per problem; nothing has run.
    """
    source = str(path)
    data = read_mapping(Path(path), "a mapping with base, set, product, zip, samples, maps, expect")
    reader = _Reader(source)
    reader.mapping(data, "", _KEYS)
    if smoke:
        if "smoke" not in data:
            raise ScenarioError([f"{source}: smoke: missing (expected a smoke block for --smoke)"])
        replaced = reader.mapping(data["smoke"], "smoke", _REPLACEABLE)
        data = {**data, **replaced}
    name = data.get("name", Path(path).stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\"):
        reader.add("name", f"got {name!r} (expected a name without slashes)")
    description = data.get("description", "")
    if not isinstance(description, str):
        reader.add("description", f"got {description!r} (expected text)")
        description = ""
    base_data, base_path = _base(reader, data.get("base"))
    fixed = dict(reader.mapping(data.get("set"), "set"))
    fixed.update(overrides or {})
    axes = _axes(reader, data, max_cells)
    if base_data is None or reader.problems:
        raise ScenarioError(reader.problems)
    resolved_base = _resolved(reader, base_data, base_path, name, fixed, "set")
    if resolved_base is None:
        raise ScenarioError(reader.problems)
    for axis in axes:
        if not _known_path(resolved_base, axis.path, {a.path for a in axes} | set(fixed)):
            reader.add(f"{axis.block}.{axis.path}", "unknown field path (expected a scenario field, e.g. "
                       "terrain.floor_friction or terrain.patches[0].friction; `wmr-mj schema` lists them)")
    if reader.problems:
        raise ScenarioError(reader.problems)
    cells = _cells(reader, base_data, base_path, name, fixed, axes)
    columns = tuple(dict.fromkeys(c for axis in axes for v in axis.values for c in flatten(axis.path, v)))
    maps = _maps(reader, data.get("maps"), axes, columns)
    expect = _expectations(reader, data.get("expect"), maps, columns)
    if reader.problems:
        raise ScenarioError(reader.problems)
    return Sweep(name, description, source, axes, tuple(cells), columns, maps, expect)


def _base(reader: _Reader, base: Any) -> tuple[dict | None, Path | None]:
    if not isinstance(base, str) or not base:
        reader.add("base", f"got {base!r} (expected a shipped scenario name or a scenario file)"
                   if base is not None else "missing (expected a shipped scenario name or a scenario file)")
        return None, None
    candidate = Path(base)
    if not candidate.is_absolute() and not candidate.exists() and candidate.suffix in (".yaml", ".yml"):
        candidate = Path(reader.source).parent / candidate  # relative to the sweep file
    target = str(candidate) if candidate.exists() else base
    try:
        data, path = read_data(target)
    except ScenarioError as err:
        reader.problems.extend(f"{reader.source}: base: {line}" for line in err.lines)
        return None, None
    return data, path


def _axes(reader: _Reader, data: dict, max_cells: int) -> list[Axis]:
    """The axes of the file, expanded only once their cell count is known to be within ``max_cells``."""
    before = len(reader.problems)
    lazy: list[tuple[str, str, int, Callable[[], tuple]]] = []  # (path, block, length, values)
    for path, spec in reader.mapping(data.get("product"), "product").items():
        values = _values(reader, spec, f"product.{path}")
        if values is not None:
            lazy.append((path, "product", *values))
    zipped = reader.mapping(data.get("zip"), "zip")
    lengths = {}
    for path, spec in zipped.items():
        values = _values(reader, spec, f"zip.{path}")
        if values is not None:
            lazy.append((path, "zip", *values))
            lengths[path] = values[0]
    if len(set(lengths.values())) > 1:
        reader.add("zip", "lists of different lengths " + ", ".join(f"{p}: {n}" for p, n in lengths.items())
                   + " (expected all of one length)")
    if "samples" in data:
        lazy.extend(_samples(reader, data["samples"]))
    if len(reader.problems) > before:
        return []
    product = [length for _, block, length, _ in lazy if block == "product"]
    aligned = {block: next(n for _, b, n, _ in lazy if b == block) for block in ("zip", "samples")
               if any(b == block for _, b, _, _ in lazy)}
    cells = math.prod(product) * math.prod(aligned.values())
    if cells > max_cells:
        counted = [f"product {' x '.join(map(str, product))}"] if product else []
        counted += [f"{block} {length}" for block, length in aligned.items()]
        reader.add("(sweep)", f"{cells} cells ({' x '.join(counted)}), above the limit of {max_cells} (expected "
                   f"fewer values or draws, or --max-cells {cells} to run them all)")
        return []
    axes = [Axis(path, make(), block) for path, block, _, make in lazy]
    seen: set[str] = set()
    for axis in axes:
        try:
            split_field_path(axis.path)
        except ValueError as err:
            reader.add(f"{axis.block}.{axis.path}", str(err))
        if axis.path in seen:
            reader.add(f"{axis.block}.{axis.path}", "swept twice (expected each field in one block only)")
        seen.add(axis.path)
    return axes


def _count(value: Any) -> int | None:
    """A whole number of values or draws (``1e6`` included), else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
        return None
    return int(value)


def _values(reader: _Reader, spec: Any, where: str) -> tuple[int, Callable[[], tuple]] | None:
    """An axis's length and (to be called once the sweep's size is known) its values: a list, or
    ``{start, stop, count, scale}`` (linear or log spaced, ends included, rounded to 4 significant digits)."""
    if isinstance(spec, list):
        if not spec:
            reader.add(where, "has no values (expected a non-empty list, or {start, stop, count, scale})")
            return None
        return len(spec), lambda: tuple(spec)
    if not isinstance(spec, dict):
        reader.add(where, f"got {spec!r} (expected a non-empty list of values, or {{start, stop, count, scale}})")
        return None
    before = len(reader.problems)
    reader.mapping(spec, where, _RANGE_KEYS)
    start, stop = (reader.number(spec.get(k), f"{where}.{k}") for k in ("start", "stop"))
    count, scale = _count(spec.get("count")), spec.get("scale", "linear")
    if count is None or count < 1:
        reader.add(f"{where}.count", f"got {spec.get('count')!r} (expected a whole number >= 1)")
    if scale not in ("linear", "log"):
        reader.add(f"{where}.scale", f"got {scale!r} (expected linear or log)")
    if scale == "log" and None not in (start, stop) and min(start, stop) <= 0:
        reader.add(where, f"start {start:g}, stop {stop:g} (expected both > 0 on a log scale)")
    if len(reader.problems) > before:
        return None
    if count == 1:
        return 1, lambda: (start,)

    def spaced() -> tuple[float, ...]:
        grid = np.geomspace(start, stop, count) if scale == "log" else np.linspace(start, stop, count)
        return (start, *(float(f"{v:.4g}") for v in grid[1:-1]), stop)

    return count, spaced


def _samples(reader: _Reader, spec: Any) -> list[tuple[str, str, int, Callable[[], tuple]]]:
    """(path, "samples", count, values) of each sampled range; the draws are made when values are called."""
    spec = reader.mapping(spec, "samples", ("count", "seed", "ranges"))
    count, seed = _count(spec.get("count")), spec.get("seed", 0)
    if count is None or count < 1:
        reader.add("samples.count", f"got {spec.get('count')!r} (expected a whole number >= 1 of draws)")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        reader.add("samples.seed", f"got {seed!r} (expected a whole number >= 0)")
    ranges = reader.mapping(spec.get("ranges"), "samples.ranges")
    if not ranges:
        reader.add("samples.ranges", "has no ranges (expected field.path: {low, high, scale})")
    bounds = []
    for path, item in ranges.items():
        where = f"samples.ranges.{path}"
        item = reader.mapping(item, where, _SAMPLE_RANGE_KEYS)
        low, high = (reader.number(item.get(k), f"{where}.{k}") for k in ("low", "high"))
        scale = item.get("scale", "linear")
        if scale not in ("linear", "log"):
            reader.add(f"{where}.scale", f"got {scale!r} (expected linear or log)")
        elif None not in (low, high):
            if low > high:
                reader.add(where, f"low {low:g} > high {high:g} (expected low <= high)")
            elif scale == "log" and low <= 0:
                reader.add(f"{where}.low", f"got {low:g} (expected > 0 on a log scale)")
        bounds.append((path, low, high, scale))
    if reader.problems:
        return []
    drawn: list[np.ndarray] = []

    def uniforms() -> np.ndarray:
        # One stream of the sweep's samples seed; draw k takes one uniform per range, in the listed order.
        if not drawn:
            drawn.append(np.random.default_rng(np.random.SeedSequence(seed)).random((count, len(bounds))))
        return drawn[0]

    def values(column: int, low: float, high: float, scale: str) -> tuple[float, ...]:
        u = uniforms()[:, column]
        points = np.exp(np.log(low) + u * (np.log(high) - np.log(low))) if scale == "log" else low + u * (high - low)
        return tuple(float(v) for v in points)

    return [(path, "samples", count, lambda c=column, lo=low, hi=high, sc=scale: values(c, lo, hi, sc))
            for column, (path, low, high, scale) in enumerate(bounds)]


def _known_path(resolved: dict, path: str, swept: set[str]) -> bool:
    """Whether ``path`` names a field of the resolved scenario (a field under a swept or set section,
    or under a null optional section, is checked when its cells are validated)."""
    keys = split_field_path(path)
    node: Any = resolved
    for depth, key in enumerate(keys):
        prefix = _join(keys[:depth])
        if depth and prefix in swept:
            return True
        if node is None:
            return True
        if isinstance(key, int):
            if not (isinstance(node, list) and key < len(node)):
                return False
        elif not (isinstance(node, dict) and key in node):
            return False
        node = node[key]
    return True


def _join(keys: list[str | int]) -> str:
    text = ""
    for key in keys:
        text += f"[{key}]" if isinstance(key, int) else (f".{key}" if text else key)
    return text


def _resolved(reader: _Reader, base: dict, base_path: Path, name: str, fixed: dict, where: str) -> dict | None:
    """The base with ``fixed`` applied, resolved (problems recorded under ``where``)."""
    try:
        scenario = _scenario(base, base_path, name, fixed)
    except ScenarioError as err:
        reader.problems.extend(f"{reader.source}: {where}: {line}" for line in err.lines)
        return None
    return json_safe(scenario.to_dict())


def _scenario(base: dict, base_path: Path, name: str, overrides: dict) -> Scenario:
    data = copy.deepcopy(base)
    problems = []
    # Whole sections first, so that ``controller`` and ``controller.k_x`` may both be set.
    for path in sorted(overrides, key=lambda p: len(split_field_path(p))):
        try:
            set_field(data, path, copy.deepcopy(overrides[path]))
        except ValueError as err:
            problems.append(f"{base_path}: {path}: {err}")
    if problems:
        raise ScenarioError(problems)
    data["name"] = name
    # Relative paths: those of the base file beside it, those the sweep sets against the working directory (as --set).
    return parse(data, str(base_path), base_path.parent, tuple(overrides))


def _cells(reader: _Reader, base: dict, base_path: Path, name: str, fixed: dict, axes: list[Axis]) -> list[Cell]:
    product = [a for a in axes if a.block == "product"]
    zipped = [a for a in axes if a.block == "zip"]
    sampled = [a for a in axes if a.block == "samples"]
    rows = [dict(zip([a.path for a in product], combo)) for combo in itertools.product(*(a.values for a in product))]
    for group in (zipped, sampled):
        if group:
            aligned = [dict(zip([a.path for a in group], combo)) for combo in zip(*(a.values for a in group))]
            rows = [{**row, **extra} for row in rows for extra in aligned]
    cells: list[Cell] = []
    failures: dict[str, list[int]] = {}
    checked_keys: set[str] = set()  # cells that differ only in what no plant or controller is built from
    for index, values in enumerate(rows):
        try:
            scenario = _scenario(base, base_path, name, {**fixed, **values})
            if "seed" in values and not draws_from_seed(scenario):
                dx, dy = start_perturbation(scenario.seed)
                x, y, theta = scenario.initial_pose
                scenario = _scenario(base, base_path, name, {**fixed, **values, "initial_pose": [x + dx, y + dy, theta]})
            plain = json_safe(scenario.to_dict())
            key = scenario_key(plain)
            buildable = scenario_key({k: v for k, v in plain.items() if k not in _NOT_BUILT})
            if buildable not in checked_keys:
                checked(parse(plain, str(base_path)), str(base_path))
                checked_keys.add(buildable)
        except ScenarioError as err:
            for line in err.lines:
                failures.setdefault(line, []).append(index)
            continue
        cells.append(Cell(index, values, plain, key, tuple(scenario.plants)))
    for line, indices in failures.items():
        first = ", ".join(f"{path}={_short(v)}" for path, v in rows[indices[0]].items())
        shown = ", ".join(map(str, indices[:8])) + (", ..." if len(indices) > 8 else "")
        reader.add(f"cell{'s' if len(indices) > 1 else ''} {shown} ({first})", line)
    keys = [c.key for c in cells]
    for key in {k for k in keys if keys.count(k) > 1}:
        same = [c.index for c in cells if c.key == key]
        reader.add(f"cells {', '.join(map(str, same))}", "resolve to the same scenario (expected every cell to differ)")
    return cells


def _short(value: Any) -> str:
    return json.dumps(value, separators=(",", ":")) if isinstance(value, (dict, list)) else str(value)


def _group_by(reader: _Reader, spec: dict, where: str, allowed: set[str], used: set[str]) -> tuple[str, ...]:
    group = spec.get("group_by", [])
    if not isinstance(group, list) or not all(isinstance(g, str) for g in group):
        reader.add(f"{where}.group_by", f"got {group!r} (expected a list of result columns)")
        return ()
    for g in group:
        if g not in allowed or g in used:
            reader.add(f"{where}.group_by", f"{g!r} is not a free axis column (expected some of: "
                       f"{', '.join(sorted(allowed - used))})")
    return tuple(dict.fromkeys(["plant", *group])) if "plant" not in used else tuple(group)


def _maps(reader: _Reader, spec: Any, axes: list[Axis], columns: tuple[str, ...]) -> tuple:
    if spec is None:
        return ()
    if not isinstance(spec, list):
        reader.add("maps", f"got {spec!r} (expected a list of {{kind: grid|threshold, ...}})")
        return ()
    allowed = {*columns, "plant"}
    maps: list = []
    files: dict[str, int] = {}
    from wmr_mj.run.metrics import Metrics
    metrics = {f for f in Metrics.__dataclass_fields__ if f not in ("status", "cause")}
    for i, item in enumerate(spec):
        where = f"maps[{i}]"
        kind = item.get("kind") if isinstance(item, dict) else None
        if kind == "grid":
            item = reader.mapping(item, where, ("kind", "metric", "x", "y", "group_by", "log_x", "log_y"))
        elif kind == "threshold":
            item = reader.mapping(item, where, ("kind", "x", "failure", "group_by", "log_x"))
        else:
            reader.add(f"{where}.kind", f"got {kind!r} (expected grid or threshold)")
            continue
        x = item.get("x")
        if x not in allowed:
            reader.add(f"{where}.x", f"got {x!r} (expected an axis column: {', '.join(sorted(allowed))})")
        logs = {k: item.get(k, False) for k in ("log_x", "log_y") if k in item or kind == "grid"}
        for k, v in logs.items():
            if not isinstance(v, bool):
                reader.add(f"{where}.{k}", f"got {v!r} (expected true or false)")
        if kind == "grid":
            y, metric = item.get("y"), item.get("metric")
            if y not in allowed or y == x:
                reader.add(f"{where}.y", f"got {y!r} (expected another axis column)")
            if metric != "status" and metric not in metrics:
                reader.add(f"{where}.metric", f"got {metric!r} (expected status or one of: {', '.join(sorted(metrics))})")
            group = _group_by(reader, item, where, allowed, {x, y})
            entry = GridMap(metric, x, y, group, logs.get("log_x", False), logs.get("log_y", False))
            file = f"grid__{metric}__{x}__{y}.csv"
        else:
            axis = next((a for a in axes if a.path == x), None)
            if x in allowed and (axis is None or axis.block == "samples"
                                 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in axis.values)):
                reader.add(f"{where}.x", f"{x!r} is not a numeric product or zip axis (expected one: a threshold "
                           "scans its listed values)")
            failure = reader.mapping(item.get("failure"), f"{where}.failure")
            for metric, bound in failure.items():
                if metric not in metrics:
                    reader.add(f"{where}.failure.{metric}", f"unknown metric (expected one of: {', '.join(sorted(metrics))})")
                reader.number(bound, f"{where}.failure.{metric}")
            aligned = tuple(c for a in axes if axis is not None and a.block == "zip" == axis.block and a is not axis
                            for c in dict.fromkeys(k for v in a.values for k in flatten(a.path, v)))
            group = _group_by(reader, item, where, allowed, {x, *aligned})
            entry = ThresholdMap(x, Failure({m: float(b) for m, b in failure.items()
                                             if isinstance(b, (int, float)) and not isinstance(b, bool)}),
                                 group, logs.get("log_x", False), aligned)
            file = f"threshold__{x}.csv"
        if file in files:
            reader.add(where, f"writes the same file as maps[{files[file]}] ({file}; expected one map per file)")
        files[file] = i
        maps.append(entry)
    return tuple(maps)


def _expectations(reader: _Reader, spec: Any, maps: tuple, columns: tuple[str, ...]) -> tuple[ThresholdExpectation, ...]:
    if spec is None:
        return ()
    if not isinstance(spec, list):
        reader.add("expect", f"got {spec!r} (expected a list of {{threshold, where, first_failure | never_fails}})")
        return ()
    thresholds = {m.x: m for m in maps if isinstance(m, ThresholdMap)}
    out = []
    for i, item in enumerate(spec):
        where = f"expect[{i}]"
        item = reader.mapping(item, where, ("threshold", "where", "first_failure", "never_fails"))
        x = item.get("threshold")
        if x not in thresholds:
            reader.add(f"{where}.threshold", f"got {x!r} (expected the x of a threshold map: {', '.join(thresholds) or 'none'})")
            continue
        selector = reader.mapping(item.get("where"), f"{where}.where")
        for key in selector:
            if key not in thresholds[x].group_by:
                reader.add(f"{where}.where.{key}", f"not a group_by column of that map (expected one of: "
                           f"{', '.join(thresholds[x].group_by)})")
        bounds, never = item.get("first_failure"), item.get("never_fails", False)
        if (bounds is None) == (never is not True):
            reader.add(where, "expected exactly one of first_failure: [low, high] and never_fails: true")
            continue
        if bounds is not None:
            if not (isinstance(bounds, list) and len(bounds) == 2):
                reader.add(f"{where}.first_failure", f"got {bounds!r} (expected [low, high])")
                continue
            low, high = (reader.number(b, f"{where}.first_failure") for b in bounds)
            if None in (low, high):
                continue
            if low > high:
                reader.add(f"{where}.first_failure", f"low {low:g} > high {high:g} (expected low <= high)")
            bounds = (low, high)
        out.append(ThresholdExpectation(x, dict(selector), bounds, never is True))
    return tuple(out)
