"""Fault injection: hostile values, files, outputs, disks and signals end in an exit status of the
contract (docs/run_contract.md), one line per problem, no traceback, and no half-written or stray file.

In-process cases call ``cli.main``; signal and pipe cases run the real command in a child process
(a small driver announces when the simulation starts, so that a signal lands where a case says).
"""

from __future__ import annotations

import errno
import json
import os
import signal
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from controllers.basis import paper_basis
from controllers.weights_io import WeightSet, load_weights, save_weights
from wmr_mj import cli
from wmr_mj.outputs.recording.reader import read_series

HERE = Path(__file__).parent
SHORT = str(HERE / "scenarios" / "short_line.yaml")
REPO = HERE.parent
QUICK = ["--set", "duration=0.2", "--set", "expect.after=0.1"]


def run(*args: str) -> int:
    return cli.main(list(args))


def one_line(capsys, *fragments: str, count: int = 1, longest: int = 400) -> str:
    """The stderr line (or ``count`` lines) of a refused command, each containing every fragment; no traceback."""
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == count, err
    assert "Traceback" not in err
    for line in lines:
        assert all(fragment in line for fragment in fragments), line
        assert len(line) < longest, "a problem is one short line"
    return lines[0]


def leftovers(folder: Path) -> list[str]:
    """Temporary files of atomic writes left in ``folder``."""
    return sorted(p.name for p in folder.rglob("*.tmp"))


def scenario_file(tmp_path: Path, text: str, name: str = "s.yaml") -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


# ---- values that parse but would crash or run away -------------------------------------------

@pytest.mark.parametrize("override, field", [
    ("controller.learner_state_scale=1e-200", "controller.learner_state_scale"),
    ("controller.learner_state_scale=1e+300", "controller.learner_state_scale"),
    ("duration=" + "9" * 400, "duration"),
    ("duration=1e400", "duration"),
    ("dt=1e-300", "dt"),
    ("seed=18446744073709551617", "seed"),
    ("torque_limit=1e308", "torque_limit"),
    ("initial_pose=[1e300, 0, 0]", "initial_pose[0]"),
    ("controller.critic_gain=.nan", "controller.critic_gain"),
    ("disturbance={type: noise, grid_step: 1e-9}", "disturbance.grid_step"),
    ("trajectory.radius=1e-30", "trajectory.radius"),
    ("terrain.floor_friction=1e200", "terrain.floor_friction"),
])
def test_an_extreme_value_is_one_line_naming_its_field(override, field, tmp_path, capsys):
    base = "paper_curve_lookahead" if override.startswith(("controller", "disturbance")) else "circle"
    started = time.perf_counter()
    status = run("run", base, "--set", override, "--no-rrd", "--summary", str(tmp_path / "s.json"))
    assert status == cli.EXIT_BAD_INPUT
    line = one_line(capsys, field, "expected")
    assert line.startswith(f"--set {override.split('=')[0]}: "), "a value typed on the command line names --set"
    assert time.perf_counter() - started < 10, "refused before anything is allocated"
    assert list(tmp_path.iterdir()) == []


def test_a_description_nested_1000_deep_is_refused_at_its_line(tmp_path, capsys):
    path = scenario_file(tmp_path, "name: deep\ndescription: " + "[" * 1000 + "]" * 1000 + "\n")
    assert run("check", path) == cli.EXIT_BAD_INPUT
    one_line(capsys, f"{path}: line 2: nested more than")


def test_an_override_nested_1000_deep_is_refused(capsys):
    assert run("check", SHORT, "--set", "description=" + "[" * 1000 + "]" * 1000) == cli.EXIT_BAD_INPUT
    one_line(capsys, "--set description=", "nested more than")


def test_yaml_aliases_that_would_expand_are_refused(tmp_path, capsys):
    lines = ["name: laughs", "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}]" for i in range(8)]
    path = scenario_file(tmp_path, "\n".join(lines) + "\n")
    assert run("check", path) == cli.EXIT_BAD_INPUT
    one_line(capsys, "anchors and aliases")


def test_a_library_error_while_building_the_controller_names_the_section(monkeypatch, capsys):
    from wmr_mj.compose import build

    def no_solution(*args, **kwargs):
        raise np.linalg.LinAlgError("Failed to find a finite solution.")

    monkeypatch.setattr(build, "controller", no_solution)
    assert run("check", SHORT) == cli.EXIT_BAD_INPUT
    one_line(capsys, f"{SHORT}: controller: a controller cannot be built", "LinAlgError", "expected")


