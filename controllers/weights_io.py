"""Critic and actor weights saved after a run and loaded as the initial or frozen weights of another.

One ``.npz`` file (numpy, no pickle) holds W1, W2, the basis labels they belong to and a few
numbers describing the controller that produced them (L, lambda, ...); ``load_weights`` refuses a
file whose labels do not match the basis it is asked for. Writes are atomic: the file is written
to a temporary name in the same directory and renamed over the target, so a crash never leaves a
half-written weights file.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class WeightSet:
    """Weights of one value basis.

    Attributes
    ----------
    critic : (K,) W1.
    actor : (K,) W2.
    labels : the basis term labels, in weight order.
    metadata : numbers describing where the weights come from (e.g. look_ahead, lam, end_time).
    """

    critic: np.ndarray
    actor: np.ndarray
    labels: tuple[str, ...]
    metadata: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        critic = np.asarray(self.critic, dtype=float).reshape(-1)
        actor = np.asarray(self.actor, dtype=float).reshape(-1)
        if critic.shape != (len(self.labels),) or actor.shape != critic.shape:
            raise ValueError(f"WeightSet: critic {critic.shape}, actor {actor.shape} and {len(self.labels)} labels "
                             "must all have the same length")
        if not (np.all(np.isfinite(critic)) and np.all(np.isfinite(actor))):
            raise ValueError("WeightSet: weights must be finite")
        for key, value in self.metadata.items():
            if not isinstance(key, str) or not isinstance(value, (int, float)):
                raise ValueError(f"WeightSet.metadata: expected str -> number, got {key!r}: {value!r}")
        object.__setattr__(self, "critic", critic)
        object.__setattr__(self, "actor", actor)
        object.__setattr__(self, "labels", tuple(str(s) for s in self.labels))


def save_weights(path: str | Path, weights: WeightSet) -> Path:
    """Write ``weights`` to ``path`` (``.npz`` appended if missing) atomically; return the path."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = sorted(weights.metadata)
    fd, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, critic=weights.critic, actor=weights.actor, labels=np.array(weights.labels),
                     metadata_keys=np.array(keys, dtype=str),
                     metadata_values=np.array([float(weights.metadata[k]) for k in keys]))
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise
    return path


def load_weights(path: str | Path, labels: tuple[str, ...] | None = None) -> WeightSet:
    """Read a file written by ``save_weights``.

    Parameters
    ----------
    path : the ``.npz`` file.
    labels : if given, the basis labels the weights must belong to (e.g. ``paper_basis().labels``).

    Raises
    ------
    ValueError
        If the file is not a weights file or its labels differ from ``labels``.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            weights = WeightSet(
                critic=data["critic"], actor=data["actor"], labels=tuple(data["labels"].tolist()),
                metadata={str(k): float(v) for k, v in zip(data["metadata_keys"].tolist(),
                                                           data["metadata_values"].tolist())})
    except (OSError, KeyError) as error:
        raise ValueError(f"path = {str(path)!r}: not a weights file written by save_weights ({error})") from None
    if labels is not None and tuple(labels) != weights.labels:
        raise ValueError(f"path = {str(path)!r}: weights for basis {weights.labels}, expected {tuple(labels)}")
    return weights
