"""The wmr-mj command end to end: outputs, exit codes, bound checks, reproducibility."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wmr_mj import cli
from wmr_mj.outputs.recording.reader import read_series

SHORT = str(Path(__file__).parent / "scenarios" / "short_line.yaml")
# Too little torque to follow a fast reference: the tracking error runs away at ~0.23 s.
RUNAWAY = ["--set", "torque_limit=0.3", "--set", "trajectory.speed=2.0", "--set", "limits.max_position_error=0.5"]


def run(*args: str) -> int:
    return cli.main(list(args))


def test_run_writes_a_recording_whose_errors_give_the_summary_metrics(tmp_path, capsys):
    rrd, summary = tmp_path / "out.rrd", tmp_path / "out.json"
    # at the full rate (the default recording is decimated: tests/test_recording.py)
    assert run("run", SHORT, "--out", str(rrd), "--summary", str(summary), "--set", "recording.series_rate=1000") == 0
    assert f"rerun {rrd}" in capsys.readouterr().out
    report = json.loads(summary.read_text())
    metrics = report["runs"]["analytic"]["metrics"]
    assert report["scenario"]["name"] == "short_line"
    assert report["scenario"]["controller"]["type"] == "kanayama"
    assert report["provenance"]["packages"]["mujoco"]
    times, error = read_series(rrd, "/analytic/tracking/position_error")
    window = times >= report["scenario"]["expect"]["after"] - 1e-9
    assert np.sqrt(np.mean(error[window, 0] ** 2)) == pytest.approx(metrics["rms_error"], rel=1e-12)
    assert np.max(error[window, 0]) == pytest.approx(metrics["max_error"], rel=1e-12)


def test_same_scenario_and_seed_give_identical_summaries(tmp_path):
    texts = []
    for name in ("a", "b"):
        summary = tmp_path / f"{name}.json"
        assert run("run", SHORT, "--no-rrd", "--summary", str(summary), "--set", "disturbance.type=noise") == 0
        texts.append(summary.read_text())
    assert texts[0] == texts[1]
    other = tmp_path / "c.json"
    run("run", SHORT, "--no-rrd", "--summary", str(other), "--set", "disturbance.type=noise", "--set", "seed=1")
    assert json.loads(other.read_text())["runs"] != json.loads(texts[0])["runs"]  # the seed draws the noise


def test_a_diverged_run_exits_3_and_still_writes_its_files(tmp_path):
    rrd, summary = tmp_path / "d.rrd", tmp_path / "d.json"
    assert run("run", SHORT, *RUNAWAY, "--out", str(rrd), "--summary", str(summary)) == cli.EXIT_DIVERGED
    metrics = json.loads(summary.read_text())["runs"]["analytic"]["metrics"]
    assert (metrics["status"], metrics["cause"]) == ("diverged", "position_error")
    assert 0.1 < metrics["end_time"] < 0.4
    assert rrd.stat().st_size > 0
    times, _ = read_series(rrd, "/analytic/tracking/position_error")
    assert times[-1] == pytest.approx(metrics["end_time"])


def test_check_passes_and_a_broken_gain_makes_it_fail(capsys):
    assert run("check", SHORT) == cli.EXIT_OK
    assert "all bounds met" in capsys.readouterr().out
    assert run("check", SHORT, "--set", "controller.k_y=0.01", "--set", "controller.k_theta=0.01") == cli.EXIT_ERROR
    out = capsys.readouterr().out
    assert "FAIL" in out and "rms_error" in out


@pytest.mark.parametrize(
    "expectation, passes",
    [
        ("{cause: position_error, between: [0.1, 0.4]}", True),
        ("{cause: saturation, between: [0.1, 0.4]}", False),  # another cause
        ("{cause: position_error, between: [1.0, 2.0]}", False),  # another time
    ],
)
def test_a_diverges_expectation_checks_cause_and_time(expectation, passes, capsys):
    status = run("check", SHORT, *RUNAWAY, "--set", f"expect.diverges={expectation}", "--set", "expect.after=0")
    assert status == (cli.EXIT_OK if passes else cli.EXIT_ERROR), capsys.readouterr().out


def test_a_run_expected_to_diverge_fails_its_check_when_it_completes():
    status = run("check", SHORT, "--set", "expect.diverges={cause: singular, between: [0, 4]}")
    assert status == cli.EXIT_ERROR


def test_list_names_every_shipped_scenario(capsys):
    from wmr_mj.resources import scenario_dir

    assert run("list") == 0
    lines = capsys.readouterr().out.splitlines()
    shipped = sorted(path.stem for path in scenario_dir().glob("*.yaml"))
    assert [line.split()[0] for line in lines] == shipped
    assert not any("INVALID" in line for line in lines)


@pytest.mark.parametrize("command", [["list"], ["schema"], ["schema", "--ranges"], ["--help"]])
def test_the_quick_commands_load_neither_numpy_scipy_nor_mujoco(command):
    """What keeps them under 0.3 s in a fresh process (benchmarks/cli_startup.py measures the time)."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "wmr_mj.cli", *command],
                          capture_output=True, text=True, cwd=Path(__file__).parents[1], timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip(), proc.stderr
    imported = {line.rsplit("|", 1)[1].strip() for line in proc.stderr.splitlines() if line.startswith("import time:")}
    assert not {name.split(".")[0] for name in imported} & {"numpy", "scipy", "mujoco", "rerun"}


