"""The summary JSON of a scenario run (metrics, checks, provenance) and the files of a run.

The summary holds nothing that changes between two runs of the same scenario and seed (no wall
times, no dates), so that identical runs give identical summaries.
"""

from __future__ import annotations

import json
import math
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
            "samples": int(result.time.size),
            "signals": signal_summary(result, outcome.metrics[plant].after),
        }
    return json_safe({"scenario": outcome.scenario.to_dict(), "runs": runs, "provenance": provenance()})


def write_outputs(outcome, rrd_path: Path | None, summary_path: Path | None) -> list[Path]:
    """Write the Rerun recording and the summary JSON of ``outcome``; return the paths written.

    Both are written to temporary files first and renamed together at the end, so an interruption
    never leaves a new recording beside an old summary.
    """
    from wmr_mj.outputs.rerun_log import save_recording
    from wmr_mj.scenario.build import reference_weights

    targets = [p for p in (rrd_path, summary_path) if p is not None]
    with atomic_paths(*targets) as temps:
        partial = dict(zip(targets, temps))
        if rrd_path is not None:
            scenario = outcome.scenario
            save_recording(partial[rrd_path], list(outcome.results.values()), scenario.robot.table1,
                           recording_name=scenario.name, terrain=scenario.terrain,
                           reference_weights=reference_weights(scenario))
        if summary_path is not None:
            text = json.dumps(summary_dict(outcome), indent=2, allow_nan=False) + "\n"
            partial[summary_path].write_text(text)
    return [Path(p) for p in targets]
