"""The summary JSON of a scenario run (metrics, checks, provenance) and the files of a run.

The summary holds nothing that changes between two runs of the same scenario and seed (no wall
times, no dates), so that identical runs give identical summaries.
"""

from __future__ import annotations

import contextlib
import copy
import errno
import functools
import json
import math
import os
import platform
import subprocess
import sys
from dataclasses import asdict
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Iterator

from wmr_mj.outputs.atomic import atomic_paths
from wmr_mj.run.record import stride

PACKAGES = ("wmr-mj", "mujoco", "numpy", "scipy", "rerun-sdk", "pyyaml")


def provenance() -> dict[str, Any]:
    """Package versions, Python version and the git commit of the source tree when there is one.

    Found once per process (the code it runs was loaded at its start): reading the packages' metadata
    and asking git cost ~0.1 s of CPU, paid by every cell of a sweep before."""
    return copy.deepcopy(_provenance())


@functools.cache
def _provenance() -> dict[str, Any]:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {"python": platform.python_version(), "packages": versions, "git_commit": _git_commit()}


def _git_commit() -> str | None:
    source = Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(["git", "-C", str(source), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if out.returncode != 0:
        return None
    dirty = subprocess.run(["git", "-C", str(source), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True, timeout=5, check=False).stdout.strip()
    return out.stdout.strip() + ("-dirty" if dirty else "")


def json_safe(value: Any) -> Any:
    """JSON-safe: NaN becomes null, infinities the strings ".inf" / "-.inf" (which scenarios read back), tuples lists."""
    if isinstance(value, float):
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def summary_dict(outcome) -> dict[str, Any]:
    """The summary of an ``experiment.Outcome`` as plain data."""
    runs = {}
    for plant, result in outcome.results.items():
        runs[plant] = {
            "metrics": outcome.metrics[plant].to_dict(),
            "checks": [asdict(row) for row in outcome.checks[plant]],
            "passed": all(row.passed for row in outcome.checks[plant]),
            "windows": _windows(outcome.metrics[plant]),
            "samples": int(round(result.end_time / result.dt)) + 1,  # simulated rows, whatever was kept
            "signals": outcome.signals[plant],
        }
        if plant in outcome.learning:  # how the run its initial weights came from ended
            runs[plant]["initial_weights_from"] = outcome.learning[plant]
        if result.error:
            runs[plant].update(error=result.error, traceback=result.traceback)
    return json_safe({"scenario": outcome.scenario.to_dict(), "runs": runs, "provenance": provenance()})


def _windows(metrics) -> dict[str, Any]:
    """The stretch of the run each metric covers: the evaluation window [after, end] in seconds, and
    per metric (estimation's by ``estimation.<name>``) "[after, end]", "whole run" or "at the end"."""
    from wmr_mj.run.metrics import stretch_of

    names = [name for name in metrics.to_dict() if name not in ("status", "cause", "end_time", "after", "estimation")]
    if metrics.estimation is not None:
        names += [f"estimation.{name}" for name in asdict(metrics.estimation)]
    return {"window": [metrics.after, metrics.end_time],
            "metrics": {name: stretch_of(name.rsplit(".", 1)[-1]) for name in names}}


class OutputError(OSError):
    """An output could not be written (a full disk, a vanished folder); ``line`` says which and why."""

    def __init__(self, line: str):
        super().__init__(line)
        self.line = line


class ScenarioOutputs:
    """The files of one scenario run while it is written (``scenario_outputs``).

    Attributes
    ----------
    recording : for ``run_scenario(..., recording=...)``: given a plant name, the consumer that logs
        its chunks into the recording (None without one).
    written : the paths written, once the ``with`` block has ended.
    """

    def __init__(self, recording: Callable[[str], Any] | None) -> None:
        self.recording = recording
        self.outcome = None
        self.written: list[Path] = []

    def summarise(self, outcome) -> None:
        """Give the ``experiment.Outcome`` whose summary (and weights) are written when the block ends."""
        self.outcome = outcome


@contextlib.contextmanager
def scenario_outputs(scenario, rrd_path: Path | None, summary_path: Path | None,
                     weights_paths: dict[str, Path] | None = None) -> Iterator[ScenarioOutputs]:
    """Write the Rerun recording (as the runs go), the summary JSON and the weights files of one scenario run::

        with scenario_outputs(scenario, rrd_path, summary_path, weights_paths) as outputs:
            outputs.summarise(run_scenario(scenario, recording=outputs.recording))

    All are written to temporary files and renamed together when the block ends, so an interruption
    or a full disk never leaves a new recording beside an old summary, and an error leaves none of
    them (and no temporary file). The recording keeps the time series at
    ``scenario.recording.series_rate`` and the 3D frames at its ``frame_rate``. ``weights_paths``
    maps plant names to the files of the outcome's ``weights`` (default: none).

    Raises
    ------
    OutputError
        If a file could not be written; the targets are left as they were.
    """
    weights_paths = dict(weights_paths or {})
    targets = [p for p in (rrd_path, summary_path) if p is not None] + list(weights_paths.values())
    running = False
    try:
        with atomic_paths(*targets) as temps:
            partial = dict(zip(targets, temps))
            writer = None
            if rrd_path is not None:
                from wmr_mj.compose.build import reference_weights
                from wmr_mj.outputs.recording.writer import RecordingWriter  # Rerun's import: 0.8 s of CPU

                with _writing(rrd_path):
                    _check_room(rrd_path, _plant_steps(scenario))
                    rates = scenario.recording
                    writer = RecordingWriter(partial[rrd_path], scenario.robot.table1, recording_name=scenario.name,
                                             pose_rate=rates.frame_rate,
                                             series_stride=stride(rates.series_rate, scenario.dt),
                                             terrain=scenario.terrain, reference_weights=reference_weights(scenario))
            outputs = ScenarioOutputs(writer.plant if writer is not None else None)
            try:
                running = True
                yield outputs
                running = False
                if outputs.outcome is None:
                    raise ValueError("scenario_outputs: no outcome was given to summarise()")
            except BaseException:
                if writer is not None:
                    writer.__exit__(*sys.exc_info())  # closed without a blueprint; atomic_paths removes it
                raise
            finish_outputs(outputs.outcome, writer, {p: partial[p] for p in (rrd_path, summary_path) if p},
                           rrd_path, summary_path, {plant: (path, partial[path]) for plant, path in weights_paths.items()})
    except OutputError:
        raise
    except OSError as err:
        if running:
            raise
        where = err.filename or (targets[0] if targets else "")
        raise OutputError(f"{where}: could not be written ({err.strerror or err}); no output of this run was changed") from None
    outputs.written = [Path(p) for p in targets]


def finish_outputs(outcome, writer, partial: dict[Path, Path], rrd_path: Path | None, summary_path: Path | None,
                   weights: dict[str, tuple[Path, Path]]) -> None:
    """After the runs: the recording's metrics and blueprint, then the summary and the weights, into
    their temporary files (``partial``; ``weights``: plant to (target, temporary file))."""
    from controllers.weights_io import write_weights

    if writer is not None:
        with _writing(rrd_path):
            for plant, metrics in outcome.metrics.items():
                writer.log_metrics(plant, metrics.after, metrics.rms_error, metrics.whole_run, metrics.max_error)
            writer.close()
    if summary_path is not None:
        with _writing(summary_path):
            text = json.dumps(summary_dict(outcome), indent=2, allow_nan=False) + "\n"
            partial[summary_path].write_text(text)
    for plant, (path, temp) in weights.items():
        if plant in outcome.weights:
            with _writing(path), open(temp, "wb") as handle:
                write_weights(handle, outcome.weights[plant])


@contextlib.contextmanager
def _writing(path: Path) -> Iterator[None]:
    """A failed write of ``path`` as an ``OutputError`` (Rerun's file writer reports one as a RuntimeError)."""
    try:
        yield
    except OutputError:
        raise
    except RuntimeError as err:
        raise OutputError(f"{path}: could not be written ({_free_space_reason(path) or err}); "
                          "no output of this run was changed") from None
    except OSError as err:
        raise OutputError(f"{path}: could not be written ({err.strerror or err}); "
                          "no output of this run was changed") from None


def _plant_steps(scenario) -> int:
    """Rows the scenario's runs simulate, all plants together (for the recording's free-space floor)."""
    return len(scenario.plants) * (int(round(scenario.duration / scenario.dt)) + 1)


# Rerun 0.41 sometimes hangs in flush or disconnect when its file sink fails (a full disk, 1 run in
# about 6-12 here), so a recording that cannot fit is refused before Rerun writes a byte. The
# smallest recording takes this much per plant-step (the decimated one of issue 12 included).
MIN_RECORDING_BYTES_PER_STEP = 50
MIN_RECORDING_BYTES = 64 * 1024


def _free_bytes(folder: Path) -> int | None:
    try:
        info = os.statvfs(folder)
    except OSError:
        return None
    return info.f_bavail * info.f_frsize


def _check_room(rrd_path: Path, plant_steps: int) -> None:
    needed = MIN_RECORDING_BYTES + MIN_RECORDING_BYTES_PER_STEP * plant_steps
    free = _free_bytes(rrd_path.parent)
    if free is not None and free < needed:
        raise OSError(errno.ENOSPC, f"No space left on device: the recording needs at least {needed / 1e6:.2f} MB, "
                                    f"{free / 1e6:.2f} MB are free")


def _free_space_reason(path: Path) -> str | None:
    free = _free_bytes(path.parent)
    return "No space left on device" if free is not None and free < 1 << 20 else None
