"""Sweep files: expansion into cells, validation (one line per problem, exit 2, nothing runs), the
results table, maps and expectations, and resuming."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from wmr_mj.cli import main
from wmr_mj.sweep import maps
from wmr_mj.outputs.results_table import cell_rows
from wmr_mj.sweep.sweep import (START_PERTURBATION, Failure, GridMap, ThresholdMap, load_sweep, start_perturbation)
from wmr_mj.sweep.sweep_job import run_sweep
from wmr_mj.scenario.definition import ScenarioError

ROOT = Path(__file__).resolve().parent.parent


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "wmr_mj.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


SMALL = """
name: small
base: circle
set: {duration: 0.5, plants: [analytic], expect: {after: 0.2}}
product:
  terrain.floor_friction: [1.0, 0.5]
  controller: [{type: reference}, {type: kanayama, k_x: 3.0}]
zip:
  disturbance.bias: [0.0, 1.0, 2.0]
  disturbance.amplitude: [0.0, 0.5, 1.0]
"""


def test_product_times_zip_in_order_with_mapping_axes_flattened(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    assert len(sweep.cells) == 2 * 2 * 3
    assert sweep.columns == ("terrain.floor_friction", "controller.type", "controller.k_x", "disturbance.bias",
                             "disturbance.amplitude")
    first, last = sweep.cells[0], sweep.cells[-1]
    assert first.values == {"terrain.floor_friction": 1.0, "controller": {"type": "reference"},
                            "disturbance.bias": 0.0, "disturbance.amplitude": 0.0}
    assert last.values["terrain.floor_friction"] == 0.5 and last.values["disturbance.bias"] == 2.0
    assert last.scenario["controller"]["k_x"] == 3.0 and last.scenario["disturbance"]["amplitude"] == 1.0
    assert last.scenario["terrain"]["floor_friction"] == 0.5 and last.scenario["duration"] == 0.5
    assert len({c.key for c in sweep.cells}) == len(sweep.cells)


def test_log_range_indexed_items_and_seeded_samples(tmp_path):
    text = """
base: ice_patch
set: {duration: 0.5, plants: [analytic], expect: {}}
product:
  terrain.patches[0].friction: {start: 1.0, stop: 0.01, count: 3, scale: log}
samples:
  count: 5
  seed: 7
  ranges:
    torque_limit: {low: 2.0, high: 8.0, scale: log}
    terrain.floor_friction: {low: 0.1, high: 0.9}
"""
    sweep = load_sweep(write(tmp_path, text))
    assert [a.values for a in sweep.axes][0] == (1.0, 0.1, 0.01)
    assert len(sweep.cells) == 15
    assert [c.scenario["terrain"]["patches"][0]["friction"] for c in sweep.cells[::5]] == [1.0, 0.1, 0.01]
    limits = [c.scenario["torque_limit"] for c in sweep.cells[:5]]
    assert all(2.0 <= v <= 8.0 for v in limits) and len(set(limits)) == 5
    again = load_sweep(write(tmp_path, text.replace("seed: 7", "seed: 8"), "other.yaml"))
    assert limits == [c.scenario["torque_limit"] for c in load_sweep(tmp_path / "s.yaml").cells[:5]]
    assert limits != [c.scenario["torque_limit"] for c in again.cells[:5]]


def test_seed_axis_moves_the_start_of_deterministic_cells_only(tmp_path):
    text = """
base: paper_curve_lookahead
set: {duration: 0.5, plants: [analytic], expect: {}}
product:
  controller: [{type: reference}, {type: irl_do}]
  seed: [0, 1, 2]