def test_an_overflow_while_building_a_plant_names_the_plant(monkeypatch, capsys):
    from wmr_mj.compose import build

    def overflow(*args, **kwargs):
        raise OverflowError("math range error")

    monkeypatch.setattr(build, "plant", overflow)
    assert run("check", SHORT) == cli.EXIT_BAD_INPUT
    one_line(capsys, "plants (analytic): a plant cannot be built", "OverflowError")


# ---- input files and memory ---------------------------------------------------------------------

def test_a_scenario_that_links_to_a_device_is_not_read(tmp_path, capsys):
    link = tmp_path / "zero.yaml"
    link.symlink_to("/dev/zero")
    assert run("check", str(link)) == cli.EXIT_BAD_INPUT
    one_line(capsys, "is a character device (expected a regular YAML file)")


def test_a_scenario_that_is_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path, capsys):
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    assert run("check", str(fifo)) == cli.EXIT_BAD_INPUT
    one_line(capsys, "is a FIFO")


def test_a_scenario_that_is_a_folder_is_refused(tmp_path, capsys):
    (tmp_path / "folder.yaml").mkdir()
    assert run("check", str(tmp_path / "folder.yaml")) == cli.EXIT_BAD_INPUT
    one_line(capsys, "is a folder")


def test_a_5_mb_list_is_refused_at_once_with_a_short_line(tmp_path, capsys):
    path = scenario_file(tmp_path, "name: big\ninitial_pose: [" + "1.0, " * 1_000_000 + "0]\n")
    started = time.perf_counter()
    assert run("check", path) == cli.EXIT_BAD_INPUT
    assert time.perf_counter() - started < 2
    one_line(capsys, "(file): longer than")


def test_a_long_list_within_the_size_limit_is_refused_with_a_short_line(tmp_path, capsys):
    path = scenario_file(tmp_path, "name: wide\nterrain: {patches: [" + "0, " * 5000 + "0]}\n")
    assert run("check", path) == cli.EXIT_BAD_INPUT
    one_line(capsys, "more than 1000 entries")


def test_a_very_long_value_is_refused(tmp_path, capsys):
    path = scenario_file(tmp_path, "name: long\ndescription: " + "x" * 20_000 + "\n")
    assert run("check", path) == cli.EXIT_BAD_INPUT
    one_line(capsys, "longer than 10000 characters")


def test_a_run_above_the_memory_budget_is_refused_naming_its_fields(tmp_path, capsys):
    assert run("run", "circle", "--memory-budget", "100M", "--out-dir", str(tmp_path)) == cli.EXIT_BAD_INPUT
    one_line(capsys, "circle.yaml: duration: the run needs about", "duration = 60 s", "dt = 0.001 s",
             "plants = mujoco+analytic", "--memory-budget")
    assert list(tmp_path.iterdir()) == []


def test_a_noise_grid_above_the_budget_names_grid_step(capsys):
    status = run("check", SHORT, "--set", "disturbance={type: noise, grid_step: 1e-4}", "--set", "duration=2000",
                 "--set", "dt=0.01", "--memory-budget", "200M")
    assert status == cli.EXIT_BAD_INPUT
    one_line(capsys, "disturbance.grid_step = 0.0001 s", "a larger dt or disturbance.grid_step")


def test_a_malformed_budget_in_the_environment_is_bad_input(monkeypatch, capsys):
    monkeypatch.setenv("WMR_MJ_MEMORY_BUDGET", "lots")
    assert run("check", SHORT) == cli.EXIT_BAD_INPUT
    one_line(capsys, "WMR_MJ_MEMORY_BUDGET: 'lots': expected a size")


# ---- weights files -------------------------------------------------------------------------------

def _weights_case(tmp_path: Path, kind: str) -> Path:
    labels = paper_basis().labels
    k = len(labels)
    path = tmp_path / f"{kind}.npz"
    good = {"critic": np.ones(k), "actor": np.ones(k), "labels": np.array(labels),
            "metadata_keys": np.array([], dtype=str), "metadata_values": np.array([])}
    if kind == "structured":
        good["critic"] = np.zeros(k, dtype=[("a", float), ("b", float)])
    elif kind == "square":
        good["critic"] = np.ones((3, 3))
    elif kind == "complex":
        good["critic"] = np.ones(k) + 1j
    elif kind == "objects":
        good["actor"] = np.array([object()] * k, dtype=object)
    elif kind == "npy_renamed":
        np.save(tmp_path / "w.npy", np.ones(k))
        (tmp_path / "w.npy").rename(path)
        return path
    elif kind == "empty":
        path.write_bytes(b"")
        return path
    elif kind == "huge_header":
        header = {"descr": "<f8", "fortran_order": False, "shape": (100_000_000_000,)}
        with zipfile.ZipFile(path, "w") as archive:
            with archive.open("critic.npy", "w") as member:
                np.lib.format.write_array_header_1_0(member, header)
            for name in ("actor", "labels", "metadata_keys", "metadata_values"):
                with archive.open(f"{name}.npy", "w") as member:
                    np.lib.format.write_array(member, good[name])
        return path
    elif kind == "fifo":
        os.mkfifo(path)
        return path
    with open(path, "wb") as handle:
        np.savez(handle, **good) if kind != "objects" else np.savez(handle, **good, allow_pickle=True)
    return path


