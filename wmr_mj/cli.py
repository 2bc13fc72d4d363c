"""The wmr-mj command: run, check, list, audit scenarios headlessly, and print their schema.

Exit status: 0 completed (or all checks passed), 1 internal error, a failed check, an output that
could not be written or a controller that raised or returned no torque mid-run (its files are still
written), 2 bad input, 3 a run diverged (its files are still written), 130 interrupted by Ctrl-C,
143 by SIGTERM (what was simulated is still written). The whole contract (signals,
outputs, limits, memory budget) is in docs/run_contract.md.

For subcommands (one function each, ``_run``, ``_check``, ...), two shared helpers keep it:

- ``wmr_mj.run.prepare.prepared(name, overrides, plants, memory_budget, recording)`` turns a
  scenario file or name into a scenario that is safe to run (limits, ranges, built once, memory
  budget), or raises ``ScenarioError`` (exit 2, one line per problem);
- ``_outputs_ready(outputs, recording)`` checks every file the invocation will write with
  ``wmr_mj.outputs.targets.check_outputs`` (a list of ``Output(label, path)``), all at once and
  before the first step, then creates their folders; a problem raises ``ScenarioError``.

Run the simulation and write its files inside ``wmr_mj.run.signals.deferred()`` and finish with
``signals.exit_status(code)``: a signal then stops the simulation, the files are still written,
and the status is 130 / 143.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import textwrap
import time
import traceback
from pathlib import Path
from typing import Sequence

from wmr_mj.run.signals import EXIT_SIGINT as EXIT_INTERRUPTED, EXIT_SIGTERM as EXIT_TERMINATED  # noqa: F401

EXIT_OK, EXIT_ERROR, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 1, 2, 3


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
    parser = argparse.ArgumentParser(prog="wmr-mj",
                                     description="Run, check, list and audit wmr-mj scenarios headlessly; print their schema.",
                                     epilog="Exit status: 0 ok, 1 failed check, error or a controller that raised, 2 bad input, 3 diverged, "
                                            "130 Ctrl-C, 143 SIGTERM (docs/run_contract.md).")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run scenarios on their plants, write an .rrd and a summary JSON for each")
    run.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                     help="path to a scenario YAML file or the name of a shipped scenario")
    run.add_argument("--plant", action="append", choices=("mujoco", "analytic"),
                     help="run only this plant (repeatable; default: the scenario's plants)")
    run.add_argument("--out", type=Path, help="Rerun recording to write, one scenario only (default: OUT_DIR/STEM.rrd, "
                                              "STEM the scenario file's, which for a shipped name is the name)")
    run.add_argument("--summary", type=Path, help="summary JSON to write, one scenario only (default: beside the recording)")
    run.add_argument("--out-dir", type=Path, default=Path("out"), metavar="DIR",
                     help="folder of the recordings and summaries not named by --out / --summary (default: out)")
    run.add_argument("--no-rrd", action="store_true", help="do not write a Rerun recording")
    _add_common(run)
    run.add_argument("--report", action="store_true",
                     help="also draw each recording's report (PNG figures, index.html) into NAME_report/ beside it")

    check = sub.add_parser("check", help="run scenarios and check their expect bounds (exit 1 on a violation)")
    check.add_argument("scenarios", nargs="*", metavar="SCENARIO", help="scenario files or shipped names")
    check.add_argument("--all", action="store_true", help="check every shipped scenario (from any folder)")
    check.add_argument("--out-dir", type=Path, metavar="DIR", help="also write each scenario's .rrd and summary here")
    _add_common(check)

    _add_report_parser(sub)
    sweep = sub.add_parser("sweep", help="run every cell of a sweep file into one results table and robustness maps")
    sweep.add_argument("sweep_file", metavar="FILE", type=Path, help="a sweep YAML file (sweeps/*.yaml)")
    sweep.add_argument("--out-dir", type=Path, required=True, help="folder of cells/, results.csv, maps/ (resumable)")
    sweep.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                       help="worker processes (default: the number of cores); on --scheduler local, Dask workers")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on Dask: a scheduler address (tcp://host:8786) or 'local' for a LocalCluster (extra [dask])")
    sweep.add_argument("--record", action="store_true", help="also write each cell's Rerun recording (cells/KEY.rrd)")
    sweep.add_argument("--batch", type=int, default=None, metavar="N",
                       help="most cells stepped together in one batch (default: the cells shared out over the "
                            "workers when that is 16 or more, at most 256, else 1: cell by cell); see docs/sweeps.md")
    sweep.add_argument("--batch-threads", type=int, default=1, metavar="T",
                       help="threads of each batch's MuJoCo simulations (default 1: the workers take the cores)")
    sweep.add_argument("--smoke", action="store_true", help="use the sweep file's reduced smoke block (CI)")
    sweep.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD.PATH=VALUE",
                       help="a fixed override added to the sweep's set block (repeatable)")
    sweep.add_argument("--max-cells", type=int, default=None, metavar="N",
                       help="refuse a sweep of more than N cells, counted before any is built (default: 100000)")

    validate = sub.add_parser("validate", help="run what the paper's claims need on both plants; write claims.json, "
                                               "the figures and index.html (docs/validate.md)")
    validate.add_argument("--out-dir", type=Path, default=Path("out/validate"), metavar="DIR",
                          help="folder of claims.json, index.html, the figures and the linked scenarios (default: out/validate)")
    validate.add_argument("--plant", action="append", choices=("mujoco", "analytic"),
                          help="judge only this plant (repeatable; default: both)")
    validate.add_argument("--seeds", type=int, metavar="N",
                          help="seeds 0..N-1 of each seed study (default: 8; 2 with --reduced)")
    validate.add_argument("--reduced", action="store_true",
                          help="CI's form: 2 seeds unless --seeds, and runs stopped where their claim is decided")
    validate.add_argument("--readme", type=Path, metavar="FILE",
                          help="also rewrite the generated claims block of this README from the new claims.json")

    listing = sub.add_parser("list", help="list the shipped scenarios")
    listing.add_argument("--controllers", action="store_true",
                         help="list the registered controller types instead (built-in and installed plug-ins)")
    schema = sub.add_parser("schema", help="print the reference table of every scenario field (Markdown)")
    schema.add_argument("--ranges", action="store_true", help="print the accepted range of every numeric field instead")
    audit = sub.add_parser("audit", help="compare the MuJoCo model with the derived and printed analytic models")
    audit.add_argument("--model", help="MJCF file to audit (default: the shipped scene)")
    return parser


def _add_common(command: argparse.ArgumentParser) -> None:
    command.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD.PATH=VALUE",
                         help="override a scenario field, e.g. --set terrain.floor_friction=0.2 (repeatable)")
    command.add_argument("--memory-budget", metavar="SIZE",
                         help="refuse a run estimated to need more memory than this, e.g. 8G or 500M "
                              "(default: WMR_MJ_MEMORY_BUDGET or 4G)")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    from wmr_mj.run import signals

    restore = signals.install() if _in_main_thread() else (lambda: None)
    # Rerun's own log lines would add to the one line a failed write gets (set RUST_LOG to see them).
    os.environ.setdefault("RUST_LOG", "off")
    try:
        _quiet_when_stdout_closes()
        args = _parser().parse_args(argv)
        return _dispatch(args)
    except KeyboardInterrupt as interrupt:  # before any simulation started: nothing to keep
        print("wmr-mj: interrupted before a simulation started; nothing was written", file=sys.stderr)
        return signals.status_of(interrupt)
    finally:
        restore()


def _dispatch(args) -> int:
    # Before the imports below (the outputs, numpy): list reads only the files, schema a shipped table.
    if args.command == "list" and not args.controllers:
        return _list()
    if args.command == "schema" and args.ranges:
        from wmr_mj.checks.limits import range_table

        print(range_table())
        return EXIT_OK
    if args.command == "schema":
        from wmr_mj.scenario.shipped_reference import shipped_table

        table = shipped_table()
        if table is None:  # an installed plug-in's fields: only the live schema knows them
            from wmr_mj.scenario.definition import reference_table

            table = reference_table()
        print(table)
        return EXIT_OK
    from wmr_mj.outputs.summary import OutputError
    from wmr_mj.scenario.definition import ScenarioError

    try:
        if args.command == "list":
            return _list_controllers() if args.controllers else _list()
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
        if args.command == "validate":
            return _validate(args)
        return _check(args)
    except ScenarioError as err:
        for line in err.lines:
            print(line, file=sys.stderr)
        return EXIT_BAD_INPUT
    except OutputError as err:
        print(f"wmr-mj: {err.line}", file=sys.stderr)
        return EXIT_ERROR
    except Exception as err:  # noqa: BLE001 - the CLI's last line of defence names the failure and exits 1
        signalled = err
        while signalled is not None and not isinstance(signalled, KeyboardInterrupt):
            signalled = signalled.__cause__ or signalled.__context__
        if signalled is not None:  # a signal inside an extension's import (mujoco's init: ImportError chains)
            raise signalled from None
        traceback.print_exc()
        print("wmr-mj: internal error (the traceback above is a bug report)", file=sys.stderr)
        return EXIT_ERROR


def _in_main_thread() -> bool:
    """Signal handlers can only be installed from the main thread (tests may call main from others)."""
    import threading

    return threading.current_thread() is threading.main_thread()


class _ClosedPipeSafe:
    """stdout that turns into a sink when its reader goes away (``wmr-mj list | head -1``): the
    command goes on (a run still writes its files) and ends with its own status, without a traceback."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._to_sink()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._to_sink()

    def _to_sink(self) -> None:
        sink = os.open(os.devnull, os.O_WRONLY)
        os.dup2(sink, self._stream.fileno())
        os.close(sink)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def _quiet_when_stdout_closes() -> None:
    if not isinstance(sys.stdout, _ClosedPipeSafe) and hasattr(sys.stdout, "fileno"):
        try:
            sys.stdout.fileno()
        except (OSError, ValueError):  # captured by a test harness: nothing to protect
            return
        sys.stdout = _ClosedPipeSafe(sys.stdout)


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


