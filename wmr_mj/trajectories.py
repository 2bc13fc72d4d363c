"""Reference trajectories of the target point T: the paper's curve (38) and a small catalog.

Each trajectory is a frozen dataclass giving the position, velocity and acceleration of T in closed
form (no numeric differentiation, no expression evaluation): ``sample(t)`` as a new
``ReferenceSample``, ``sample_into(t, out)`` into a preallocated (6,) array (the runner's per-step
path, with a ``ReferenceSample`` of views into it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.interface import ReferenceSample
from wmr_mj.checks.schema import check_fields


class _Sampled:
    """``sample`` and ``sample_into`` from a trajectory's ``values(t)`` = (x, y, vx, vy, ax, ay)."""

    def values(self, t: float) -> tuple[float, float, float, float, float, float]:
        raise NotImplementedError

    def sample(self, t: float) -> ReferenceSample:
        """Position, velocity and acceleration of T at time ``t`` [s]."""
        x, y, vx, vy, ax, ay = self.values(t)
        return ReferenceSample(np.array([x, y]), np.array([vx, vy]), np.array([ax, ay]))

    def sample_into(self, t: float, out: np.ndarray) -> None:
        """Write (x, y, vx, vy, ax, ay) at time ``t`` into ``out``."""
        out[:] = self.values(t)


def sample_views(out: np.ndarray) -> ReferenceSample:
    """A ``ReferenceSample`` whose arrays are views into the (6,) buffer that ``sample_into`` fills."""
    return ReferenceSample(out[0:2], out[2:4], out[4:6])


@dataclass(frozen=True)
class PaperCurve(_Sampled):
    """Eq (38): x = speed * t, y = amplitude * sin(frequency * t) + slope * t + offset.

    The defaults are the paper's: x = t, y = sin(0.5 t) + 0.5 t + 1.

    Attributes
    ----------
    speed : x velocity [m/s].
    amplitude : of the sine in y [m].
    frequency : of the sine [rad/s].
    slope : y drift per second [m/s].
    offset : y at t = 0 [m].
    """

    speed: float = 1.0
    amplitude: float = 1.0
    frequency: float = 0.5
    slope: float = 0.5
    offset: float = 1.0

    def values(self, t: float) -> tuple[float, float, float, float, float, float]:
        """(x, y, vx, vy, ax, ay) of T at time ``t`` [s]."""
        w = self.frequency
        s, c = math.sin(w * t), math.cos(w * t)
        return (
            self.speed * t, self.amplitude * s + self.slope * t + self.offset,
            self.speed, self.amplitude * w * c + self.slope,
            0.0, -self.amplitude * w * w * s,
        )


@dataclass(frozen=True)
class Line(_Sampled):
    """Straight line at constant speed.

    Attributes
    ----------
    start : position at t = 0 [m].
    heading : direction [rad] from +x.
    speed : [m/s].
    """

    start: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 0.5

    def values(self, t: float) -> tuple[float, float, float, float, float, float]:
        """(x, y, vx, vy, ax, ay) of T at time ``t`` [s]."""
        vx, vy = self.speed * math.cos(self.heading), self.speed * math.sin(self.heading)
        return (self.start[0] + vx * t, self.start[1] + vy * t, vx, vy, 0.0, 0.0)


@dataclass(frozen=True)
class Circle(_Sampled):
    """Circle traversed at constant speed.

    Attributes
    ----------
    center : [m].
    radius : [m].
    speed : along the circle [m/s], negative for clockwise.
    phase : polar angle of the start point about the centre [rad].
    """

    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 2.0
    speed: float = 0.5
    phase: float = -math.pi / 2

    def __post_init__(self) -> None:
        check_fields([("radius", self.radius > 0, f"got {self.radius} (expected > 0 m)"),
                      ("speed", self.speed != 0, "got 0 (expected a non-zero speed in m/s)")])

    def values(self, t: float) -> tuple[float, float, float, float, float, float]:
        """(x, y, vx, vy, ax, ay) of T at time ``t`` [s]."""
        w = self.speed / self.radius
        angle = self.phase + w * t
        c, s = math.cos(angle), math.sin(angle)
        rad = self.radius
        return (
            self.center[0] + rad * c, self.center[1] + rad * s,
            -rad * w * s, rad * w * c,
            -rad * w * w * c, -rad * w * w * s,
        )


@dataclass(frozen=True)
class FigureEight(_Sampled):
    """Lemniscate of Gerono: x = A sin(w t), y = (B/2) sin(2 w t) about a centre.

    Attributes
    ----------
    center : [m].
    half_length : A, half the extent along x [m].
    half_width : B/2, half the extent along y [m].
    period : time of one figure eight, 2 pi / w [s].
    """

    center: tuple[float, float] = (0.0, 0.0)
    half_length: float = 3.0
    half_width: float = 1.5
    period: float = 60.0

    def __post_init__(self) -> None:
        check_fields([(name, getattr(self, name) > 0, f"got {getattr(self, name)} (expected > 0)")
                      for name in ("half_length", "half_width", "period")])

    def values(self, t: float) -> tuple[float, float, float, float, float, float]:
        """(x, y, vx, vy, ax, ay) of T at time ``t`` [s]."""
        w = 2.0 * math.pi / self.period
        a, h = self.half_length, self.half_width
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        return (
            self.center[0] + a * s1, self.center[1] + h * s2,
            a * w * c1, 2 * h * w * c2,
            -a * w * w * s1, -4 * h * w * w * s2,
        )


Trajectory = PaperCurve | Line | Circle | FigureEight

TRAJECTORIES: dict[str, type] = {
    "paper_curve": PaperCurve,
    "line": Line,
    "circle": Circle,
    "figure_eight": FigureEight,
}
