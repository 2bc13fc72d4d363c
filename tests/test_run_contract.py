"""The run contract's reference parts: every numeric field has a range, numbers round-trip through a
summary, the memory estimate and budget, and the CLI's wording (check --all, list, hints, outcomes)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wmr_mj import cli
from wmr_mj.outputs.summary import json_safe
from wmr_mj.resources import scenario_dir
from wmr_mj.run import memory
from wmr_mj.checks import limits
from wmr_mj.scenario import catalogs
from wmr_mj.scenario.definition import ScenarioError, load, parse

HERE = Path(__file__).parent
SHORT = str(HERE / "scenarios" / "short_line.yaml")
SHIPPED = sorted(scenario_dir().glob("*.yaml"))


def numeric_paths(data, path: str = "") -> list[str]:
    if isinstance(data, dict):
        return [p for k, v in data.items() for p in numeric_paths(v, f"{path}.{k}" if path else k)]
    if isinstance(data, list):
        return [p for i, v in enumerate(data) for p in numeric_paths(v, f"{path}[{i}]")]
    return [path] if isinstance(data, (int, float)) and not isinstance(data, bool) else []


def every_entry_scenario_dicts():
    """Resolved scenarios covering every catalog entry, with every optional section present."""
    base = {"name": "cover", "terrain": {"patches": [{"x_range": [0, 1], "y_range": [0, 1], "friction": 0.5}],
                                         "slope": {"angle": 0.0}},
            "expect": {"after": 1.0, "rms_error": 1.0, "max_error": 1.0, "min_rms_error": 0.0,
                       "max_saturated_fraction": 0.5, "max_torque": 1.0, "cost": 1.0, "max_gap_to_mujoco": 1.0,
                       "diverges": {"cause": "singular", "between": [0, 1]},
                       "mujoco": {"after": 1.0}, "analytic": {"after": 1.0}}}
    for section, catalog in (("trajectory", catalogs.TRAJECTORY), ("disturbance", catalogs.DISTURBANCE),
                             ("controller", catalogs.CONTROLLER), ("slip", catalogs.SLIP)):
        for kind in catalog.entries:
            data = {**base, section: {"type": kind}}
            if section == "slip" and kind == "replay":
                continue
            try:
                yield parse(data, "cover").to_dict()
            except ScenarioError as err:  # an entry with required fields (e.g. a plug-in's factory)
                assert all("missing" in line for line in err.lines), err.lines


def test_every_numeric_field_has_a_documented_range():
    missing = sorted({limits.range_key(p) for d in every_entry_scenario_dicts() for p in numeric_paths(d)}
                     - set(limits.RANGES))
    assert missing == [], f"add these fields to wmr_mj/checks/limits.py RANGES: {missing}"


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenarios_and_their_defaults_lie_inside_the_ranges(path):
    assert limits.range_problems(load(str(path)).to_dict()) == []


def test_the_documented_range_table_is_the_generated_one():
    text = (HERE.parent / "docs" / "run_contract.md").read_text()
    assert limits.range_table() in text


def test_integers_outside_their_range_print_as_integers():
    assert limits.range_problems({"seed": 2**32, "sensing": {"encoders": {"counts_per_revolution": 2**31 + 1}}}) == [
        ("seed", "got 4294967296 (expected a number in [0, 4294967295])"),
        ("sensing.encoders.counts_per_revolution", "got 2147483649 (expected a number in [1, 2147483648])")]
    assert limits.range_problems({"dt": 0.5}) == [("dt", "got 0.5 (expected a number in [1e-05, 0.01])")]


@pytest.mark.parametrize("text, value", [("5e-05", 5e-05), ("1e+3", 1000.0), ("1.0e9", 1e9), ("-2.5E-7", -2.5e-7),
                                         (".5e3", 500.0), ("1e400", math.inf)])
def test_the_reader_takes_every_float_json_and_python_print(text, value):
    data, _ = limits.parse_yaml(f"x: {text}\n")
    assert isinstance(data["x"], float) and data["x"] == value


def test_plain_ints_strings_and_yaml_floats_read_as_before():
    data, _ = limits.parse_yaml("a: 12\nb: 1_000\nc: 1.5\nd: .inf\ne: abc\nf: 1e3x\ng: '5e-05'\n")
    assert data == {"a": 12, "b": 1000, "c": 1.5, "d": math.inf, "e": "abc", "f": "1e3x", "g": "5e-05"}


DTS = [5e-05, 1e-4, 2.5e-4, 5e-4, 1e-3, 2e-3]
finite = dict(allow_nan=False, allow_infinity=False)


@st.composite
def in_range_scenarios(draw):
    dt = draw(st.sampled_from(DTS))
    steps = draw(st.integers(1, 4000))
    duration = steps * dt
    data = {
        "name": "prop", "dt": dt, "duration": duration, "seed": draw(st.integers(0, 2**32 - 1)),
        "control_period": draw(st.integers(1, 20)),
        "torque_limit": draw(st.floats(1e-3, 1e3, **finite)),
        "initial_pose": draw(st.lists(st.floats(-1e3, 1e3, **finite), min_size=3, max_size=3)),
        "terrain": {"floor_friction": draw(st.floats(0, 10, **finite))},
        "limits": {"max_position_error": draw(st.floats(1e-6, 1e6, **finite))},
        "expect": {"after": draw(st.floats(0, 1, **finite)) * duration * 0.999,
                   "rms_error": draw(st.none() | st.floats(0, 1e6, **finite))},
        "disturbance": draw(st.sampled_from([
            {"type": "noise", "std": 1e-5, "grid_step": 2.5e-4},
            {"type": "paper_sinusoid", "frequency": 1.2345e-7},
            {"type": "step", "start": 3e-05}])),
        "controller": {"type": "irl_do", "critic_gain": draw(st.floats(0, 1e8, **finite)),
                       "learner_state_scale": draw(st.floats(1e-6, 1e6, **finite)),
                       "probe_stop": draw(st.sampled_from([math.inf, 1e-05, 30.0]))},
    }
    return data


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(in_range_scenarios())
def test_a_resolved_scenario_written_as_a_summary_writes_it_reads_back_equal(tmp_path_factory, data):
    scenario = parse(data, "generated")
    folder = tmp_path_factory.mktemp("rt")
    path = folder / "prop.yaml"
    path.write_text(json.dumps(json_safe(scenario.to_dict()), allow_nan=False))
    assert load(str(path)) == scenario


def test_a_summary_with_exponent_floats_runs_again_identically(tmp_path):
    first = tmp_path / "first.json"
    assert cli.main(["run", SHORT, "--no-rrd", "--summary", str(first), "--set", "dt=5e-05",
                     "--set", "duration=0.05", "--set", "expect.after=2.5e-02",
                     "--set", "disturbance={type: noise, std: 1e-05}"]) == 0
    report = json.loads(first.read_text())
    assert report["scenario"]["dt"] == 5e-05 and "5e-05" in first.read_text()
    again = tmp_path / "again.yaml"
    again.write_text(json.dumps(report["scenario"]))
    second = tmp_path / "second.json"
    assert cli.main(["run", str(again), "--no-rrd", "--summary", str(second)]) == 0
    assert json.loads(second.read_text())["runs"] == report["runs"]


# ---- memory --------------------------------------------------------------------------------------

def test_the_estimate_grows_with_the_fields_that_drive_it():
    base = load("circle")
    longer = dataclasses.replace(base, duration=120.0)
    finer = dataclasses.replace(base, dt=0.0005)
    total = memory.estimate_run_bytes(base).total
    grows = total - memory.CONSTANT_BYTES
    # Twice the duration doubles all but the bounded chunk buffer; half the dt doubles the full-rate
    # state, while the kept rows follow recording.series_rate, not dt (issue 12's streaming recording).
    assert memory.estimate_run_bytes(longer).total - memory.CONSTANT_BYTES > 1.5 * grows
    assert memory.estimate_run_bytes(finer).total - memory.CONSTANT_BYTES > 1.15 * grows
    assert memory.estimate_run_bytes(base, ["analytic"]).total < total
    assert memory.estimate_run_bytes(base, recording=False).total < total


def test_a_batch_of_mixed_controllers_is_estimated_with_the_widest_signals_in_every_cell():
    """Every cell of a batch of mixed controllers keeps the widest kind's signal columns (wmr_mj.run.sub_batches)."""
    kanayama, learning = (load("paper_curve_lookahead", {"controller": {"type": kind}, "plants": ["mujoco"]})
                          for kind in ("kanayama", "irl_do"))
    estimate = memory.estimate_batch_bytes([kanayama, learning])
    assert estimate == memory.estimate_batch_bytes([learning, kanayama])
    assert estimate.total > memory.estimate_batch_bytes([kanayama, kanayama]).total


