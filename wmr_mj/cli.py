"""The ``wmr-mj`` command: run, check, list, audit scenarios headlessly, and print their schema.

Exit status: 0 completed (or all checks passed), 1 internal error or a failed check, 2 bad input,
3 a run diverged (its files are still written), 130 interrupted by Ctrl-C (files still written).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Sequence

EXIT_OK, EXIT_ERROR, EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


class _Progress:
    """A one-line progress bar on a terminal; silent when stderr is not a terminal."""

    def __init__(self, label: str, stream=sys.stderr):
        self.label, self.stream = label, stream
        self.active = stream.isatty()
        self.last = -1

    def __call__(self, fraction: float) -> None:
        if not self.active:
            return
        percent = int(100 * fraction)
        if percent == self.last:
            return
        self.last = percent
        filled = percent // 4
        self.stream.write(f"\r{self.label:<24} [{'#' * filled}{'.' * (25 - filled)}] {percent:3d}%")
        if percent >= 100:
            self.stream.write("\n")
        self.stream.flush()


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wmr-mj", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run scenarios on their plants, write an .rrd and a summary JSON for each")
    run.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                     help="path to a scenario YAML file or the name of a shipped scenario")
    run.add_argument("--plant", action="append", choices=("mujoco", "analytic"),
                     help="run only this plant (repeatable; default: the scenario's plants)")
    run.add_argument("--out", type=Path, help="Rerun recording to write, one scenario only (default: out/NAME.rrd)")
    run.add_argument("--summary", type=Path, help="summary JSON to write, one scenario only (default: beside the recording)")
    run.add_argument("--no-rrd", action="store_true", help="do not write a Rerun recording")
    run.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD.PATH=VALUE",
                     help="override a scenario field, e.g. --set terrain.floor_friction=0.2 (repeatable)")
    run.add_argument("--report", action="store_true",
                     help="also draw each recording's report (PNG figures, index.html) into NAME_report/ beside it")

    check = sub.add_parser("check", help="run scenarios and check their expect bounds (exit 1 on a violation)")
    check.add_argument("scenarios", nargs="+", help="scenario files or shipped names")
    check.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD.PATH=VALUE")
    check.add_argument("--out-dir", type=Path, help="also write each scenario's .rrd and summary here")

    _add_report_parser(sub)
    sweep = sub.add_parser("sweep", help="run every cell of a sweep file into one results table and robustness maps")
    sweep.add_argument("sweep_file", metavar="FILE", type=Path, help="a sweep YAML file (sweeps/*.yaml)")
    sweep.add_argument("--out-dir", type=Path, required=True, help="folder of cells/, results.csv, maps/ (resumable)")
    sweep.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                       help="worker processes (default: the number of cores); on --scheduler local, Dask workers")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on Dask: a scheduler address (tcp://host:8786) or 'local' for a LocalCluster (extra [dask])")
    sweep.add_argument("--record", action="store_true", help="also write each cell's Rerun recording (cells/KEY.rrd)")
    sweep.add_argument("--smoke", action="store_true", help="use the sweep file's reduced smoke block (CI)")
    sweep.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD.PATH=VALUE",
                       help="a fixed override added to the sweep's set block (repeatable)")

    listing = sub.add_parser("list", help="list the shipped scenarios")
    listing.add_argument("--controllers", action="store_true",
                         help="list the registered controller types instead (built-in and installed plug-ins)")
    sub.add_parser("schema", help="print the reference table of every scenario field (Markdown)")
    audit = sub.add_parser("audit", help="compare the MuJoCo model with the derived and printed analytic models")
    audit.add_argument("--model", help="MJCF file to audit (default: the shipped scene)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    args = _parser().parse_args(argv)
    from wmr_mj.scenario.definition import ScenarioError

    try:
        if args.command == "list":
            return _list_controllers() if args.controllers else _list()
        if args.command == "schema":
            from wmr_mj.scenario.definition import reference_table

            print(reference_table())
            return EXIT_OK
        if args.command == "audit":
            from wmr_mj import audit

            if args.model and not (Path(args.model).is_file() and Path(args.model).suffix == ".xml"):
                print(f"{args.model}: (file): not an .xml file (expected an MJCF scene file)", file=sys.stderr)
                return EXIT_BAD_INPUT
            try:
                return audit.main(["--model", args.model] if args.model else [])
            except ValueError as err:  # MuJoCo could not compile it, or it is not the wmr.xml layout
                print(f"{args.model}: (file): {err}", file=sys.stderr)
                return EXIT_BAD_INPUT
        if args.command == "run":
            return _run(args)
        if args.command == "report":
            return _report(args)
        if args.command == "sweep":
            return _sweep(args)
        return _check(args)
    except ScenarioError as err:
        for line in err.lines:
            print(line, file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("wmr-mj: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception:  # noqa: BLE001 - the CLI's last line of defence names the failure and exits 1
        traceback.print_exc()
        print("wmr-mj: internal error (the traceback above is a bug report)", file=sys.stderr)
        return EXIT_ERROR


def _overrides(items: list[str]) -> dict:
    from wmr_mj.scenario.definition import ScenarioError, parse_override

    pairs, problems = {}, []
    for item in items:
        try:
            key, value = parse_override(item)
        except ScenarioError as err:
            problems.extend(err.lines)
            continue
        pairs[key] = value
    if problems:
        raise ScenarioError(problems)
    return pairs


def _load(name: str, overrides: dict):
    """Load a scenario and check that its plants and controller can be built (else ScenarioError).

    Prints (stdout) each piece of external controller code the check loaded: it has run.
    """
    from wmr_mj.scenario.build import checked
    from wmr_mj.scenario.definition import load, resolve_path
    from wmr_mj.scenario.registry import loaded

    before = len(loaded())
    try:
        return checked(load(name, overrides), str(resolve_path(name)))
    finally:
        for line in loaded()[before:]:
            print(f"loaded external code: {line}", flush=True)


def _list_controllers() -> int:
    from wmr_mj.scenario.registry import CONTROLLERS

    for name, origin, description in CONTROLLERS.rows():
        print(f"{name:<16} {origin:<12} {description}" if origin == "built-in" else f"{name:<16} {origin}: {description}")
    return EXIT_OK


def _list() -> int:
    from wmr_mj.resources import scenario_dir
    from wmr_mj.scenario.definition import ScenarioError, load

    for path in sorted(scenario_dir().glob("*.yaml")):
        try:
            scenario = load(str(path))
        except ScenarioError as err:
            print(f"{path.stem:<24} INVALID: {err.lines[0]}")
            continue
        summary = scenario.description.strip().splitlines()[0] if scenario.description.strip() else ""
        print(f"{scenario.name:<24} {'+'.join(scenario.plants):<16} {summary}")
    return EXIT_OK


def _execute(scenario, plants, out, summary_path, write_rrd: bool):
    from wmr_mj.run.experiment import run_scenario
    from wmr_mj.outputs.summary import scenario_outputs

    started = time.perf_counter()
    with scenario_outputs(scenario, out if write_rrd else None, summary_path) as outputs:
        outcome = run_scenario(scenario, plants=plants, progress_factory=lambda plant: _Progress(f"{scenario.name}/{plant}"),
                               recording=outputs.recording)
        outputs.summarise(outcome)
    return outcome, time.perf_counter() - started, outputs.written


def _run(args) -> int:
    from wmr_mj.scenario.definition import ScenarioError

    if len(args.scenarios) > 1 and (args.out or args.summary):
        raise ScenarioError(["--out, --summary: name the files of one scenario (expected one SCENARIO with them)"])
    if args.no_rrd and args.out:
        raise ScenarioError(["--out: names a recording that --no-rrd says not to write (expected one of the two)"])
    if args.report:
        _check_report_possible(args.no_rrd)
    overrides = _overrides(args.overrides)
    scenarios, problems = [], []
    for name in args.scenarios:
        try:
            scenario = _load(name, overrides)
        except ScenarioError as err:
            problems.extend(err.lines)
            continue
        problems.extend(f"--plant {p}: not among the plants of {scenario.name} ({', '.join(scenario.plants)})"
                        for p in args.plant or () if p not in scenario.plants)
        scenarios.append(scenario)
    if problems:
        raise ScenarioError(problems)
    targets = []
    for scenario in scenarios:
        out = args.out or Path("out") / f"{scenario.name}.rrd"
        targets.append((scenario, out, args.summary or out.with_suffix(".json")))
    problems = [line for _, out, summary in targets for line in _output_problems(out, summary, not args.no_rrd)]
    if problems:
        raise ScenarioError(problems)
    codes = []
    for scenario, out, summary in targets:
        outcome, wall, written = _execute(scenario, args.plant, out, summary, not args.no_rrd)
        print(f"== {scenario.name}")
        _print_metrics(outcome)
        simulated = sum(r.end_time for r in outcome.results.values())
        pace = f" ({wall / simulated:.3f} s per simulated s)" if simulated > 0 else ""
        print(f"wall time {wall:.1f} s for {simulated:.1f} s simulated{pace}")
        for path in written:
            print(f"wrote {path}")
        if not args.no_rrd:
            print(f"open it with: rerun {out}")
        if args.report:
            _write_report(out)
        codes.append(_status_code(outcome))
        if codes[-1] == EXIT_INTERRUPTED:
            break
    return max(codes)


def _add_report_parser(sub) -> None:
    report = sub.add_parser("report", help="draw PNG figures and one HTML page of a recording or a sweep folder")
    report.add_argument("source", type=Path, metavar="RUN.rrd|SWEEP_DIR",
                        help="a recording written by wmr-mj run, or a sweep's output folder (with maps/index.json)")
    report.add_argument("--out-dir", type=Path,
                        help="folder for the figures and index.html (default: NAME_report/ beside a recording, "
                             "report/ inside a sweep folder)")


def _report(args) -> int:
    """``wmr-mj report``: exit 2 with one line per problem if the source cannot be reported on."""
    from wmr_mj.outputs.report import ReportError, default_out_dir

    try:
        _write_report(args.source, args.out_dir or default_out_dir(args.source))
    except ReportError as err:
        for line in err.lines:
            print(line, file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def _write_report(source: Path, out_dir: Path | None = None) -> None:
    from wmr_mj.outputs.report import PAGE_NAME, default_out_dir, write_report

    out_dir = out_dir or default_out_dir(source)
    written = write_report(source, out_dir)
    print(f"wrote {len(written) - 1} figure(s) and {out_dir / PAGE_NAME}")


def _check_report_possible(no_rrd: bool) -> None:
    """Before any run: --report needs the recording and matplotlib (else ScenarioError, exit 2)."""
    from wmr_mj.outputs.report import ReportError, require_matplotlib
    from wmr_mj.scenario.definition import ScenarioError

    if no_rrd:
        raise ScenarioError(["--report: draws from the recording that --no-rrd says not to write (expected one of the two)"])
    try:
        require_matplotlib()
    except ReportError as err:
        raise ScenarioError(err.lines) from None


def _output_problems(rrd: Path, summary: Path, write_rrd: bool) -> list[str]:
    """What would make writing the outputs fail after the simulation: checked before it starts."""
    paths = [("--summary", summary)] + ([("--out", rrd)] if write_rrd else [])
    problems = []
    if write_rrd and rrd.resolve() == summary.resolve():
        problems.append(f"--out, --summary: both name {rrd} (expected two different files)")
    for option, path in paths:
        if path.is_dir():
            problems.append(f"{option} {path}: is a folder (expected a file name)")
            continue
        folder = path.parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not (folder.is_dir() and os.access(folder, os.W_OK | os.X_OK)):
            problems.append(f"{option} {path}: {folder} is not a writable folder (expected somewhere files can be written)")
    return problems


def _status_code(outcome) -> int:
    """130 if a run was interrupted, else 3 if one diverged, else 0 (the worst status wins)."""
    statuses = {r.status for r in outcome.results.values()}
    if "interrupted" in statuses:
        return EXIT_INTERRUPTED
    if "diverged" in statuses:
        return EXIT_DIVERGED
    return EXIT_OK


def _fmt(value: float, digits: int = 4) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}g}"


def _print_metrics(outcome) -> None:
    header = f"{'plant':<9} {'status':<22} {'rms [m]':>9} {'max [m]':>9} {'|tau| [Nm]':>10} {'cost':>9} {'slip [m/s]':>10}"
    print(header)
    for plant, m in outcome.metrics.items():
        status = m.status if not m.cause else f"{m.status}:{m.cause}@{m.end_time:.2f}s"
        print(f"{plant:<9} {status:<22} {_fmt(m.rms_error):>9} {_fmt(m.max_error):>9} {_fmt(m.max_torque):>10} "
              f"{_fmt(m.cost):>9} {_fmt(m.max_slip):>10}")


def _check(args) -> int:
    from wmr_mj.scenario.definition import ScenarioError

    overrides = _overrides(args.overrides)
    scenarios, problems = [], []
    for name in args.scenarios:
        try:
            scenarios.append(_load(name, overrides))
        except ScenarioError as err:
            problems.extend(err.lines)
    if args.out_dir:
        problems.extend(line for scenario in scenarios for line in _output_problems(
            args.out_dir / f"{scenario.name}.rrd", args.out_dir / f"{scenario.name}.json", True))
    if problems:
        raise ScenarioError(problems)
    failed = 0
    print(f"{'scenario':<24} {'plant':<9} {'metric':<18} {'bound':<28} {'measured':<22} pass")
    for scenario in scenarios:
        out = args.out_dir / f"{scenario.name}.rrd" if args.out_dir else None
        summary = out.with_suffix(".json") if out else None
        outcome, wall, _ = _execute(scenario, None, out, summary, out is not None)
        if _status_code(outcome) == EXIT_INTERRUPTED:
            print(f"{scenario.name:<24} interrupted: the remaining scenarios were not checked")
            return EXIT_INTERRUPTED
        for plant, rows in outcome.checks.items():
            for row in rows:
                failed += not row.passed
                print(f"{scenario.name:<24} {plant:<9} {row.metric:<18} {row.bound:<28} {row.measured:<22} "
                      f"{'ok' if row.passed else 'FAIL'}")
        print(f"{scenario.name:<24} wall time {wall:.1f} s")
    print(f"{failed} bound(s) violated" if failed else "all bounds met")
    return EXIT_ERROR if failed else EXIT_OK


def _sweep(args) -> int:
    from wmr_mj.run import executors
    from wmr_mj.run.cell import run_cell
    from wmr_mj.run.sweep import load_sweep
    from wmr_mj.run.sweep_job import run_sweep
    from wmr_mj.scenario.definition import ScenarioError

    problems = []
    if args.workers < 1:
        problems.append(f"--workers {args.workers}: expected a whole number >= 1")
    if args.scheduler is not None and not executors.dask_available():
        problems.append(f"--scheduler {args.scheduler}: Dask is not installed (expected pip install 'wmr-mj[dask]')")
    problems.extend(line for line in _output_problems(args.out_dir / "results.csv", args.out_dir / "sweep.json", False))
    if problems:
        raise ScenarioError(problems)
    sweep = load_sweep(args.sweep_file, smoke=args.smoke, overrides=_overrides(args.overrides))
    if args.scheduler is None:
        executor = executors.ProcessPool(run_cell, min(args.workers, max(1, len(sweep.cells))))
    else:
        executor = executors.DaskCluster(run_cell, args.scheduler, args.workers)
    print(f"== sweep {sweep.name}: {len(sweep.cells)} cells, {type(executor).__name__} of {executor.workers} worker(s)")
    try:
        report = run_sweep(sweep, args.out_dir, executor, record=args.record)
    except ConnectionError as err:
        raise ScenarioError([str(err)]) from None
    print(f"{report.skipped} cell(s) already done, {report.ran} run, {len(report.errors)} error(s), "
          f"wall time {report.seconds:.1f} s, peak worker memory {report.peak_rss_mb:.0f} MB")
    for index, message in sorted(report.errors.items()):
        print(f"cell {index}: error: {message}")
    if report.checks:
        print(f"{'expectation':<36} {'group':<44} {'bound':<28} {'measured':<40} pass")
        for c in report.checks:
            print(f"{c.expectation:<36} {c.group:<44} {c.bound:<28} {c.measured:<40} {'ok' if c.passed else 'FAIL'}")
    for path in report.written:
        print(f"wrote {path}")
    if report.interrupted:
        print("wmr-mj: interrupted: the table holds the cells that finished", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_ERROR if report.errors or report.failed_checks else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
