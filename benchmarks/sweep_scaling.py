"""Sweep scaling: 8 cells of 10 s (MuJoCo, the reference controller on the circle) on a pool of 1 and
of 2 worker processes, and on a Dask LocalCluster of 2 workers; Dask's overhead per cell against the
pool, from the same cells and from cells of almost no work.

    python benchmarks/sweep_scaling.py [--rounds 5] [--no-dask]

Every executor is started (and has imported the cell code) before its timed part: start-up is
excluded. Rounds interleave the cases, so a slow spell of a shared machine spreads over all of
them; the figures are medians over rounds with the [min, max] spread. The ratio of a round is
the 1-worker time over the 2-worker time of that round. The target of issue 11 is >= 1.7x on 2 cores.

It also prints the CPU the cells received per second of wall time (the sum of their CPU times over
the round's wall time): about 1 for one worker and 2 for two on an idle 2-core machine. On a
loaded machine with the kernel's autogroup scheduling (``/proc/sys/kernel/sched_autogroup_enabled``),
CPU is shared fairly between sessions, not processes: a second worker then adds little CPU to
the session, and the wall-time ratio shows the machine, not the pool.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # see docs/speed.md: idle BLAS threads compete with the loop

from wmr_mj.sweep.cell import run_cell  # noqa: E402
from wmr_mj.sweep.executors import DaskCluster, ProcessPool, dask_available  # noqa: E402
from wmr_mj.sweep.sweep import load_sweep  # noqa: E402

TRIVIAL_TASKS = 200
SWEEP = """
name: scaling
base: circle
set: {{duration: {duration}, plants: [mujoco], expect: {{}}}}
product:
  terrain.floor_friction: [1.0, 0.95, 0.9, 0.85, 0.8, 0.75, 0.7, 0.65]
"""


def payloads(duration: float) -> list[dict]:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scaling.yaml"
        path.write_text(SWEEP.format(duration=duration))
        return [{"scenario": cell.scenario, "record": False} for cell in load_sweep(path).cells]


def timed(executor, work: list[dict]) -> tuple[float, list[dict]]:
    started = time.perf_counter()
    done = sorted(executor.run(work), key=lambda d: d.index)
    seconds = time.perf_counter() - started
    if any(d.lost or d.value["error"] for d in done):
        raise RuntimeError(f"a cell failed: {[d.lost or d.value['error'] for d in done]}")
    return seconds, [d.value for d in done]


def spread(values: list[float], unit: str = "s") -> str:
    return f"{statistics.median(values):.3f} {unit} [{min(values):.3f}, {max(values):.3f}]"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--no-dask", action="store_true", help="pool only")
    args = parser.parse_args(argv)
    use_dask = not args.no_dask and dask_available()
    cells, tiny = payloads(10.0), payloads(0.01) * 2
    times: dict[str, list[float]] = {"pool 1": [], "pool 2": [], "dask 2": [], "tiny pool 2": [], "tiny dask 2": []}
    cpu_rate: dict[str, list[float]] = {name: [] for name in times}
    peak: dict[str, float] = {}
    executors = {"pool 1": ProcessPool(run_cell, 1), "pool 2": ProcessPool(run_cell, 2)}
    if use_dask:
        executors["dask 2"] = DaskCluster(run_cell, "local", 2)
    for executor in executors.values():
        executor.start()
    # The executors' own cost per task, without a cell: len(()) as the task (2 workers each).
    trivial = {"pool 2": ProcessPool(len, 2), **({"dask 2": DaskCluster(len, "local", 2)} if use_dask else {})}
    per_task: dict[str, list[float]] = {name: [] for name in trivial}
    for executor in trivial.values():
        executor.start()
    try:
        for _ in range(args.rounds):
            for name, executor in trivial.items():
                started = time.perf_counter()
                list(executor.run([()] * TRIVIAL_TASKS))
                per_task[name].append((time.perf_counter() - started) / TRIVIAL_TASKS * 1e3)
    finally:
        for executor in trivial.values():
            executor.close()
    try:
        reference = None
        for round_number in range(args.rounds):
            for name, executor in executors.items():
                seconds, values = timed(executor, cells)
                times[name].append(seconds)
                cpu_rate[name].append(sum(v["cpu_seconds"] for v in values) / seconds)
                peak[name] = max(peak.get(name, 0.0), *(v["peak_rss_mb"] for v in values))
                metrics = [v["summary"]["runs"] for v in values]
                if reference is None:
                    reference = metrics
                elif metrics != reference:
                    raise RuntimeError(f"{name}: results differ from the first executor's")
                if name != "pool 1":
                    times[f"tiny {name}"].append(timed(executor, tiny)[0])
            print(f"round {round_number + 1}: " + ", ".join(f"{n} {t[-1]:.2f} s" for n, t in times.items() if t),
                  file=sys.stderr)
    finally:
        for executor in executors.values():
            executor.close()
    ratios = [one / two for one, two in zip(times["pool 1"], times["pool 2"])]
    print(f"8 cells of 10 s (MuJoCo, reference controller), {args.rounds} interleaved rounds, os.cpu_count() = "
          f"{os.cpu_count()}; medians [min, max]")
    for name in ("pool 1", "pool 2", "dask 2"):
        if times[name]:
            print(f"  {name:<8} {spread(times[name])}  ({statistics.median(times[name]) / len(cells):.3f} s per cell, "
                  f"peak worker memory {peak[name]:.0f} MB; CPU per wall second {spread(cpu_rate[name], '')})")
    print(f"  speed-up 2 vs 1 pool workers: {spread(ratios, 'x')}  (target >= 1.7x)")
    autogroup = Path("/proc/sys/kernel/sched_autogroup_enabled")
    load = os.getloadavg()[0]
    print(f"  load average {load:.1f} on {os.cpu_count()} cores, autogroup scheduling "
          f"{autogroup.read_text().strip() if autogroup.exists() else 'unknown'}")
    if use_dask:
        per_cell = [(d - p) / len(cells) * 1e3 for d, p in zip(times["dask 2"], times["pool 2"])]
        per_tiny = [(d - p) / len(tiny) * 1e3 for d, p in zip(times["tiny dask 2"], times["tiny pool 2"])]
        print(f"  Dask overhead per cell vs the pool (2 workers each), 10 s cells: {spread(per_cell, 'ms')}")
        print(f"  the same from {len(tiny)} cells of 0.01 s: {spread(per_tiny, 'ms')} "
              f"(pool {spread([t / len(tiny) * 1e3 for t in times['tiny pool 2']], 'ms')} per cell)")
    for name, values in per_task.items():
        print(f"  {name} cost per task without a cell ({TRIVIAL_TASKS} x len(())): {spread(values, 'ms')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