def _load(name: str, overrides: dict, args, plants=None, recording: bool = True):
    """A scenario safe to run (``prepare.prepared``), within the memory budget of ``--memory-budget``.

    Prints (stdout) each piece of external controller code the check loaded: it has run.
    """
    from wmr_mj.run.memory import parse_size
    from wmr_mj.run.prepare import prepared
    from wmr_mj.scenario.definition import ScenarioError
    from wmr_mj.scenario.registry import loaded

    budget = None
    if args.memory_budget is not None:
        try:
            budget = parse_size(args.memory_budget)
        except ValueError as err:
            raise ScenarioError([f"--memory-budget {err}"]) from None
    before = len(loaded())
    try:
        return prepared(name, overrides, plants, budget, recording)
    finally:
        for line in loaded()[before:]:
            print(f"loaded external code: {line}", flush=True)


def _outputs_ready(outputs, recording: bool, inputs=()) -> None:
    """Check every output of the invocation at once (``check_outputs``; none may be one of the
    ``inputs``, the scenario files it reads), then create their folders.

    Raises ScenarioError (exit 2) with one line per problem; nothing is created then.
    """
    from wmr_mj.outputs.targets import check_outputs, make_folders
    from wmr_mj.run import signals
    from wmr_mj.scenario.definition import ScenarioError

    with signals.deferred():  # the checks create and remove probe files: never leave one behind
        problems = check_outputs(outputs, recording, inputs)
        if not problems:
            make_folders(outputs)
    if problems:
        raise ScenarioError(problems)
    signals.deliver_pending()