"""
    sweep = load_sweep(write(tmp_path, text))
    x0, y0, _ = (0.75, 1.0, 0.0)
    for cell in sweep.cells:
        x, y, _ = cell.scenario["initial_pose"]
        moved = math.hypot(x - x0, y - y0)
        if cell.values["controller"]["type"] == "reference":  # nothing random: the seed moves the start
            assert moved == pytest.approx(START_PERTURBATION, rel=1e-6)
            assert (x - x0, y - y0) == pytest.approx(start_perturbation(cell.values["seed"]), abs=1e-15)
        else:  # irl_do draws W(0) from the seed: the start stays
            assert moved == 0.0
    directions = {tuple(start_perturbation(s)) for s in range(3)}
    assert len(directions) == 3


BAD = {
    "unknown field path": ("product: {terrain.floor_frcition: [1.0]}", "product.terrain.floor_frcition: unknown field path"),
    "axis with no values": ("product: {terrain.floor_friction: []}", "product.terrain.floor_friction: has no values"),
    "low above high": ("samples: {count: 2, ranges: {torque_limit: {low: 5.0, high: 1.0}}}",
                       "samples.ranges.torque_limit: low 5 > high 1"),
    "sample count 0": ("samples: {count: 0, ranges: {torque_limit: {low: 1.0, high: 5.0}}}", "samples.count: got 0"),
    "invalid cell": ("product: {terrain.floor_friction: [1.0, -0.5]}", "terrain.floor_friction:"),
    "zip of two lengths": ("zip: {disturbance.bias: [1.0, 2.0], disturbance.amplitude: [1.0]}", "zip: lists of different"),
    "index beyond the list": ("product: {'terrain.patches[3].friction': [0.1]}", "unknown field path"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_malformed_sweep_is_one_line_exit_2_and_nothing_runs(tmp_path, capsys, case):
    body, expected = BAD[case]
    base = "ice_patch" if "patches" in body else "circle"
    path = write(tmp_path, f"base: {base}\nset: {{duration: 0.5, plants: [analytic], expect: {{}}}}\n{body}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out-dir", str(out), "--workers", "1"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(str(path)) and expected in lines[0], lines
    assert not out.exists()


def test_every_problem_is_reported_at_once(tmp_path):
    path = write(tmp_path, """
base: circle
bogus: 1
product: {terrain.floor_friction: [], seed: {start: 1, stop: 2, count: 0}}
samples: {count: 0, ranges: {torque_limit: {low: 3.0, high: 1.0}}}
""")
    with pytest.raises(ScenarioError) as err:
        load_sweep(path)
    text = "\n".join(err.value.lines)
    assert len(err.value.lines) == 5, text
    for part in ("bogus: unknown key", "has no values", "seed.count: got 0", "samples.count: got 0", "low 3 > high 1"):
        assert part in text


def test_invalid_cells_are_grouped_into_one_line_per_problem(tmp_path):
    path = write(tmp_path, """
