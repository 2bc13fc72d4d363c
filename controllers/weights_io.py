"""Critic and actor weights saved after a run and loaded as the initial or frozen weights of another.

One ``.npz`` file (numpy, no pickle) holds W1, W2, the basis labels they belong to and a few
numbers describing the controller that produced them (L, lambda, ...); ``load_weights`` refuses a
file whose labels do not match the basis it is asked for. Writes are atomic: the file is written
to a temporary name in the same directory and renamed over the target, so a crash never leaves a
half-written weights file.
"""

from __future__ import annotations

import os
import stat
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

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
    path = weights_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            write_weights(handle, weights)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise
    return path


def weights_path(path: str | Path) -> Path:
    """The file ``save_weights`` writes for ``path``: ``.npz`` appended if missing."""
    path = Path(path)
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def write_weights(handle: BinaryIO, weights: WeightSet) -> None:
    """Write ``weights`` as ``.npz`` into an open binary file (not atomic: see ``save_weights``)."""
    keys = sorted(weights.metadata)
    np.savez(handle, critic=weights.critic, actor=weights.actor, labels=np.array(weights.labels),
             metadata_keys=np.array(keys, dtype=str),
             metadata_values=np.array([float(weights.metadata[k]) for k in keys]))


# A weights file holds a few dozen numbers; anything larger is not one.
MAX_WEIGHTS_FILE_BYTES = 1 << 20
MAX_TERMS = 10_000
_HEADER_READERS = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
_MEMBERS = ("critic", "actor", "labels", "metadata_keys", "metadata_values")


def load_weights(path: str | Path, labels: tuple[str, ...] | None = None) -> WeightSet:
    """Read a file written by ``save_weights``.

    Every member is checked from its ``.npy`` header before its data is read: a regular file of at
    most ``MAX_WEIGHTS_FILE_BYTES``, a zip archive, real float64 weights of shape (K,), unicode
    labels and metadata keys of shape (K,) and (M,), float metadata values (no pickles, no
    structured or complex dtypes, nothing reshaped).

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

    def refuse(why: str) -> ValueError:
        return ValueError(f"path = {str(path)!r}: {why} (expected a weights .npz written by save_weights)")

    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            raise refuse("not a regular file")
        if info.st_size > MAX_WEIGHTS_FILE_BYTES:
            raise refuse(f"{info.st_size} bytes, more than {MAX_WEIGHTS_FILE_BYTES}")
        arrays = _read_members(path, refuse)
    except OSError as error:
        raise refuse(f"cannot be read ({error.strerror or error})") from None
    try:
        weights = WeightSet(critic=arrays["critic"], actor=arrays["actor"], labels=tuple(arrays["labels"].tolist()),
                            metadata=dict(zip(arrays["metadata_keys"].tolist(), arrays["metadata_values"].tolist())))
    except ValueError as error:
        raise refuse(str(error)) from None
    if labels is not None and tuple(labels) != weights.labels:
        raise ValueError(f"path = {str(path)!r}: weights for basis {weights.labels}, expected {tuple(labels)}")
    return weights


def _read_members(path: Path, refuse) -> dict[str, np.ndarray]:
    if not zipfile.is_zipfile(path):
        raise refuse("not a zip archive (an .npz)")
    arrays: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
        for member in _MEMBERS:
            if f"{member}.npy" not in names:
                raise refuse(f"no {member} array")
            with archive.open(f"{member}.npy") as stream:  # the header alone, before any data
                try:
                    version = np.lib.format.read_magic(stream)
                    if version not in _HEADER_READERS:
                        raise ValueError(f"format version {version}")
                    shape, _, dtype = _HEADER_READERS[version](stream)
                except ValueError as error:
                    raise refuse(f"{member}: not an .npy array ({error})") from None
            _check_member(member, shape, dtype, refuse)
            with archive.open(f"{member}.npy") as stream:
                arrays[member] = np.lib.format.read_array(stream, allow_pickle=False)
    if arrays["actor"].shape != arrays["critic"].shape or arrays["labels"].shape != arrays["critic"].shape:
        raise refuse(f"critic {arrays['critic'].shape}, actor {arrays['actor'].shape} and labels "
                     f"{arrays['labels'].shape} differ in length")
    if arrays["metadata_keys"].shape != arrays["metadata_values"].shape:
        raise refuse("metadata keys and values differ in length")
    return arrays


def _check_member(member: str, shape: tuple[int, ...], dtype: np.dtype, refuse) -> None:
    if len(shape) != 1 or shape[0] > MAX_TERMS:
        raise refuse(f"{member} has shape {shape} (expected one dimension of at most {MAX_TERMS})")
    text = member in ("labels", "metadata_keys")
    if dtype.fields is not None or dtype.hasobject or dtype.kind != ("U" if text else "f") or dtype.itemsize > 4096:
        raise refuse(f"{member} has dtype {dtype} (expected {'unicode text' if text else 'real floats'})")