def _sources(names) -> list:
    """The scenario files named on the command line, as inputs no output may overwrite."""
    from wmr_mj.outputs.targets import Output
    from wmr_mj.scenario.definition import resolve_path

    return [Output("scenario", resolve_path(name)) for name in names]


def _list_controllers() -> int:
    from wmr_mj.scenario.registry import CONTROLLERS

    for name, origin, description in CONTROLLERS.rows():
        print(f"{name:<16} {origin:<12} {description}" if origin == "built-in" else f"{name:<16} {origin}: {description}")
    return EXIT_OK


def _list() -> int:
    """One line per shipped scenario: name, plants, the description shortened at a phrase boundary.

    Read from the files alone (YAML, no validation: ``wmr-mj check --all`` validates and runs them, a
    test loads every one), so that it answers without importing numpy or the scenario schema; a file
    without a name, plants or description goes through ``load`` (its default plants, or INVALID).
    """
    from wmr_mj.resources import scenario_dir
    from wmr_mj.checks import limits

    rows = []
    for path in sorted(scenario_dir().glob("*.yaml")):
        try:
            data, _ = limits.parse_yaml(limits.read_text(path))
        except Exception:  # noqa: BLE001 - load() below names the problem in its own words
            data = None
        fields = data if isinstance(data, dict) else {}
        name, plants, description = fields.get("name"), fields.get("plants"), fields.get("description")
        if not (isinstance(name, str) and isinstance(plants, list) and isinstance(description, str)):
            from wmr_mj.scenario.definition import ScenarioError, load

            try:
                scenario = load(str(path))
            except ScenarioError as err:
                rows.append((path.stem, "INVALID", err.lines[0]))
                continue
            name, plants, description = scenario.name, scenario.plants, scenario.description
        rows.append((name, "+".join(map(str, plants)), " ".join(description.split())))
    name_width = max(len(row[0]) for row in rows)
    plants_width = max(len(row[1]) for row in rows)
    width = max(40, shutil.get_terminal_size((120, 24)).columns - name_width - plants_width - 2)
    for name, plants, description in rows:
        print(f"{name:<{name_width}} {plants:<{plants_width}} {_shorten(description, width)}")
    return EXIT_OK


