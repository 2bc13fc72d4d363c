"""Input disturbances tau_d(t) of eq (4), a catalog of callables returning (right, left) [N m].

Each disturbance returns the same preallocated array from every call (a plant calls it once per
physics step); copy the value to keep it. The buffers take no part in equality, so two
disturbances with the same parameters compare equal, and ``dataclasses.replace`` gives a copy
with buffers of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wmr_mj.checks.schema import check_fields


def _buffer() -> np.ndarray:
    return field(default_factory=lambda: np.zeros(2), init=False, repr=False, compare=False)


@dataclass(frozen=True)
class NoDisturbance:
    """tau_d = 0."""

    _out: np.ndarray = _buffer()

    def __call__(self, t: float) -> np.ndarray:
        return self._out


@dataclass(frozen=True)
class ConstantDisturbance:
    """A constant input disturbance.

    Attributes
    ----------
    value : (right, left) tau_d [N m].
    """

    value: tuple[float, float] = (1.0, 1.0)
    _out: np.ndarray = _buffer()

    def __post_init__(self) -> None:
        self._out[:] = self.value

    def __call__(self, t: float) -> np.ndarray:
        return self._out


@dataclass(frozen=True)
class PaperSinusoid:
    """Section 4.1: d = [bias + amplitude sin(w t); bias + amplitude cos(w t)].

    Attributes
    ----------
    bias : [N m] (paper: 1).
    amplitude : [N m] (paper: 1).
    frequency : w [rad/s] (paper: 0.2).
    """

    bias: float = 1.0
    amplitude: float = 1.0
    frequency: float = 0.2
    _out: np.ndarray = _buffer()

    def __call__(self, t: float) -> np.ndarray:
        wt = self.frequency * t
        self._out[0] = self.bias + self.amplitude * math.sin(wt)
        self._out[1] = self.bias + self.amplitude * math.cos(wt)
        return self._out


@dataclass(frozen=True)
class StepDisturbance:
    """A step: zero, then a constant from a start time on (a load change or a push).

    Attributes
    ----------
    value : (right, left) tau_d after the step [N m].
    start : time of the step [s].
    """

    value: tuple[float, float] = (1.0, 1.0)
    start: float = 5.0
    _on: np.ndarray = _buffer()
    _off: np.ndarray = _buffer()

    def __post_init__(self) -> None:
        self._on[:] = self.value

    def __call__(self, t: float) -> np.ndarray:
        return self._on if t >= self.start else self._off


@dataclass(frozen=True)
class SeededNoise:
    """Band-limited noise: an Ornstein-Uhlenbeck process per wheel, drawn once from ``seed``.

    It is sampled on a grid up to ``duration`` and linearly interpolated, so the value at a time
    does not depend on how often it is asked. Past ``duration`` it holds.

    Attributes
    ----------
    std : standard deviation [N m].
    correlation_time : [s].
    duration : length of the drawn series [s] (in a scenario: its duration).
    seed : of the draw, >= 0 (in a scenario: its seed).
    grid_step : spacing of the drawn samples [s].
    """

    std: float = 0.5
    correlation_time: float = 0.5
    duration: float = 60.0
    seed: int = 0
    grid_step: float = 0.01
    _grid: np.ndarray = field(default=None, init=False, repr=False, compare=False)
    _out: np.ndarray = _buffer()

    def __post_init__(self) -> None:
        check_fields([
            ("std", self.std >= 0, f"got {self.std} (expected >= 0 N m)"),
            ("correlation_time", self.correlation_time > 0, f"got {self.correlation_time} (expected > 0 s)"),
            ("grid_step", self.grid_step > 0, f"got {self.grid_step} (expected > 0 s)"),
            ("duration", self.duration >= 0, f"got {self.duration} (expected >= 0 s)"),
            ("seed", self.seed >= 0, f"got {self.seed} (expected a whole number >= 0)"),
        ])

    def _draw(self) -> np.ndarray:
        """The grid, drawn at the first call: a scenario is checked (and its memory estimated,
        ``wmr_mj.run.memory``) before its duration / grid_step samples are allocated."""
        rng = np.random.default_rng(self.seed)
        n = int(math.ceil(self.duration / self.grid_step)) + 2
        decay = math.exp(-self.grid_step / self.correlation_time)
        kick = self.std * math.sqrt(1.0 - decay * decay)
        grid = np.empty((n, 2))
        grid[0] = self.std * rng.standard_normal(2)
        shocks = kick * rng.standard_normal((n - 1, 2))
        for k in range(1, n):
            grid[k] = decay * grid[k - 1] + shocks[k - 1]
        object.__setattr__(self, "_grid", grid)
        return grid

    def __call__(self, t: float) -> np.ndarray:
        grid = self._grid if self._grid is not None else self._draw()
        position = min(max(t, 0.0) / self.grid_step, grid.shape[0] - 1.000001)
        k = int(position)
        frac = position - k
        self._out[:] = (1.0 - frac) * grid[k] + frac * grid[k + 1]
        return self._out


Disturbance = NoDisturbance | ConstantDisturbance | PaperSinusoid | StepDisturbance | SeededNoise

DISTURBANCES: dict[str, type] = {
    "none": NoDisturbance,
    "constant": ConstantDisturbance,
    "paper_sinusoid": PaperSinusoid,
    "step": StepDisturbance,
    "noise": SeededNoise,
}
