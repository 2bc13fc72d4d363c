"""Read time series back from a recording (``.rrd``), e.g. to recompute metrics or draw the report."""

from __future__ import annotations

import os

import numpy as np
from rerun.chunk import RrdReader

from wmr_mj.outputs.recording.blueprint import TIMELINE


def read_series(
    path: str | os.PathLike, entity: str, component: str = "Scalars:scalars"
) -> tuple[np.ndarray, np.ndarray]:
    """Read one time-indexed component back from a recording, e.g. to recompute metrics from it.

    Parameters
    ----------
    path : an ``.rrd`` file.
    entity : full entity path, e.g. ``"/mujoco/tracking/position_error"``.
    component : component column, e.g. ``"Scalars:scalars"`` or ``"Transform3D:translation"``.

    Returns
    -------
    times : (N,) ``sim_time`` [s], ascending (a long series is stored in several chunks).
    values : (N, k) float values, one row per time.

    Raises
    ------
    ValueError
        If the file holds no temporal ``component`` at ``entity``.
    """
    stream = RrdReader(path).stream().filter(content=entity, is_static=False, components=component)
    series = _joined([chunk.to_record_batch() for chunk in stream.to_chunks()], component)
    if series is None:
        raise ValueError(f"entity = {entity!r}: {path} holds no {component} on {TIMELINE} there")
    return series


def read_all_series(path: str | os.PathLike,
                    component: str = "Scalars:scalars") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every time-indexed ``component`` of a recording in one pass over the file (``read_series``
    reads the whole file for each entity): entity path -> (times (N,), values (N, k))."""
    grouped: dict[str, list] = {}
    for chunk in RrdReader(path).stream().filter(is_static=False, components=component).to_chunks():
        grouped.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    joined = {entity: _joined(batches, component) for entity, batches in grouped.items()}
    return {entity: series for entity, series in joined.items() if series is not None}


def _joined(batches: list, component: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The rows of ``component`` in record batches (chunks of one entity) in time order; None if none."""
    batches = [b for b in batches if b.num_rows and TIMELINE in b.schema.names and component in b.schema.names]
    if not batches:
        return None
    times = np.concatenate([b.column(TIMELINE).cast("int64").to_numpy() for b in batches]) * 1e-9
    values = np.concatenate([_flat_rows(b.column(component), b.num_rows) for b in batches])
    order = np.argsort(times, kind="stable")
    return times[order], values[order]


def _flat_rows(column, rows: int) -> np.ndarray:
    """(rows, k) floats of an Arrow column of lists (of fixed-size lists) of numbers, k per row."""
    while hasattr(column.type, "value_type"):  # list<double>, list<fixed_size_list<float>[3]>, ...
        column = column.flatten()
    return np.asarray(column.to_numpy(zero_copy_only=False), dtype=float).reshape(rows, -1)