def _shorten(text: str, width: int) -> str:
    """``text`` if it fits in ``width``, else its longest start ending a phrase (at , ; : . or a closing
    parenthesis, outside parentheses) that fits with " ...", else its longest start of whole words."""
    if len(text) <= width:
        return text
    room = width - len(" ...")
    depth, phrase_end = 0, 0
    for position, char in enumerate(text[:room]):
        depth += {"(": 1, ")": -1}.get(char, 0)
        ends = char in ",;:." and depth == 0 or char == ")" and depth == 0
        if ends and (position + 1 == len(text) or text[position + 1] == " "):
            phrase_end = position + 1
    if phrase_end:
        return text[:phrase_end] + " ..."
    return textwrap.shorten(text, width=width, placeholder=" ...")


def _output_stem(name_or_path: str) -> str:
    """The stem of a run's default outputs: the scenario file's, so that a copy of a shipped file
    (``my_study.yaml`` still saying ``name: circle``) writes ``my_study.rrd`` and never overwrites
    another scenario's outputs; a shipped name's file is named after it (``circle`` -> ``circle``)."""
    from wmr_mj.scenario.definition import resolve_path

    return resolve_path(name_or_path).stem


def _execute(scenario, plants, out, summary_path, write_rrd: bool, weights: dict | None = None):
    """Run ``scenario`` and write its files as it runs; signals stop the simulation but not the writing."""
    from wmr_mj.outputs.summary import scenario_outputs
    from wmr_mj.run import signals
    from wmr_mj.run.experiment import run_scenario

    started = time.perf_counter()
    with signals.deferred(), scenario_outputs(scenario, out if write_rrd else None, summary_path, weights) as outputs:
        outcome = run_scenario(scenario, plants=plants, progress_factory=lambda plant: _Progress(f"{scenario.name}/{plant}"),
                               recording=outputs.recording)
        wall = time.perf_counter() - started
        outputs.summarise(outcome)
    return outcome, wall, outputs.written


