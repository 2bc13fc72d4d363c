"""The tidy table of a sweep: one row per cell and plant, written as ``results.csv`` (and
``results.parquet`` when pyarrow is importable), atomically.

Columns (docs/sweeps.md; the names and the order of the first ones are fixed): every axis column
(mapping-valued axes flattened to ``axis.key``), ``plant``, ``status`` (completed, diverged, failed,
error),
``cause``, ``divergence_time``, every numeric metric of the summary by its summary name, then
``passed`` (the cell scenario's own ``expect`` bounds), ``message`` (an error's, or the exception
of a controller that raised), ``cell`` (its
index in the sweep) and ``key`` (the hash naming ``cells/KEY.json``). Nothing in it depends on the
executor, the order cells finished in, or wall time.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from pathlib import Path
from typing import Any, Sequence

from wmr_mj.outputs.atomic import atomic_path, write_text
from wmr_mj.run.metrics import Metrics, WholeRun
from wmr_mj.checks.schema import INFINITIES
from wmr_mj.run.estimation_metrics import EstimationMetrics

# Sections of Metrics holding figures of their own: a column ``section.figure`` each (empty without one).
_SECTIONS = {"whole_run": WholeRun, "estimation": EstimationMetrics}
METRICS = tuple(name for f in dataclasses.fields(Metrics) if f.name not in ("status", "cause")
                for name in ([f"{f.name}.{g.name}" for g in dataclasses.fields(_SECTIONS[f.name])]
                             if f.name in _SECTIONS else [f.name]))
_TAIL = ("passed", "message", "cell", "key")


def columns(axis_columns: Sequence[str]) -> list[str]:
    """Every column of the table, in order."""
    return [*axis_columns, "plant", "status", "cause", "divergence_time", *METRICS, *_TAIL]


def cell_rows(cell, axis_values: dict[str, Any], summary: dict | None, error: str | None) -> list[dict[str, Any]]:
    """The rows of one cell (``sweep.Cell``): from its summary, or (``error``) a row per plant saying why not.

    ``axis_values`` are the cell's flattened axis columns.
    """
    rows = []
    for plant in cell.plants:
        row: dict[str, Any] = {**axis_values, "plant": plant, "cell": cell.index, "key": cell.key}
        run = (summary or {}).get("runs", {}).get(plant)
        if run is None:
            row.update(status="error", cause="", message=error or "no run of this plant in the cell's summary")
        else:
            measured = run["metrics"]
            row.update(status=measured["status"], cause=measured["cause"], passed=run["passed"], message=run.get("error", ""))
            row.update({name: _number(_metric(measured, name)) for name in METRICS})
            if measured["status"] == "diverged":
                row["divergence_time"] = row["end_time"]
        rows.append(row)
    return rows


def _metric(measured: dict, name: str) -> Any:
    """``measured[name]``, or for ``section.figure`` that figure of the section (None if it has none)."""
    section, _, figure = name.partition(".")
    return (measured.get(section) or {}).get(figure) if figure else measured.get(name)


def _number(value: Any) -> float | None:
    """A summary number back as a float (its JSON writes NaN as null, infinities as '.inf')."""
    if value is None:
        return None
    return INFINITIES[value] if isinstance(value, str) else float(value)


def text(value: Any) -> str:
    """A value as the table writes it: full-precision numbers, true/false, JSON for lists and mappings."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, dict, tuple)):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def csv_text(header: Sequence[str], rows: Sequence[dict[str, Any]]) -> str:
    """``rows`` as CSV text with the columns ``header`` (missing values empty)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([text(row.get(name)) for name in header])
    return buffer.getvalue()


def write(folder: Path, header: list[str], rows: list[dict[str, Any]]) -> list[Path]:
    """Write ``folder/results.csv`` (and ``results.parquet`` with pyarrow); return the paths written."""
    written = [write_text(folder / "results.csv", csv_text(header, rows))]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = pa.table({name: _arrow_column(pa, [row.get(name) for row in rows]) for name in header})
    target = folder / "results.parquet"
    with atomic_path(target) as tmp:
        pq.write_table(table, tmp)
    return [*written, target]


def _arrow_column(pa, values: list[Any]):
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.array(values, pa.bool_())
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.array(values, pa.int64())
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return pa.array([None if v is None else float(v) for v in values], pa.float64())
    return pa.array([None if v is None else text(v) for v in values], pa.string())
