"""The ground a plant drives on: floor friction, per-wheel friction, friction patches, slope.

Friction rule (one for every wheel-surface pair): the sliding friction of a wheel on a surface is
the smaller of the wheel's and the surface's coefficient. A wheel on a patch sees the patch only;
the surface under a wheel is decided by the wheel's ground point (where it touches the floor), so
a wheel crossing a patch edge changes friction at one instant and never touches both surfaces.

All coordinates are in the floor plane: x, y span the (possibly inclined) floor, which is the
frame every plant reports its pose in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

STANDARD_GRAVITY = 9.81  # [m/s^2], the gravity of models/scene.xml


def _is_real(value: object) -> bool:
    try:
        return math.isfinite(float(value))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False


def _check_friction(name: str, value: float) -> None:
    if not (_is_real(value) and value >= 0.0):
        raise ValueError(f"{name} = {value!r}: expected a finite friction coefficient >= 0")


def _check_range(name: str, extent: tuple[float, float]) -> None:
    if len(extent) != 2 or not all(_is_real(v) for v in extent) or extent[0] > extent[1]:
        raise ValueError(f"{name} = {extent!r}: expected (min, max) with finite min <= max")


@dataclass(frozen=True)
class FrictionPatch:
    """An axis-aligned rectangle of the floor with its own sliding friction.

    Attributes
    ----------
    x_range, y_range : (min, max) extent in the floor plane [m].
    friction : sliding friction coefficient of the patch surface (>= 0).
    """

    x_range: tuple[float, float]
    y_range: tuple[float, float]
    friction: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "x_range", tuple(self.x_range))
        object.__setattr__(self, "y_range", tuple(self.y_range))
        _check_range("FrictionPatch.x_range", self.x_range)
        _check_range("FrictionPatch.y_range", self.y_range)
        _check_friction("FrictionPatch.friction", self.friction)

    def contains(self, x: float, y: float) -> bool:
        """Whether the floor point (x, y) lies on the patch (edges included)."""
        return self.x_range[0] <= x <= self.x_range[1] and self.y_range[0] <= y <= self.y_range[1]


@dataclass(frozen=True)
class Slope:
    """A constant floor inclination.

    Attributes
    ----------
    angle : inclination of the floor [rad], 0 for level ground, |angle| < pi/2.
    downhill_heading : direction of steepest descent in the floor plane [rad], from +x.
    """

    angle: float = 0.0
    downhill_heading: float = 0.0

    def __post_init__(self) -> None:
        if not (_is_real(self.angle) and abs(self.angle) < math.pi / 2):
            raise ValueError(f"Slope.angle = {self.angle!r}: expected a finite angle with |angle| < pi/2 [rad]")
        if not _is_real(self.downhill_heading):
            raise ValueError(f"Slope.downhill_heading = {self.downhill_heading!r}: expected a finite angle [rad]")

    def downhill_acceleration(self, gravity: float = STANDARD_GRAVITY) -> np.ndarray:
        """In-plane component of gravity, (2,) [m/s^2], floor-plane coordinates."""
        g = gravity * math.sin(self.angle)
        return g * np.array([math.cos(self.downhill_heading), math.sin(self.downhill_heading)])

    def normal_acceleration(self, gravity: float = STANDARD_GRAVITY) -> float:
        """Component of gravity pressing into the floor [m/s^2] (g cos angle)."""
        return gravity * math.cos(self.angle)


@dataclass(frozen=True)
class Terrain:
    """Ground description for a plant.

    Attributes
    ----------
    floor_friction : sliding friction of the floor outside any patch (>= 0).
    wheel_friction : (right, left) sliding friction of each wheel's tyre (>= 0).
    patches : friction patches; where patches overlap, the first listed wins.
    slope : floor inclination.
    """

    floor_friction: float = 1.0
    wheel_friction: tuple[float, float] = (1.0, 1.0)
    patches: tuple[FrictionPatch, ...] = field(default_factory=tuple)
    slope: Slope = field(default_factory=Slope)

    def __post_init__(self) -> None:
        _check_friction("Terrain.floor_friction", self.floor_friction)
        if len(self.wheel_friction) != 2:
            raise ValueError(f"Terrain.wheel_friction = {self.wheel_friction!r}: expected (right, left)")
        for side, value in zip(("right", "left"), self.wheel_friction):
            _check_friction(f"Terrain.wheel_friction ({side})", value)
        # Accept any sequence but store a tuple, so that a Terrain stays hashable and immutable.
        object.__setattr__(self, "wheel_friction", tuple(self.wheel_friction))
        object.__setattr__(self, "patches", tuple(self.patches))
        for i, patch in enumerate(self.patches):
            if not isinstance(patch, FrictionPatch):
                raise ValueError(f"Terrain.patches[{i}] = {patch!r}: expected a FrictionPatch")
        if not isinstance(self.slope, Slope):
            raise ValueError(f"Terrain.slope = {self.slope!r}: expected a Slope")

    def surface_friction(self, x: float, y: float) -> float:
        """Friction of the surface under the floor point (x, y)."""
        for patch in self.patches:
            if patch.contains(x, y):
                return patch.friction
        return self.floor_friction

    def pair_friction(self, wheel: int, x: float, y: float) -> float:
        """Friction of wheel ``wheel`` (0 right, 1 left) touching the floor at (x, y): the smaller one."""
        return min(self.wheel_friction[wheel], self.surface_friction(x, y))
