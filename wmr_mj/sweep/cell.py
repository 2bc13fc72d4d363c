"""One sweep cell, as a worker runs it: a resolved scenario in, its summary (and recording) out.

Everything crosses the process boundary as plain data, so that the same function runs in a local
worker process or on a Dask worker of another machine (which need not share the output folder:
the caller writes the files).
"""

from __future__ import annotations

import resource
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any


def run_cell(task: dict[str, Any]) -> dict[str, Any]:
    """Run one cell.

    Parameters
    ----------
    task : ``{"scenario": resolved scenario as plain data, "record": bool}``.

    Returns
    -------
    dict
        ``summary`` (the summary JSON's data, None on error), ``recording`` (the .rrd bytes when
        asked for), ``error`` (None, or the exception in one line,
        ``wmr_mj.run.result.describe_error``), ``seconds`` and
        ``cpu_seconds`` (wall and CPU time of the cell) and ``peak_rss_mb`` (the worker process's peak resident memory so far).
    """
    started, cpu_started = time.perf_counter(), time.process_time()
    summary = recording = error = None
    try:
        from wmr_mj.outputs.summary import scenario_outputs, summary_dict
        from wmr_mj.run.experiment import run_scenario, weights_paths
        from wmr_mj.scenario.definition import parse

        scenario = parse(task["scenario"], "<sweep cell>")
        with tempfile.TemporaryDirectory() as folder:
            rrd = Path(folder) / "cell.rrd" if task.get("record") else None
            # As wmr-mj run writes them: the recording as the run goes, weights where the scenario says.
            with scenario_outputs(scenario, rrd, None, weights_paths(scenario)) as outputs:
                outcome = run_scenario(scenario, recording=outputs.recording)
                outputs.summarise(outcome)
            recording = rrd.read_bytes() if rrd is not None else None
        summary = summary_dict(outcome)
    except Exception as err:  # noqa: BLE001 - a failing cell is a row of the table, not the end of the sweep
        from wmr_mj.run.result import describe_error

        error = describe_error(err)
        print(traceback.format_exc(), file=sys.stderr)
    return {"summary": summary, "recording": recording, "error": error,
            "seconds": time.perf_counter() - started, "cpu_seconds": time.process_time() - cpu_started,
            "peak_rss_mb": peak_rss_mb()}


def peak_rss_mb() -> float:
    """Peak resident memory of this process [MB] (Linux reports ``ru_maxrss`` in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