@pytest.mark.parametrize("kind, words", [
    ("structured", "dtype"), ("square", "shape (3, 3)"), ("complex", "dtype complex"), ("objects", "dtype object"),
    ("npy_renamed", "not a zip archive"), ("empty", "not a zip archive"), ("huge_header", "shape (100000000000,)"),
    ("fifo", "not a regular file"),
])
def test_a_broken_weights_file_is_one_line_naming_initial_weights(kind, words, tmp_path, capsys):
    path = _weights_case(tmp_path, kind)
    status = run("check", "paper_curve_lookahead", *QUICK, "--set", "controller.type=irl_do",
                 "--set", f"controller.initial_weights={path}")
    assert status == cli.EXIT_BAD_INPUT
    one_line(capsys, ": controller.initial_weights: ", words)


def test_weights_still_round_trip_exactly(tmp_path):
    labels = paper_basis().labels
    weights = WeightSet(np.arange(len(labels)) * 0.1, -np.arange(len(labels)) * 1e-5, labels, {"lam": 2.0})
    again = load_weights(save_weights(tmp_path / "w", weights), labels)
    assert np.array_equal(again.critic, weights.critic) and np.array_equal(again.actor, weights.actor)
    assert again.metadata == {"lam": 2.0}


# ---- outputs checked before the first step -------------------------------------------------------

def _refused_before_running(capsys, tmp_path, *args: str, fragments=(), count: int = 1) -> str:
    started = time.perf_counter()
    assert run("run", SHORT, *args) == cli.EXIT_BAD_INPUT
    line = one_line(capsys, *fragments, count=count, longest=400 + max(map(len, args)))
    assert time.perf_counter() - started < 10
    assert leftovers(tmp_path) == []
    return line


def test_a_name_too_long_for_the_temporary_file_is_refused(tmp_path, capsys):
    name = "r" * 250 + ".rrd"
    _refused_before_running(capsys, tmp_path, "--no-rrd", "--summary", str(tmp_path / name),
                            fragments=("file name is longer",))


def test_a_name_that_cannot_be_encoded_is_refused(tmp_path, capsys):
    _refused_before_running(capsys, tmp_path, "--out", str(tmp_path / "\ud800.rrd"),
                            fragments=("cannot be encoded", "\\ud800"), count=2)


def test_a_symlink_loop_is_refused(tmp_path, capsys):
    (tmp_path / "loop.rrd").symlink_to(tmp_path / "loop.rrd")
    _refused_before_running(capsys, tmp_path, "--out", str(tmp_path / "loop.rrd"), fragments=("loop",))


def test_save_weights_under_a_file_is_refused_before_running(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    status = run("run", "paper_curve_lookahead", *QUICK, "--plant", "analytic", "--no-rrd",
                 "--summary", str(tmp_path / "s.json"), "--set", f"controller.save_weights={tmp_path}/afile/w.npz")
    assert status == cli.EXIT_BAD_INPUT
    one_line(capsys, "controller.save_weights (analytic)", "is a regular file (expected a folder there)")
    assert not (tmp_path / "s.json").exists()


def test_rerun_switched_off_by_the_environment_is_refused_before_running(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("RERUN", "off")
    _refused_before_running(capsys, tmp_path, "--out", str(tmp_path / "r.rrd"), fragments=("RERUN=off",))
    assert list(tmp_path.iterdir()) == []


def test_an_output_that_is_a_fifo_is_refused_and_the_fifo_survives(tmp_path, capsys):
    fifo = tmp_path / "pipe.rrd"
    os.mkfifo(fifo)
    _refused_before_running(capsys, tmp_path, "--out", str(fifo), fragments=("is a FIFO",))
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


@pytest.mark.skipif(os.geteuid() != 0, reason="creating a device node needs root")
def test_an_output_that_is_a_device_is_refused_and_the_device_survives(tmp_path, capsys):
    node = tmp_path / "null.json"
    os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, 3))  # a /dev/null of our own
    _refused_before_running(capsys, tmp_path, "--no-rrd", "--summary", str(node),
                            fragments=("is a character device",))
    assert stat.S_ISCHR(os.stat(node).st_mode)


