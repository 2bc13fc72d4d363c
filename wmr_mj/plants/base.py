"""The plant interface shared by the MuJoCo and the analytic plant.

A plant is reset to a planar pose of M, stepped with two wheel torques held over one physics step
``dt``, and answers with an ``Observation`` in two parts: ``sensed`` (what a controller may read)
and ``truth`` (slip and contact, for logging and metrics only).

For speed, a plant returns the same ``Observation`` object from every call and updates its arrays
in place; call ``Observation.copy()`` to keep one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

# Default symmetric wheel-torque limit [N m]. A wheel carries 46.9 N at rest (MuJoCo,
# docs/mujoco_plant.md), so at mu = 1 it transmits about 7.0 N m before sliding; 5 N m keeps the
# start-up turn of the paper's scenario from sliding and lifting the wheels (at 6 N m they slide at
# up to 3.9 m/s with 3 kN normal-force spikes: docs/wmr_controllers.md).
DEFAULT_TORQUE_LIMIT = 5.0


# Layout of ``Observation.values``, the flat buffer behind every array of an observation. A plant
# publishes a step with one slice assignment into it, and the runner records it with one copy.
LAYOUT = {
    "pose": slice(0, 3),
    "velocity": slice(3, 6),
    "wheel_angle": slice(6, 8),
    "wheel_rate": slice(8, 10),
    "applied_torque": slice(10, 12),
    "slip_longitudinal": slice(12, 14),
    "slip_lateral": slice(14, 15),
    "normal_force": slice(15, 17),
    "wheel_contact": slice(17, 19),
    "disturbance": slice(19, 21),
    "tilt": slice(21, 23),
    "lift": slice(23, 25),
}
SIZE = 25

# Codes of ``Truth.lift`` for a wheel over one step (docs/mujoco_plant.md, "Tips and hops").
ON_FLOOR, TIPPING, HOPPING = 0.0, 1.0, 2.0


def saturated_torque(owner: str, torque, limit: float) -> tuple[float, float]:
    """(right, left) of ``torque`` as floats clipped to +-``limit``; ValueError naming ``owner`` if not two finite numbers."""
    try:
        tau_r, tau_l = torque
        tau_r, tau_l = float(tau_r), float(tau_l)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}: torque = {torque!r}: expected (right, left) [N m]") from None
    if not (math.isfinite(tau_r) and math.isfinite(tau_l)):
        raise ValueError(f"{owner}: torque = {torque!r}: expected finite values")
    return min(max(tau_r, -limit), limit), min(max(tau_l, -limit), limit)


def checked_pose(owner: str, pose) -> tuple[float, float, float]:
    """``pose`` as three finite floats (x, y, theta); ValueError naming ``owner`` otherwise."""
    try:
        x, y, theta = (float(v) for v in pose)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}: pose = {pose!r}: expected (x, y, theta)") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(theta)):
        raise ValueError(f"{owner}: pose = {pose!r}: expected finite values")
    return x, y, theta


@dataclass
class Sensed:
    """Encoder and localisation signals (see ``controllers.interface.SensedSignals``)."""

    time: float
    pose: np.ndarray
    velocity: np.ndarray
    wheel_angle: np.ndarray
    wheel_rate: np.ndarray
    applied_torque: np.ndarray


@dataclass
class Truth:
    """What only the simulator knows.

    Attributes
    ----------
    slip_longitudinal : (2,) right, left: forward speed of the wheel centre minus r * wheel rate [m/s].
    slip_lateral : velocity of M along the axle (+y of the robot frame) [m/s].
    normal_force : (2,) right, left wheel normal force [N] (NaN where the plant does not model it).
    wheel_contact : (2,) right, left: 1.0 if the wheel touches the ground, else 0.0.
    disturbance : (2,) right, left input disturbance tau_d of eq (4) that acted over the last step [N m].
    tilt : (2,) roll (about the body x axis, + lifts the left side) and pitch (about the body y axis,
        + lowers the nose) of the chassis relative to the floor [rad]; NaN on the planar plants.
    lift : (2,) right, left: ``ON_FLOOR`` when the wheel carried load over the last step, else
        ``TIPPING`` (the moment lifting it, the chassis' rotation included, reached the tipping
        moment, or the lift is a tip's rebound) or ``HOPPING`` (a lift neither explains: the robot's
        heave); NaN on the planar plants.

    Like ``Sensed.applied_torque``, normal force, contact, disturbance and lift describe the step
    just taken (MuJoCo solves the contact at the state the step starts from); the tilt is the new
    state's.
    """

    slip_longitudinal: np.ndarray
    lateral: np.ndarray = field(repr=False)  # (1,) view holding slip_lateral
    normal_force: np.ndarray
    wheel_contact: np.ndarray
    disturbance: np.ndarray
    tilt: np.ndarray
    lift: np.ndarray

    @property
    def slip_lateral(self) -> float:
        """Velocity of M along the axle [m/s]."""
        return float(self.lateral[0])


class Observation:
    """One observation of a plant: ``sensed`` for controllers, ``truth`` for loggers.

    Every array is a view into ``values`` (``LAYOUT``); a new observation starts at rest at the
    origin with NaN normal forces, tilt and lift (unknown until a plant that models them writes them) and
    both wheels in contact.
    """

    def __init__(self, values: np.ndarray | None = None):
        if values is None:
            values = np.zeros(SIZE)
            values[LAYOUT["normal_force"]] = np.nan
            values[LAYOUT["wheel_contact"]] = 1.0
            values[LAYOUT["tilt"]] = np.nan
            values[LAYOUT["lift"]] = np.nan
        self.values = values
        v = {name: values[part] for name, part in LAYOUT.items()}
        self.sensed = Sensed(0.0, v["pose"], v["velocity"], v["wheel_angle"], v["wheel_rate"], v["applied_torque"])
        self.truth = Truth(v["slip_longitudinal"], v["slip_lateral"], v["normal_force"], v["wheel_contact"],
                           v["disturbance"], v["tilt"], v["lift"])

    def copy(self) -> "Observation":
        """A deep copy that later steps do not change."""
        twin = Observation(self.values.copy())
        twin.sensed.time = self.sensed.time
        return twin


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
