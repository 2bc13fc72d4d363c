"""Localisation fixes (motion capture, GNSS-like): the true pose plus noise, taken at a rate, late.

A fix is taken at t = 0, 1/rate, 2/rate, ... (at the first control instant on or after each), as the
true pose plus independent Gaussian noise on x, y and heading, unless the instant falls in a
dropout window; it reaches the robot ``latency`` seconds later (at the first control instant on or
after), carrying the time it was taken.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from wmr_mj.checks.schema import check_fields
from wmr_mj.sensing.streams import FIX_STREAM, NormalStream

_EPS = 1e-9  # [s] a control instant counts as "on" a time within this


@dataclass(frozen=True)
class Fixes:
    """Localisation fixes (``sensing.fixes``).

    Attributes
    ----------
    enabled : whether the robot receives fixes.
    rate : fixes per second [Hz].
    position_noise : standard deviation of x and y [m].
    heading_noise : standard deviation of the heading [rad].
    latency : time from taking a fix to its arrival [s].
    dropouts : [start, end] windows [s] in which no fix is taken.
    """

    enabled: bool = False
    rate: float = 10.0
    position_noise: float = 0.005
    heading_noise: float = 0.01
    latency: float = 0.05
    dropouts: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        check_fields([
            ("rate", self.rate > 0, f"got {self.rate} (expected > 0 Hz)"),
            ("position_noise", self.position_noise >= 0, f"got {self.position_noise} (expected >= 0 m)"),
            ("heading_noise", self.heading_noise >= 0, f"got {self.heading_noise} (expected >= 0 rad)"),
            ("latency", self.latency >= 0, f"got {self.latency} (expected >= 0 s)"),
            *((f"dropouts[{i}]", 0 <= start <= end, f"got {[start, end]} (expected [start, end], 0 <= start <= end)")
              for i, (start, end) in enumerate(self.dropouts)),
        ])


class FixSource:
    """The fixes of ``settings``, polled at every control instant.

    Attributes
    ----------
    arrived : fixes that arrived at the last poll, each (x, y, theta, time taken, step taken).
    """

    def __init__(self, settings: Fixes, period: float):
        self._settings = settings
        self._period = period
        self._interval = 1.0 / settings.rate
        self._draws = NormalStream(FIX_STREAM)
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Restart the noise stream of ``seed``; the first fix is taken at t = 0."""
        self._draws.reset(seed)
        self._taken = 0
        self._in_flight: deque = deque()
        self.arrived: list[tuple[float, float, float, float, int]] = []

    def poll(self, step: int, x: float, y: float, theta: float) -> None:
        """At control step ``step`` with the true pose (x, y, theta): take a fix if one is due, and
        collect those that arrive now in ``arrived``."""
        t = step * self._period
        if self.arrived:
            self.arrived = []
        if t >= self._taken * self._interval - _EPS:
            self._taken = int(math.floor(t / self._interval + _EPS)) + 1  # one fix per instant at most
            settings = self._settings
            if not any(start - _EPS <= t <= end + _EPS for start, end in settings.dropouts):
                draw = self._draws.draw
                noise_p, noise_h = settings.position_noise, settings.heading_noise
                self._in_flight.append((x + noise_p * draw(), y + noise_p * draw(), theta + noise_h * draw(), t, step))
        in_flight = self._in_flight
        latency = self._settings.latency
        while in_flight and t >= in_flight[0][3] + latency - _EPS:
            self.arrived.append(in_flight.popleft())
