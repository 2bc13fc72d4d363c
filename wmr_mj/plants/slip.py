"""Slip signals for the analytic plant: the mu_R, mu_L, delta of eqs (1)-(4) as functions of time.

In the paper's model slip is not a consequence of friction but an input: the longitudinal slip
velocities mu_R', mu_L' of the wheel centres (eqs 2-3; wmr-mj measures them as forward speed of
the wheel centre minus r * wheel rate) and the lateral slip velocity delta' of M along +y of the
robot frame (eq 1). Their accelerations enter eq (4) through Q mu'' and G delta''; the printed first
row of eq (1) also uses the lateral displacement delta itself.

A slip source is anything with ``sample(t) -> SlipSample``. Three are provided: ``NoSlip``,
``PrescribedSlip`` (a constant-plus-sinusoid profile per channel, parameters only) and
``ReplayedSlip`` (a recorded series such as a MuJoCo run's measured ``truth`` slip, interpolated
by a C1 cubic so that every sampled acceleration is the exact derivative of the sampled velocity).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np


class SlipSample(NamedTuple):
    """The slip signals at one instant.

    Attributes
    ----------
    mu_rate_right, mu_rate_left : mu_R', mu_L', longitudinal slip velocities [m/s].
    delta_rate : delta', lateral slip velocity of M along +y of the robot frame [m/s].
    mu_accel_right, mu_accel_left : mu_R'', mu_L'' [m/s^2].
    delta_accel : delta'' [m/s^2].
    delta : lateral slip displacement since t = 0 [m] (used only by the printed eq (1)).
    """

    mu_rate_right: float
    mu_rate_left: float
    delta_rate: float
    mu_accel_right: float
    mu_accel_left: float
    delta_accel: float
    delta: float


ZERO_SLIP = SlipSample(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class SlipSource(Protocol):
    """What the analytic plant samples: the slip signals at time ``t`` [s] since reset."""

    def sample(self, t: float) -> SlipSample:
        """The slip signals at ``t``."""
        ...


@dataclass(frozen=True)
class NoSlip:
    """Pure rolling: every slip signal is zero (the default of the analytic plant)."""

    def sample(self, t: float) -> SlipSample:
        """Always ``ZERO_SLIP``."""
        return ZERO_SLIP


@dataclass(frozen=True)
class RateProfile:
    """One slip velocity over time: ``mean + amplitude * sin(2 pi frequency t + phase)``.

    Attributes
    ----------
    mean : constant part [m/s].
    amplitude : sinusoid amplitude [m/s] (0 for a constant rate).
    frequency : [Hz], >= 0.
    phase : [rad].
    """

    mean: float = 0.0
    amplitude: float = 0.0
    frequency: float = 0.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mean", "amplitude", "frequency", "phase"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"RateProfile.{name} = {getattr(self, name)!r}: expected a finite number")
        if self.frequency < 0.0:
            raise ValueError(f"RateProfile.frequency = {self.frequency!r}: expected a number >= 0 [Hz]")

    def rate(self, t: float) -> float:
        """Velocity at ``t`` [m/s]."""
        return self.mean + self.amplitude * math.sin(2.0 * math.pi * self.frequency * t + self.phase)

    def accel(self, t: float) -> float:
        """Time derivative of ``rate`` at ``t`` [m/s^2]."""
        omega = 2.0 * math.pi * self.frequency
        return self.amplitude * omega * math.cos(omega * t + self.phase)

    def displacement(self, t: float) -> float:
        """Integral of ``rate`` from 0 to ``t`` [m]."""
        omega = 2.0 * math.pi * self.frequency
        if omega == 0.0:
            return (self.mean + self.amplitude * math.sin(self.phase)) * t
        return self.mean * t + self.amplitude / omega * (math.cos(self.phase) - math.cos(omega * t + self.phase))


@dataclass(frozen=True)
class PrescribedSlip:
    """Slip velocities given as profiles (constant or sinusoidal), one per channel.

    Attributes
    ----------
    right, left : profiles of mu_R', mu_L' [m/s].
    lateral : profile of delta' [m/s].
    """

    right: RateProfile = field(default_factory=RateProfile)
    left: RateProfile = field(default_factory=RateProfile)
    lateral: RateProfile = field(default_factory=RateProfile)

    def sample(self, t: float) -> SlipSample:
        """The profiles, their derivatives, and the lateral displacement at ``t``."""
        right, left, lateral = self.right, self.left, self.lateral
        return SlipSample(
            right.rate(t), left.rate(t), lateral.rate(t),
            right.accel(t), left.accel(t), lateral.accel(t),
            lateral.displacement(t),
        )


def _hermite_segments(time: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Per-segment cubic coefficients (c0, c1, c2, c3) in s = t - time[i] of a C1 interpolant.

    Knot slopes are the mean of the adjacent secant slopes (one-sided at the ends), so the
    interpolant passes through every sample and has a continuous derivative: no knot where the
    sampled acceleration jumps, whichever side of a step boundary the integrator samples.
    """
    h = np.diff(time)
    secant = np.diff(values) / h
    slope = np.empty_like(values)
    slope[0], slope[-1] = secant[0], secant[-1]
    slope[1:-1] = 0.5 * (secant[:-1] + secant[1:])
    c0 = values[:-1]
    c1 = slope[:-1]
    c2 = (3.0 * secant - 2.0 * slope[:-1] - slope[1:]) / h
    c3 = (slope[:-1] + slope[1:] - 2.0 * secant) / h**2
    return np.stack([c0, c1, c2, c3], axis=1)


