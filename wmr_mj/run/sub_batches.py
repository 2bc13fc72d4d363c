"""One batch of cells whose controllers differ: the controller side split into sub-batches of one kind each.

A sweep over controller types (``sweeps/friction_robustness.yaml``: IRL+DO, the LQR reference and
Kanayama) has cells that share the plant's model, time step and control period but not the
controller. ``SubBatches`` lets them share one batch plant and one ``BatchLoop`` (whose per-step
numpy calls are then paid once for all of them): it is a ``controllers.batch.BatchController``
over N cells made of sub-batches, each a ``BatchController`` of one kind over a contiguous range of
the cells (``wmr_mj.run.experiment.run_batch`` orders a batch's cells by kind). A sub-batch reads
and writes slices of the batch's arrays (views, no copy); nothing reduces across cells, so a cell's
numbers are those of its sub-batch alone (``tests/test_batch.py``: a mixed batch's summaries ``==``
the per-kind batches' and the single runs').
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from controllers.batch import BatchController, BatchReference, BatchSensed


class SubBatches:
    """A ``BatchController`` over N cells made of sub-batches over consecutive ranges of them.

    Parameters
    ----------
    parts : the sub-batches in cell order: part p takes cells ``[start_p, start_p + part.size)``,
        ``start_p`` the sizes of the parts before it.

    Attributes
    ----------
    cell_names, cell_signal_sizes : per cell, its sub-batch's ``name`` and ``signal_sizes`` (the runner
        gives each cell its own layout, ``wmr_mj.run.batch.BatchLoop``).
    name : the sub-batches' names joined with "+" (the batch's, for messages).
    signal_sizes : the widest sub-batch's (the columns every cell keeps for its signals).
    """

    def __init__(self, parts: Sequence[BatchController]):
        if not parts:
            raise ValueError("parts: expected at least one sub-batch")
        self.parts = list(parts)
        bounds = np.cumsum([0] + [part.size for part in self.parts])
        self.ranges = [slice(int(lo), int(hi)) for lo, hi in zip(bounds[:-1], bounds[1:])]
        self.size = int(bounds[-1])
        self.name = "+".join(part.name for part in self.parts)
        self.cell_names = [part.name for part in self.parts for _ in range(part.size)]
        self.cell_signal_sizes = [dict(part.signal_sizes) for part in self.parts for _ in range(part.size)]
        self.signal_sizes = dict(max(self.cell_signal_sizes, key=lambda sizes: sum(sizes.values())))
        self.tracking_offset = np.concatenate([np.asarray(part.tracking_offset, dtype=float).reshape(part.size)
                                               for part in self.parts])
        self.faults: list[str | None] = [None] * self.size
        self.errors: list[BaseException | None] = [None] * self.size
        self.torque = np.zeros((self.size, 2))
        self._views: tuple | None = None  # (sensed, reference) of the batch, and each part's slices of them
        self._called: list[int] = []  # the parts called at the last control instant

    @property
    def active(self) -> np.ndarray:
        """(N,) bool: the cells still computed."""
        return np.concatenate([np.asarray(part.active, dtype=bool) for part in self.parts])

    def _gather(self) -> None:
        """Each part's faults and errors into the batch's lists (what the runner scans)."""
        for cells, part in zip(self.ranges, self.parts):
            self.faults[cells] = part.faults
            self.errors[cells] = part.errors

    def reset(self, seeds: Sequence[int]) -> None:
        """Each part's ``reset`` with its cells' seeds."""
        if len(seeds) != self.size:
            raise ValueError(f"seeds: expected {self.size} seeds, got {len(seeds)}")
        seeds = list(seeds)
        for cells, part in zip(self.ranges, self.parts):
            part.reset(seeds[cells])
        self.torque.fill(0.0)
        self._gather()

    def _part_views(self, sensed: BatchSensed, reference: BatchReference) -> list[tuple[BatchSensed, BatchReference]]:
        """Each part's ``BatchSensed`` and ``BatchReference``: slices (views) of the batch's, made once."""
        if self._views is None or self._views[0] is not sensed or self._views[1] is not reference:
            parts = [(BatchSensed(sensed.time, sensed.pose[cells], sensed.velocity[cells], sensed.wheel_angle[cells],
                                  sensed.wheel_rate[cells], sensed.applied_torque[cells]),
                      BatchReference(reference.position[cells], reference.velocity[cells],
                                     reference.acceleration[cells])) for cells in self.ranges]
            self._views = (sensed, reference, parts)
        return self._views[2]

    def __call__(self, t: float, sensed: BatchSensed, reference: BatchReference) -> np.ndarray:
        """(N, 2) torques: each part's for its cells (a part whose cells have all ended is not called,
        as a batch of its cells alone would not be)."""
        self._called = []
        for p, (cells, part) in enumerate(zip(self.ranges, self.parts)):
            if not part.active.any():
                continue
            part_sensed, part_reference = self._part_views(sensed, reference)[p]
            part_sensed.time = sensed.time
            self.torque[cells] = part(t, part_sensed, part_reference)
            self._called.append(p)
        self._gather()
        return self.torque

    def write_signals(self, out: np.ndarray) -> None:
        """The signals of each part called last into its cells' rows of ``out``, in the part's own columns."""
        for p in self._called:
            part = self.parts[p]
            part.write_signals(out[self.ranges[p], :sum(part.signal_sizes.values())])
        self._gather()

    def retire(self, cells) -> None:
        """Stop computing ``cells`` (indices or a boolean mask over the N cells): each part its own."""
        ended = np.zeros(self.size, dtype=bool)
        ended[cells] = True
        for part_cells, part in zip(self.ranges, self.parts):
            mine = np.flatnonzero(ended[part_cells])
            if mine.size:
                part.retire(mine)
