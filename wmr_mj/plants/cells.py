"""Plants over a batch of cells: N closed loops' plants stepped together (issue 20).

A batch plant has ``name``, ``dt``, ``torque_limit`` (N,), ``observations`` (a ``CellObservations``),
``reset(poses (N, 3)) -> values (N, SIZE)`` and ``step(torque (N, 2), ids)``, which steps the cells
``ids`` (sorted) and leaves the others as they are. ``MujocoBatchPlant`` (``wmr_mj.plants.mujoco_batch``)
is the MuJoCo one on ``mujoco.batch``; ``PlantCells`` steps single plants one after the other (the
analytic plants, a plant behind motors), whose numbers are then those of the single run by construction.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from wmr_mj.plants.base import SIZE, Observation, Plant, checked_pose
from wmr_mj.plants.payload import PayloadSchedule


class CellObservations:
    """The observations of N cells as one (N, SIZE) array, and one ``Observation`` per cell viewing its row."""

    def __init__(self, n: int) -> None:
        self.values = np.zeros((n, SIZE))
        self.cells = [Observation(self.values[i]) for i in range(n)]
        self.values[:] = Observation().values  # a new Observation's defaults (NaN normal force, contact 1, ...)
        self._sensed = [cell.sensed for cell in self.cells]

    def set_time(self, time: float, ids: Sequence[int] | None = None) -> None:
        """Write ``time`` as the ``sensed.time`` of the cells ``ids`` (None: every cell; a float attribute,
        not in ``values``)."""
        if ids is None:
            for sensed in self._sensed:
                sensed.time = time
        else:
            sensed = self._sensed
            for i in ids:
                sensed[i].time = time

    def set_times(self, times: Sequence[float], ids: Sequence[int]) -> None:
        """Write ``times[i]`` as the ``sensed.time`` of each cell ``i`` of ``ids`` (cells at their own steps)."""
        sensed = self._sensed
        for i in ids:
            sensed[i].time = times[i]


class PlantCells:
    """N single plants as one batch plant: each steps alone, its observation copied into the batch's row.

    The batch plant of the plants no vectorised one takes: the friction-slip plant, an analytic plant
    with a slip source, a plant behind motors, and analytic batches below
    ``wmr_mj.plants.analytic_batch.VECTORISED_FROM`` cells (``wmr_mj.plants.batching.batch_plant`` chooses).

    Parameters
    ----------
    plants : one ``Plant`` per cell, of one name and time step.
    """

    def __init__(self, plants: Sequence[Plant]) -> None:
        if not plants:
            raise ValueError("plants: expected at least one plant")
        if len({(p.name, p.dt) for p in plants}) != 1:
            raise ValueError("plants: expected one plant kind and time step")
        self.plants = list(plants)
        self.n = len(self.plants)
        self.name, self.dt = self.plants[0].name, self.plants[0].dt
        self.torque_limit = np.array([p.torque_limit for p in self.plants])
        self.observations = CellObservations(self.n)
        self._own: list[Observation] = []

    def reset(self, poses: np.ndarray) -> np.ndarray:
        """Reset each plant to its pose; returns the (N, SIZE) observation values."""
        poses = np.asarray(poses, dtype=float).reshape(self.n, 3)
        self._own = [plant.reset(pose) for plant, pose in zip(self.plants, poses)]
        self._copy(range(self.n))
        return self.observations.values

    def step(self, torque: np.ndarray, ids: np.ndarray) -> None:
        """Step the plants ``ids`` with their rows of ``torque``."""
        plants = self.plants
        for i in ids.tolist():
            plants[i].step(torque[i])
        self._copy(ids.tolist())

    def _copy(self, ids) -> None:
        values, cells, own = self.observations.values, self.observations.cells, self._own
        for i in ids:
            values[i] = own[i].values
            cells[i].sensed.time = own[i].sensed.time


class ScheduledCells:
    """What the vectorised analytic plants share: their cells (each a single plant, or the plant of a
    ``PayloadSchedule``) checked to share one ``key``, and the payloads added at their steps.

    A subclass defines ``_load_constants(i)`` (cell i's per-cell constants from its plant's current
    parameters) and keeps ``_steps`` (each cell's steps since reset).

    Parameters
    ----------
    plants : one plant per cell.
    key : plant -> what cells must share, None for a plant the subclass does not take.
    expected : the one-line description of the plants taken, for the error.
    """

    def __init__(self, plants: Sequence, key, expected: str) -> None:
        if not plants:
            raise ValueError("plants: expected at least one plant")
        keys = {key(p) for p in plants}
        if None in keys or len(keys) != 1:
            raise ValueError(f"plants: expected {expected}")
        self.n = len(plants)
        self.schedules = [p if isinstance(p, PayloadSchedule) else None for p in plants]
        self.cells = [p.plant if isinstance(p, PayloadSchedule) else p for p in plants]
        self.dt = self.cells[0].dt
        self.torque_limit = np.array([p.torque_limit for p in self.cells])
        self._payload_steps = np.array([-1 if s is None else s._step_at for s in self.schedules], dtype=np.int64)
        self._has_payload = bool(np.any(self._payload_steps >= 0))

    def _load_constants(self, i: int) -> None:
        raise NotImplementedError

    def _reset_cells(self, owner: str, poses: np.ndarray) -> np.ndarray:
        """``poses`` as (N, 3), each checked (ValueError naming ``owner``), each cell without its payload."""
        poses = np.asarray(poses, dtype=float).reshape(self.n, 3)
        for i, pose in enumerate(poses):
            checked_pose(owner, pose)
            if self.schedules[i] is not None:
                self.cells[i].remove_payload()
                self._load_constants(i)
        return poses

    def _add_payloads(self, ids: np.ndarray) -> None:
        """Add the payloads of the cells ``ids`` whose step has come (``PayloadSchedule.step``)."""
        if self._has_payload:
            for i in np.flatnonzero(self._payload_steps[ids] == self._steps[ids]).tolist():
                cell = int(ids[i])
                self.cells[cell].add_payload(self.schedules[cell].payload)
                self._load_constants(cell)
