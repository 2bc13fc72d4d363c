"""Independent random streams of the sensors, all from the scenario's seed.

Each sensor draws from ``numpy.random.SeedSequence(seed, spawn_key=(stream,))`` with its own
``stream`` number: independent of each other and of ``default_rng(seed)`` (the controller's probe
and the noise disturbance, whose spawn key is empty). Normal deviates are drawn in blocks, so the
per-step path takes one from a list instead of calling the generator.
"""

from __future__ import annotations

import numpy as np

GYRO_STREAM = 1
FIX_STREAM = 2
_BLOCK = 4096


class NormalStream:
    """Standard normal deviates of one sensor's stream, one at a time."""

    def __init__(self, stream: int):
        self._stream = stream
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Restart the stream of ``seed``."""
        self._rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(self._stream,)))
        self._block: list[float] = []
        self._next = 0

    def draw(self) -> float:
        """The next deviate."""
        if self._next == len(self._block):
            self._block = self._rng.standard_normal(_BLOCK).tolist()
            self._next = 0
        value = self._block[self._next]
        self._next += 1
        return value