def test_sizes_read_as_powers_of_1024():
    assert memory.parse_size("4G") == 4 * 2**30 and memory.parse_size("500MiB") == 500 * 2**20
    assert memory.parse_size("123456") == 123456
    for bad in ("", "lots", "-1G", "infG"):
        with pytest.raises(ValueError):
            memory.parse_size(bad)


def test_the_budget_comes_from_the_environment(monkeypatch, capsys):
    monkeypatch.setenv(memory.BUDGET_VARIABLE, "50M")
    assert cli.main(["check", SHORT]) == cli.EXIT_BAD_INPUT
    assert "above the budget of 0.05 GiB" in capsys.readouterr().err
    assert cli.main(["check", SHORT, "--memory-budget", "2G"]) == cli.EXIT_OK  # the option wins


# ---- CLI wording --------------------------------------------------------------------------------

def test_check_all_checks_every_shipped_scenario_from_any_folder(monkeypatch, tmp_path, capsys):
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    for name in ("one", "two"):
        (shipped / f"{name}.yaml").write_text(Path(SHORT).read_text().replace("name: short_line", f"name: {name}"))
    monkeypatch.setattr("wmr_mj.resources.scenario_dir", lambda: shipped)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["check", "--all"]) == cli.EXIT_OK
    out = capsys.readouterr().out
    assert "one " in out and "two " in out and "all bounds met" in out