def test_an_output_folder_that_is_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "plain").write_text("x")
    _refused_before_running(capsys, tmp_path, "--out-dir", str(tmp_path / "plain"), fragments=("expected a folder",),
                            count=2)


def test_an_unwritable_folder_is_refused(tmp_path, capsys):
    assert run("run", SHORT, "--no-rrd", "--summary", "/proc/wmr-mj-summary.json") == cli.EXIT_BAD_INPUT
    one_line(capsys, "/proc")


def test_two_scenarios_of_the_same_name_in_one_run_are_refused(tmp_path, capsys):
    other = tmp_path / "elsewhere"
    other.mkdir()
    twin = other / "short_line.yaml"
    twin.write_text(Path(SHORT).read_text())
    status = run("run", SHORT, str(twin), "--out-dir", str(tmp_path / "out"))
    assert status == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("the same file as" in line for line in err), err
    assert not (tmp_path / "out").exists()


def test_a_hard_link_between_two_outputs_is_a_collision(tmp_path, capsys):
    (tmp_path / "a.json").write_text("{}")
    os.link(tmp_path / "a.json", tmp_path / "b.rrd")
    _refused_before_running(capsys, tmp_path, "--out", str(tmp_path / "b.rrd"), "--summary", str(tmp_path / "a.json"),
                            fragments=("the same file as",))


def test_weights_and_summary_naming_one_file_collide(tmp_path, capsys):
    status = run("run", "paper_curve_lookahead", *QUICK, "--plant", "analytic", "--no-rrd",
                 "--summary", str(tmp_path / "w_analytic.npz"), "--set", f"controller.save_weights={tmp_path}/w.npz")
    assert status == cli.EXIT_BAD_INPUT
    one_line(capsys, "the same file as")


# ---- writing: a full disk -------------------------------------------------------------------------

def test_a_full_disk_is_one_line_exit_1_with_old_outputs_intact(monkeypatch, tmp_path, capsys):
    rrd, summary = tmp_path / "r.rrd", tmp_path / "r.json"
    rrd.write_text("old recording")
    summary.write_text("old summary")
    real_write_text = Path.write_text

    def full(self, *args, **kwargs):
        if self.name.endswith(".tmp"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write_text(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full)
    assert run("run", SHORT, "--out", str(rrd), "--summary", str(summary)) == cli.EXIT_ERROR
    line = one_line(capsys, "No space left on device", "no output of this run was changed")
    assert line.startswith("wmr-mj: ")
    assert (rrd.read_text(), summary.read_text()) == ("old recording", "old summary")
    assert leftovers(tmp_path) == []


def test_a_recording_the_rerun_writer_cannot_finish_is_one_line(monkeypatch, tmp_path, capsys):
    from wmr_mj.outputs.recording import writer

    def shut_down(*args, **kwargs):
        raise RuntimeError("File-writer thread shut down prematurely")

    monkeypatch.setattr(writer.RecordingWriter, "close", shut_down)
    assert run("run", SHORT, "--out", str(tmp_path / "r.rrd")) == cli.EXIT_ERROR
    one_line(capsys, "r.rrd: could not be written")
    assert list(tmp_path.iterdir()) == []


def test_a_disk_without_room_for_the_recording_is_refused_before_rerun_writes(monkeypatch, tmp_path, capsys):
    from wmr_mj.outputs import summary as summary_module

    monkeypatch.setattr(summary_module, "_free_bytes", lambda folder: 10_000)
    (tmp_path / "r.rrd").write_text("old recording")
    assert run("run", SHORT, "--out", str(tmp_path / "r.rrd")) == cli.EXIT_ERROR
    one_line(capsys, "No space left on device: the recording needs at least", "no output of this run was changed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.rrd"] and (tmp_path / "r.rrd").read_text() == "old recording"


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a small tmpfs needs root")
def test_a_really_full_disk_leaves_old_outputs_and_no_temporary_file(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)], capture_output=True).returncode:
        pytest.skip("tmpfs cannot be mounted here")
    try:
        (disk / "r.json").write_text("old summary")
        proc = subprocess.run([sys.executable, "-m", "wmr_mj.cli", "run", SHORT, "--out", str(disk / "r.rrd")],
                              capture_output=True, text=True, timeout=300, cwd=tmp_path)
        assert proc.returncode == cli.EXIT_ERROR, proc.stderr
        assert proc.stderr.strip().splitlines() == [proc.stderr.strip()], proc.stderr
        assert "No space left on device" in proc.stderr
        assert sorted(p.name for p in disk.iterdir()) == ["r.json"]
        assert (disk / "r.json").read_text() == "old summary"
    finally:
        subprocess.run(["umount", str(disk)], check=False)


