"""Running a sweep into a folder: resume, dispatch the missing cells, keep each finished one, write
the table, the maps and the expectation check.

``DIR/cells/KEY.json`` is a cell's summary (the summary JSON of ``wmr-mj run``; KEY hashes the
resolved scenario), written as soon as the cell finishes, so an interrupted or crashed sweep keeps
everything that finished; a rerun skips cells whose file holds the same resolved scenario and runs
the missing or changed ones. A cell that raised leaves ``cells/KEY.error.txt`` and is run again
next time. ``DIR/sweep.json`` records the run (executor, counts, wall time, peak worker memory,
expectations): the only output that holds wall times.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TextIO

from wmr_mj.outputs import results_table
from wmr_mj.sweep import maps
from wmr_mj.outputs.atomic import atomic_paths, write_text
from wmr_mj.run import signals
from wmr_mj.sweep.cell import batches as cell_batches
from wmr_mj.sweep.executors import Done
from wmr_mj.sweep.sweep import Cell, Sweep, flatten


@dataclass
class SweepReport:
    """What a sweep run did.

    Attributes
    ----------
    cells : cells in the sweep.
    skipped : cells already done in the folder (same resolved scenario).
    ran : cells run now (finished, whatever their status).
    errors : cells that raised or lost their worker twice: index -> message.
    interrupted : Ctrl-C stopped it (the table holds what finished).
    checks : the expectation checks (empty when interrupted or none asked for).
    written : files written.
    seconds : wall time of the run.
    cell_seconds : summed wall time of the cells run now, as their workers measured it.
    peak_rss_mb : largest peak resident memory reported by a worker [MB].
    """

    cells: int
    skipped: int = 0
    ran: int = 0
    errors: dict[int, str] = field(default_factory=dict)
    interrupted: bool = False
    checks: list[maps.ExpectationCheck] = field(default_factory=list)
    written: list[Path] = field(default_factory=list)
    seconds: float = 0.0
    cell_seconds: float = 0.0
    peak_rss_mb: float = 0.0

    @property
    def failed_checks(self) -> int:
        """Expectation checks that failed."""
        return sum(not c.passed for c in self.checks)


class _Progress:
    """``done/total, failed, running, ETA`` on one terminal line; silent when the stream is not a terminal."""

    def __init__(self, total: int, stream: TextIO | None):
        self.total, self.stream = total, stream
        self.active = stream is not None and stream.isatty()
        self.started = time.perf_counter()

    def __call__(self, done: int, fresh: int, failed: int, running: int, remaining: int) -> None:
        if not self.active:
            return
        elapsed = time.perf_counter() - self.started
        eta = f"{elapsed / fresh * remaining:.0f} s" if fresh else "-"
        self.stream.write(f"\r{done}/{self.total} cells done, {failed} failed, {running} running, ETA {eta}   ")
        self.stream.flush()

    def end(self) -> None:
        if self.active:
            self.stream.write("\n")
            self.stream.flush()


def cell_path(folder: Path, cell: Cell) -> Path:
    """The summary file of ``cell`` in sweep folder ``folder``."""
    return folder / "cells" / f"{cell.key}.json"


def _finished(folder: Path, cell: Cell, record: bool) -> dict | None:
    """The summary of ``cell`` if the folder holds it for the same resolved scenario (and its recording)."""
    path = cell_path(folder, cell)
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict) or summary.get("scenario") != cell.scenario:
        return None
    if record and not path.with_suffix(".rrd").is_file():
        return None
    if _controller_errors(summary):
        return None  # run again: the scenario's hash does not cover the (perhaps fixed) controller code
    return summary


def _controller_errors(summary: dict) -> str:
    """The runs of a cell's summary whose controller raised, as one line ("" if none)."""
    runs = summary.get("runs") if isinstance(summary.get("runs"), dict) else {}
    return "; ".join(f"{plant}: the controller {'raised' if run.get('traceback') else 'failed'}: {run.get('error', '')}"
                     for plant, run in runs.items()
                     if isinstance(run, dict) and run.get("metrics", {}).get("status") == "failed")


