"""The memory estimate of a run (wmr_mj.run.memory) against the measured peak-RSS rise, per shipped scenario.

Each scenario runs in a fresh child process: it loads and checks the scenario (everything imported
and built that is not proportional to the run), resets the kernel's peak-RSS mark
(``/proc/self/clear_refs``), notes the RSS, runs every plant and writes the recording and the summary
to a temporary folder, then reads the peak. The rise is peak minus the RSS before the run; the
estimate is ``estimate_run_bytes`` for the same run. Each scenario is measured ``--rounds`` times
in interleaved rounds (the peak varies by up to ~20 % between identical runs: glibc's allocator
keeps freed blocks of the record in the heap after its mmap threshold has risen); the median is
compared with the estimate, and the acceptance band is +-20 %.

    python benchmarks/memory_estimate.py                 # every shipped scenario
    python benchmarks/memory_estimate.py circle ice_patch --set duration=30 --set expect.after=10
    python benchmarks/memory_estimate.py baseline_curve --batch 256 --set plants=[mujoco] --rounds 1

With ``--batch N`` each measurement runs N cells of the scenario (seeds 0 .. N-1) as one batch
(``wmr_mj.run.experiment.run_batch``, no recording, the summaries made as a sweep's worker makes
them) against ``wmr_mj.run.memory.estimate_batch_bytes``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

BAND = 0.20


def _status(field: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return float(line.split()[1]) * 1024
    raise RuntimeError(f"/proc/self/status has no {field}")


def measure_one(name: str, overrides: list[str]) -> dict:
    """Run scenario ``name`` in this process and return its estimate and measured rise [bytes]."""
    from wmr_mj.cli import _overrides
    from wmr_mj.outputs.summary import scenario_outputs
    from wmr_mj.run.experiment import run_scenario, weights_paths
    from wmr_mj.run.memory import estimate_run_bytes
    from wmr_mj.run.prepare import prepared

    scenario = prepared(name, _overrides(overrides))
    estimate = estimate_run_bytes(scenario)
    try:
        Path("/proc/self/clear_refs").write_text("5")
        reset = True
    except OSError:
        reset = False
    before = _status("VmRSS") if reset else max(_status("VmRSS"), _status("VmHWM"))
    with tempfile.TemporaryDirectory() as folder:
        # Written as by wmr-mj run (the recording as the run goes), weights where the scenario says: a
        # scenario that starts from them (paper_curve_learning_frozen) comes after the one that saves them.
        with scenario_outputs(scenario, Path(folder) / "run.rrd", Path(folder) / "run.json",
                              weights_paths(scenario)) as outputs:
            outcome = run_scenario(scenario, recording=outputs.recording)
            outputs.summarise(outcome)
    peak = _status("VmHWM")
    steps = sum(int(round(r.end_time / r.dt)) + 1 for r in outcome.results.values())  # simulated rows
    return {"name": name, "estimate": estimate.total, "rise": peak - before, "plant_steps": steps,
            "record": estimate.record, "recording": estimate.recording, "peak_reset": reset}


def measure_batch(name: str, overrides: list[str], size: int) -> dict:
    """Run ``size`` cells of scenario ``name`` as one batch in this process; the estimate and the rise [bytes]."""
    from wmr_mj.cli import _overrides
    from wmr_mj.outputs.summary import summary_dict
    from wmr_mj.run.experiment import run_batch
    from wmr_mj.run.memory import estimate_batch_bytes
    from wmr_mj.run.prepare import prepared

    fixed = _overrides(overrides)
    scenarios = [prepared(name, {**fixed, "seed": seed}, recording=False) for seed in range(size)]
    estimate = estimate_batch_bytes(scenarios)
    Path("/proc/self/clear_refs").write_text("5")
    before = _status("VmRSS")
    outcomes = run_batch(scenarios)
    summaries = [summary_dict(outcome) for outcome in outcomes]
    peak = _status("VmHWM")
    steps = sum(int(round(r.end_time / r.dt)) + 1 for o in outcomes for r in o.results.values())
    return {"name": f"{name} x {size}", "estimate": estimate.total, "rise": peak - before, "plant_steps": steps,
            "record": estimate.record, "recording": estimate.recording, "peak_reset": True,
            "peak_rss": peak, "cells": len(summaries)}


def _child(name: str, overrides: list[str], batch: int = 0) -> dict | str:
    extra = [item for o in overrides for item in ("--set", o)] + (["--batch", str(batch)] if batch else [])
    child = subprocess.run([sys.executable, __file__, "--one", name, *extra], capture_output=True, text=True,
                           check=False)
    if child.returncode != 0:
        return (child.stderr.strip().splitlines() or ["no output"])[-1]
    return json.loads(child.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", help="shipped names or files (default: every shipped scenario)")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--rounds", type=int, default=3, help="measurements per scenario, interleaved (default 3)")
    parser.add_argument("--batch", type=int, default=0, metavar="N",
                        help="measure N cells of each scenario run as one batch (no recording)")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # child mode
    args = parser.parse_args()
    if args.one:
        print(json.dumps(measure_batch(args.scenarios[0], args.overrides, args.batch) if args.batch
                         else measure_one(args.scenarios[0], args.overrides)))
        return 0
    from wmr_mj.resources import scenario_dir

    names = args.scenarios or sorted(path.stem for path in scenario_dir().glob("*.yaml"))
    rows: dict[str, list[dict]] = {name: [] for name in names}
    failures: dict[str, str] = {}
    for _ in range(args.rounds):  # interleaved: each round measures every scenario once
        for name in names:
            row = _child(name, args.overrides, args.batch)
            if isinstance(row, str):
                failures[name] = row
            else:
                rows[name].append(row)
    print(f"{'scenario':<24} {'plant-steps':>11} {'estimate MB':>11} {'measured MB (median, min-max)':>30} "
          f"{'ratio':>6}  within 20%")
    worst = 0.0
    for name in names:
        if name in failures or not rows[name]:
            print(f"{name:<24} failed: {failures.get(name)}")
            worst = float("inf")
            continue
        rises = sorted(r["rise"] for r in rows[name])
        median = statistics.median(rises)
        estimate = rows[name][0]["estimate"]
        ratio = estimate / median
        worst = max(worst, abs(ratio - 1.0))
        spread = f"{median / 1e6:.1f} ({rises[0] / 1e6:.1f}-{rises[-1] / 1e6:.1f})"
        print(f"{name:<24} {rows[name][0]['plant_steps']:>11} {estimate / 1e6:>11.1f} {spread:>30} {ratio:>6.2f}  "
              f"{'yes' if abs(ratio - 1) <= BAND else 'NO'}")
        if "peak_rss" in rows[name][0]:
            print(f"{'':<24} peak RSS of the process {max(r['peak_rss'] for r in rows[name]) / 2**30:.2f} GiB")
    print(f"largest deviation of the estimate from the median measured rise: {worst:.1%} (band {BAND:.0%}, "
          f"{args.rounds} interleaved rounds)")
    return 0 if worst <= BAND else 1


if __name__ == "__main__":
    sys.exit(main())
