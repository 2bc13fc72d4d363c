"""Controllers from the user's code: type python, entry points, the one path rule, the example.

Malformed plug-ins are files of tests/scenarios/bad (plugin_*.yaml, checked by test_scenario.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from wmr_mj import cli
from wmr_mj.compose import build
from wmr_mj.scenario.definition import ScenarioError, load, parse
from wmr_mj.scenario.registry import CONTROLLERS, ControllerRegistry

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "pd_feedforward.yaml"
SHORT = ["--set", "duration=2.0", "--set", "expect={after: 1.0}"]


def test_the_built_in_types_are_registrations_of_the_same_registry():
    from wmr_mj.scenario import catalogs

    assert catalogs.CONTROLLER.entries is CONTROLLERS
    assert [name for name, origin, _ in CONTROLLERS.rows() if origin == "built-in"] == [
        "irl_do", "reference", "kanayama", "python"]
    with pytest.raises(ValueError, match="already registered"):
        CONTROLLERS.register("kanayama", lambda context: None)


def test_the_example_runs_from_another_folder_with_its_signals_in_summary_and_recording(tmp_path, capsys, monkeypatch):
    from wmr_mj.outputs.recording.reader import read_series

    monkeypatch.chdir(tmp_path)  # the factory's file is found beside the scenario, not in the working directory
    rrd, summary = tmp_path / "pd.rrd", tmp_path / "pd.json"
    assert cli.main(["run", str(EXAMPLE), *SHORT, "--out", str(rrd), "--summary", str(summary)]) == cli.EXIT_OK
    out = capsys.readouterr().out
    assert f"loaded external code: controller.factory: file {EXAMPLE.parent / 'pd_feedforward.py'}" in out
    report = json.loads(summary.read_text())
    assert report["scenario"]["controller"]["factory"] == f"{EXAMPLE.parent / 'pd_feedforward.py'}:make"
    for plant in ("mujoco", "analytic"):
        signals = report["runs"][plant]["signals"]
        assert sorted(signals) == ["e_p", "torque"]
        # e_p is the error of P in the robot frame: its RMS is the run's RMS error (rows of calls only)
        assert np.hypot(*signals["e_p"]["rms"]) == pytest.approx(report["runs"][plant]["metrics"]["rms_error"], rel=0.02)
        times, values = read_series(rrd, f"/{plant}/signals/e_p")
        # the recording keeps its series at recording.series_rate (every stride-th step and the last)
        kept = round(report["scenario"]["duration"] * report["scenario"]["recording"]["series_rate"]) + 1
        assert values.shape == (times.size, 2) and times.size == kept >= 200


def test_a_relative_path_means_a_file_beside_where_it_was_written(tmp_path, monkeypatch):
    folder, elsewhere = tmp_path / "study", tmp_path / "cwd"
    folder.mkdir(), elsewhere.mkdir()
    scenario_file = folder / "s.yaml"
    scenario_file.write_text("controller: {type: reference, save_weights: w.npz}\n")
    monkeypatch.chdir(elsewhere)
    assert load(str(scenario_file)).controller.params.save_weights == str(folder / "w.npz")
    typed = load(str(scenario_file), {"controller.save_weights": "typed.npz"})
    assert typed.controller.params.save_weights == str(elsewhere / "typed.npz")
    assert parse({"name": "x", "controller": {"type": "irl_do", "initial_weights": "a.npz"}}
                 ).controller.params.initial_weights == str(elsewhere / "a.npz")
    absolute = load(str(scenario_file), {"controller.save_weights": "/abs/w.npz"})
    assert absolute.controller.params.save_weights == "/abs/w.npz"
    assert cli.main(["run", str(scenario_file), "--plant", "analytic", "--no-rrd", "--set", "duration=0.01",
                     "--set", "expect.after=0"]) == cli.EXIT_OK
    assert (folder / "w_analytic.npz").exists() and not (elsewhere / "w_analytic.npz").exists()


def test_a_module_factory_and_its_params_reach_the_controller(tmp_path, monkeypatch):
    package = tmp_path / "my_controllers"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "constant.py").write_text(textwrap.dedent("""
        import numpy as np
        from controllers.interface import ControllerContext
        seen = []

        class Constant:
            name, tracking_offset, signal_sizes, fault = "constant", 0.0, {}, None
            def __init__(self, torque): self.torque = np.array(torque, dtype=float)
            def reset(self, seed): pass
            def __call__(self, t, sensed, reference): return self.torque
            def write_signals(self, out): pass

        def make(context: ControllerContext):
            seen.append(context)
            return Constant(context.params["torque"])
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    scenario = parse({"name": "m", "dt": 0.002, "control_period": 5, "torque_limit": 3.0,
                      "controller": {"type": "python", "factory": "my_controllers.constant:make",
                                     "params": {"torque": [0.5, -0.5], "nested": {"a": [1, 2]}}}})
    controller = build.controller(scenario)
    context = sys.modules["my_controllers.constant"].seen[-1]
    assert (context.torque_limit, context.dt, context.control_period) == (3.0, 0.002, 5)
    assert context.control_interval == pytest.approx(0.01)
    assert context.params["nested"]["a"] == (1, 2) and context.resolve("w.npz") == Path.cwd() / "w.npz"
    assert context.model == build.nominal_model(scenario)
    np.testing.assert_array_equal(controller(0.0, None, None), [0.5, -0.5])
    assert scenario.to_dict()["controller"]["params"] == {"torque": [0.5, -0.5], "nested": {"a": [1, 2]}}


