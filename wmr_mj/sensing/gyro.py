"""A yaw-rate gyro: the true turn over each control period plus white noise and bias.

The gyro is modelled as it is read, as a delta-angle: over a period h it reports the true change
of heading plus b h + sigma sqrt(h) n (n standard normal), sigma the white-noise density; its bias
b is a constant plus a random walk, b += sigma_b sqrt(h) n'. The reported rate is that increment
over h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wmr_mj.checks.schema import check_fields
from wmr_mj.sensing.streams import GYRO_STREAM, NormalStream


@dataclass(frozen=True)
class Gyro:
    """Yaw-rate gyro (``sensing.gyro``).

    Attributes
    ----------
    enabled : whether the robot has one.
    noise_density : white-noise density of the rate [rad/s/sqrt(Hz)] (angle random walk).
    bias : constant bias of the rate [rad/s].
    bias_random_walk : random-walk density of the bias [rad/s/sqrt(s)] (0: the bias stays constant).
    """

    enabled: bool = False
    noise_density: float = 1e-3
    bias: float = 0.0
    bias_random_walk: float = 0.0

    def __post_init__(self) -> None:
        check_fields([(name, getattr(self, name) >= 0, f"got {getattr(self, name)} (expected >= 0)")
                      for name in ("noise_density", "bias_random_walk")])


class GyroSensor:
    """The gyro of ``settings`` read every ``period`` seconds.

    Attributes
    ----------
    increment : the reported heading change of the last period [rad]; rate : increment / period.
    """

    def __init__(self, settings: Gyro, period: float):
        self._period = period
        self._noise = settings.noise_density * math.sqrt(period)
        self._bias_step = settings.bias_random_walk * math.sqrt(period)
        self._initial_bias = settings.bias
        self._draws = NormalStream(GYRO_STREAM)
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Restart the noise stream of ``seed`` and the bias."""
        self._draws.reset(seed)
        self._bias = self._initial_bias
        self.increment = self.rate = 0.0

    def read(self, true_increment: float) -> None:
        """Report the period in which the heading truly changed by ``true_increment`` [rad]."""
        draw = self._draws.draw
        increment = true_increment + self._bias * self._period
        if self._noise:
            increment += self._noise * draw()
        if self._bias_step:
            self._bias += self._bias_step * draw()
        self.increment = increment
        self.rate = increment / self._period