def _run(args) -> int:
    from wmr_mj.outputs.targets import Output
    from wmr_mj.run import signals
    from wmr_mj.run.experiment import weights_paths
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
            scenario = _load(name, overrides, args, args.plant, not args.no_rrd)
        except ScenarioError as err:
            problems.extend(err.lines)
            continue
        problems.extend(f"--plant {p}: not among the plants of {scenario.name} ({', '.join(scenario.plants)})"
                        for p in args.plant or () if p not in scenario.plants)
        scenarios.append((name, scenario))
    if problems:
        raise ScenarioError(list(dict.fromkeys(problems)))  # an override's problem once, whatever the scenarios
    targets, outputs = [], []
    for name, scenario in scenarios:
        out = args.out or args.out_dir / f"{_output_stem(name)}.rrd"
        summary = args.summary or out.with_suffix(".json")
        weights = weights_paths(scenario, args.plant)
        targets.append((scenario, out, summary, weights))
        mine = "" if len(scenarios) == 1 else f"{name}: "
        if not args.no_rrd:
            outputs.append(Output(f"{mine}--out" if args.out else f"{mine}recording", out))
        outputs.append(Output(f"{mine}--summary" if args.summary else f"{mine}summary", summary))
        outputs.extend(Output(f"{mine}controller.save_weights ({plant})", path) for plant, path in weights.items())
        if args.report:
            from wmr_mj.outputs.report import PAGE_NAME, default_out_dir

            outputs.append(Output(f"{mine}--report", default_out_dir(out) / PAGE_NAME))
    _outputs_ready(outputs, recording=not args.no_rrd, inputs=_sources(args.scenarios))
    codes = []
    for scenario, out, summary, weights in targets:
        if signals.pending():
            break
        outcome, wall, written = _execute(scenario, args.plant, out, summary, not args.no_rrd, weights)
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
        _explain_outcome(outcome, codes[-1], args.plant)
        if codes[-1] == EXIT_INTERRUPTED:
            break
    return signals.exit_status(max(codes, default=EXIT_OK))


def _validate(args) -> int:
    """``wmr-mj validate``: the runs of the claims catalogue, their verdicts checked, then the folder."""
    from wmr_mj.outputs.summary import provenance
    from wmr_mj.outputs.targets import Output
    from wmr_mj.run import signals
    from wmr_mj.scenario.definition import ScenarioError
    from wmr_mj.validate import claims, document, evidence, figures, page

    seeds = args.seeds if args.seeds is not None else (2 if args.reduced else 8)
    if seeds < 1:
        raise ScenarioError([f"--seeds {seeds}: expected a whole number >= 1"])
    if args.readme is not None:
        _readme_block_replaced(args.readme, "")  # before any run: the file has the block
    plants = [p for p in claims.PLANTS if p in (args.plant or claims.PLANTS)]
    _outputs_ready([Output("validate", args.out_dir / page.CLAIMS_NAME), Output("validate", args.out_dir / page.PAGE_NAME)],
                   recording=False)
    needed = claims.runs(claims.CLAIMS)
    wanted = {run.key: {t.metric for c in claims.CLAIMS for t in c.tests() if t.run.key == run.key} for run in needed}
    started = time.perf_counter()
    try:
        measured = evidence.collect(needed, lambda run: wanted[run.key], plants, seeds, args.reduced,
                                    keep=[key for key, _ in figures.CONTROLLERS.values()],
                                    progress=lambda line: print(f"running {line}", flush=True))
    except evidence.Interrupted as stopped:
        print(f"wmr-mj validate: interrupted during {stopped}; nothing was written", file=sys.stderr)
        return signals.exit_status(EXIT_INTERRUPTED)
    built = document.build_document(measured, plants, seeds, args.reduced, provenance())
    problems = document.audit_document(built)
    written, note = page.write_validation(built, measured.results, args.out_dir)
    if note:
        print(f"wmr-mj validate: {note}", file=sys.stderr)
    for entry in built["claims"]:
        verdicts = "; ".join(f"{p}: {v['verdict']}" + (f" ({v['change']})" if v["change"] else "")
                             for p, v in entry["plants"].items())
        print(f"{entry['id']:<18} {verdicts}")
    print(f"wall time {time.perf_counter() - started:.0f} s; wrote {len(written)} files in {args.out_dir}, "
          f"open {args.out_dir / page.PAGE_NAME}")
    if args.readme is not None and not problems:
        from wmr_mj.outputs.atomic import write_text

        write_text(args.readme, _readme_block_replaced(args.readme, document.readme_block(built)))  # read again: edits made meanwhile stay
        print(f"rewrote the claims block of {args.readme}")
    for line in problems:
        print(f"wmr-mj validate: claims.json inconsistent: {line}", file=sys.stderr)
    return EXIT_ERROR if problems else EXIT_OK