def test_the_shipped_field_reference_is_the_live_schema():
    """``wmr-mj schema`` prints the shipped file when no plug-in is installed: it must be reference_table()."""
    from wmr_mj.scenario.definition import reference_table
    from wmr_mj.scenario.shipped_reference import REFERENCE_FILE

    assert REFERENCE_FILE.read_text() == reference_table() + "\n", \
        ("the schema changed: run python -c 'from wmr_mj.scenario.definition import reference_table; "
         "print(reference_table())' > wmr_mj/scenario/reference.md")


def test_plant_not_in_the_scenario_is_bad_input(capsys):
    assert run("run", SHORT, "--plant", "mujoco", "--no-rrd") == cli.EXIT_BAD_INPUT
    assert "--plant mujoco" in capsys.readouterr().err


def test_weights_saved_by_one_run_reproduce_it_when_loaded_frozen_in_another(tmp_path):
    weights = tmp_path / "lqr.npz"
    common = ["--set", "duration=1.0", "--set", "expect.after=0.5", "--plant", "analytic", "--no-rrd"]
    assert run("run", "paper_curve_lookahead", *common, "--summary", str(tmp_path / "a.json"),
               "--set", f"controller.save_weights={weights}") == 0
    saved = tmp_path / "lqr_analytic.npz"
    assert saved.exists()
    assert run("run", "paper_curve_lookahead", *common, "--summary", str(tmp_path / "b.json"),
               "--set", "controller.type=irl_do", "--set", "controller.learning=false",
               "--set", f"controller.initial_weights={saved}") == 0
    first, second = (json.loads((tmp_path / f"{n}.json").read_text())["runs"]["analytic"]["metrics"] for n in "ab")
    assert first == second


def test_the_resolved_scenario_of_a_summary_runs_again_to_the_same_numbers(tmp_path):
    """Every default filled in, infinities and the noise section included: summary -> file -> same run."""
    first = tmp_path / "first.json"
    assert run("run", SHORT, "--no-rrd", "--summary", str(first), "--set", "disturbance.type=noise",
               "--set", "controller={type: irl_do}", "--set", "duration=1.0", "--set", "expect.after=0.5") == 0
    report = json.loads(first.read_text())
    assert report["scenario"]["controller"]["probe_stop"] == ".inf"
    assert "seed" not in report["scenario"]["disturbance"]
    again = tmp_path / "again.yaml"
    again.write_text(json.dumps(report["scenario"]))
    second = tmp_path / "second.json"
    assert run("run", str(again), "--no-rrd", "--summary", str(second)) == 0
    assert json.loads(second.read_text())["runs"] == report["runs"]
    assert json.loads(second.read_text())["scenario"] == report["scenario"]