# ---- signals ----------------------------------------------------------------------------------------

# Runs the real CLI; says "simulating" when a closed loop is 1 % done and "writing" when the
# outputs are being written (then sleeps there, so that a signal lands inside the writing).
DRIVER = """
import sys, time
from wmr_mj.run import experiment
from wmr_mj.outputs import summary
simulate, write = experiment.simulate, summary.finish_outputs
def announced(*args, **kwargs):
    relay, said = kwargs["progress"], []
    def progress(fraction):
        if 0 < fraction < 1 and not said:
            said.append(print("simulating", file=sys.stderr, flush=True))
        relay(fraction)
    return simulate(*args, **{**kwargs, "progress": progress})
def slow_write(*args, **kwargs):
    print("writing", file=sys.stderr, flush=True)
    time.sleep(float(sys.argv[1]))
    return write(*args, **kwargs)
experiment.simulate, summary.finish_outputs = announced, slow_write
from wmr_mj.cli import main
sys.exit(main(sys.argv[2:]))
"""
LONG = ["--set", "duration=300", "--set", "expect.after=1"]


def _start(tmp_path: Path, *args: str, write_delay: float = 0.0) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", DRIVER, str(write_delay), *args], stderr=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, cwd=tmp_path)


def _wait_for(proc: subprocess.Popen, word: str) -> list[str]:
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if line.strip() == word:
            return seen
    raise AssertionError(f"{word!r} never announced: {''.join(seen)}")


def _finish(proc: subprocess.Popen) -> tuple[int, str]:
    out, err = proc.communicate(timeout=300)
    return proc.returncode, err


def _assert_kept(tmp_path: Path, status: str = "interrupted") -> dict:
    report = json.loads((tmp_path / "s.json").read_text())
    run_ = report["runs"]["analytic"]
    assert run_["metrics"]["status"] == status
    times, _ = read_series(tmp_path / "s.rrd", "/analytic/tracking/position_error")
    assert times[-1] == pytest.approx(run_["metrics"]["end_time"])
    assert leftovers(tmp_path) == []
    return report


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_during_the_simulation_keeps_and_writes_what_was_simulated(signum, code, tmp_path):
    proc = _start(tmp_path, "run", SHORT, *LONG, "--out", "s.rrd")
    _wait_for(proc, "simulating")
    time.sleep(1.0)
    proc.send_signal(signum)
    status, err = _finish(proc)
    assert status == code, err
    assert "Traceback" not in err
    report = _assert_kept(tmp_path)
    assert 0 < report["runs"]["analytic"]["metrics"]["end_time"] < 300


def test_a_second_signal_during_writing_does_not_lose_the_first_write(tmp_path):
    proc = _start(tmp_path, "run", SHORT, *LONG, "--out", "s.rrd", write_delay=1.5)
    _wait_for(proc, "simulating")
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _wait_for(proc, "writing")
    proc.send_signal(signal.SIGINT)
    time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    status, err = _finish(proc)
    assert status == 130, err  # the first signal decides
    assert "Traceback" not in err
    _assert_kept(tmp_path)


def test_sigterm_while_writing_a_finished_run_writes_it_whole(tmp_path):
    proc = _start(tmp_path, "run", SHORT, "--out", "s.rrd", write_delay=1.0)
    _wait_for(proc, "writing")
    proc.send_signal(signal.SIGTERM)
    status, err = _finish(proc)
    assert status == 143, err
    _assert_kept(tmp_path, status="completed")


def test_a_signal_between_two_scenarios_stops_before_the_second(tmp_path):
    twin = tmp_path / "second.yaml"
    twin.write_text(Path(SHORT).read_text().replace("name: short_line", "name: second"))
    proc = _start(tmp_path, "run", SHORT, str(twin), "--out-dir", ".", write_delay=1.0)
    _wait_for(proc, "writing")
    proc.send_signal(signal.SIGINT)
    status, err = _finish(proc)
    assert status == 130, err
    assert (tmp_path / "short_line.json").exists() and not (tmp_path / "second.json").exists()
    assert leftovers(tmp_path) == []