def _readme_block_replaced(readme: Path, block: str) -> str:
    """The text of ``readme`` with its generated claims block replaced by ``block`` (else ScenarioError, exit 2)."""
    from wmr_mj.scenario.definition import ScenarioError
    from wmr_mj.validate.document import replace_readme_block

    try:
        return replace_readme_block(readme.read_text(), block)
    except (OSError, ValueError) as err:
        raise ScenarioError([f"--readme {readme}: {err}"]) from None


def _add_report_parser(sub) -> None:
    report = sub.add_parser("report", help="draw PNG figures and one HTML page of a recording or a sweep folder")
    report.add_argument("source", type=Path, metavar="RUN.rrd|SWEEP_DIR",
                        help="a recording written by wmr-mj run, or a sweep's output folder (with maps/index.json)")
    report.add_argument("--out-dir", type=Path,
                        help="folder for the figures and index.html (default: NAME_report/ beside a recording, "
                             "report/ inside a sweep folder)")


def _report(args) -> int:
    """``wmr-mj report``: exit 2 with one line per problem if the source cannot be reported on."""
    from wmr_mj.outputs.report import PAGE_NAME, ReportError, default_out_dir
    from wmr_mj.outputs.targets import Output, check_outputs
    from wmr_mj.scenario.definition import ScenarioError

    out_dir = args.out_dir or default_out_dir(args.source)
    problems = check_outputs([Output("report", out_dir / PAGE_NAME)])  # its folder is made once the source reads
    if problems:
        raise ScenarioError(problems)
    try:
        _write_report(args.source, out_dir)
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


def _report_controller_errors(outcome) -> None:
    """On stderr, for each run whose controller raised or returned no torque: its traceback (if it
    raised), then one line naming it."""
    for plant, result in outcome.results.items():
        if result.error:
            print(result.traceback, end="", file=sys.stderr)
            verb = "raised" if result.traceback else "failed"
            print(f"{outcome.scenario.name}: {plant}: the controller {verb} at t = {result.end_time:.4f} s: "
                  f"{result.error}; what was simulated is kept and written", file=sys.stderr)


def _explain_outcome(outcome, code: int, plants=None) -> None:
    """Say in words how the runs ended where the exit status alone could mislead: a divergence the
    scenario expects (exit 3), a controller that raised (1), an interruption (130 / 143)."""
    from wmr_mj.run import signals

    expected = []
    for plant, m in outcome.metrics.items():
        diverges = outcome.scenario.expect.for_plant(plant).diverges
        if m.status == "diverged" and diverges is not None and all(row.passed for row in outcome.checks[plant]):
            expected.append(f"{plant} diverged as expected: {m.cause} at {m.end_time:.2f} s "
                            f"(expect.diverges: {' or '.join(diverges.causes)} in [{diverges.between[0]:g}, "
                            f"{diverges.between[1]:g}] s)")
    for line in expected:
        print(line)
    _report_controller_errors(outcome)
    if code == EXIT_ERROR:
        print("exit status 1: a controller raised or returned no torque (see above)")
    if code == EXIT_DIVERGED:
        print("exit status 3: a run diverged" + (", the documented outcome of this scenario (see above)"
                                                 if expected else ""))
    if code == EXIT_INTERRUPTED or signals.pending():
        missing = [p for p in plants or outcome.scenario.plants if p not in outcome.results]
        print("interrupted: what was simulated is kept and written (exit status 130, or 143 for SIGTERM)"
              + (f"; not run: {', '.join(missing)}" if missing else ""))