def test_params_of_a_python_controller_must_be_a_mapping():
    with pytest.raises(ScenarioError, match="controller.params: got 3 .expected a mapping"):
        parse({"name": "p", "controller": {"type": "python", "factory": "x.py:make", "params": 3}})


def _fake_distribution(site: Path) -> None:
    """An installed distribution 'wmr-mj-plugin-demo' registering three entry points (one broken)."""
    (site / "demo_plugin.py").write_text(textwrap.dedent('''
        from dataclasses import dataclass
        import numpy as np
        from wmr_mj.scenario.registry import ControllerType

        class Constant:
            name, tracking_offset, fault = "constant", 0.0, None
            signal_sizes = {"torque": 2}
            def __init__(self, torque): self.torque = np.array(torque, dtype=float)
            def reset(self, seed): pass
            def __call__(self, t, sensed, reference): return self.torque
            def write_signals(self, out): out[:] = self.torque

        @dataclass(frozen=True)
        class ConstantSettings:
            """Settings of the constant controller.

            Attributes
            ----------
            torque : wheel torques held for ever [N m].
            """
            torque: tuple[float, float] = (0.5, 0.5)

        CONSTANT = ControllerType(lambda context: Constant(context.params.torque), ConstantSettings,
                                  "holds a constant torque")

        def bare(context):
            """A bare factory: its section is a params mapping."""
            return Constant(context.params["torque"])
        '''))
    info = site / "wmr_mj_plugin_demo-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: wmr-mj-plugin-demo\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[wmr_mj.controllers]\nconstant = demo_plugin:CONSTANT\n"
                                           "bare = demo_plugin:bare\nbroken = demo_plugin_missing:make\n")


def test_an_installed_package_registers_controllers_by_entry_point(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    _fake_distribution(site)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}

    def wmr_mj(*args):
        return subprocess.run([sys.executable, "-m", "wmr_mj.cli", *args], capture_output=True, text=True,
                              cwd=tmp_path, env=env, timeout=300)

    listing = wmr_mj("list", "--controllers")
    assert listing.returncode == 0, listing.stderr
    lines = {line.split()[0]: line for line in listing.stdout.splitlines()}
    assert "entry point constant = demo_plugin:CONSTANT (wmr-mj-plugin-demo 1.0): holds a constant torque" in lines["constant"]
    assert "CANNOT BE LOADED" in lines["broken"] and "ModuleNotFoundError" in lines["broken"]
    schema = wmr_mj("schema")
    assert "| `controller.torque` | a list of 2 items (a number, a number) | `[0.5, 0.5]` | (`constant`) wheel torques" in schema.stdout
    scenario = tmp_path / "plugin.yaml"
    scenario.write_text("duration: 0.5\nplants: [analytic]\ncontroller: {type: constant, torque: [0.2, 0.1]}\n"
                        "trajectory: {type: line, speed: 0.0}\ninitial_pose: [0.0, 0.0, 0.0]\n")
    ran = wmr_mj("run", str(scenario), "--summary", str(tmp_path / "c.json"), "--no-rrd")
    assert ran.returncode == 0, ran.stderr
    assert "loaded external code: controller.type = constant: entry point constant = demo_plugin:CONSTANT" in ran.stdout
    summary = json.loads((tmp_path / "c.json").read_text())
    assert summary["runs"]["analytic"]["signals"]["torque"]["final"] == [0.2, 0.1]
    scenario.write_text("duration: 0.5\nplants: [analytic]\ncontroller: {type: bare, params: {torque: [0.0, 0.0, 1.0]}}\n")
    wrong = wmr_mj("run", str(scenario), "--no-rrd", "--summary", str(tmp_path / "d.json"))
    (line,) = wrong.stderr.strip().splitlines()
    assert wrong.returncode == 2 and line.startswith(f"{scenario}: controller.type: a call at t = 0 ")
    assert "shape (3,)" in line and "(expected a torque of shape (2,)" in line
    scenario.write_text("plants: [analytic]\ncontroller: {type: broken}\n")
    broken = wmr_mj("run", str(scenario), "--no-rrd")
    assert broken.returncode == 2 and len(broken.stderr.strip().splitlines()) == 1
    assert broken.stderr.startswith(f"{scenario}: controller.type: entry point broken = demo_plugin_missing:make")


