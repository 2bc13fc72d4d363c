"""The scenario's sections the loop reads: how densely a run is kept, when it is declared diverged,
and how many steps a duration is (the loop, ``wmr_mj.run``, takes them from here)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from wmr_mj.checks.schema import check_fields

MAX_STEPS = 2_000_000  # ~33 min at 1 ms; what a run keeps per step: docs/speed.md, "Memory"


@dataclass(frozen=True)
class DivergenceLimits:
    """When a run is declared diverged.

    Attributes
    ----------
    max_position_error : distance of the tracked point from the target beyond which the run stops [m].
    max_saturation_time : longest continuous time any wheel torque may sit at its limit [s].
    """

    max_position_error: float = 20.0
    max_saturation_time: float = 10.0

    def __post_init__(self) -> None:
        check_fields([(name, getattr(self, name) > 0, f"got {getattr(self, name)} (expected > 0)")
                      for name in ("max_position_error", "max_saturation_time")])


def step_count(duration: float, dt: float) -> int:
    """Number of physics steps in ``duration``; raises ValueError unless it is a whole multiple of ``dt``."""
    if not (duration > 0 and dt > 0):
        raise ValueError(f"duration = {duration!r}, dt = {dt!r}: expected positive numbers of seconds")
    steps = round(duration / dt)
    if abs(steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"duration = {duration!r}: expected a whole multiple of dt = {dt!r} s")
    if steps > MAX_STEPS:
        raise ValueError(f"duration = {duration!r}: expected at most {MAX_STEPS} steps of {dt!r} s (a run's record), "
                         f"got {steps}")
    return int(steps)


@dataclass(frozen=True)
class RecordingRates:
    """How densely a run is kept: the ``recording`` section of a scenario.

    Attributes
    ----------
    series_rate : rate [Hz] of the time series in the recording and of the rows of the run's
        ``Result`` (every ``round(1 / (series_rate dt))``-th step and the last); metrics and derived
        signals are computed at the full rate whatever it is. 1 / dt keeps every step.
    frame_rate : rate [Hz] of the 3D pose, the moving markers and the drawn paths in the recording.
    """

    series_rate: float = 100.0
    frame_rate: float = 30.0

    def __post_init__(self) -> None:
        check_fields([(name, math.isfinite(getattr(self, name)) and getattr(self, name) > 0,
                       f"got {getattr(self, name)} (expected a rate > 0 Hz)") for name in ("series_rate", "frame_rate")])
