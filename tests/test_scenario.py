"""Scenario files: shipped ones resolve; malformed ones give exit 2 and one line per problem."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from wmr_mj import cli
from wmr_mj.resources import scenario_dir
from wmr_mj.scenario.definition import ScenarioError, load, parse

BAD = sorted((Path(__file__).parent / "scenarios" / "bad").glob("*.yaml"))
SHIPPED = sorted(scenario_dir().glob("*.yaml"))


def expected_field(path: Path) -> str:
    first = path.read_bytes().split(b"\n", 1)[0].decode("utf-8")
    assert first.startswith("# expect: "), f"{path.name}: first line must be '# expect: FIELD'"
    return first.removeprefix("# expect: ").strip()


def test_there_are_at_least_fifteen_malformed_files():
    assert len(BAD) >= 15


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.stem)
def test_malformed_file_exits_2_with_one_line_naming_the_field(path, capsys, tmp_path):
    summary = tmp_path / "never.json"
    status = cli.main(["run", str(path), "--no-rrd", "--summary", str(summary)])
    captured = capsys.readouterr()
    assert status == cli.EXIT_BAD_INPUT
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"{path}: {expected_field(path)}"), lines[0]
    assert "expected" in lines[0], f"the message says what was expected: {lines[0]}"
    assert "Traceback" not in captured.err
    assert not summary.exists()


def test_several_problems_in_one_file_give_one_line_each(tmp_path):
    bad = tmp_path / "many.yaml"
    bad.write_text("name: many\nduration: -1\ncolour: red\ntorque_limit: -3\n")
    with pytest.raises(ScenarioError) as err:
        load(str(bad))
    fields = sorted(line.split(": ")[1] for line in err.value.lines)
    assert fields == ["colour", "duration", "torque_limit"]


def test_missing_file_is_bad_input_not_a_crash(tmp_path, capsys):
    status = cli.main(["check", str(tmp_path / "nowhere.yaml")])
    assert status == cli.EXIT_BAD_INPUT
    assert "cannot read" in capsys.readouterr().err


def test_bad_override_is_bad_input(capsys):
    status = cli.main(["run", str(BAD[0]), "--set", "duration"])
    assert status == cli.EXIT_BAD_INPUT
    assert "expected field.path=value" in capsys.readouterr().err


def test_the_real_command_exits_2_without_a_traceback(tmp_path):
    bad = tmp_path / "typo.yaml"
    bad.write_text("name: typo\ntrajectry: {type: line}\n")
    proc = subprocess.run([sys.executable, "-m", "wmr_mj.cli", "run", str(bad), "--no-rrd"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1
    assert proc.stderr.startswith(f"{bad}: trajectry: unknown key (expected one of: name, description, duration, ")


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenario_resolves_and_round_trips(path):
    scenario = load(str(path))
    assert scenario.name == path.stem
    assert scenario.description.strip(), "every shipped scenario says what it studies"
    again = parse(yaml.safe_load(yaml.safe_dump(scenario.to_dict())), "round-trip")
    assert again == scenario


def test_problems_in_several_sections_give_a_line_each(tmp_path):
    bad = tmp_path / "sections.yaml"
    bad.write_text("name: s\n"
                   "controller: {type: kanayama, k_q: 1}\n"
                   "robot: {table1: {m_wheel: -1}}\n"
                   "disturbance: {type: noise, std: -1, correlation_time: 0}\n"
                   "terrain: {patches: [{x_range: [1, 0], y_range: [0, 1], friction: 0.1}]}\n")
    with pytest.raises(ScenarioError) as err:
        load(str(bad))
    fields = sorted(line.split(": ")[1] for line in err.value.lines)
    assert fields == ["controller.k_q", "disturbance.correlation_time", "disturbance.std",
                      "robot.table1.m_wheel", "terrain.patches[0].x_range"], err.value.lines


def test_overrides_reach_nested_fields(tmp_path):
    path = tmp_path / "override_base.yaml"
    path.write_text(yaml.safe_dump({"name": "o", "trajectory": {"type": "circle"}}))
    scenario = load(str(path), {"trajectory.radius": 3.5, "terrain.floor_friction": 0.3, "seed": 7})
    assert scenario.trajectory.params.radius == 3.5
    assert scenario.terrain.floor_friction == 0.3
    assert scenario.seed == 7
