"""Ctrl-C and SIGTERM: before a simulation they stop the command; during one they stop the simulation
and what it made is kept and written; while results are finished and written they are only noted.

The CLI installs the handlers (``install``) and wraps each scenario's run and writing in
``deferred()``; ``wmr_mj.run.experiment.run_scenario`` wraps each plant's closed loop in
``delivered()``, where a signal raises ``KeyboardInterrupt`` (``Terminated`` for SIGTERM) that the
runner turns into an ``interrupted`` run with its record kept. Outside both (loading, checking) a
signal raises at once: nothing has been simulated, nothing is written. Without ``install`` (the
library used from Python) nothing changes: Ctrl-C raises ``KeyboardInterrupt`` as usual.
"""

from __future__ import annotations

import contextlib
import signal
from typing import Iterator

EXIT_SIGINT, EXIT_SIGTERM = 130, 143  # 128 + the signal number, as shells report them


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as a KeyboardInterrupt so that the runner ends the run and keeps its record."""


class _Guard:
    def __init__(self) -> None:
        self.received: list[int] = []
        self.installed = False
        self._deferring = 0

    def handle(self, signum: int, frame) -> None:
        self.received.append(signum)
        if not self._deferring:
            raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


_GUARD = _Guard()


def install() -> None:
    """Route SIGINT and SIGTERM through this module (call once, first, from the main thread)."""
    _GUARD.received.clear()
    _GUARD.installed = True
    signal.signal(signal.SIGINT, _GUARD.handle)
    signal.signal(signal.SIGTERM, _GUARD.handle)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Inside, a signal is noted and does not interrupt (results being finished or written)."""
    _GUARD._deferring += 1
    try:
        yield
    finally:
        _GUARD._deferring -= 1


@contextlib.contextmanager
def delivered() -> Iterator[None]:
    """Inside, a signal interrupts at once (a closed loop, which keeps its record when interrupted).

    A signal noted before entering is delivered on entry.
    """
    saved = _GUARD._deferring
    _GUARD._deferring = 0
    try:
        if _GUARD.received and _GUARD.installed:
            raise Terminated() if _GUARD.received[0] == signal.SIGTERM else KeyboardInterrupt()
        yield
    finally:
        _GUARD._deferring = saved


def pending() -> bool:
    """Whether a signal has been received since ``install``."""
    return bool(_GUARD.received)


def exit_status(default: int) -> int:
    """130 after SIGINT, 143 after SIGTERM (the first signal received decides), else ``default``."""
    if not _GUARD.received:
        return default
    return EXIT_SIGTERM if _GUARD.received[0] == signal.SIGTERM else EXIT_SIGINT


def status_of(interrupt: KeyboardInterrupt) -> int:
    """The exit status of an interrupt that ended the command."""
    return EXIT_SIGTERM if isinstance(interrupt, Terminated) else EXIT_SIGINT