def test_a_fresh_registry_lists_no_entry_points_of_an_unused_group():
    registry = ControllerRegistry(group="wmr_mj.no_such_group")
    assert list(registry) == [] and "python" not in registry


FAULTY = """
import numpy as np

class Faulty:
    name, tracking_offset, signal_sizes, fault = "faulty", 0.0, {"calls": 1}, None
    def reset(self, seed): self.calls = 0
    def __call__(self, t, sensed, reference):
        self.calls += 1
        if t >= 0.05:
            return np.zeros(2) / self.calls * {}[t]
        return np.zeros(2)
    def write_signals(self, out): out[0] = self.calls

def make(context):
    return Faulty()
"""
FAULTY_LINE = "faulty.py:10)"  # the line of {}[t]


def faulty_scenario(folder: Path) -> Path:
    """A 1 s scenario whose python controller raises KeyError at t = 0.05 s."""
    (folder / "faulty.py").write_text(FAULTY)
    scenario = folder / "faulty.yaml"
    scenario.write_text("name: faulty\nduration: 1.0\ncontroller: {type: python, factory: faulty.py:make}\n")
    return scenario


def test_a_controller_that_raises_mid_run_stops_it_and_what_was_simulated_is_written(tmp_path, capsys):
    """The user's bug at t = 0.05 s: status "failed", its traceback and one line naming the exception
    and where it was raised, exit 1, and the summary and recording of the 0.05 s simulated (both plants)."""
    rrd, summary = tmp_path / "faulty.rrd", tmp_path / "faulty.json"
    assert cli.main(["run", str(faulty_scenario(tmp_path)), "--out", str(rrd), "--summary", str(summary)]) == cli.EXIT_ERROR
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if "the controller raised" in line]
    assert len(lines) == 2 and all("KeyError: 0.05 (" in line and FAULTY_LINE in line for line in lines)
    assert captured.err.count("Traceback (most recent call last)") == 2
    assert "exit status 1: a controller raised" in captured.out
    assert rrd.stat().st_size > 0
    for plant, run in json.loads(summary.read_text())["runs"].items():
        assert (run["metrics"]["status"], run["metrics"]["cause"]) == ("failed", "controller_error"), plant
        assert run["metrics"]["end_time"] == pytest.approx(0.05) and run["samples"] == 51
        assert run["error"].startswith("KeyError: 0.05 (") and not run["passed"]
        assert run["traceback"].startswith("Traceback") and "KeyError: 0.05" in run["traceback"]
        assert run["signals"]["calls"]["final"] == [50.0]  # the signals of the calls that returned


def test_a_sweep_cell_whose_controller_raises_is_an_error_and_runs_again(tmp_path):
    faulty_scenario(tmp_path)
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("base: faulty.yaml\nset: {plants: [analytic], expect: {}}\nproduct: {seed: [0, 1]}\n")
    command = [sys.executable, "-m", "wmr_mj.cli", "sweep", str(sweep), "--out-dir", str(tmp_path / "out"),
               "--workers", "1"]
    first = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert first.returncode == 1, first.stderr
    assert "0 cell(s) already done, 2 run, 2 error(s)" in first.stdout
    assert first.stdout.count("the controller raised: KeyError: 0.05 (") == 2
    rows = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(rows) == 3 and all(",failed,controller_error," in row for row in rows[1:])
    assert len(list((tmp_path / "out" / "cells").glob("*.error.txt"))) == 2
    (tmp_path / "faulty.py").write_text(FAULTY.replace("if t >= 0.05:", "if t >= 99.0:"))  # the bug fixed
    second = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stdout + second.stderr
    assert "0 cell(s) already done, 2 run, 0 error(s)" in second.stdout
    assert not list((tmp_path / "out" / "cells").glob("*.error.txt"))