base: circle
set: {duration: 0.5, plants: [analytic], expect: {}}
product: {terrain.floor_friction: [-1.0, 1.0], torque_limit: [-2.0, 5.0, -3.0]}
""")
    with pytest.raises(ScenarioError) as err:
        load_sweep(path)
    lines = err.value.lines
    assert any("cells 0, 1, 2 (terrain.floor_friction=-1.0, torque_limit=-2.0)" in l and "floor_friction" in l
               for l in lines), lines
    assert sum("torque_limit: got" in l for l in lines) == 2  # -2 and -3 are different problems


def test_a_threshold_over_a_zip_axis_does_not_take_its_companions_for_replicates(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL + "maps:\n  - {kind: threshold, x: disturbance.bias, group_by: [controller.type]}\n"))
    (spec,) = sweep.maps
    assert spec.aligned == ("disturbance.amplitude",) and spec.group_by == ("plant", "controller.type")
    rows = [{**{k: v for k, v in zip(sweep.columns, (f, t, None, b, a))}, "plant": "analytic",
             "status": "diverged" if b >= 1.0 and f == 0.5 else "completed"}
            for f in (1.0, 0.5) for t in ("reference",) for b, a in ((0.0, 0.0), (1.0, 0.5), (2.0, 1.0))]
    (row,) = maps.threshold(rows, spec, sweep.columns)
    assert (row["count"], row["first_failure_min"], row["never_failed"]) == (2, 1.0, 1)


def test_maps_of_synthetic_rows():
    rows = []
    for controller, fails_at in (("a", 0.3), ("b", None)):
        for seed in (0, 1, 2):
            for friction in (1.0, 0.5, 0.3, 0.1):
                failed = fails_at is not None and friction <= fails_at + (0.2 if seed == 2 else 0.0)
                rows.append({"terrain.floor_friction": friction, "controller.type": controller, "seed": seed,
                             "plant": "mujoco", "status": "diverged" if failed and seed == 0 else "completed",
                             "rms_error": 1.0 if failed else 0.001 * (seed + 1)})
    spec = ThresholdMap("terrain.floor_friction", Failure({"rms_error": 0.05}), ("plant", "controller.type"))
    table = maps.threshold(rows, spec, ("terrain.floor_friction", "controller.type", "seed"))
    assert table == [
        {"plant": "mujoco", "controller.type": "a", "count": 3, "first_failure_median": 0.3,
         "first_failure_min": 0.3, "first_failure_max": 0.5, "never_failed": 0},
        {"plant": "mujoco", "controller.type": "b", "count": 3, "first_failure_median": None,
         "first_failure_min": None, "first_failure_max": None, "never_failed": 3}]
    grid = maps.grid(rows, GridMap("rms_error", "terrain.floor_friction", "controller.type", ("plant",)))
    assert [g["value"] for g in grid if g["controller.type"] == "b"] == [0.002] * 4
    assert grid[0]["min"] == 0.001 and grid[0]["max"] == 0.003 and grid[0]["count"] == 3
    status = maps.grid(rows, GridMap("status", "terrain.floor_friction", "controller.type", ("plant",)))
    low = next(g for g in status if g["controller.type"] == "a" and g["terrain.floor_friction"] == 0.3)
    assert (low["completed"], low["diverged"], low["error"], low["value"]) == (2, 1, 0, 2 / 3)


def frictions(executor) -> list[float]:
    """The floor friction of each cell ``executor`` ran, in order."""
    return [payload["scenario"]["terrain"]["floor_friction"] for payload in executor.payloads]


SWEEP = """
name: tiny
base: circle
set: {duration: 0.3, plants: [analytic, mujoco], expect: {after: 0.1}}
product:
  terrain.floor_friction: [1.0, 0.5, 0.2]
maps:
  - {kind: grid, metric: status, x: terrain.floor_friction, y: plant}
  - {kind: threshold, x: terrain.floor_friction, failure: {rms_error: 1.0}}
expect:
  - {threshold: terrain.floor_friction, where: {plant: analytic}, never_fails: true}
  - {threshold: terrain.floor_friction, where: {plant: mujoco}, first_failure: [0.1, 0.3]}
"""


def test_table_maps_expectations_and_resume(tmp_path, inline_executor):
    path = write(tmp_path, SWEEP)
    out = tmp_path / "out"
    executor = inline_executor(lost=lambda payload: payload["scenario"]["terrain"]["floor_friction"] == 0.5)
    report = run_sweep(load_sweep(path), out, executor, progress=None)
    assert report.ran == 2 and set(report.errors) == {1} and "boom" in report.errors[1]
    with open(out / "results.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["terrain.floor_friction"], r["plant"], r["status"]) for r in rows] == [
        ("1.0", "analytic", "completed"), ("1.0", "mujoco", "completed"),
        ("0.5", "analytic", "error"), ("0.5", "mujoco", "error"),
        ("0.2", "analytic", "completed"), ("0.2", "mujoco", "completed")]
    assert rows[2]["message"] == "RuntimeError: boom" and rows[0]["message"] == ""
    assert list(rows[0])[:8] == ["terrain.floor_friction", "plant", "status", "cause", "divergence_time",
                                 "end_time", "after", "rms_error"]
    summary = json.loads((out / "cells" / f"{rows[0]['key']}.json").read_text())
    assert float(rows[0]["rms_error"]) == summary["runs"]["analytic"]["metrics"]["rms_error"]
    index = json.loads((out / "maps" / "index.json").read_text())
    assert [m["file"] for m in index["maps"]] == ["grid__status__terrain.floor_friction__plant.csv",
                                                  "threshold__terrain.floor_friction.csv"]
    assert index["maps"][1]["failure"] == "status != completed or rms_error > 1"
    # the error counts as a failure at 0.5 on both plants: the second expectation fails, the first too
    assert [c.passed for c in report.checks] == [False, False]
    try:
        import pyarrow.parquet as pq
    except ImportError:  # the parquet twin is written only where pyarrow is importable
        assert not (out / "results.parquet").exists()
    else:
        parquet = pq.read_table(out / "results.parquet")
        assert parquet.column("rms_error").to_pylist()[0] == float(rows[0]["rms_error"])
        assert parquet.column("status").to_pylist() == [r["status"] for r in rows]

    again = inline_executor()
    report = run_sweep(load_sweep(path), out, again, progress=None)
    assert frictions(again) == [0.5] and report.skipped == 2 and report.ran == 1 and not report.errors
    assert not list((out / "cells").glob("*.error.txt"))
    assert [c.passed for c in report.checks] == [True, False]  # mujoco never fails in 0.3 s

    changed = inline_executor()
    run_sweep(load_sweep(write(tmp_path, SWEEP.replace("[1.0, 0.5, 0.2]", "[1.0, 0.5, 0.25]"))), out, changed,
              progress=None)
    assert frictions(changed) == [0.25]


def test_a_cell_that_raises_is_an_error_row_and_exit_1(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    path = write(tmp_path, f"""
base: circle
set: {{duration: 0.2, plants: [analytic], expect: {{}}}}
product:
  controller: [{{type: reference}}, {{type: reference, save_weights: {blocker}/w.npz}}]