def test_ctrl_c_during_check_exits_130_without_a_traceback(tmp_path):
    proc = _start(tmp_path, "check", SHORT, *LONG)
    _wait_for(proc, "simulating")
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    status, err = _finish(proc)
    assert status == 130 and "Traceback" not in err, err


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.1, 0.15, 0.3, 0.5, 0.8, 1.2, 1.8])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_at_any_moment_of_start_up_exits_cleanly(delay, signum, tmp_path):
    """Python start-up, ``import mujoco``, loading and checking: a clean exit, no traceback, no file."""
    proc = subprocess.Popen([sys.executable, "-m", "wmr_mj.cli", "run", "circle", "--out-dir", "."], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=300)
    if "Traceback" in err:
        # The interpreter's own start-up (runpy, importlib, the first lines of wmr_mj/__init__.py
        # before its handler is set, ~0.1 s on a loaded machine) is Python's; nothing of wmr-mj ran.
        assert "wmr_mj" not in err.replace("wmr_mj/__init__.py", ""), err
        return
    if proc.returncode < 0:  # the signal arrived before Python's own start-up had finished
        assert -proc.returncode == signum
        return
    assert proc.returncode == (130 if signum == signal.SIGINT else 143), err
    assert leftovers(tmp_path) == []
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written in ([], ["circle.json", "circle.rrd"]), written


# ---- pipes --------------------------------------------------------------------------------------------

def test_list_into_a_closed_pipe_exits_quietly():
    proc = subprocess.run(f"'{sys.executable}' -m wmr_mj.cli list | head -1", shell=True, capture_output=True,
                          text=True, timeout=120, executable="/bin/bash")
    assert len(proc.stdout.splitlines()) == 1
    assert proc.stderr == ""


def test_a_run_whose_stdout_closes_still_writes_its_files(tmp_path):
    command = f"'{sys.executable}' -m wmr_mj.cli run '{SHORT}' --out-dir '{tmp_path}' | true; echo ${{PIPESTATUS[0]}}"
    proc = subprocess.run(command, shell=True, capture_output=True, text=True, timeout=120, executable="/bin/bash")
    assert proc.stdout.strip() == "0" and "Traceback" not in proc.stderr, proc.stderr
    assert json.loads((tmp_path / "short_line.json").read_text())["runs"]["analytic"]["passed"]


# ---- plug-ins that misbehave after the check at t = 0 --------------------------------------------

LATE = """
import sys
import numpy as np

RESETS = []

class Late:
    name, tracking_offset, signal_sizes = "late", 0.0, {"calls": 1}
    def __init__(self, kind): self.kind, self.calls = kind, 0
    @property
    def fault(self):
        if self.kind == "fault" and self.calls > 50:
            raise AttributeError("no health monitor")
        return None
    def reset(self, seed):
        self.calls = 0
        RESETS.append(seed)
        if self.kind == "reset" and len(RESETS) > 2:  # the check resets twice; the run's reset raises
            raise RuntimeError("no calibration file")
    def __call__(self, t, sensed, reference):
        self.calls += 1
        if t < 0.05:
            return np.zeros(2)
        if self.kind == "exit":
            sys.exit(0)
        return {"shape": np.zeros(3), "none": None, "complex": [0.3 + 1j, 0.3], "text": "left",
                "objects": [object(), 0.0]}.get(self.kind, np.zeros(2))
    def write_signals(self, out): out[0] = self.calls

def make(context):
    return Late(context.params["kind"])
"""


@pytest.mark.parametrize("kind, words", [
    ("shape", "returned shape (3,) (expected a torque of shape (2,)"),
    ("none", "returned None (expected a torque of shape (2,)"),
    ("complex", "returned a complex torque [0.3+1.j 0.3+0.j] (expected"),
    ("text", "returned 'left' of type str (expected"),
    ("objects", "of type list (expected a torque"),
    ("exit", "SystemExit: 0 ("),
    ("fault", "AttributeError: no health monitor ("),
])
def test_a_controller_that_returns_no_torque_mid_run_fails_its_run_and_keeps_it(kind, words, tmp_path, capsys):
    """After the check's call at t = 0 the plug-in returns garbage (or calls sys.exit) at t = 0.05 s:
    the run is "failed" there, one line names it, exit 1, and the 0.05 s simulated are written."""
    (tmp_path / "late.py").write_text(LATE)
    path = scenario_file(tmp_path, f"name: late\nduration: 0.5\nplants: [analytic]\n"
                                   f"controller: {{type: python, factory: late.py:make, params: {{kind: {kind}}}}}\n")
    rrd, summary = tmp_path / "late.rrd", tmp_path / "late.json"
    assert run("run", path, "--out", str(rrd), "--summary", str(summary)) == cli.EXIT_ERROR
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("late: analytic: the controller ")]
    assert len(lines) == 1 and words in lines[0] and "at t = 0.0500 s" in lines[0], err
    # a plug-in's own traceback for an exception (sys.exit, its fault property), none for a returned value
    assert err.count("Traceback") == (1 if kind in ("exit", "fault") else 0), err
    report = json.loads(summary.read_text())["runs"]["analytic"]
    assert (report["metrics"]["status"], report["metrics"]["cause"]) == ("failed", "controller_error")
    assert report["metrics"]["end_time"] == pytest.approx(0.05) and report["samples"] == 51
    assert words in report["error"]
    times, _ = read_series(rrd, "/analytic/tracking/position_error")
    assert times[-1] == pytest.approx(0.05)
    assert leftovers(tmp_path) == []


