"""Sweep executors: the same table on 1 and 2 pool workers and on a Dask LocalCluster (real scheduler
and workers over localhost TCP); a SIGKILLed worker costs only its cell (retried), on the pool and on
Dask; Ctrl-C keeps what finished; a payload whose worker dies twice is lost, the rest goes on.

Dask tests skip when the ``[dask]`` extra is missing, except where WMR_MJ_REQUIRE_DASK is set (CI):
there a missing Dask is a failure.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controllers import compiled
from wmr_mj.sweep.executors import ProcessPool, dask_available

SWEEP = Path(__file__).parent / "sweeps" / "pair.yaml"
# A worker's peak RSS: under 300 MB on the numpy paths. With the kernels on (extra [jit]) a worker also
# holds numba's LLVM and the compiled kernels: measured 2026-12-22 on this pair, 246 MB against 146 MB
# with WMR_MJ_JIT=0 (kernels loaded from numba's cache), 336 and 374 MB (pool, Dask) on a fresh clone,
# where the workers compile them.
WORKER_RSS_MB = 300 + (200 if compiled.active() else 0)


def _require_dask() -> None:
    if not dask_available():
        if os.environ.get("WMR_MJ_REQUIRE_DASK"):
            pytest.fail("WMR_MJ_REQUIRE_DASK is set but distributed is not importable (pip install '.[dask]')")
        pytest.skip("the [dask] extra is not installed")


def _sweep(folder: Path, *args: str, wait: bool = True):
    command = [sys.executable, "-m", "wmr_mj.cli", "sweep", str(folder / "pair.yaml"), *args]
    if not wait:
        return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return subprocess.run(command, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("sweep")
    (path / "pair.yaml").write_text(SWEEP.read_text())
    return path


@pytest.fixture(scope="module")
def one_worker(folder) -> str:
    proc = _sweep(folder, "--out-dir", str(folder / "one"), "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    return (folder / "one" / "results.csv").read_text()


def _children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def _is_spawned_worker(pid: int) -> bool:
    try:
        return b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def _spawned_children(pid: int) -> list[int]:
    return [p for p in _children(pid) if _is_spawned_worker(p)]


def _kill_a_worker_mid_sweep(proc: subprocess.Popen, out: Path, workers_of) -> None:
    """Once a cell has finished, SIGKILL one worker process (found by ``workers_of(pid)``)."""
    deadline = time.monotonic() + 300
    while not list((out / "cells").glob("*.json")):
        assert proc.poll() is None and time.monotonic() < deadline, "the sweep ended before a worker was killed"
        time.sleep(0.05)
    victims = workers_of(proc.pid)
    assert victims, "no worker process found"
    os.kill(victims[0], signal.SIGKILL)


def test_two_workers_give_the_table_of_one(folder, one_worker):
    proc = _sweep(folder, "--out-dir", str(folder / "two"), "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    assert (folder / "two" / "results.csv").read_text() == one_worker
    assert one_worker.count("\n") == 1 + 6 * 2
    assert proc.stderr == ""  # no progress line where stderr is not a terminal
    record = json.loads((folder / "two" / "sweep.json").read_text())
    assert record["ran"] == 6 and 0 < record["peak_worker_rss_mb"] < WORKER_RSS_MB


def test_a_dask_local_cluster_gives_the_table_of_the_pool(folder, one_worker):
    _require_dask()
    proc = _sweep(folder, "--out-dir", str(folder / "dask"), "--scheduler", "local", "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    assert (folder / "dask" / "results.csv").read_text() == one_worker
    assert proc.stderr == ""
    record = json.loads((folder / "dask" / "sweep.json").read_text())
    assert record["executor"] == "DaskCluster local" and 0 < record["peak_worker_rss_mb"] < WORKER_RSS_MB


@pytest.mark.slow
def test_a_killed_pool_worker_costs_only_its_cell_and_a_rerun_fills_the_gaps(folder, one_worker):
    out = folder / "killed_pool"
    proc = _sweep(folder, "--out-dir", str(out), "--workers", "2", wait=False)
    _kill_a_worker_mid_sweep(proc, out, _spawned_children)
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    record = json.loads((out / "sweep.json").read_text())
    assert record["worker_restarts"] == 1 and record["errors"] == {}
    assert (out / "results.csv").read_text() == one_worker  # the killed cell was run again
    cells = sorted((out / "cells").glob("*.json"))
    for path in cells[:2]:
        path.unlink()
    rerun = _sweep(folder, "--out-dir", str(out), "--workers", "2")
    assert rerun.returncode == 0, rerun.stderr
    assert "4 cell(s) already done, 2 run" in rerun.stdout
    assert (out / "results.csv").read_text() == one_worker


@pytest.mark.slow
def test_a_killed_dask_worker_costs_only_its_cell(folder, one_worker):
    _require_dask()
    out = folder / "killed_dask"
    proc = _sweep(folder, "--out-dir", str(out), "--scheduler", "local", "--workers", "2", wait=False)

    # LocalCluster's nannies run in the CLI process; each starts its worker as a child process
    _kill_a_worker_mid_sweep(proc, out, _spawned_children)
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    assert (out / "results.csv").read_text() == one_worker


@pytest.mark.slow
@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_keeps_the_finished_cells_and_writes_their_table(folder, one_worker, signum, status):
    """Ctrl-C (130) or SIGTERM (143, as for run) mid-sweep: the finished cells' table, no worker left."""
    out = folder / f"interrupted_{signum}"
    proc = _sweep(folder, "--out-dir", str(out), "--workers", "1", wait=False)
    deadline = time.monotonic() + 300
    while not list((out / "cells").glob("*.json")):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    workers = _children(proc.pid)
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == status, stderr
    assert "Traceback" not in stderr
    deadline = time.monotonic() + 10
    while [p for p in workers if Path(f"/proc/{p}").exists()] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in workers if Path(f"/proc/{p}").exists()], "no worker is left running"
    finished = len(list((out / "cells").glob("*.json")))
    table = (out / "results.csv").read_text().splitlines()
    assert 1 <= finished < 6 and len(table) == 1 + 2 * finished
    assert table == one_worker.splitlines()[:len(table)]  # the first cells, as the full run has them
    assert not [p for p in _children(proc.pid)]


def _dies_on_negative(value: int) -> int:
    if value < 0:
        os._exit(3)
    return value * 10


def test_a_payload_whose_worker_dies_twice_is_lost_and_the_rest_runs():
    with ProcessPool(_dies_on_negative, 2) as pool:
        done = {d.index: d for d in pool.run([1, -1, 2, 3])}
        assert pool.restarts == 2
    assert {i: d.value for i, d in done.items() if d.lost is None} == {0: 10, 2: 20, 3: 30}
    assert done[1].lost == "its worker died 2 times (last exit code 3)"


@pytest.mark.slow
def test_a_task_whose_dask_worker_dies_twice_is_lost_and_the_rest_runs():
    _require_dask()
    from wmr_mj.sweep.executors import DaskCluster

    with DaskCluster(_dies_on_negative, "local", 2) as cluster:
        done = {d.index: d for d in cluster.run([1, -1, 2, 3])}
    assert done[1].lost.startswith("KilledWorker"), done[1].lost
    # the neighbours computed, however the deaths fell: neither lost with the cell that killed their
    # worker (queued behind it) nor for a result that worker held (recomputed)
    assert {i: (d.value, d.lost) for i, d in done.items() if i != 1} == {0: (10, None), 2: (20, None), 3: (30, None)}
