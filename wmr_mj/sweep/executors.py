"""Where sweep cells run: a local pool of worker processes (the default) or a Dask cluster.

Both run one module-level function over a list of payloads and yield a ``Done`` per payload as it
finishes, in completion order. A worker that dies (killed, out of memory, a crash in native code)
costs only the payload it was running: the pool starts a replacement and runs that payload once
more; if it dies again the payload is ``lost`` and the sweep goes on. On Dask the nannies restart
dead workers and the scheduler retries the task (``allowed-failures``: 1 on a cluster started
here; an existing cluster keeps its own setting, Dask's default being 3); tasks are submitted one
per worker thread, so that a worker's death counts against the payload it was running only.

The pool has its own worker bookkeeping instead of ``concurrent.futures.ProcessPoolExecutor``,
which breaks as a whole when one worker dies and cannot say whose payload was lost.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import signal
from collections import deque
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any, Callable, Iterator, Sequence

from wmr_mj.run import signals

RETRIES = 1  # reruns of a payload whose worker died
# glibc's sliding mmap threshold moves the large record arrays of a run onto the heap once one has
# been freed, where successive cells fragment it: a pool worker's peak grew from 157 to 272 MB over
# the 28 two-plant 40 s cells of disturbance_margin. A fixed threshold keeps them mmapped (148 MB flat).
WORKER_ENVIRONMENT = {"MALLOC_MMAP_THRESHOLD_": str(1 << 20)}


@dataclass(frozen=True)
class Done:
    """One finished payload.

    Attributes
    ----------
    index : its position in the payload list.
    value : what the function returned (None when lost).
    lost : None, or why there is no value (the worker died twice, or the function raised).
    """

    index: int
    value: Any = None
    lost: str | None = None


def _serve(connection: Connection, function: Callable[[Any], Any]) -> None:
    """A pool worker: run payloads until told to stop. Ctrl-C is the parent's to handle."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    connection.send("ready")
    while True:
        try:
            message = connection.recv()
        except EOFError:
            return
        if message is None:
            return
        index, payload = message
        try:
            reply = (index, function(payload), None)
        except Exception as err:  # noqa: BLE001 - reported as this payload's failure
            reply = (index, None, f"{type(err).__name__}: {err}")
        connection.send(reply)


