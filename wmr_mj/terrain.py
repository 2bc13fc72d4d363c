"""The ground a plant drives on: floor friction, per-wheel friction, friction patches, slope.

Friction rule (one for every wheel-surface pair): the sliding friction of a wheel on a surface is
the smaller of the wheel's and the surface's coefficient. A wheel on a patch sees the patch only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class FrictionPatch:
    """An axis-aligned rectangle of the floor with its own sliding friction.

    Attributes
    ----------
    x_range, y_range : (min, max) extent in the floor plane [m].
    friction : sliding friction coefficient of the patch surface.
    """

    x_range: tuple[float, float]
    y_range: tuple[float, float]
    friction: float

    def contains(self, x: float, y: float) -> bool:
        """Whether the floor point (x, y) lies on the patch (edges included)."""
        return self.x_range[0] <= x <= self.x_range[1] and self.y_range[0] <= y <= self.y_range[1]


@dataclass(frozen=True)
class Slope:
    """A constant floor inclination.

    Attributes
    ----------
    angle : inclination of the floor [rad], 0 for level ground.
    downhill_heading : direction of steepest descent in the floor plane [rad], from +x.
    """

    angle: float = 0.0
    downhill_heading: float = 0.0

    def downhill_acceleration(self, gravity: float = 9.81) -> np.ndarray:
        """In-plane component of gravity, (2,) [m/s^2]."""
        g = gravity * np.sin(self.angle)
        return g * np.array([np.cos(self.downhill_heading), np.sin(self.downhill_heading)])


@dataclass(frozen=True)
class Terrain:
    """Ground description for a plant.

    Attributes
    ----------
    floor_friction : sliding friction of the floor outside any patch.
    wheel_friction : (right, left) sliding friction of each wheel's tyre.
    patches : friction patches; where patches overlap, the first listed wins.
    slope : floor inclination.
    """

    floor_friction: float = 1.0
    wheel_friction: tuple[float, float] = (1.0, 1.0)
    patches: tuple[FrictionPatch, ...] = field(default_factory=tuple)
    slope: Slope = field(default_factory=Slope)

    def surface_friction(self, x: float, y: float) -> float:
        """Friction of the surface under the floor point (x, y)."""
        for patch in self.patches:
            if patch.contains(x, y):
                return patch.friction
        return self.floor_friction

    def pair_friction(self, wheel: int, x: float, y: float) -> float:
        """Friction of wheel ``wheel`` (0 right, 1 left) touching the floor at (x, y): the smaller one."""
        return min(self.wheel_friction[wheel], self.surface_friction(x, y))
