"""Robustness maps of a sweep's results table, written as ``DIR/maps/*.csv`` and ``DIR/maps/index.json``
(format: ``/work/brief/maps.md``), and the sweep's expectations checked on them.

- grid: a metric (median, min, max over the cells sharing x, y and the group) or the status
  (fraction completed and the counts) over two axes.
- threshold: per group (plant and ``group_by``), the x value at which each replicate (each
  combination of the remaining axes, e.g. each seed) first fails, scanning x in the order the
  sweep lists it (benign to harsh).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from wmr_mj.outputs.atomic import write_text
from wmr_mj.outputs.results_table import csv_text, text
from wmr_mj.sweep.sweep import GridMap, Sweep, ThresholdExpectation, ThresholdMap

_STATUSES = ("completed", "diverged", "failed", "error")


@dataclass(frozen=True)
class ExpectationCheck:
    """One row of the sweep's expectation check."""

    expectation: str
    group: str
    bound: str
    measured: str
    passed: bool


def _ordered(rows: Sequence[dict], column: str) -> list[Any]:
    """The distinct values of ``column`` in the order they first appear (the sweep's order)."""
    seen: dict[str, Any] = {}
    for row in rows:
        seen.setdefault(text(row.get(column)), row.get(column))
    return list(seen.values())


def _groups(rows: Sequence[dict], columns: Sequence[str]) -> dict[tuple[str, ...], list[dict]]:
    groups: dict[tuple[str, ...], list[dict]] = {}
    for row in rows:
        groups.setdefault(tuple(text(row.get(c)) for c in columns), []).append(row)
    return groups


def grid(rows: Sequence[dict], spec: GridMap) -> list[dict[str, Any]]:
    """The rows of a grid map."""
    out = []
    for group_rows in _groups(rows, spec.group_by).values():
        by_cell = _groups(group_rows, (spec.x, spec.y))
        for x in _ordered(group_rows, spec.x):
            for y in _ordered(group_rows, spec.y):
                cells = by_cell.get((text(x), text(y)))
                if not cells:
                    continue
                entry = {c: cells[0].get(c) for c in spec.group_by}
                entry.update({spec.x: x, spec.y: y, "count": len(cells)})
                if spec.metric == "status":
                    counts = {s: sum(r["status"] == s for r in cells) for s in _STATUSES}
                    entry.update(value=counts["completed"] / len(cells), min=None, max=None, **counts)
                else:
                    values = [r.get(spec.metric) for r in cells]
                    finite = np.array([v for v in values if isinstance(v, float) and math.isfinite(v)])
                    entry.update(value=float(np.median(finite)) if finite.size else None,
                                 min=float(finite.min()) if finite.size else None,
                                 max=float(finite.max()) if finite.size else None, finite=int(finite.size))
                out.append(entry)
    return out


def threshold(rows: Sequence[dict], spec: ThresholdMap, axis_columns: Sequence[str]) -> list[dict[str, Any]]:
    """The rows of a threshold map."""
    replicate_columns = [c for c in axis_columns if c not in (spec.x, *spec.group_by, *spec.aligned)]
    out = []
    for group_rows in _groups(rows, spec.group_by).values():
        firsts: list[float | None] = []
        for replicate in _groups(group_rows, replicate_columns).values():
            scanned = {text(r[spec.x]): r for r in replicate}
            first = next((x for x in _ordered(replicate, spec.x) if spec.failure.failed(scanned[text(x)])), None)
            firsts.append(first)
        failed = np.array([f for f in firsts if f is not None], dtype=float)
        entry = {c: group_rows[0].get(c) for c in spec.group_by}
        entry.update(count=len(firsts),
                     first_failure_median=float(np.median(failed)) if failed.size else None,
                     first_failure_min=float(failed.min()) if failed.size else None,
                     first_failure_max=float(failed.max()) if failed.size else None,
                     never_failed=len(firsts) - int(failed.size))
        out.append(entry)
    return out


def _file(spec: GridMap | ThresholdMap) -> str:
    if isinstance(spec, GridMap):
        return f"grid__{spec.metric}__{spec.x}__{spec.y}.csv"
    return f"threshold__{spec.x}.csv"


def write_maps(folder: Path, sweep: Sweep, rows: Sequence[dict]) -> list[Path]:
    """Write every map of ``sweep`` and ``index.json`` into ``folder``; return the paths written."""
    if not sweep.maps:
        return []
    index: list[dict[str, Any]] = []
    written = []
    for spec in sweep.maps:
        name = _file(spec)
        if isinstance(spec, GridMap):
            extra = list(_STATUSES) if spec.metric == "status" else ["finite"]
            header = [*spec.group_by, spec.x, spec.y, "count", "value", "min", "max", *extra]
            body = grid(rows, spec)
            index.append({"file": name, "kind": "grid", "metric": spec.metric, "x": spec.x, "y": spec.y,
                          "group_by": list(spec.group_by), "log_x": spec.log_x, "log_y": spec.log_y})
        else:
            header = [*spec.group_by, "count", "first_failure_median", "first_failure_min", "first_failure_max",
                      "never_failed"]
            body = threshold(rows, spec, sweep.columns)
            index.append({"file": name, "kind": "threshold", "x": spec.x, "failure": spec.failure.text(),
                          "group_by": list(spec.group_by), "log_x": spec.log_x,
                          "x_order": [_plain(v) for v in _ordered(rows, spec.x)]})
        written.append(write_text(folder / name, csv_text(header, body)))
    text_index = json.dumps({"sweep": sweep.name, "maps": index}, indent=1, allow_nan=False) + "\n"
    written.append(write_text(folder / "index.json", text_index))
    return written


def _plain(value: Any) -> Any:
    return value if isinstance(value, (int, float, str, bool)) or value is None else text(value)


def check_expectations(sweep: Sweep, rows: Sequence[dict]) -> list[ExpectationCheck]:
    """Each expectation of ``sweep`` against its threshold map: one check per matching group."""
    maps = {m.x: m for m in sweep.maps if isinstance(m, ThresholdMap)}
    checks = []
    for number, expectation in enumerate(sweep.expect):
        spec = maps[expectation.x]
        label = f"expect[{number}] {expectation.x}"
        matching = [row for row in threshold(rows, spec, sweep.columns)
                    if all(text(row.get(k)) == text(v) for k, v in expectation.where.items())]
        if not matching:
            where = ", ".join(f"{k}={text(v)}" for k, v in expectation.where.items())
            checks.append(ExpectationCheck(label, where or "-", expectation.text(), "no such group in the results", False))
        for row in matching:
            group = ", ".join(f"{c}={text(row.get(c))}" for c in spec.group_by)
            checks.append(_check(label, group, expectation, row))
    return checks


def _check(label: str, group: str, expectation: ThresholdExpectation, row: dict[str, Any]) -> ExpectationCheck:
    count, never = row["count"], row["never_failed"]
    if expectation.never_fails:
        measured = f"{count - never} of {count} failed" + (f" (first at {row['first_failure_min']:g})" if never < count else "")
        return ExpectationCheck(label, group, expectation.text(), measured, never == count)
    low, high = expectation.first_failure
    if never == count:
        return ExpectationCheck(label, group, expectation.text(), f"never failed ({count} replicates)", False)
    lo, hi, median = row["first_failure_min"], row["first_failure_max"], row["first_failure_median"]
    measured = f"median {median:g}, [{lo:g}, {hi:g}] over {count}" + (f", {never} never failed" if never else "")
    return ExpectationCheck(label, group, expectation.text(), measured, never == 0 and low <= lo and hi <= high)
