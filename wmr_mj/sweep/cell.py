"""One sweep cell, as a worker runs it: a resolved scenario in, its summary (and recording) out.

Everything crosses the process boundary as plain data, so that the same function runs in a local
worker process or on a Dask worker of another machine (which need not share the output folder:
the caller writes the files).
"""

from __future__ import annotations

import json
import math
import resource
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any, Sequence


def run_cell(task: dict[str, Any]) -> dict[str, Any]:
    """Run one cell, or a batch of cells (``run_batch_cells``) when ``task`` has ``scenarios``.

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
    if "scenarios" in task:
        return run_batch_cells(task)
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


def run_batch_cells(task: dict[str, Any]) -> dict[str, Any]:
    """Run the cells of one batch together (``wmr_mj.run.experiment.run_batch``).

    Parameters
    ----------
    task : ``{"scenarios": [resolved scenario as plain data, ...], "nthread": threads of the MuJoCo batch}``.

    Returns
    -------
    dict
        ``cells``: one ``run_cell`` answer per scenario, in order (``seconds`` and ``cpu_seconds`` the
        batch's shared out over its cells). If the batch as a whole raises, each cell runs alone, so
        that an error is its own cell's.
    """
    started, cpu_started = time.perf_counter(), time.process_time()
    try:
        from wmr_mj.outputs.summary import scenario_outputs, summary_dict
        from wmr_mj.run.experiment import run_batch, weights_paths
        from wmr_mj.scenario.definition import parse

        scenarios = [parse(plain, "<sweep cell>") for plain in task["scenarios"]]
        outcomes = run_batch(scenarios, nthread=int(task.get("nthread", 1)))
        summaries = []
        for scenario, outcome in zip(scenarios, outcomes):
            with scenario_outputs(scenario, None, None, weights_paths(scenario)) as outputs:
                outputs.summarise(outcome)
            summaries.append(summary_dict(outcome))
    except Exception:  # noqa: BLE001 - then each cell alone: its own error, or its own result
        print(traceback.format_exc(), file=sys.stderr)
        return {"cells": [run_cell({"scenario": plain, "record": False}) for plain in task["scenarios"]]}
    share = len(summaries)
    seconds, cpu_seconds = (time.perf_counter() - started) / share, (time.process_time() - cpu_started) / share
    return {"cells": [{"summary": summary, "recording": None, "error": None, "seconds": seconds,
                       "cpu_seconds": cpu_seconds, "peak_rss_mb": peak_rss_mb()} for summary in summaries]}


def batch_group(scenario: dict[str, Any]) -> str:
    """What cells (resolved scenarios as plain data) must share to run in one batch, as a string
    (``wmr_mj.run.experiment.run_batch`` groups its cells finer by the models it builds). The
    controller is not among them: cells of different controllers share the batch's plant and loop,
    each kind its own sub-batch of the controllers (``wmr_mj.run.sub_batches``)."""
    terrain = scenario.get("terrain") or {}
    torque_limit = scenario.get("torque_limit")
    return json.dumps([scenario.get("dt"), scenario.get("control_period"), scenario.get("plants"),
                       len(terrain.get("patches") or ()), terrain.get("slope"),
                       scenario.get("robot"), scenario.get("actuation"), (scenario.get("slip") or {}).get("type"),
                       isinstance(torque_limit, (int, float)) and math.isfinite(torque_limit)],
                      sort_keys=True, default=str)


def controller_kind(scenario: dict[str, Any]) -> str:
    """The controller type of a cell (resolved scenario as plain data): what ``run_batch`` splits a
    batch's controllers into sub-batches by first (``wmr_mj.run.sub_batches``; it may split a type
    further, e.g. learning from frozen IRL+DO)."""
    return str((scenario.get("controller") or {}).get("type"))


def batches(scenarios: Sequence[dict[str, Any]], size: int, workers: int) -> list[list[int]]:
    """Indices of ``scenarios`` in batches of at most ``size`` cells that share ``batch_group``, each
    group split into batches of even sizes and into at least as many as there are ``workers`` (while
    it has cells for them), so that the workers finish together.

    Each controller kind in a batch pays its per-step calls once per step whatever its number of
    cells (docs/sweeps.md, "Batches": the learning IRL+DO ~260 us, the reference ~65 us at 16 or 32
    cells alike), so a group's cells are laid out kind after kind (``controller_kind``, in the order
    of their first cell) and cut into consecutive batches: a kind is in as few batches as the sizes
    allow. The cells of a kind that spans several batches are dealt out among them in turn, in the
    sweep's order (each batch its share of every friction of the grid, not one batch all the long runs).
    """
    groups: dict[str, list[int]] = {}
    for index, scenario in enumerate(scenarios):
        groups.setdefault(batch_group(scenario), []).append(index)
    out: list[list[int]] = []
    for members in groups.values():
        count = max(math.ceil(len(members) / max(size, 1)), min(workers, len(members)))
        kinds: dict[str, list[int]] = {}
        for index in members:
            kinds.setdefault(controller_kind(scenarios[index]), []).append(index)
        bounds = [len(members) * b // count for b in range(count + 1)]  # batch b: places bounds[b] to bounds[b + 1]
        parts: list[list[int]] = [[] for _ in range(count)]
        start = 0
        for cells in kinds.values():
            stop = start + len(cells)
            shares = [(b, min(stop, bounds[b + 1]) - max(start, bounds[b])) for b in range(count)]
            _deal(cells, [(b, share) for b, share in shares if share > 0], parts)
            start = stop
        out.extend(sorted(part) for part in parts)
    return out


def _deal(cells: Sequence[int], shares: Sequence[tuple[int, int]], parts: list[list[int]]) -> None:
    """Cells in turn to the batches ``(b, share)`` (the shares sum to the cells): each next cell to the
    batch furthest behind its share of the cells so far (the lower b on a tie)."""
    given = dict.fromkeys((b for b, _ in shares), 0)
    for j, index in enumerate(cells):
        b = max(shares, key=lambda item: (item[1] * (j + 1) / len(cells) - given[item[0]], -item[0]))[0]
        parts[b].append(index)
        given[b] += 1


# Measured (docs/sweeps.md, "Batches"): the full friction_robustness sweep on 2 workers ran 1.11-1.17x
# faster in batches of 16 than cell by cell; with the kernels, as 2 batches of 48 with the controller kinds
# kept together, 2.70-4.02x wall (2.54-3.10x CPU, 3 rounds); its smoke block 1.8x slower in batches of 2 (the batch
# runner's numpy calls per step are shared by the cells: a few cells pay them nearly in full).
SMALLEST_USEFUL_BATCH = 16
LARGEST_DEFAULT_BATCH = 256


def default_batch_size(cells: int, workers: int) -> int:
    """The batch size ``wmr-mj sweep`` takes without ``--batch``: the cells shared out over the workers
    (at most ``LARGEST_DEFAULT_BATCH``) when that gives batches of ``SMALLEST_USEFUL_BATCH`` cells or
    more, else 1 (cell by cell)."""
    share = math.ceil(cells / max(workers, 1))
    return min(share, LARGEST_DEFAULT_BATCH) if share >= SMALLEST_USEFUL_BATCH else 1


def peak_rss_mb() -> float:
    """Peak resident memory of this process [MB] (Linux reports ``ru_maxrss`` in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
