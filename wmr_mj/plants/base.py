"""The plant interface shared by the MuJoCo and the analytic plant.

A plant is reset to a planar pose of M, stepped with two wheel torques held over one physics step
``dt``, and answers with an ``Observation`` in two parts: ``sensed`` (what a controller may read)
and ``truth`` (slip and contact, for logging and metrics only).

For speed, a plant returns the same ``Observation`` object from every call and updates its arrays
in place; call ``Observation.copy()`` to keep one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

# Default symmetric wheel-torque limit [N m]. A wheel carries 46.9 N at rest (MuJoCo, docs/mujoco_plant.md),
# so at mu = 1 it transmits about 7.0 N m before sliding: above that MuJoCo slips where the analytic
# (no-slip) plant does not.
DEFAULT_TORQUE_LIMIT = 10.0


def _zeros(n: int) -> np.ndarray:
    return np.zeros(n)


@dataclass
class Sensed:
    """Encoder and localisation signals (see ``controllers.signals.SensedSignals``)."""

    time: float = 0.0
    pose: np.ndarray = field(default_factory=lambda: _zeros(3))
    velocity: np.ndarray = field(default_factory=lambda: _zeros(3))
    wheel_angle: np.ndarray = field(default_factory=lambda: _zeros(2))
    wheel_rate: np.ndarray = field(default_factory=lambda: _zeros(2))
    applied_torque: np.ndarray = field(default_factory=lambda: _zeros(2))


@dataclass
class Truth:
    """What only the simulator knows.

    Attributes
    ----------
    slip_longitudinal : (2,) right, left: forward speed of the wheel centre minus r * wheel rate [m/s].
    slip_lateral : velocity of M along the axle (+y of the robot frame) [m/s].
    normal_force : (2,) right, left wheel normal force [N] (NaN where the plant does not model it).
    wheel_contact : (2,) right, left: 1.0 if the wheel touches the ground, else 0.0.
    """

    slip_longitudinal: np.ndarray = field(default_factory=lambda: _zeros(2))
    slip_lateral: float = 0.0
    normal_force: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    wheel_contact: np.ndarray = field(default_factory=lambda: np.ones(2))


@dataclass
class Observation:
    """One observation of a plant: ``sensed`` for controllers, ``truth`` for loggers."""

    sensed: Sensed = field(default_factory=Sensed)
    truth: Truth = field(default_factory=Truth)

    def copy(self) -> "Observation":
        """A deep copy that later steps do not change."""
        s, t = self.sensed, self.truth
        return Observation(
            Sensed(s.time, s.pose.copy(), s.velocity.copy(), s.wheel_angle.copy(),
                   s.wheel_rate.copy(), s.applied_torque.copy()),
            Truth(t.slip_longitudinal.copy(), t.slip_lateral, t.normal_force.copy(),
                  t.wheel_contact.copy()),
        )


class Plant(Protocol):
    """The interface of both plants.

    Attributes
    ----------
    name : "mujoco" or "analytic".
    dt : physics step [s].
    torque_limit : symmetric saturation of each wheel torque [N m] (inf for none).
    """

    name: str
    dt: float
    torque_limit: float

    def reset(self, pose: np.ndarray) -> Observation:
        """Place M at ``pose`` = (x, y, theta) at rest, time 0, and return the first observation."""
        ...

    def step(self, torque: np.ndarray) -> Observation:
        """Apply (right, left) wheel torque, saturated to ``torque_limit``, for one ``dt``."""
        ...
