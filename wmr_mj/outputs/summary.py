"""The summary JSON of a scenario run (metrics, checks, provenance) and the files of a run.

The summary holds nothing that changes between two runs of the same scenario and seed (no wall
times, no dates), so that identical runs give identical summaries.
"""

from __future__ import annotations

import errno
import json
import math
import os
import platform
import subprocess
from dataclasses import asdict
from importlib import metadata
from pathlib import Path
from typing import Any

from wmr_mj.outputs.atomic import atomic_paths
from wmr_mj.run.metrics import signal_summary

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


def _clean(value: Any) -> Any:
    """JSON-safe: NaN becomes null, infinities the strings ".inf" / "-.inf" (which scenarios read back), tuples lists."""
    if isinstance(value, float):
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def summary_dict(outcome) -> dict[str, Any]:
    """The summary of an ``experiment.Outcome`` as plain data."""
    runs = {}
    for plant, result in outcome.results.items():
        runs[plant] = {
            "metrics": outcome.metrics[plant].to_dict(),
            "checks": [asdict(row) for row in outcome.checks[plant]],
            "passed": all(row.passed for row in outcome.checks[plant]),
            "samples": int(result.time.size),
            "signals": signal_summary(result, outcome.metrics[plant].after),
        }
    return _clean({"scenario": outcome.scenario.to_dict(), "runs": runs, "provenance": provenance()})


class OutputError(OSError):
    """An output could not be written (a full disk, a vanished folder); ``line`` says which and why."""

    def __init__(self, line: str):
        super().__init__(line)
        self.line = line


def write_outputs(outcome, rrd_path: Path | None, summary_path: Path | None,
                  weights_paths: dict[str, Path] | None = None) -> list[Path]:
    """Write the Rerun recording, the summary JSON and the weights files of ``outcome``; return the paths written.

    All are written to temporary files first and renamed together at the end, so an interruption
    or a full disk never leaves a new recording beside an old summary, and never a temporary file.
    ``weights_paths`` maps plant names to the files of ``outcome.weights`` (default: none).

    Raises
    ------
    OutputError
        If a file could not be written; the targets are left as they were.
    """
    from controllers.weights_io import write_weights
    from wmr_mj.outputs.rerun_log import save_recording

    weights = {plant: path for plant, path in (weights_paths or {}).items() if plant in outcome.weights}
    targets = [p for p in (rrd_path, summary_path) if p is not None] + list(weights.values())
    current = targets[0] if targets else None
    try:
        with atomic_paths(*targets) as temps:
            partial = dict(zip(targets, temps))
            if rrd_path is not None:
                current = rrd_path
                scenario = outcome.scenario
                _check_room(rrd_path, sum(r.time.size for r in outcome.results.values()))
                try:
                    save_recording(partial[rrd_path], list(outcome.results.values()), scenario.robot.table1,
                                   recording_name=scenario.name, terrain=scenario.terrain)
                except RuntimeError as err:  # how Rerun's file writer reports a failed write (a full disk)
                    raise OSError(_free_space_reason(rrd_path) or str(err)) from None
            if summary_path is not None:
                current = summary_path
                text = json.dumps(summary_dict(outcome), indent=2, allow_nan=False) + "\n"
                partial[summary_path].write_text(text)
            for plant, path in weights.items():
                current = path
                with open(partial[path], "wb") as handle:
                    write_weights(handle, outcome.weights[plant])
    except OSError as err:
        reason = err.strerror or str(err)
        raise OutputError(f"{current}: could not be written ({reason}); no output of this run was changed") from None
    return [Path(p) for p in targets]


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
