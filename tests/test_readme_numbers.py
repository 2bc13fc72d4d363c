"""The README's table of findings holds what the shipped scenarios measure today (slow: runs each one).

Every RMS and max error in the table's last two columns is the summary's (over the evaluation
window [after, end], MuJoCo / analytic) rounded to the decimals printed: one rounding rule, so
0.6088 mm reads 0.61, never 0.60. A "-" is a run that did not complete. When a change moves a
number (the contact model, a controller), this test says which cell to update.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import pytest

from wmr_mj.run.experiment import run_scenario
from wmr_mj.scenario.definition import load

README = Path(__file__).resolve().parents[1] / "README.md"
_VALUE = re.compile(r"(-|\d+(?:\.\d+)?)(?:\s*(mm|m)\b)?")
_UNITS = {"mm": 1e3, "m": 1.0}


def table_rows() -> list[tuple[list[str], str, str]]:
    """(scenario names, RMS cell, max cell) of each table row that names shipped scenarios."""
    text = README.read_text()
    table = text[text.index("| scenario | controller | outcome | RMS error | max error |"):]
    rows = []
    for line in table.splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        names = re.findall(r"`([a-z0-9_]+)`", cells[0])
        if names:
            rows.append((names, cells[3], cells[4]))
    return rows


def parse_cell(cell: str) -> list[tuple[str, str | None]]:
    """The printed values of a cell in order, each with its unit (a unit written once at the end
    applies to the values before it that have none); a trailing note in parentheses is left out."""
    cell = re.sub(r"\s*\([^)]*\)\s*$", "", cell)
    values = [(number, unit or None) for number, unit in _VALUE.findall(cell)]
    last_unit = next((unit for _, unit in reversed(values) if unit), None)
    return [(number, unit or last_unit) for number, unit in values]


@functools.cache
def measured(name: str) -> dict[str, object]:
    outcome = run_scenario(load(name))
    return {plant: metrics for plant, metrics in outcome.metrics.items()}


def expected_cells(names: list[str], cell: str) -> list[tuple[str, str, str | None, str]]:
    """(scenario, plant, unit, printed) for each value of a cell: one scenario's plants "MuJoCo /
    analytic", or several scenarios' MuJoCo values "a, b"."""
    values = parse_cell(cell)
    if len(names) > 1:
        assert len(values) == len(names), f"{names}: {cell!r}"
        return [(name, "mujoco", unit, number) for name, (number, unit) in zip(names, values)]
    plants = ["mujoco", "analytic"][:len(values)]
    return [(names[0], plant, unit, number) for plant, (number, unit) in zip(plants, values)]


ROWS = table_rows()


def test_the_table_is_found_and_names_shipped_scenarios():
    from wmr_mj.resources import scenario_dir

    shipped = {path.stem for path in scenario_dir().glob("*.yaml")}
    assert len(ROWS) >= 10
    assert all(name in shipped for names, _, _ in ROWS for name in names)
    assert parse_cell("0.61 / 0.59 mm") == [("0.61", "mm"), ("0.59", "mm")]
    assert parse_cell("0.97 m / 14.3 mm") == [("0.97", "m"), ("14.3", "mm")]
    assert parse_cell("1.09 / 1.37 mm (10-20 s)") == [("1.09", "mm"), ("1.37", "mm")]
    assert parse_cell("- / 0.59 mm") == [("-", "mm"), ("0.59", "mm")]


@pytest.mark.slow
@pytest.mark.parametrize("names, rms, largest", ROWS, ids=["+".join(row[0]) for row in ROWS])
def test_readme_errors_are_the_runs_rounded_to_the_printed_decimals(names, rms, largest):
    wrong = []
    for metric, cell in (("rms_error", rms), ("max_error", largest)):
        for name, plant, unit, printed in expected_cells(names, cell):
            metrics = measured(name)[plant]
            value = getattr(metrics, metric)
            if printed == "-":
                if metrics.status == "completed" and math.isfinite(value):
                    wrong.append(f"{name} {plant} {metric}: README '-', measured {value:.6g} m ({metrics.status})")
                continue
            decimals = len(printed.split(".")[1]) if "." in printed else 0
            shown = f"{value * _UNITS[unit]:.{decimals}f}" if math.isfinite(value) else "nan"
            if shown != printed or metrics.status != "completed":
                wrong.append(f"{name} {plant} {metric}: README {printed} {unit}, measured {shown} {unit} "
                             f"({value:.6g} m, {metrics.status})")
    assert not wrong, "README table cells to update:\n" + "\n".join(wrong)
