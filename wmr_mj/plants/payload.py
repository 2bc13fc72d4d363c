"""A payload added to the platform during a run (issue 14): the plants change, the controller's model does not.

``Payload`` says what and when: a mass with its own yaw inertia, placed on the platform at a point
of the base frame, added at ``time``. ``combined_platform`` merges it into Table 1's platform (mass,
centre G on the x axis, yaw inertia about G, by the parallel-axis theorem), which is how both
plants take it: the analytic plants recompute every mass-dependent term of eqs (1)-(4) from the
new parameters, the MuJoCo plant writes the base body's mass, centre and inertia and recomputes
MuJoCo's derived constants (``MujocoPlant.add_payload``). ``PayloadSchedule`` wraps a plant and adds
the payload at the first step that starts at or after ``time``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from wmr_mj.params import RobotParams
from wmr_mj.plants.base import Observation, Plant


@dataclass(frozen=True)
class Payload:
    """A mass put on the platform at a given time.

    Attributes
    ----------
    mass : [kg] (0: no payload).
    time : when it is added [s] since reset.
    position : (x, y) of its centre in the base frame (origin M, x forward) [m]; y must be 0 for the
        planar model of the paper (G on the x axis); default (0.2, 0): Table 1's G.
    yaw_inertia : about its own centre [kg m^2] (roll and pitch: the platform's ratios, 0.4 and 0.6).
    """

    mass: float = 0.0
    time: float = 0.0
    position: tuple[float, float] = (0.2, 0.0)
    yaw_inertia: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", tuple(self.position))
        problems = []
        if not (math.isfinite(self.mass) and self.mass >= 0.0):
            problems.append(f"payload.mass = {self.mass!r}: expected a mass >= 0 [kg]")
        if not (math.isfinite(self.time) and self.time >= 0.0):
            problems.append(f"payload.time = {self.time!r}: expected a time >= 0 [s]")
        if len(self.position) != 2 or not all(math.isfinite(v) for v in self.position) or self.position[1] != 0.0:
            problems.append(f"payload.position = {self.position!r}: expected (x, 0) [m] (the model keeps G on the x axis)")
        if not (math.isfinite(self.yaw_inertia) and self.yaw_inertia >= 0.0):
            problems.append(f"payload.yaw_inertia = {self.yaw_inertia!r}: expected an inertia >= 0 [kg m^2]")
        if problems:
            raise ValueError("; ".join(problems))


def combined_platform(params: RobotParams, payload: Payload) -> RobotParams:
    """``params`` with the payload merged into the platform (mG, a, IG about the new G)."""
    mass = params.m_platform + payload.mass
    x = payload.position[0]
    com = (params.m_platform * params.com_offset + payload.mass * x) / mass
    inertia = (params.i_platform + params.m_platform * (params.com_offset - com) ** 2
               + payload.yaw_inertia + payload.mass * (x - com) ** 2)
    return dataclasses.replace(params, m_platform=mass, com_offset=com, i_platform=inertia)


class TakesPayload:
    """``add_payload`` / ``remove_payload`` for a plant whose equations are built from its ``RobotParams``.

    The plant sets ``_base_params`` (its parameters as built) and defines ``_set_params(params)``,
    which rebuilds every mass-dependent term and keeps the state.
    """

    _base_params: RobotParams

    def _set_params(self, params: RobotParams) -> None:
        raise NotImplementedError

    def add_payload(self, payload: Payload) -> None:
        """Merge ``payload`` into the platform (``combined_platform``) from the next step on."""
        self._set_params(combined_platform(self._base_params, payload))

    def remove_payload(self) -> None:
        """Back to the parameters the plant was built with."""
        self._set_params(self._base_params)


class PayloadSchedule:
    """``plant`` that gets ``payload`` (``plant.add_payload``) at the first step starting at or after its time.

    Forwards the ``Plant`` protocol; ``reset`` restores the plant without the payload.
    """

    def __init__(self, plant: Plant, payload: Payload) -> None:
        self.plant = plant
        self.payload = payload
        self.name = plant.name
        self.dt = plant.dt
        self.torque_limit = plant.torque_limit
        self._step_at = int(math.ceil(payload.time / plant.dt - 1e-9))
        self._steps = 0

    def reset(self, pose: np.ndarray) -> Observation:
        """Reset the plant to its parameters without the payload, then to ``pose``."""
        self.plant.remove_payload()
        self._steps = 0
        return self.plant.reset(pose)

    def step(self, torque: np.ndarray) -> Observation:
        """Add the payload when its time has come, then step the plant."""
        if self._steps == self._step_at:
            self.plant.add_payload(self.payload)
        self._steps += 1
        return self.plant.step(torque)