def run_sweep(sweep: Sweep, folder: Path, executor, record: bool = False, progress: TextIO | None = sys.stderr,
              batch: int = 1, nthread: int = 1) -> SweepReport:
    """Run the cells of ``sweep`` that ``folder`` does not hold yet, then write the table and maps.

    Parameters
    ----------
    sweep : the loaded sweep (every cell already checked).
    folder : the output folder.
    executor : an ``executors.ProcessPool`` or ``executors.DaskCluster`` of ``cell.run_cell``, not yet
        started (it is started only if there is a cell to run).
    record : also keep each cell's Rerun recording (``cells/KEY.rrd``).
    progress : stream of the progress line (shown only if it is a terminal).
    batch : most cells per batch (``wmr_mj.sweep.cell.batches``; 1: cell by cell). The executor runs
        batches; each cell's files, resume and rows are as without batches. A recording needs the
        single run: with ``record`` the cells run one by one.
    nthread : threads of each batch's MuJoCo simulations.
    """
    started = time.perf_counter()
    report = SweepReport(cells=len(sweep.cells))
    outcomes: dict[int, tuple[dict | None, str | None]] = {}
    todo = []
    for cell in sweep.cells:
        summary = _finished(folder, cell, record)
        if summary is None:
            todo.append(cell)
        else:
            outcomes[cell.index] = (summary, None)
    report.skipped = len(outcomes)
    line = _Progress(len(sweep.cells), progress)
    try:
        if todo:
            with executor:
                line(len(outcomes), 0, 0, 0, len(todo))
                if batch > 1 and not record:
                    groups = cell_batches([cell.scenario for cell in todo], batch, executor.workers)
                    payloads = [{"scenarios": [todo[i].scenario for i in group], "nthread": nthread} for group in groups]
                else:
                    groups = [[i] for i in range(len(todo))]
                    payloads = [{"scenario": cell.scenario, "record": record} for cell in todo]
                for done in executor.run(payloads):
                    members = groups[done.index]
                    answers = (done.value or {}).get("cells") if "scenarios" in payloads[done.index] else None
                    for position, member in enumerate(members):
                        cell = todo[member]
                        if answers is not None:
                            cell_done = Done(member, answers[position])
                        else:
                            cell_done = Done(member, done.value, done.lost) if len(members) == 1 or done.lost \
                                else Done(member, lost="its batch returned no cells")
                        with signals.deferred():  # a finished cell's files are written whole
                            outcomes[cell.index] = _keep(folder, cell, cell_done, report)
                    signals.deliver_pending()
                    line(len(outcomes), report.ran, len(report.errors), executor.running, len(sweep.cells) - len(outcomes))
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (wmr_mj.run.signals): the cells that finished are kept
        report.interrupted = True
    finally:
        line.end()
    with signals.deferred():  # what finished is written whole; a signal now only sets the exit status
        rows = [row for cell in sweep.cells if cell.index in outcomes
                for row in results_table.cell_rows(cell, _axis_columns(cell), *outcomes[cell.index])]
        report.written += results_table.write(folder, results_table.columns(sweep.columns), rows)
        report.written += maps.write_maps(folder / "maps", sweep, rows)
        if not report.interrupted:
            report.checks = maps.check_expectations(sweep, rows)
        report.seconds = time.perf_counter() - started
        report.written.append(_write_record(folder, sweep, executor, report))
    return report


def _axis_columns(cell: Cell) -> dict[str, Any]:
    columns: dict[str, Any] = {}
    for path, value in cell.values.items():
        columns.update(flatten(path, value))
    return columns


def _keep(folder: Path, cell: Cell, done, report: SweepReport) -> tuple[dict | None, str | None]:
    """Write a finished cell's files; return its (summary, error)."""
    value = done.value or {}
    report.cell_seconds += value.get("seconds", 0.0)
    report.peak_rss_mb = max(report.peak_rss_mb, value.get("peak_rss_mb", 0.0))
    error = done.lost or value.get("error")
    path = cell_path(folder, cell)
    failure_note = path.with_suffix(".error.txt")
    if error is not None:
        report.errors[cell.index] = error
        write_text(failure_note, error + "\n")
        return None, error
    summary = value["summary"]
    targets = [path] + ([path.with_suffix(".rrd")] if value.get("recording") is not None else [])
    with atomic_paths(*targets) as temps:
        temps[0].write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
        if len(temps) > 1:
            temps[1].write_bytes(value["recording"])
    report.ran += 1
    raised = _controller_errors(summary)
    if raised:
        # its rows say "failed" with the exception; the cell still counts as an error (exit 1)
        report.errors[cell.index] = raised
        write_text(failure_note, raised + "\n")
    else:
        failure_note.unlink(missing_ok=True)
    return summary, None


def _write_record(folder: Path, sweep: Sweep, executor, report: SweepReport) -> Path:
    kind = type(executor).__name__
    where = getattr(executor, "address", None)
    record = {
        "sweep": sweep.name, "source": sweep.source, "executor": kind if where is None else f"{kind} {where}",
        "workers": executor.workers, "worker_restarts": getattr(executor, "restarts", None), "cells": report.cells, "skipped": report.skipped, "ran": report.ran,
        "errors": {str(k): v for k, v in report.errors.items()}, "interrupted": report.interrupted,
        "seconds": report.seconds, "cell_seconds": report.cell_seconds, "peak_worker_rss_mb": report.peak_rss_mb,
        "expectations": [asdict(c) for c in report.checks],
    }
    return write_text(folder / "sweep.json", json.dumps(record, indent=1) + "\n")
