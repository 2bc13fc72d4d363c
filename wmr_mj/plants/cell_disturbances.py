"""The input disturbances tau_d(t) of eq (4) of N cells, sampled once per step for a vectorised batch plant (issue 20).

Cells with equal disturbances (frozen dataclasses of d(t), ``wmr_mj.disturbances``) share one call
per step, its value written into all their cells; a disturbance that reads its plant's state (the
lumped d of eq (14), ``controllers.wmr.tracking.LumpedInputDisturbance``: it has ``bind``) is bound
to its cell's row of the batch's observations and called cell by cell. Each value is that of the
cell's single plant at the same t (the same callable, the same call).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from wmr_mj.plants.cells import CellObservations


class CellDisturbances:
    """tau_d of each cell (None: zero, never written) for the batch plant whose observations are ``observations``."""

    def __init__(self, disturbances: Sequence[Callable[[float], np.ndarray] | None],
                 observations: CellObservations) -> None:
        n = len(disturbances)
        shared: dict = {}
        self._own: list[tuple[int, Callable]] = []
        for i, d in enumerate(disturbances):
            if d is None:
                continue
            if hasattr(d, "bind"):  # reads the state each step starts from
                d.bind(observations.cells[i].sensed)
                self._own.append((i, d))
            else:
                shared.setdefault(d, []).append(i)
        self._shared = [(d, slice(None) if len(ids) == n else np.array(ids)) for d, ids in shared.items()]

    def write(self, t: float, ids: np.ndarray, right: np.ndarray, left: np.ndarray) -> None:
        """tau_d(t) of the cells ``ids`` into their entries of the (N,) rows ``right`` and ``left`` (the shared
        ones into all their cells: a cell not stepped is not read)."""
        for signal, cells in self._shared:
            value = signal(t)
            right[cells], left[cells] = float(value[0]), float(value[1])
        if self._own:
            active = set(ids.tolist())
            for i, signal in self._own:
                if i in active:
                    value = signal(t)
                    right[i], left[i] = float(value[0]), float(value[1])