def test_a_controller_whose_reset_raises_when_the_run_starts_fails_at_t_0(tmp_path, capsys):
    (tmp_path / "late.py").write_text(LATE)
    path = scenario_file(tmp_path, "name: late\nduration: 0.5\nplants: [analytic]\n"
                                   "controller: {type: python, factory: late.py:make, params: {kind: reset}}\n")
    assert run("run", path, "--no-rrd", "--summary", str(tmp_path / "late.json")) == cli.EXIT_ERROR
    assert "late: analytic: the controller raised at t = 0.0000 s: RuntimeError: no calibration file" in \
        capsys.readouterr().err
    metrics = json.loads((tmp_path / "late.json").read_text())["runs"]["analytic"]["metrics"]
    assert (metrics["status"], metrics["end_time"]) == ("failed", 0.0)


# ---- sweeps: the size before anything is expanded; the scheduler address ------------------------

@pytest.mark.parametrize("axes, cells", [
    ("product:\n" + "".join(f"  {name}: [{', '.join(str(v + 1) for v in range(10))}]\n" for name in (
        "seed", "terrain.floor_friction", "torque_limit", "duration", "trajectory.speed", "control_period",
        "controller.k_x")), 10**7),
    ("product: {terrain.floor_friction: {start: 0.1, stop: 1.0, count: 10000000}}", 10**7),
    ("product: {terrain.floor_friction: {start: 0.1, stop: 1.0, count: 1e15}}", 10**15),
    ("samples: {count: 1e9, ranges: {terrain.floor_friction: {low: 0.1, high: 1.0}}}", 10**9),
    ("product: {seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}\nsamples: {count: 20000, ranges: {torque_limit: {low: 1, high: 5}}}",
     200_000),
])
def test_a_sweep_too_large_is_refused_before_it_is_expanded(axes, cells, tmp_path, capsys):
    sweep = tmp_path / "huge.yaml"
    sweep.write_text(f"base: {SHORT}\n{axes}\n")
    started = time.perf_counter()
    assert run("sweep", str(sweep), "--out-dir", str(tmp_path / "out")) == cli.EXIT_BAD_INPUT
    assert time.perf_counter() - started < 10, "counted, not expanded"
    one_line(capsys, f"{sweep}: (sweep): {cells} cells (", "above the limit of 100000", f"--max-cells {cells}")
    assert not (tmp_path / "out").exists()


def test_the_sweep_limit_is_raised_by_an_option(tmp_path):
    from wmr_mj.sweep.sweep import load_sweep
    from wmr_mj.scenario.definition import ScenarioError

    sweep = tmp_path / "four.yaml"
    sweep.write_text(f"base: {SHORT}\nproduct: {{seed: [0, 1], torque_limit: [2.0, 3.0]}}\n")
    with pytest.raises(ScenarioError, match=r"\(sweep\): 4 cells \(product 2 x 2\), above the limit of 3"):
        load_sweep(sweep, max_cells=3)
    assert len(load_sweep(sweep, max_cells=4).cells) == 4


@pytest.mark.parametrize("address, words", [
    ("no such scheduler", "missing port number"), ("tcp://host", "missing port number"),
    ("foo://host:8786", "unknown address scheme"), ("tcp://host:99999", "port 99999 out of range"),
])
def test_a_malformed_scheduler_address_is_one_line(address, words, tmp_path, capsys):
    pytest.importorskip("distributed")
    status = run("sweep", str(HERE / "sweeps" / "pair.yaml"), "--out-dir", str(tmp_path / "out"), "--scheduler", address)
    assert status == cli.EXIT_BAD_INPUT
    one_line(capsys, f"--scheduler {address}: not a scheduler address", words, "expected tcp://HOST:PORT")
    assert not (tmp_path / "out").exists()


