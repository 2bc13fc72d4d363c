"""The scenario's ``sensing`` section: which sensors the robot has and what its controller reads.

``pose_source`` chooses the pose and velocity handed to the controller:

=================  ==============================================  ==========================
pose_source        pose                                            velocity (x', y', theta')
=================  ==============================================  ==========================
``truth``          the plant's true pose (the default)             the true velocity
``fixes``          the latest fix that arrived, held               change between the last two fixes
``odometry``       wheel odometry from the encoders                encoder rates along the estimate
``odometry_gyro``  odometry with the gyro's heading                encoder speed, gyro yaw rate
``ekf``            EKF of odometry (and gyro) with delayed fixes    as odometry (gyro yaw rate if any)
=================  ==============================================  ==========================

The tracking layer's ``velocity_source`` then says how e' is formed from what it is handed:
``pose`` from that velocity, ``wheels`` from the (encoder) wheel rates by eq (6).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from controllers.wmr.estimation import EkfSettings
from wmr_mj.checks.schema import Problems, check_fields
from wmr_mj.sensing.encoders import Encoders
from wmr_mj.sensing.fixes import Fixes
from wmr_mj.sensing.gyro import Gyro

PoseSource = Literal["truth", "fixes", "odometry", "odometry_gyro", "ekf"]
# The sensors each pose source reads.
NEEDS = {"truth": (), "fixes": ("fixes",), "odometry": ("encoders",), "odometry_gyro": ("encoders", "gyro"),
         "ekf": ("encoders", "fixes")}


@dataclass(frozen=True)
class Sensing:
    """What the robot senses (``sensing``); everything off by default (the controller reads the truth).

    Attributes
    ----------
    pose_source : what the controller reads as pose and velocity: ``truth``, ``fixes``, ``odometry``,
        ``odometry_gyro``, ``ekf`` (docs/sensing.md).
    encoders : wheel encoders.
    gyro : yaw-rate gyro.
    fixes : localisation fixes.
    ekf : the EKF's noise model (``pose_source: ekf``).
    """

    pose_source: PoseSource = "truth"
    encoders: Encoders = field(default_factory=Encoders)
    gyro: Gyro = field(default_factory=Gyro)
    fixes: Fixes = field(default_factory=Fixes)
    ekf: EkfSettings = field(default_factory=EkfSettings)

    def __post_init__(self) -> None:
        missing = [name for name in NEEDS[self.pose_source] if not getattr(self, name).enabled]
        check_fields([("pose_source", not missing,
                       f"{self.pose_source} reads {' and '.join(missing)}, which {'is' if len(missing) == 1 else 'are'} "
                       f"off (expected {', '.join(f'{name}.enabled: true' for name in missing)})")])
        if self.pose_source == "ekf":
            check_fields([(f"fixes.{name}", getattr(self.fixes, name) > 0,
                           "got 0 (expected > 0: the EKF weighs fixes by their noise)")
                          for name in ("position_noise", "heading_noise")])

    @property
    def active(self) -> bool:
        """Whether the controller reads anything but the truth."""
        return self.pose_source != "truth" or self.encoders.enabled or self.gyro.enabled or self.fixes.enabled

    def problems(self, duration: float, period: float) -> Problems:
        """What does not fit the run: a latency not shorter than it, fixes faster than the control rate."""
        problems: Problems = []
        if self.fixes.enabled and self.fixes.latency >= duration:
            problems.append(("sensing.fixes.latency", f"got {self.fixes.latency} (expected less than the duration "
                                                      f"{duration} s: no fix would ever arrive)"))
        if self.fixes.enabled and self.fixes.rate * period > 1.0 + 1e-9:
            problems.append(("sensing.fixes.rate", f"got {self.fixes.rate} (expected at most the control rate "
                                                   f"{1.0 / period:g} Hz)"))
        return problems
