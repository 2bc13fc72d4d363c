"""Wall time of the quick commands (``wmr-mj list``, ``schema``, ``--help``) in fresh processes, against 0.3 s.

    python benchmarks/cli_startup.py [--rounds 9] [--command "schema --ranges"]

Each round starts one new ``python -m wmr_mj.cli ...`` process per command (interleaved, so a busy
neighbour slows all commands alike) and times it from spawn to exit; a bare ``python -c pass`` is timed
alongside as the interpreter's own start-up. Prints, per command, the median, the lowest and highest of
the rounds, and whether the median is under the issue-22 target (0.3 s; a person waiting for a list of
names should not wait for numpy, scipy or MuJoCo to load).
"""

from __future__ import annotations

import argparse
import shlex
import statistics
import subprocess
import sys
import time

TARGET_SECONDS = 0.3
COMMANDS = ("list", "schema", "schema --ranges", "--help")


def seconds(arguments: list[str]) -> float:
    """Wall time of one fresh process running ``arguments``; SystemExit if it fails."""
    start = time.perf_counter()
    proc = subprocess.run(arguments, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{shlex.join(arguments)} exited {proc.returncode}:\n{proc.stderr}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--command", action="append", help="a wmr-mj command line to time (repeatable; "
                        f"default: {', '.join(COMMANDS)})")
    args = parser.parse_args()
    commands = {"python -c pass": [sys.executable, "-c", "pass"]}
    commands |= {f"wmr-mj {c}": [sys.executable, "-m", "wmr_mj.cli", *shlex.split(c)] for c in args.command or COMMANDS}
    times: dict[str, list[float]] = {label: [] for label in commands}
    for _ in range(args.rounds):
        for label, arguments in commands.items():
            times[label].append(seconds(arguments))
    print(f"{args.rounds} fresh processes each, interleaved; target {TARGET_SECONDS} s")
    print(f"{'command':<26} {'median [s]':>10} {'range [s]':>14}  target")
    for label, values in times.items():
        median = statistics.median(values)
        verdict = "" if label.startswith("python") else ("met" if median < TARGET_SECONDS else "MISSED")
        print(f"{label:<26} {median:>10.3f} {min(values):>6.3f}-{max(values):<7.3f}  {verdict}")


if __name__ == "__main__":
    main()