""")
    proc = cli("sweep", str(path), "--out-dir", str(tmp_path / "out"), "--workers", "1")
    assert proc.returncode == 1, proc.stderr
    with open(tmp_path / "out" / "results.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["status"] for r in rows] == ["completed", "error"]
    # weights are written with the cell's other outputs (wmr_mj.outputs.summary.scenario_outputs)
    assert rows[1]["message"].startswith("OutputError: "), rows[1]["message"]
    assert "could not be written" in rows[1]["message"]
    assert "cell 1: error:" in proc.stdout


@pytest.mark.parametrize("name", ["friction_robustness", "disturbance_margin", "learning_friction"])
def test_shipped_sweeps_and_their_smoke_blocks_load(name):
    full = load_sweep(ROOT / "sweeps" / f"{name}.yaml")
    smoke = load_sweep(ROOT / "sweeps" / f"{name}.yaml", smoke=True)
    assert len(smoke.cells) < len(full.cells) and full.expect and smoke.expect


def test_recordings_only_when_asked_and_resume_wants_them(tmp_path, inline_executor):
    path = write(tmp_path, SWEEP.replace("[1.0, 0.5, 0.2]", "[1.0]").split("maps:")[0])
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, inline_executor(), progress=None)
    assert not list((out / "cells").glob("*.rrd"))
    again = inline_executor()
    run_sweep(load_sweep(path), out, again, record=True, progress=None)
    (recording,) = (out / "cells").glob("*.rrd")
    assert frictions(again) == [1.0] and recording.stat().st_size > 1000
    assert recording.name == f"{load_sweep(path).cells[0].key}.rrd"


def test_progress_line_on_a_terminal_only():
    import io

    from wmr_mj.sweep.sweep_job import _Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    terminal, pipe = Terminal(), io.StringIO()
    for stream in (terminal, pipe):
        line = _Progress(10, stream)
        line(4, 2, 1, 2, 6)
        line.end()
    assert pipe.getvalue() == ""
    text = terminal.getvalue()
    assert text.startswith("\r4/10 cells done, 1 failed, 2 running, ETA ") and text.endswith(" s   \n")


def test_command_line_overrides_join_the_set_block(tmp_path):
    path = write(tmp_path, SMALL)
    cells = load_sweep(path, overrides={"duration": 0.3, "terrain.wheel_friction": [0.9, 0.8]}).cells
    assert {c.scenario["duration"] for c in cells} == {0.3}
    assert {tuple(c.scenario["terrain"]["wheel_friction"]) for c in cells} == {(0.9, 0.8)}
    assert {c.key for c in cells}.isdisjoint(c.key for c in load_sweep(path).cells)