# ---- inputs that are also outputs, names, overrides -------------------------------------------------

def test_an_output_name_that_is_not_utf8_is_refused(tmp_path, capsys):
    bad = tmp_path / os.fsdecode(b"bad\xff.rrd")
    _refused_before_running(capsys, tmp_path, "--out", str(bad), fragments=("not valid UTF-8", "bad\\xff."), count=2)
    assert list(tmp_path.iterdir()) == []


def test_a_summary_runs_again_as_its_scenario_and_is_never_written_over(tmp_path, capsys):
    first = tmp_path / "short_line.json"
    assert run("run", SHORT, "--out-dir", str(tmp_path)) == 0
    text = first.read_text()
    capsys.readouterr()
    assert run("run", str(first), "--out-dir", str(tmp_path)) == cli.EXIT_BAD_INPUT  # its own folder: refused
    one_line(capsys, f"summary {first}: the same file as scenario {first}, which it reads", "--out-dir")
    assert first.read_text() == text
    again = tmp_path / "again"
    assert run("run", str(first), "--out-dir", str(again)) == cli.EXIT_OK
    assert json.loads((again / "short_line.json").read_text())["runs"] == json.loads(text)["runs"]
    assert run("check", str(first)) == cli.EXIT_OK


def test_a_typo_in_an_override_names_set_as_its_source_once(capsys):
    assert run("check", "circle", "paper_curve", "--set", "terrain.friction=0.3") == cli.EXIT_BAD_INPUT
    line = one_line(capsys, "unknown key", "floor_friction")
    assert line.startswith("--set terrain.friction: ")
    assert run("check", SHORT, "--set", "controller={type: kanayama, k_z: 1}") == cli.EXIT_BAD_INPUT
    assert one_line(capsys, "unknown key").startswith("--set controller: controller.k_z: ")


# ---- signals: a second Ctrl-C, and one while a chunk of the run is handed on ------------------------

def test_only_the_first_signal_interrupts():
    from wmr_mj.run import signals

    restore = signals.install()
    try:
        with signals.deferred(), signals.closed_loop() as progress:
            progress(0.0)
            with pytest.raises(KeyboardInterrupt):
                signals._GUARD.handle(signal.SIGINT, None)
            signals._GUARD.handle(signal.SIGINT, None)  # lands in the code that keeps the run: noted only
            signals._GUARD.handle(signal.SIGTERM, None)
            progress(1.0)
        assert signals.exit_status(0) == 130
    finally:
        restore()
    assert not signals.pending(), "a later run in the same process (the library) starts afresh"


def test_two_quick_ctrl_c_during_a_run_still_write_what_was_simulated(tmp_path):
    proc = _start(tmp_path, "run", SHORT, *LONG, "--out", "s.rrd")
    _wait_for(proc, "simulating")
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    status, err = _finish(proc)
    assert status == 130, err
    assert "Traceback" not in err
    _assert_kept(tmp_path)


@pytest.mark.parametrize("when", ["first", "final"])
def test_a_signal_while_a_chunk_is_handed_on_reaches_every_consumer(when, monkeypatch, tmp_path):
    """SIGINT inside the metrics' consumer of the first chunk (the run stops after the chunk reached
    the recording too) or of the last one (the run has ended: it completes; exit 130): the summary
    and the recording hold the same run with its status."""
    from wmr_mj.run import metrics

    consume, sent = metrics.Accumulator.__call__, []

    def interrupted_inside(self, chunk):
        if not sent and (chunk.final if when == "final" else chunk.start == 0):
            sent.append(os.kill(os.getpid(), signal.SIGINT))
        return consume(self, chunk)

    monkeypatch.setattr(metrics.Accumulator, "__call__", interrupted_inside)
    rrd, summary = tmp_path / "s.rrd", tmp_path / "s.json"
    status = run("run", SHORT, "--set", "duration=30", "--set", "expect.after=1", "--out", str(rrd),
                 "--summary", str(summary))
    assert status == 130
    metrics_ = json.loads(summary.read_text())["runs"]["analytic"]["metrics"]
    assert metrics_["status"] == ("completed" if when == "final" else "interrupted")
    assert 0 < metrics_["end_time"] <= 30 and (metrics_["end_time"] == 30) == (when == "final")
    times, _ = read_series(rrd, "/analytic/tracking/position_error")
    assert times[-1] == pytest.approx(metrics_["end_time"])
    assert leftovers(tmp_path) == []