class _Worker:
    def __init__(self, context, function: Callable[[Any], Any]):
        self.connection, child = context.Pipe()
        self.process = context.Process(target=_serve, args=(child, function), daemon=True,
                                       name="wmr-mj-sweep-worker")
        added = {k: v for k, v in WORKER_ENVIRONMENT.items() if k not in os.environ}
        os.environ.update(added)  # a spawned interpreter takes the environment at its start
        try:
            self.process.start()
        finally:
            for key in added:
                del os.environ[key]
        child.close()
        self.task: int | None = None

    def stop(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join()
        self.connection.close()


class _Started:
    """A context manager that starts the executor on entry and closes it on exit."""

    def start(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        with signals.deferred():  # a signal now must not leave a worker running
            self.close()


class ProcessPool(_Started):
    """``workers`` local processes (started with ``spawn``: a clean interpreter each, no inherited
    MuJoCo state or threads) running ``function`` on payloads.

    Use as a context manager; ``start`` (called on entry) returns when every worker has imported
    ``function``'s module, so that timing ``run`` excludes the start-up.
    """

    def __init__(self, function: Callable[[Any], Any], workers: int):
        if workers < 1:
            raise ValueError(f"workers = {workers!r}: expected a whole number >= 1")
        self.function, self.workers = function, workers
        self._context = multiprocessing.get_context("spawn")
        self._pool: list[_Worker] = []
        self.restarts = 0

    @property
    def running(self) -> int:
        """Payloads being run now."""
        return sum(w.task is not None for w in self._pool)

    def pids(self) -> list[int]:
        """Process ids of the current workers."""
        return [w.process.pid for w in self._pool]

    def start(self) -> None:
        """Start the workers and wait until each is ready."""
        while len(self._pool) < self.workers:
            self._pool.append(self._ready(_Worker(self._context, self.function)))

    def _ready(self, worker: _Worker) -> _Worker:
        wait([worker.connection, worker.process.sentinel])
        try:
            worker.connection.recv()
        except EOFError:
            worker.stop()
            raise RuntimeError(f"a sweep worker exited at start-up (exit code {worker.process.exitcode})") from None
        return worker

    def run(self, payloads: Sequence[Any]) -> Iterator[Done]:
        """Run every payload; yield each ``Done`` as it finishes."""
        queue = deque(range(len(payloads)))
        deaths = [0] * len(payloads)
        while queue or self.running:
            for position, worker in enumerate(self._pool):
                if worker.task is None and queue:
                    task = queue.popleft()
                    try:
                        worker.connection.send((task, payloads[task]))
                    except OSError:  # it died idle: its replacement takes the payload
                        self._replace(worker)
                        worker = self._pool[position]
                        worker.connection.send((task, payloads[task]))
                    worker.task = task
            busy = [w for w in self._pool if w.task is not None]
            ready = set(wait([w.connection for w in busy] + [w.process.sentinel for w in busy]))
            for worker in busy:
                if worker.connection not in ready and worker.process.sentinel not in ready:
                    continue
                task = worker.task
                try:
                    index, value, error = worker.connection.recv()
                except (EOFError, OSError):
                    exitcode = self._replace(worker)
                    deaths[task] += 1
                    if deaths[task] <= RETRIES:
                        queue.appendleft(task)
                        continue
                    yield Done(task, lost=f"its worker died {deaths[task]} times (last exit code {exitcode})")
                    continue
                worker.task = None
                yield Done(index, value, error)

    def _replace(self, dead: _Worker) -> int | None:
        dead.stop()
        self.restarts += 1
        exitcode = dead.process.exitcode
        self._pool[self._pool.index(dead)] = self._ready(_Worker(self._context, self.function))
        return exitcode

    def close(self) -> None:
        """Stop the workers (a payload still running is abandoned)."""
        for worker in self._pool:
            if worker.task is None and worker.process.is_alive():
                try:
                    worker.connection.send(None)
                except OSError:
                    pass
        for worker in self._pool:
            if worker.task is None:
                worker.process.join(timeout=5)
            worker.stop()
        self._pool = []


class DaskCluster(_Started):
    """``function`` on payloads as Dask tasks: on the scheduler at ``address``, or (``"local"``) on a
    ``distributed.LocalCluster`` of ``workers`` single-threaded worker processes started here over
    localhost TCP. Needs the ``[dask]`` extra."""

    def __init__(self, function: Callable[[Any], Any], address: str, workers: int):
        self.function, self.address, self.workers = function, address, workers
        self._client = self._cluster = None
        self._in_flight: dict[Any, int] = {}  # submitted and not yet yielded: future -> payload index
        self._threads = workers

    @property
    def running(self) -> int:
        """Payloads submitted and not finished (at most one per worker thread)."""
        return len(self._in_flight)

    @property
    def client(self):
        """The ``distributed.Client``."""
        return self._client

    def start(self) -> None:
        """Connect (or start the local cluster) and import ``function``'s module on every worker."""
        import logging

        import dask
        from distributed import Client, LocalCluster

        if self.address == "local":
            environment = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **WORKER_ENVIRONMENT}
            with dask.config.set({"distributed.scheduler.allowed-failures": RETRIES,
                                  "distributed.nanny.pre-spawn-environ": environment}):
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                             host="127.0.0.1", dashboard_address=":0", silence_logs=logging.ERROR)
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(self.address, timeout="10s")
                self._client.wait_for_workers(1, timeout=60)
            except (OSError, TimeoutError, ValueError) as err:  # refused, unreachable or not an address
                raise ConnectionError(f"--scheduler {self.address}: cannot use it ({err}; expected the address "
                                      "of a running Dask scheduler with workers, or 'local')") from None
        self._client.run(importlib.import_module, self.function.__module__)
        threads = self._client.nthreads()
        self.workers, self._threads = len(threads), max(1, sum(threads.values()))

    def run(self, payloads: Sequence[Any]) -> Iterator[Done]:
        """Submit the payloads, as many at a time as the cluster has worker threads; yield each
        ``Done`` as it finishes."""
        from distributed import as_completed

        token = os.urandom(4).hex()
        waiting = deque(range(len(payloads)))
        completed = as_completed()

        # The scheduler counts a worker's death against every task assigned to that worker, queued
        # or running: with all payloads submitted at once, a cell queued behind one that kills its
        # worker twice was lost with it (KilledWorker). One task per thread holds only the one running.
        def submit_to_free_threads() -> None:
            while waiting and len(self._in_flight) < self._threads:
                index = waiting.popleft()
                future = self._client.submit(self.function, payloads[index], key=f"wmr-mj-cell-{token}-{index}",
                                             pure=False)
                self._in_flight[future] = index
                completed.add(future)

        submit_to_free_threads()
        try:
            for future in completed:
                index = self._in_flight.pop(future)
                try:
                    # not status == "finished": a result held by a worker that died since is
                    # recomputed, and result() waits for it
                    done = Done(index, future.result())
                except Exception as error:  # noqa: BLE001 - the task raised, or Dask gave it up
                    done = Done(index, lost=f"{type(error).__name__}: {error}")
                future.release()
                self._threads = max(1, sum(self._client.nthreads().values()))  # workers come and go
                submit_to_free_threads()
                yield done
        finally:
            if self._in_flight:
                self._client.cancel(list(self._in_flight))
                self._in_flight.clear()

    def close(self) -> None:
        """Disconnect (and stop the local cluster)."""
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._client = self._cluster = None


def address_problem(address: str) -> str:
    """What is wrong with a ``--scheduler`` address ("" if nothing; ``local`` is always right)."""
    if address == "local":
        return ""
    from distributed.comm.addressing import get_address_host_port

    try:
        host, port = get_address_host_port(address)
    except (ValueError, TypeError) as err:
        reason = str(err)
    else:
        if host and 0 < port < 65536:
            return ""
        reason = "no host" if not host else f"port {port} out of range"
    return f"not a scheduler address ({reason}; expected tcp://HOST:PORT of a Dask scheduler, or 'local')"


def dask_available() -> bool:
    """Whether the ``[dask]`` extra is installed."""
    try:
        importlib.import_module("distributed")
    except ImportError:
        return False
    return True