def _status_code(outcome) -> int:
    """130 if a run was interrupted, else 3 if one diverged, else 1 if its controller raised, else 0
    (the largest wins, as across scenarios)."""
    statuses = {r.status for r in outcome.results.values()}
    if "interrupted" in statuses:
        return EXIT_INTERRUPTED
    if "diverged" in statuses:
        return EXIT_DIVERGED
    if "failed" in statuses:
        return EXIT_ERROR
    return EXIT_OK


def _fmt(value: float, digits: int = 4, scale: float = 1.0) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value * scale:.{digits}g}"


def _print_metrics(outcome) -> None:
    """Each plant's figures over its evaluation window [after, end] (named in its column), then the
    whole run's peak torque in a column that says so."""
    statuses = {plant: m.status if not m.cause else f"{m.status}:{m.cause}@{m.end_time:.2f}s"
                for plant, m in outcome.metrics.items()}
    windows = {plant: f"{m.after:g}-{m.end_time:g}" for plant, m in outcome.metrics.items()}
    width = max([9, *map(len, statuses.values())])  # "failed:controller_error@12.34s" is 30
    window_width = max([10, *map(len, windows.values())])
    print(f"{'plant':<9} {'status':<{width}} {'window [s]':<{window_width}} {'rms [mm]':>9} {'max [mm]':>9} "
          f"{'cost':>9} {'slip [m/s]':>10}  {'whole run: |tau| [N m]'}")
    for plant, m in outcome.metrics.items():
        print(f"{plant:<9} {statuses[plant]:<{width}} {windows[plant]:<{window_width}} "
              f"{_fmt(m.rms_error, scale=1e3):>9} {_fmt(m.max_error, scale=1e3):>9} {_fmt(m.cost):>9} "
              f"{_fmt(m.max_slip):>10}  {_fmt(m.max_torque)}")


def _check(args) -> int:
    from wmr_mj.outputs.targets import Output
    from wmr_mj.resources import scenario_dir
    from wmr_mj.run import signals
    from wmr_mj.run.experiment import weights_paths
    from wmr_mj.scenario.definition import ScenarioError

    names = list(args.scenarios) + (sorted(str(p) for p in scenario_dir().glob("*.yaml")) if args.all else [])
    if not names:
        raise ScenarioError(["check: no scenario named (expected SCENARIO ... or --all)"])
    overrides = _overrides(args.overrides)
    scenarios, problems, outputs = [], [], []
    for name in names:
        try:
            scenario = _load(name, overrides, args, recording=args.out_dir is not None)
        except ScenarioError as err:
            problems.extend(err.lines)
            continue
        out = args.out_dir / f"{_output_stem(name)}.rrd" if args.out_dir else None
        weights = weights_paths(scenario)
        scenarios.append((scenario, out, weights))
        if out is not None:
            outputs += [Output(f"{name}: recording", out), Output(f"{name}: summary", out.with_suffix(".json"))]
        outputs.extend(Output(f"{name}: controller.save_weights ({plant})", path) for plant, path in weights.items())
    if problems:
        raise ScenarioError(list(dict.fromkeys(problems)))
    _outputs_ready(outputs, recording=args.out_dir is not None, inputs=_sources(names))
    failed = 0
    from dataclasses import fields

    from wmr_mj.run.metrics import Metrics, stretch_of

    # Widths from what can appear: every scenario's name, every metric a bound can check (a Metrics field).
    name_width = max([8, *(len(scenario.name) for scenario, _, _ in scenarios)])
    metric_width = max(len(f.name) for f in fields(Metrics))
    columns = (f"{{:<{name_width}}} {{:<9}} {{:<{metric_width}}} {{:<16}} {{:<28}} {{:<22}} {{}}")
    print(columns.format("scenario", "plant", "metric", "over", "bound", "measured", "pass"))
    for scenario, out, weights in scenarios:
        if signals.pending():
            break
        outcome, wall, _ = _execute(scenario, None, out, out.with_suffix(".json") if out else None, out is not None,
                                    weights)
        if _status_code(outcome) == EXIT_INTERRUPTED:
            print(f"{scenario.name:<{name_width}} interrupted: the remaining scenarios were not checked")
            break
        _report_controller_errors(outcome)
        for plant, rows in outcome.checks.items():
            metrics = outcome.metrics[plant]
            for row in rows:
                failed += not row.passed
                stretch = stretch_of(row.metric)
                over = f"[{metrics.after:g}, {metrics.end_time:g}] s" if stretch == "[after, end]" else stretch
                print(columns.format(scenario.name, plant, row.metric, over if row.metric not in
                                     ("status", "cause", "end_time") else "-", row.bound, row.measured,
                                     "ok" if row.passed else "FAIL"))
        print(f"{scenario.name:<{name_width}} wall time {wall:.1f} s")
    if signals.pending():
        return signals.exit_status(EXIT_INTERRUPTED)
    print(f"{failed} bound(s) violated" if failed else "all bounds met")
    return EXIT_ERROR if failed else EXIT_OK