def test_outputs_that_cannot_be_written_are_bad_input_before_anything_runs(tmp_path, capsys):
    same = tmp_path / "x.json"
    assert run("run", SHORT, "--out", str(same), "--summary", str(same)) == cli.EXIT_BAD_INPUT
    assert run("run", SHORT, "--summary", str(tmp_path)) == cli.EXIT_BAD_INPUT
    assert run("run", SHORT, "--no-rrd", "--out", str(tmp_path / "r.rrd")) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and "two different files" in err[0] and "is a folder" in err[1] and "--no-rrd" in err[2]
    assert list(tmp_path.iterdir()) == []


def test_a_copied_scenario_file_writes_outputs_named_after_the_file_not_its_name(tmp_path, capsys):
    """A copy keeps ``name: short_line``: its outputs must not overwrite the original's (both in one folder)."""
    copy = tmp_path / "my_study.yaml"
    copy.write_text(Path(SHORT).read_text())
    out = tmp_path / "out"
    assert run("run", SHORT, str(copy), "--out-dir", str(out), "--no-rrd") == 0
    assert sorted(p.name for p in out.iterdir()) == ["my_study.json", "short_line.json"]
    assert json.loads((out / "my_study.json").read_text())["scenario"]["name"] == "short_line"
    assert run("check", str(copy), "--out-dir", str(tmp_path / "checked")) == 0
    assert sorted(p.name for p in (tmp_path / "checked").iterdir()) == ["my_study.json", "my_study.rrd"]


def test_check_table_columns_hold_the_longest_metric_and_name_the_window(capsys):
    assert run("check", SHORT) == 0
    from dataclasses import fields

    from wmr_mj.run.metrics import Metrics

    lines = capsys.readouterr().out.splitlines()
    header = lines[0]
    # room for any metric a bound can check (weight_distance_to_fixed_point overflowed 18 characters)
    assert header.index("over") - header.index("metric") > max(len(f.name) for f in fields(Metrics))
    for row in lines[1:-2]:
        if " wall time " in row:
            continue
        # every cell starts where its header does: no column pushed out of line
        for title in ("plant", "metric", "over", "bound", "measured"):
            start = header.index(title)
            assert row[start - 1] == " " and row[start] != " ", (title, row)
        over = row[header.index("over"):header.index("bound")].strip()
        assert over in ("-", "whole run", "at the end") or over.startswith("["), row


def test_the_summary_names_the_stretch_of_the_run_each_metric_covers(tmp_path):
    summary = tmp_path / "s.json"
    assert run("run", SHORT, "--no-rrd", "--summary", str(summary)) == 0
    run_ = json.loads(summary.read_text())["runs"]["analytic"]
    windows, metrics = run_["windows"], run_["metrics"]
    assert windows["window"] == [metrics["after"], metrics["end_time"]]
    assert set(windows["metrics"]) == set(metrics) - {"status", "cause", "end_time", "after", "estimation"}
    assert windows["metrics"]["rms_error"] == windows["metrics"]["max_error"] == "[after, end]"
    assert windows["metrics"]["max_torque"] == windows["metrics"]["whole_run"] == "whole run"


def test_the_status_panel_of_a_completed_run_says_so_with_its_headline_numbers(tmp_path):
    from rerun.chunk import RrdReader

    rrd, summary = tmp_path / "run.rrd", tmp_path / "run.json"
    assert run("run", SHORT, "--out", str(rrd), "--summary", str(summary)) == 0
    metrics = json.loads(summary.read_text())["runs"]["analytic"]["metrics"]
    (text,) = [c.to_record_batch().column("TextLog:text").to_pylist()[0][0]
               for c in RrdReader(rrd).stream().to_chunks() if c.entity_path == "/analytic/status"]
    assert text == (f"analytic: completed at {metrics['end_time']:.3f} s; P error over "
                    f"[{metrics['after']:g}, {metrics['end_time']:g}] s: RMS {metrics['rms_error'] * 1e3:.3g}, "
                    f"max {metrics['max_error'] * 1e3:.3g} mm")
    assert len(text) <= 80  # whole in a narrow status pane
