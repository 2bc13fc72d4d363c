"""Fixtures shared by the test modules."""

from __future__ import annotations

from typing import Callable

import pytest


class InlineExecutor:
    """A sweep executor (``wmr_mj.sweep.executors``' protocol) that runs each payload (a cell or a batch)
    in this process, notes it in ``payloads``, and reports the ones ``lost`` picks as raised.

    Parameters
    ----------
    workers : the worker count the sweep plans its batches for.
    lost : ``lost(payload)`` true for a payload to report as lost ("RuntimeError: boom") unrun.
    """

    running = 0

    def __init__(self, workers: int = 1, lost: Callable[[dict], bool] | None = None) -> None:
        self.workers, self._lost = workers, lost
        self.payloads: list[dict] = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        pass

    def run(self, payloads):
        from wmr_mj.sweep.cell import run_cell
        from wmr_mj.sweep.executors import Done

        for i, payload in enumerate(payloads):
            self.payloads.append(payload)
            if self._lost is not None and self._lost(payload):
                yield Done(i, lost="RuntimeError: boom")
            else:
                yield Done(i, run_cell(payload))

    @property
    def batch_sizes(self) -> list[int]:
        """Cells per payload run, in order (a single cell's payload counts 1)."""
        return [len(payload.get("scenarios", [None])) for payload in self.payloads]


@pytest.fixture
def inline_executor() -> type[InlineExecutor]:
    """``InlineExecutor``, to build one per sweep run of a test."""
    return InlineExecutor
