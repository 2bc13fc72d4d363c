"""Ctrl-C and SIGTERM: before a simulation they stop the command; during a closed loop they stop
the loop and what it made is kept and written; while results are finished and written they are
only noted.

The CLI installs the handlers (``install``) and wraps each scenario's run and writing in
``deferred()``; ``wmr_mj.run.experiment.run_scenario`` hands the runner a ``closed_loop`` progress
callback, which opens the closed loop to signals from its first step to its last: there a signal
raises ``KeyboardInterrupt`` (``Terminated`` for SIGTERM), which the runner turns into an
``interrupted`` run with its record kept. Outside ``deferred()`` (loading, checking) a signal
raises at once: nothing has been simulated, nothing is written. Without ``install`` (the library
used from Python) nothing changes: Ctrl-C raises ``KeyboardInterrupt`` as usual.
"""

from __future__ import annotations

import contextlib
import signal
from typing import Callable, Iterator

EXIT_SIGINT, EXIT_SIGTERM = 130, 143  # 128 + the signal number, as shells report them


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as a KeyboardInterrupt so that the runner ends the run and keeps its record."""


class _Guard:
    def __init__(self) -> None:
        self.received: list[int] = []
        self.installed = False
        self.deferring = 0
        self.looping = False
        self.holding = 0

    def handle(self, signum: int, frame) -> None:
        self.received.append(signum)
        # Only the first signal interrupts: a second one would land in the code that ends the run
        # and keeps its record (a second Ctrl-C lost the run).
        if len(self.received) == 1 and ((self.looping and not self.holding) or not self.deferring):
            self.interrupt()

    def interrupt(self) -> None:
        raise Terminated() if self.received[0] == signal.SIGTERM else KeyboardInterrupt()


_GUARD = _Guard()


def install() -> Callable[[], None]:
    """Route SIGINT and SIGTERM through this module (first thing, from the main thread).

    Returns a function that puts the previous handlers back (for a command called in-process).
    """
    _GUARD.received.clear()
    _GUARD.installed = True
    previous = {signum: signal.signal(signum, _GUARD.handle) for signum in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        _GUARD.installed = False
        _GUARD.received.clear()  # the command has taken its status: a later run in this process starts afresh
        for signum, handler in previous.items():
            signal.signal(signum, handler)

    return restore


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Inside (outside a closed loop), a signal is noted and does not interrupt."""
    _GUARD.deferring += 1
    try:
        yield
    finally:
        _GUARD.deferring -= 1


@contextlib.contextmanager
def closed_loop(progress: Callable[[float], None] | None = None) -> Iterator[Callable[[float], None]]:
    """A progress callback for ``wmr_mj.run.runner.simulate`` that opens its closed loop to signals.

    The runner calls it at its first step (fraction 0) and after its loop (fraction 1). In between
    a signal raises at once, and one noted before the first step is raised at that step, so the
    runner ends the run as ``interrupted`` with its record kept; after the loop, while the record
    is cut into a ``Result``, signals are deferred again. ``progress`` (if any) is called too.
    """

    def relay(fraction: float) -> None:
        if fraction >= 1.0:
            _GUARD.looping = False
        elif not _GUARD.looping:
            _GUARD.looping = True
            if _GUARD.received and _GUARD.installed:
                _GUARD.interrupt()
        if progress is not None:
            progress(fraction)

    try:
        yield relay
    finally:
        _GUARD.looping = False


@contextlib.contextmanager
def held(reraise: bool = True) -> Iterator[None]:
    """Inside a closed loop: a signal arriving in the block is noted and, with ``reraise``, raised
    when the block ends (the runner hands a chunk of rows to its consumers whole, the metrics and
    the recording alike)."""
    before = len(_GUARD.received)
    _GUARD.holding += 1
    try:
        yield
    finally:
        _GUARD.holding -= 1
    if reraise and before == 0 and _GUARD.received and _GUARD.looping and not _GUARD.holding:
        _GUARD.interrupt()


def installed() -> bool:
    """Whether ``install`` routes the signals here."""
    return _GUARD.installed


def deliver_pending() -> None:
    """Raise the interrupt of a signal noted while deferred (before any simulation: the command stops)."""
    if _GUARD.received and _GUARD.installed:
        _GUARD.interrupt()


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
