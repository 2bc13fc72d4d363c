"""Wheel encoders: angles quantised to whole counts, rates from counts over a window.

An encoder of ``n`` counts per revolution reports floor(phi / q) counts, q = 2 pi / n, read here as
the angle q * counts (truncation: the reading lags the true angle by up to one count). Two ways to
get a rate from the counts over the last ``rate_window`` (whole control periods):

* ``difference``: the change of the reading over the window divided by the window. At 4096 counts
  a count in 1 ms is 1.53 rad/s (0.23 m/s of wheel speed); in 10 ms 0.15 rad/s. Measured: this
  noise makes the reference controller chatter at its torque limit (docs/sensing.md).
* ``edge_timing`` (default; the M/T method of motor drives): counts between the last edge (count
  change) and the last edge before the window, over the time between those two edges, as a timer
  capturing each edge gives it. The edge times are those at which the true angle crosses the count
  boundary, interpolated linearly within the physics step. No edge within the window: rate 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from wmr_mj.checks.schema import check_fields


@dataclass(frozen=True)
class Encoders:
    """Wheel encoders (``sensing.encoders``).

    Attributes
    ----------
    enabled : whether the controller reads encoder angles and rates instead of the true ones.
    counts_per_revolution : resolution (null: unquantised, an ideal encoder).
    rate_window : time over which the rate is formed [s] (rounded to whole control periods, at
        least one).
    rate_method : ``edge_timing`` (counts over the time between edges) or ``difference`` (counts
        over the window); the same for unquantised encoders.
    """

    enabled: bool = False
    counts_per_revolution: int | None = 4096
    rate_window: float = 0.01
    rate_method: Literal["edge_timing", "difference"] = "edge_timing"

    def __post_init__(self) -> None:
        check_fields([
            ("counts_per_revolution", self.counts_per_revolution is None or self.counts_per_revolution >= 1,
             f"got {self.counts_per_revolution} (expected a whole number >= 1, or null for unquantised)"),
            ("rate_window", self.rate_window > 0, f"got {self.rate_window} (expected > 0 s)"),
        ])

    @property
    def count(self) -> float:
        """Angle of one count [rad] (0 when unquantised)."""
        return 0.0 if self.counts_per_revolution is None else 2.0 * math.pi / self.counts_per_revolution


class EncoderPair:
    """The two wheel encoders of the robot, read once per control period.

    Parameters
    ----------
    settings : the section.
    period : control period [s].

    Attributes
    ----------
    angle_right, angle_left : the last readings [rad]; rate_right, rate_left : rates from counts [rad/s].
    """

    def __init__(self, settings: Encoders, period: float):
        self._count = settings.count
        self._period = period
        self._window = max(1, int(round(settings.rate_window / period)))
        self._span = self._window * period
        self._edges = settings.rate_method == "edge_timing" and settings.counts_per_revolution is not None
        self.reset(0.0, 0.0)

    def _quantised(self, angle: float) -> float:
        count = self._count
        return count * math.floor(angle / count) if count else angle

    def reset(self, angle_right: float, angle_left: float) -> None:
        """Power on at the given true angles (the rate window starts full of that reading)."""
        self.angle_right, self.angle_left = self._quantised(angle_right), self._quantised(angle_left)
        self.rate_right = self.rate_left = 0.0
        self._true = (angle_right, angle_left)
        self._time = 0.0
        # Per control period: the readings, and the last edge of each wheel (angle, time) so far.
        first = (self.angle_right, self.angle_left, self.angle_right, -math.inf, self.angle_left, -math.inf)
        self._history = [first] * self._window
        self._slot = 0

    def _edge(self, true_before: float, true_now: float, reading_before: float, reading_now: float,
              last_angle: float, last_time: float) -> tuple[float, float]:
        """The last count edge crossed up to now (angle, time), interpolated within the period."""
        if reading_now == reading_before:
            return last_angle, last_time
        # Moving up, the last edge crossed is the reading itself; moving down, one count above it.
        edge = reading_now if true_now > true_before else reading_now + self._count
        fraction = (edge - true_before) / (true_now - true_before)
        return edge, self._time - self._period + fraction * self._period

    def read(self, angle_right: float, angle_left: float) -> None:
        """Read the encoders at the true angles [rad]."""
        right, left = self._quantised(angle_right), self._quantised(angle_left)
        self._time += self._period
        before = self._history[self._slot - 1]
        old = self._history[self._slot]
        if self._edges:
            true_right, true_left = self._true
            edge_r, time_r = self._edge(true_right, angle_right, self.angle_right, right, before[2], before[3])
            edge_l, time_l = self._edge(true_left, angle_left, self.angle_left, left, before[4], before[5])
            self.rate_right = (edge_r - old[2]) / (time_r - old[3]) if time_r > old[3] else 0.0
            self.rate_left = (edge_l - old[4]) / (time_l - old[5]) if time_l > old[5] else 0.0
            self._history[self._slot] = (right, left, edge_r, time_r, edge_l, time_l)
        else:
            self.rate_right = (right - old[0]) / self._span
            self.rate_left = (left - old[1]) / self._span
            self._history[self._slot] = (right, left, 0.0, 0.0, 0.0, 0.0)
        self._true = (angle_right, angle_left)
        self._slot = (self._slot + 1) % self._window
        self.angle_right, self.angle_left = right, left
