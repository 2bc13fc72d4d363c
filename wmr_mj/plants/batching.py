"""Which batch plant steps a group of cells: one choice for ``run_batch``, the vector environment and the tests.

A group's single plants (built as for single runs) go to the vectorised plant that takes all of
them once the group is large enough to pay for it (each ``VECTORISED_FROM``, measured in
docs/speed.md), else to the plant that steps the cells one after the other:

- MuJoCo plants (or a ``PayloadSchedule`` of one): ``MujocoBatchPlant``, below it ``MujocoCells``
  (one ``mujoco.batch.Batch`` either way);
- analytic plants without slip source: ``AnalyticBatchPlant``; friction-slip plants:
  ``FrictionBatchPlant``; below them, and for any other plant, ``PlantCells``.
"""

from __future__ import annotations

from typing import Sequence

from wmr_mj.plants import analytic_batch, friction_batch
from wmr_mj.plants.cells import PlantCells
from wmr_mj.plants.mujoco import MujocoPlant
from wmr_mj.plants.payload import PayloadSchedule


def vectorised_mujoco(plant) -> tuple | None:
    """(MujocoPlant, payload or None) of a plant the MuJoCo batch plants take, else None (e.g. behind motors)."""
    if isinstance(plant, PayloadSchedule) and isinstance(plant.plant, MujocoPlant):
        return plant.plant, plant.payload
    return (plant, None) if isinstance(plant, MujocoPlant) else None


def group_key(plant) -> tuple:
    """What the cells of one batch plant must share, from one cell's plant."""
    vectorised = vectorised_mujoco(plant)
    if vectorised is not None:
        from wmr_mj.plants.mujoco_batch import batch_key

        return batch_key(vectorised[0])
    return ("cells", plant.name, analytic_batch.batch_key(plant) or friction_batch.batch_key(plant))


def batch_plant(plants: Sequence, nthread: int = 1):
    """The batch plant of one group's single plants (one ``group_key``); ``nthread``: MuJoCo's threads."""
    vectorised = [vectorised_mujoco(p) for p in plants]
    if all(v is not None for v in vectorised):
        from wmr_mj.plants.mujoco_batch import VECTORISED_FROM, MujocoBatchPlant, MujocoCells

        if len(plants) >= VECTORISED_FROM:
            return MujocoBatchPlant([v[0] for v in vectorised], [v[1] for v in vectorised], nthread)
        return MujocoCells(plants, nthread)
    keys = {analytic_batch.batch_key(p) or friction_batch.batch_key(p) for p in plants}
    kind = next(iter(keys))[0] if len(keys) == 1 and None not in keys else None
    if kind == "analytic" and len(plants) >= analytic_batch.VECTORISED_FROM:
        return analytic_batch.AnalyticBatchPlant(plants)
    if kind == "friction" and len(plants) >= friction_batch.VECTORISED_FROM:
        return friction_batch.FrictionBatchPlant(plants)
    return PlantCells(plants)
