"""Actuation: a first-order lag of the motor torque and a delay of whole physics steps on the command.

``ActuatedPlant`` wraps a plant: the command given at step k reaches the motor at step
k + ``command_delay`` (zero before), and the motor torque follows it with time constant T,
tau' = (command - tau) / T. Over a step of length h with the command held the lag is integrated
exactly: the plant is given the mean torque of the step, command + (tau_0 - command) (T/h)(1 - a),
a = exp(-h/T), and the lag ends the step at command + (tau_0 - command) a. The plant saturates
what it is given, as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmr_mj.plants.base import Observation, Plant
from wmr_mj.checks.schema import check_fields


@dataclass(frozen=True)
class Actuation:
    """Motor dynamics between the controller and the plant (``actuation``).

    Attributes
    ----------
    torque_lag : time constant of the first-order motor torque lag [s] (0: none).
    command_delay : physics steps between a command and the motor receiving it (0: none).
    """

    torque_lag: float = 0.0
    command_delay: int = 0

    def __post_init__(self) -> None:
        check_fields([("torque_lag", self.torque_lag >= 0, f"got {self.torque_lag} (expected >= 0 s)"),
                      ("command_delay", self.command_delay >= 0,
                       f"got {self.command_delay} (expected a whole number of steps >= 0)")])

    @property
    def active(self) -> bool:
        """Whether anything lies between the command and the plant."""
        return self.torque_lag > 0 or self.command_delay > 0

    def problems(self, steps: int) -> list[tuple[str, str]]:
        """What does not fit a run of ``steps`` physics steps: a delay no command outlives (as a
        fix latency as long as the run, ``wmr_mj.sensing.section.Sensing.problems``)."""
        if self.command_delay >= steps:
            return [("actuation.command_delay", f"got {self.command_delay} (expected fewer physics steps than the "
                                                f"run's {steps}: no command would ever reach the motors)")]
        return []


class ActuatedPlant:
    """``plant`` behind the motor lag and command delay of ``actuation`` (the ``Plant`` protocol)."""

    def __init__(self, plant: Plant, actuation: Actuation):
        self.plant = plant
        self.name, self.dt, self.torque_limit = plant.name, plant.dt, plant.torque_limit
        self._delay = int(actuation.command_delay)
        lag = actuation.torque_lag
        self._decay = math.exp(-self.dt / lag) if lag > 0 else 0.0
        self._mean_weight = lag / self.dt * (1.0 - self._decay) if lag > 0 else 0.0
        self._applied = np.zeros(2)
        self._reset_state()

    def _reset_state(self) -> None:
        self._pending = [(0.0, 0.0)] * self._delay
        self._slot = 0
        self._motor = (0.0, 0.0)

    def reset(self, pose: np.ndarray) -> Observation:
        """Reset the plant, the motors (zero torque) and the delay line (zero commands)."""
        self._reset_state()
        return self.plant.reset(pose)

    def step(self, torque: np.ndarray) -> Observation:
        """Give the command ``torque`` to the delay line and the motors, and step the plant."""
        command = (float(torque[0]), float(torque[1]))
        if self._delay:
            command, self._pending[self._slot] = self._pending[self._slot], command
            self._slot = (self._slot + 1) % self._delay
        if self._mean_weight:
            (motor_r, motor_l), (cmd_r, cmd_l) = self._motor, command
            weight, decay = self._mean_weight, self._decay
            command = (cmd_r + (motor_r - cmd_r) * weight, cmd_l + (motor_l - cmd_l) * weight)
            self._motor = (cmd_r + (motor_r - cmd_r) * decay, cmd_l + (motor_l - cmd_l) * decay)
        self._applied[0], self._applied[1] = command
        return self.plant.step(self._applied)
