"""The record of one closed-loop run: time series as numpy arrays plus how the run ended."""

from __future__ import annotations

import sys
import sysconfig
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

COMPLETED = "completed"
DIVERGED = "diverged"
INTERRUPTED = "interrupted"
FAILED = "failed"  # the controller raised: the run stops at that step and keeps what it recorded


@dataclass
class Result:
    """Time series of one run of one plant under one controller (python-control style).

    Row k of every series is the instant ``time[k]``. The per-step series (``inputs``,
    ``commanded``, ``normal_force``, ``wheel_contact``, ``disturbance``) describe the step from
    ``time[k]`` to ``time[k] + dt`` (the next row when ``stride`` is 1); their last row is NaN (no
    step followed it), and so are the controller's signals there (the controller is not called at
    the final instant).

    Attributes
    ----------
    plant, controller : names of the plant and controller.
    dt : physics step [s]; ``control_period`` : physics steps per controller call.
    tracking_offset : L of the controller's tracked point ahead of M [m].
    torque_limit : the plant's symmetric wheel-torque saturation [N m].
    time : (N,) [s].
    states : (N, 7) x, y, theta, wheel angles, wheel rates (``STATE_NAMES``).
    inputs : (N, 2) torque actually applied after saturation [N m].
    commanded : (N, 2) torque the controller asked for [N m].
    velocity : (N, 3) xdot, ydot of M and yaw rate, world frame.
    reference : (N, 4) target position and velocity (world frame).
    reference_acceleration : (N, 2) target acceleration.
    slip_longitudinal : (N, 2); slip_lateral : (N,); normal_force : (N, 2); wheel_contact : (N, 2)
        the plant's truth signals (NaN where a plant does not model them).
    disturbance : (N, 2) the input disturbance tau_d of eq (4) acting over each step [N m].
    tilt : (N, 2) roll and pitch of the chassis [rad]; lift : (N, 2) each wheel over each step:
        on the floor, tipping or hopping (``wmr_mj.plants.base.Truth``); NaN on the planar plants.
    signals : controller signals by name, each (N, size).
    status : "completed", "diverged", "interrupted" or "failed" (the controller raised); cause : why
        it stopped early ("" if completed; "controller_error" if failed).
    error : what the controller raised, one line "Type: message (file:line)" ("" unless failed).
    traceback : the full traceback of that exception ("" unless failed; not kept in recordings).
    end_time : time of the last recorded row [s].
    stride : physics steps between rows: 1 is every step; a run of a scenario keeps every
        ``stride``-th step and the last (``recording.series_rate``). A per-step series then holds
        the step after each kept row, not an average over the stride.
    """

    plant: str
    controller: str
    dt: float
    control_period: int
    tracking_offset: float
    torque_limit: float
    time: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    commanded: np.ndarray
    velocity: np.ndarray
    reference: np.ndarray
    reference_acceleration: np.ndarray
    slip_longitudinal: np.ndarray
    slip_lateral: np.ndarray
    normal_force: np.ndarray
    wheel_contact: np.ndarray
    disturbance: np.ndarray
    tilt: np.ndarray
    lift: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    status: str = COMPLETED
    cause: str = ""
    end_time: float = 0.0
    stride: int = 1
    error: str = ""
    traceback: str = ""

    @property
    def pose(self) -> np.ndarray:
        """(N, 3) x, y, theta of M."""
        return self.states[:, :3]

    @property
    def tracked_point(self) -> np.ndarray:
        """(N, 2) world position of the tracked point P, a distance L ahead of M."""
        theta = self.states[:, 2]
        offset = self.tracking_offset
        return self.states[:, :2] + offset * np.column_stack((np.cos(theta), np.sin(theta)))

    @property
    def position_error(self) -> np.ndarray:
        """(N,) distance from the tracked point to the target [m]."""
        return np.linalg.norm(self.reference[:, :2] - self.tracked_point, axis=1)


_ERROR_LENGTH = 240  # characters of an exception's one-line description


def _library_folders() -> tuple[str, ...]:
    """Folders whose frames do not say where a user's code went wrong: the standard library, numpy,
    scipy and mujoco (an exception raised inside them was caused by the caller's frame)."""
    folders = [sysconfig.get_paths()["stdlib"]]
    for name in ("numpy", "scipy", "mujoco"):
        module = sys.modules.get(name)
        if module is not None and getattr(module, "__file__", None):
            folders.append(str(Path(module.__file__).parent))
    return tuple(folders)


def describe_error(err: BaseException) -> str:
    """One line for an exception: "Type: message (file:line)" at the innermost frame outside the
    standard library, numpy, scipy and mujoco (the innermost of all if every frame is inside them);
    the form of ``Result.error``, of a sweep cell's error and of a controller's failed dry call."""
    frames = traceback.extract_tb(err.__traceback__)
    library = _library_folders()
    own = [frame for frame in frames if not frame.filename.startswith(library)] or frames
    where = f" ({own[-1].filename}:{own[-1].lineno})" if own else ""
    try:
        message = " ".join(str(err).split())
    except Exception:  # noqa: BLE001 - an exception whose message cannot be formatted still has a type
        message = ""
    text = f"{type(err).__name__}: {message}" if message else type(err).__name__
    if len(text) > _ERROR_LENGTH:
        text = text[:_ERROR_LENGTH - 3] + "..."
    return text + where