def _sweep(args) -> int:
    from wmr_mj.outputs.targets import Output, check_outputs
    from wmr_mj.run import signals
    from wmr_mj.sweep import executors
    from wmr_mj.sweep.cell import run_cell
    from wmr_mj.sweep.sweep import MAX_CELLS, load_sweep
    from wmr_mj.sweep.sweep_job import run_sweep
    from wmr_mj.scenario.definition import ScenarioError

    problems = []
    if args.workers < 1:
        problems.append(f"--workers {args.workers}: expected a whole number >= 1")
    if args.batch is not None and args.batch < 1:
        problems.append(f"--batch {args.batch}: expected a whole number >= 1")
    if args.batch_threads < 1:
        problems.append(f"--batch-threads {args.batch_threads}: expected a whole number >= 1")
    if args.max_cells is not None and args.max_cells < 1:
        problems.append(f"--max-cells {args.max_cells}: expected a whole number >= 1")
    if args.scheduler is not None and not executors.dask_available():
        problems.append(f"--scheduler {args.scheduler}: Dask is not installed (expected pip install 'wmr-mj[dask]')")
    elif args.scheduler is not None and (problem := executors.address_problem(args.scheduler)):
        problems.append(f"--scheduler {args.scheduler}: {problem}")
    problems.extend(check_outputs([Output("sweep table", args.out_dir / "results.csv"),
                                   Output("sweep summary", args.out_dir / "sweep.json")]))
    if problems:
        raise ScenarioError(problems)
    sweep = load_sweep(args.sweep_file, smoke=args.smoke, overrides=_overrides(args.overrides),
                       max_cells=args.max_cells or MAX_CELLS)
    if args.scheduler is None:
        executor = executors.ProcessPool(run_cell, min(args.workers, max(1, len(sweep.cells))))
    else:
        executor = executors.DaskCluster(run_cell, args.scheduler, args.workers)
    from wmr_mj.sweep.cell import default_batch_size

    batch = args.batch if args.batch is not None else default_batch_size(len(sweep.cells), executor.workers)
    if args.record and batch > 1:
        batch_note = "batch 1 (--record: each cell's recording comes from its single run)"
    else:
        batch_note = f"batch {batch}" + ("" if args.batch is not None else
                                         " (default: cells / workers when that is 16 or more, at most 256; else 1)")
        if batch > 1:
            batch_note += f", {args.batch_threads} thread(s) each"
    print(f"== sweep {sweep.name}: {len(sweep.cells)} cells, {type(executor).__name__} of {executor.workers} worker(s), "
          f"{batch_note}")
    try:
        report = run_sweep(sweep, args.out_dir, executor, record=args.record, batch=batch, nthread=args.batch_threads)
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
        return signals.exit_status(EXIT_INTERRUPTED)  # 143 after SIGTERM, as for run
    return signals.exit_status(EXIT_ERROR if report.errors or report.failed_checks else EXIT_OK)


if __name__ == "__main__":
    sys.exit(main())
