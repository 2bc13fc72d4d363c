"""The summary JSON of a scenario run (metrics, checks, provenance) and the files of a run.

The summary holds nothing that changes between two runs of the same scenario and seed (no wall
times, no dates), so that identical runs give identical summaries.
"""

from __future__ import annotations

import contextlib
import json
import math
import platform
import subprocess
from dataclasses import asdict
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Iterator

from wmr_mj.outputs.atomic import atomic_paths
from wmr_mj.run.record import stride

PACKAGES = ("wmr-mj", "mujoco", "numpy", "scipy", "rerun-sdk", "pyyaml")


def provenance() -> dict[str, Any]:
    """Package versions, Python version and the git commit of the source tree when there is one."""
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
            "samples": int(round(result.end_time / result.dt)) + 1,  # simulated rows, whatever was kept
            "signals": outcome.signals[plant],
        }
    return json_safe({"scenario": outcome.scenario.to_dict(), "runs": runs, "provenance": provenance()})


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
        """Give the ``experiment.Outcome`` whose summary is written when the block ends."""
        self.outcome = outcome


@contextlib.contextmanager
def scenario_outputs(scenario, rrd_path: Path | None, summary_path: Path | None) -> Iterator[ScenarioOutputs]:
    """Write the Rerun recording (as the runs go) and the summary JSON of one scenario run::

        with scenario_outputs(scenario, rrd_path, summary_path) as outputs:
            outputs.summarise(run_scenario(scenario, recording=outputs.recording))

    Both are written to temporary files and renamed together when the block ends, so an
    interruption never leaves a new recording beside an old summary, and an error leaves neither.
    The recording keeps the time series at ``scenario.recording.series_rate`` and the 3D frames at
    its ``frame_rate``.
    """
    from wmr_mj.outputs.rerun_log import RecordingWriter
    from wmr_mj.scenario.build import reference_weights

    targets = [p for p in (rrd_path, summary_path) if p is not None]
    with atomic_paths(*targets) as temps:
        partial = dict(zip(targets, temps))
        writer = None
        if rrd_path is not None:
            rates = scenario.recording
            writer = RecordingWriter(partial[rrd_path], scenario.robot.table1, recording_name=scenario.name,
                                     pose_rate=rates.frame_rate, series_stride=stride(rates.series_rate, scenario.dt),
                                     terrain=scenario.terrain, reference_weights=reference_weights(scenario))
        outputs = ScenarioOutputs(writer.plant if writer is not None else None)
        with writer if writer is not None else contextlib.nullcontext():
            yield outputs
            if writer is not None and outputs.outcome is not None:
                for plant, metrics in outputs.outcome.metrics.items():
                    writer.log_metrics(plant, metrics.after, metrics.rms_error)
        if outputs.outcome is None:
            raise ValueError("scenario_outputs: no outcome was given to summarise()")
        if summary_path is not None:
            text = json.dumps(summary_dict(outputs.outcome), indent=2, allow_nan=False) + "\n"
            partial[summary_path].write_text(text)
    outputs.written = [Path(p) for p in targets]