class ReplayedSlip:
    """Slip replayed from a recorded series, e.g. the ``truth`` slip of a MuJoCo run.

    Each channel is interpolated by a C1 piecewise cubic through the samples (see
    ``_hermite_segments``); accelerations are its exact derivative and the lateral displacement its
    exact integral from t = 0. Outside the recorded times the first or last velocity is held
    (acceleration zero).

    Parameters
    ----------
    time : (N,) strictly increasing sample times [s], N >= 2.
    longitudinal : (N, 2) right, left longitudinal slip velocities mu' [m/s].
    lateral : (N,) lateral slip velocity delta' of M [m/s].
    """

    def __init__(self, time: np.ndarray, longitudinal: np.ndarray, lateral: np.ndarray) -> None:
        time = np.asarray(time, dtype=float)
        longitudinal = np.asarray(longitudinal, dtype=float)
        lateral = np.asarray(lateral, dtype=float)
        if time.ndim != 1 or time.size < 2 or not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0.0):
            raise ValueError("ReplayedSlip: time: expected at least 2 finite, strictly increasing samples")
        n = time.size
        if longitudinal.shape != (n, 2) or not np.all(np.isfinite(longitudinal)):
            raise ValueError(f"ReplayedSlip: longitudinal: expected a finite ({n}, 2) array, got shape {longitudinal.shape}")
        if lateral.shape != (n,) or not np.all(np.isfinite(lateral)):
            raise ValueError(f"ReplayedSlip: lateral: expected a finite ({n},) array, got shape {lateral.shape}")
        channels = (longitudinal[:, 0], longitudinal[:, 1], lateral)
        coefficients = [_hermite_segments(time, values) for values in channels]
        lateral_c = coefficients[2]
        h = np.diff(time)
        # Exact integral of the lateral cubic over each segment, accumulated from time[0].
        segment_integral = h * (lateral_c[:, 0] + h * (lateral_c[:, 1] / 2 + h * (lateral_c[:, 2] / 3 + h * lateral_c[:, 3] / 4)))
        self._time = time.tolist()
        self._end = len(self._time) - 1
        # Python tuples per segment: the per-step path reads a handful of floats, not numpy scalars.
        self._segments = list(zip(*(map(tuple, c.tolist()) for c in coefficients)))
        self._lateral_integral = np.concatenate([[0.0], np.cumsum(segment_integral)]).tolist()
        self._first = (float(channels[0][0]), float(channels[1][0]), float(channels[2][0]))
        self._last = (float(channels[0][-1]), float(channels[1][-1]), float(channels[2][-1]))
        self._origin = 0.0
        self._origin = self.sample(0.0).delta

    def sample(self, t: float) -> SlipSample:
        """Interpolated velocities, their derivatives, and the lateral displacement at ``t``."""
        time, end = self._time, self._end
        if t <= time[0]:
            r, l, d = self._first
            return SlipSample(r, l, d, 0.0, 0.0, 0.0, d * (t - time[0]) - self._origin)
        if t >= time[end]:
            r, l, d = self._last
            return SlipSample(r, l, d, 0.0, 0.0, 0.0, self._lateral_integral[end] + d * (t - time[end]) - self._origin)
        i = bisect_right(time, t) - 1
        s = t - time[i]
        (r0, r1, r2, r3), (l0, l1, l2, l3), (d0, d1, d2, d3) = self._segments[i]
        return SlipSample(
            r0 + s * (r1 + s * (r2 + s * r3)),
            l0 + s * (l1 + s * (l2 + s * l3)),
            d0 + s * (d1 + s * (d2 + s * d3)),
            r1 + s * (2.0 * r2 + 3.0 * s * r3),
            l1 + s * (2.0 * l2 + 3.0 * s * l3),
            d1 + s * (2.0 * d2 + 3.0 * s * d3),
            self._lateral_integral[i] + s * (d0 + s * (d1 / 2 + s * (d2 / 3 + s * d3 / 4))) - self._origin,
        )
