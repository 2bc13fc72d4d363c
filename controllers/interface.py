"""The contract between a WMR controller and whatever drives it.

``SensedSignals`` is what a controller may read, ``ReferenceSample`` what it tracks, ``Controller``
the call shape the runner uses, ``ControllerContext`` what a factory builds a controller from. Any object with the attributes of ``SensedSignals`` can be fed to
a controller (wmr_mj's ``Sensed`` is one); truth signals (slip, contact) never reach a controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np

if TYPE_CHECKING:
    from controllers.wmr.tracking import NominalModel


class SensedSignals(Protocol):
    """What a perfect encoder-plus-localisation sensor suite reports (no slip, no contact truth).

    Under a scenario's ``sensing`` section the pose and velocity are those of its pose source
    (fixes, odometry, an EKF) and the wheel signals the encoders' (docs/sensing.md).

    Attributes
    ----------
    time : float, seconds since reset.
    pose : (3,) x_M, y_M [m] and heading theta [rad] of the axle midpoint M, world frame.
    velocity : (3,) xdot_M, ydot_M [m/s] and yaw rate [rad/s], world frame.
    wheel_angle : (2,) right, left wheel angles [rad].
    wheel_rate : (2,) right, left wheel rates [rad/s], positive rolling forward.
    applied_torque : (2,) right, left torque actually applied over the last step [N m]
        (after saturation; zero before the first step).
    """

    time: float
    pose: np.ndarray
    velocity: np.ndarray
    wheel_angle: np.ndarray
    wheel_rate: np.ndarray
    applied_torque: np.ndarray


class ReferenceSample(NamedTuple):
    """Target point T of the trajectory at one instant, world frame.

    Attributes
    ----------
    position : (2,) [m]
    velocity : (2,) [m/s]
    acceleration : (2,) [m/s^2]
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class Controller(Protocol):
    """A WMR trajectory-tracking controller as the runner drives it.

    Attributes
    ----------
    name : short identifier ("irl_do", "reference", "kanayama", ...).
    tracking_offset : L, distance ahead of M of the point that tracks the reference [m]
        (0 tracks M itself, as in the paper).
    signal_sizes : ordered mapping of internal signal name -> length, fixed after construction.
    fault : None while the controller can act; otherwise a short cause ("singular", ...) that
        makes the runner stop the run.
    """

    name: str
    tracking_offset: float
    signal_sizes: dict[str, int]
    fault: str | None

    def reset(self, seed: int) -> None:
        """Restore the initial weights and states; all random draws afterwards come from ``seed``."""
        ...

    def __call__(self, t: float, sensed: SensedSignals, reference: ReferenceSample) -> np.ndarray:
        """Wheel torque command (right, left) [N m] for the control period starting at ``t``."""
        ...

    def write_signals(self, out: np.ndarray) -> None:
        """Write the internal signals of the last call, concatenated in ``signal_sizes`` order, into ``out``."""
        ...


@dataclass(frozen=True)
class ControllerContext:
    """Everything a controller factory is handed: ``factory(context) -> Controller``.

    Attributes
    ----------
    model : the nominal model (``controllers.wmr.tracking.NominalModel``: r, b, M, c_B of eq 4) in
        the scenario's ``robot.controller_model`` variant.
    params : the controller section's settings: a read-only mapping (``params: {...}`` of
        ``type: python`` and of plug-ins registered without a settings class), else an instance of
        the registered settings dataclass.
    torque_limit : symmetric saturation of each wheel torque [N m] (the plant enforces it too).
    dt : physics step [s].
    control_period : physics steps per controller call; the torque is held in between.
    folder : the scenario file's folder; relative paths in ``params`` mean files there (``resolve``).
    """

    model: "NominalModel"
    params: Any
    torque_limit: float
    dt: float
    control_period: int
    folder: Path

    @property
    def control_interval(self) -> float:
        """Time between two controller calls, ``control_period * dt`` [s]."""
        return self.control_period * self.dt

    def resolve(self, path: str | Path) -> Path:
        """``path`` as the scenario means it: relative paths are relative to the scenario file's folder."""
        path = Path(path)
        return path if path.is_absolute() else self.folder / path
