"""Size of a scenario's default recording and peak memory of a long run, against the issue-12 budgets.

    python benchmarks/recording_size.py [--scenario paper_curve_lookahead] [--short 60] [--long 300] [--set FIELD=VALUE]

Runs ``wmr-mj run SCENARIO`` in child processes (each with its own peak RSS, read with ``os.wait4``):
once for ``--short`` seconds (default 60: the recording's size) and once for ``--long`` seconds
(default 300: the peak RSS), both plants, default recording settings unless ``--set`` changes them.
Prints the file sizes, bytes of recording per simulated second per plant, each run's peak RSS, and
the growth of the peak RSS per plant-step between the two durations (what a run keeps in memory per
step; ``docs/speed.md``, "Memory"). Budgets (issue 12): at most 100 kB per simulated second per plant,
12 MB for the 60 s ``paper_curve_lookahead``, a 300 s two-plant run below 400 MB.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

BUDGET_BYTES_PER_SECOND = 100e3
BUDGET_SHORT_FILE = 12e6
BUDGET_LONG_RSS = 400e6


def run(scenario: str, duration: float, out: Path, overrides: list[str]) -> tuple[int, int, int]:
    """(exit status, peak RSS in bytes, plants run) of ``wmr-mj run`` for ``duration`` seconds into ``out``."""
    command = [sys.executable, "-m", "wmr_mj.cli", "run", scenario, "--out", str(out), "--set", f"duration={duration}"]
    for item in overrides:
        command += ["--set", item]
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    output = child.stdout.read()
    _, status, usage = os.wait4(child.pid, 0)
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode not in (0, 3):
        raise SystemExit(f"{' '.join(command)} exited {child.returncode}:\n{output}")
    plants = sum(1 for line in output.splitlines() if line.split()[:1] in (["mujoco"], ["analytic"]))
    return child.returncode, usage.ru_maxrss * 1024, plants


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_curve_lookahead")
    parser.add_argument("--short", type=float, default=60.0, help="simulated seconds of the size run")
    parser.add_argument("--long", type=float, default=300.0, help="simulated seconds of the memory run")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD.PATH=VALUE")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        rows = []
        for duration in (args.short, args.long):
            out = Path(folder) / f"run_{duration:g}.rrd"
            status, rss, plants = run(args.scenario, duration, out, args.overrides)
            rows.append((duration, status, out.stat().st_size, rss, plants))
    print(f"{args.scenario}, both plants, --set {' '.join(args.overrides) or '(defaults)'}")
    print(f"{'simulated':>10} {'exit':>5} {'file [MB]':>10} {'B per sim. s per plant':>23} {'peak RSS [MB]':>14}")
    for duration, status, size, rss, plants in rows:
        print(f"{duration:>8g} s {status:>5} {size / 1e6:>10.2f} {size / (duration * plants):>23.0f} {rss / 1e6:>14.1f}")
    (short, _, short_size, short_rss, plants), (long, _, long_size, long_rss, _) = rows
    steps_per_second = 1000.0  # the scenario's dt of 1 ms
    per_step = (long_rss - short_rss) / ((long - short) * steps_per_second * plants)
    print(f"peak RSS growth: {per_step:.0f} B per plant-step ({args.long:g} s vs {args.short:g} s, at 1 ms)")
    print(f"budgets: {short_size / (short * plants) / 1e3:.1f} kB/s per plant (<= {BUDGET_BYTES_PER_SECOND / 1e3:g}), "
          f"{short_size / 1e6:.2f} MB at {short:g} s (<= {BUDGET_SHORT_FILE / 1e6:g} MB for 60 s), "
          f"{long_rss / 1e6:.0f} MB peak at {long:g} s (< {BUDGET_LONG_RSS / 1e6:g} MB for 300 s)")


if __name__ == "__main__":
    main()