def test_check_with_nothing_to_check_is_bad_input(capsys):
    assert cli.main(["check"]) == cli.EXIT_BAD_INPUT
    assert "--all" in capsys.readouterr().err


def test_an_unknown_scenario_name_points_to_list(capsys):
    assert cli.main(["run", "paper_curv"]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith("paper_curv: (file): neither a file nor a shipped scenario") and "wmr-mj list" in err


def test_a_duration_shorter_than_expect_after_says_which_field_to_set(capsys):
    assert cli.main(["run", "circle", "--set", "duration=1"]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert err.endswith("--set expect.after=0.5)") and ": expect.after: " in err


def test_help_texts_carry_no_rest_markup():
    parser = cli._parser()
    texts = [parser.format_help()] + [choice.format_help() for action in parser._actions
                                      if isinstance(action, type(parser._subparsers._group_actions[0]))
                                      for choice in action.choices.values()]
    assert all("``" not in text and ":func:" not in text for text in texts)


def test_list_shortens_descriptions_at_word_boundaries(capsys):
    assert cli.main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    for path, line in zip(SHIPPED, lines):
        words = " ".join(yaml.safe_load(path.read_text())["description"].split())
        shown = line.split(None, 2)[2]
        assert shown == words or (shown.endswith(" ...") and (words + " ").startswith(shown[:-4] + " ")), line


def test_a_run_that_diverges_as_its_scenario_expects_says_so(tmp_path, capsys):
    status = cli.main(["run", "paper_curve", "--set", "duration=3", "--set", "expect.after=1",
                       "--plant", "analytic", "--no-rrd", "--summary", str(tmp_path / "p.json")])
    assert status == cli.EXIT_DIVERGED
    out = capsys.readouterr().out
    assert "analytic diverged as expected: singular at " in out
    assert "exit status 3: a run diverged, the documented outcome of this scenario" in out


def test_run_writes_into_out_dir(tmp_path):
    assert cli.main(["run", SHORT, "--out-dir", str(tmp_path / "results")]) == 0
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == ["short_line.json", "short_line.rrd"]


def test_weights_are_written_with_the_other_outputs(tmp_path):
    status = cli.main(["run", "paper_curve_lookahead", "--set", "duration=0.2", "--set", "expect.after=0.1",
                       "--out-dir", str(tmp_path), "--set", f"controller.save_weights={tmp_path}/w.npz"])
    assert status == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper_curve_lookahead.json", "paper_curve_lookahead.rrd",
                                                         "w_analytic.npz", "w_mujoco.npz"]


# ---- a shipped scenario checks on its own: the learning stage of paper_curve_learning_frozen --------

STAGE = ["--set", "plants=[analytic]", "--set", "duration=2", "--set", "expect={after: 1.0}",
         "--set", "terrain.floor_friction=0.8"]


def _tree(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*")}


def test_the_frozen_evaluation_learns_its_weights_itself_as_a_saved_learning_run_would(tmp_path, monkeypatch):
    """paper_curve_learning_frozen names paper_curve_learning (controller.initial_weights_from): run
    alone from an empty folder it learns first on the same plant, seed and overrides and writes
    nothing but its own summary; the same as saving the learning run's weights and reading them,
    and its summary runs again to the same numbers."""
    monkeypatch.chdir(tmp_path)
    shipped = _tree(scenario_dir())
    learned = tmp_path / "learned.json"
    assert cli.main(["run", "paper_curve_learning_frozen", *STAGE, "--no-rrd", "--summary", str(learned)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["learned.json"] and _tree(scenario_dir()) == shipped
    summary = json.loads(learned.read_text())
    assert summary["scenario"]["controller"]["initial_weights_overrides"] == {"duration": 2,
                                                                             "terrain.floor_friction": 0.8}
    assert summary["runs"]["analytic"]["initial_weights_from"] == {
        "scenario": "paper_curve_learning", "status": "completed", "cause": "", "end_time": 2.0}
    weights = tmp_path / "w.npz"
    assert cli.main(["run", "paper_curve_learning", *STAGE, "--no-rrd", "--summary", str(tmp_path / "l.json"),
                     "--set", f"controller.save_weights={weights}"]) == 0
    assert cli.main(["run", "paper_curve_learning_frozen", *STAGE, "--no-rrd", "--summary", str(tmp_path / "f.json"),
                     "--set", "controller.initial_weights_from=null",
                     "--set", f"controller.initial_weights={tmp_path / 'w_{plant}.npz'}"]) == 0
    from_file = json.loads((tmp_path / "f.json").read_text())["runs"]["analytic"]
    assert from_file["metrics"] == summary["runs"]["analytic"]["metrics"]
    assert cli.main(["run", str(learned), "--no-rrd", "--summary", str(tmp_path / "again.json")]) == 0
    assert json.loads((tmp_path / "again.json").read_text())["runs"] == summary["runs"]


@pytest.mark.parametrize("value, words", [
    ("paper_curve_lookahead", "paper_curve_lookahead has a reference controller (expected an irl_do scenario"),
    ("paper_curve_learning_frozen", "whose weights are learned by another scenario"),
    ("no_such_scenario", "neither a file nor a shipped scenario"),
])
def test_a_learning_stage_that_cannot_give_the_weights_is_bad_input(value, words, capsys):
    status = cli.main(["check", "paper_curve_learning_frozen", *STAGE, "--set", f"controller.initial_weights_from={value}"])
    assert status == cli.EXIT_BAD_INPUT
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert ": controller.initial_weights_from: " in line and words in line, line


@pytest.mark.slow
def test_check_all_from_an_installation_writes_nothing_into_it(tmp_path):
    """The wheel's layout (wmr_mj with _data/models and _data/scenarios, controllers; compiled as pip
    does), imported from another folder: `wmr-mj check --all` and `check FILE...` in reverse order
    pass and leave every file of the installation as it was."""
    import compileall
    import shutil
    import subprocess

    root, site = HERE.parent, tmp_path / "site"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "learned")
    for package in ("wmr_mj", "controllers"):
        shutil.copytree(root / package, site / package, ignore=ignore)
    for data in ("models", "scenarios"):
        shutil.copytree(root / data, site / "wmr_mj" / "_data" / data, ignore=ignore)
    assert compileall.compile_dir(site, quiet=1)
    before = _tree(site)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    quick = ["--set", "duration=1", "--set", "expect={after: 0.5}"]
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = subprocess.run([sys.executable, "-c", "import wmr_mj.resources as r; print(r.scenario_dir())"],
                           cwd=elsewhere, env=env, capture_output=True, text=True, timeout=120)
    assert where.stdout.strip() == str(site / "wmr_mj" / "_data" / "scenarios"), where.stderr
    files = sorted((site / "wmr_mj" / "_data" / "scenarios").glob("*.yaml"), reverse=True)
    for command in (["check", "--all", *quick], ["check", *map(str, files), *quick]):
        proc = subprocess.run([sys.executable, "-m", "wmr_mj.cli", *command], cwd=elsewhere, env=env,
                              capture_output=True, text=True, timeout=1200)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        assert "all bounds met" in proc.stdout
    assert _tree(site) == before
    assert list(elsewhere.iterdir()) == []
