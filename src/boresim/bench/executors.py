"""Where sweep tasks run: in this process, in local worker processes, or on Dask.

Every executor maps a picklable function over JSON-able task payloads and yields the results
as they complete (in any order: the sweep never depends on the order). Rows are identical
on every executor because each task carries its own seed sequence.

- :class:`SerialExecutor`: in this process, one task after another (``--workers 0``; tests,
  debugging).
- :class:`LocalExecutor`: a ``ProcessPoolExecutor`` with the *spawn* start method
  (docs/rendering.md: Mitsuba does not survive fork, and threads sharing it failed), one
  task (so at most one render) at a time per process; each worker gets ``threads`` Dr.Jit /
  BLAS threads so ``workers × threads`` does not oversubscribe the cores.
- :class:`DaskExecutor`: a ``distributed`` client on a scheduler address (more machines) or
  on a :class:`distributed.LocalCluster` of ``n_workers`` (one thread each).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from types import TracebackType
from typing import Any

log = logging.getLogger(__name__)

TaskFn = Callable[[dict[str, Any]], dict[str, Any]]
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def default_threads(workers: int) -> int:
    """Threads per worker so that workers × threads ≈ the number of cores."""
    return max(1, (os.cpu_count() or 1) // max(1, workers))


#: how often a worker looks whether its parent is still alive (seconds)
PARENT_POLL_S = 0.5


def die_with_parent(parent_pid: int) -> None:
    """Make this (worker) process end when ``parent_pid`` does, however it ends (a kill -9
    runs no clean-up in the parent): the kernel's parent-death signal where Linux has it,
    and a daemon thread that polls the parent for everything else."""
    import signal
    import threading
    import time

    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the watchdog alone
        pass
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)  # orphaned: no clean-up to wait for, the results have no reader
            time.sleep(PARENT_POLL_S)

    threading.Thread(target=watch, name="boresim-parent-watch", daemon=True).start()


def _init_worker(threads: int, parent_pid: int | None = None) -> None:
    """Worker start-up (spawned process): end with the parent; cap the native thread pools
    before they start."""
    if parent_pid is not None:
        die_with_parent(parent_pid)
    for var in _THREAD_VARS:
        os.environ[var] = str(threads)
    os.environ["BORESIM_WORKER_THREADS"] = str(threads)


class Executor:
    """Base: a context manager with :meth:`map_unordered`."""

    name = "executor"
    workers = 1
    threads = 1

    def map_unordered(
        self, fn: TaskFn, tasks: Sequence[dict[str, Any]]
    ) -> Iterator[dict[str, Any]]:
        raise NotImplementedError

    def close(self) -> None:
        """Release workers (idempotent)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def describe(self) -> str:
        return f"{self.name} ({self.workers} worker(s) × {self.threads} thread(s))"


class SerialExecutor(Executor):
    """Run every task in this process, in order."""

    name = "serial"

    def __init__(self, threads: int | None = None) -> None:
        self.threads = threads or (os.cpu_count() or 1)

    def map_unordered(
        self, fn: TaskFn, tasks: Sequence[dict[str, Any]]
    ) -> Iterator[dict[str, Any]]:
        for t in tasks:
            yield fn({**t, "threads": self.threads})


class LocalExecutor(Executor):
    """Local worker processes (spawn), ``workers`` of them with ``threads`` threads each."""

    name = "local"

    def __init__(self, workers: int = 2, threads: int | None = None) -> None:
        self.workers = max(1, int(workers))
        self.threads = threads or default_threads(self.workers)
        self._pool: ProcessPoolExecutor | None = None

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_worker,
                initargs=(self.threads, os.getpid()),
            )
        return self._pool

    def map_unordered(
        self, fn: TaskFn, tasks: Sequence[dict[str, Any]]
    ) -> Iterator[dict[str, Any]]:
        pool = self._get_pool()
        pending: set[Future[dict[str, Any]]] = set()
        queue = list(tasks)
        queue.reverse()
        # keep a few tasks per worker in flight (not all: payloads may hold images)
        limit = 2 * self.workers
        try:
            while queue or pending:
                while queue and len(pending) < limit:
                    pending.add(pool.submit(fn, {**queue.pop(), "threads": self.threads}))
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    yield f.result()
        except BaseException:
            for f in pending:
                f.cancel()
            self._terminate()  # an interrupt does not wait for running renders
            raise

    def _terminate(self) -> None:
        """End the workers now (an interrupted sweep; the rows done are on disk)."""
        if self._pool is None:
            return
        procs = list((getattr(self._pool, "_processes", None) or {}).values())
        for proc in procs:
            proc.terminate()
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            proc.join(timeout=5)
        self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    """Dask ``distributed``: a scheduler at ``address``, or a local cluster of ``n_workers``.

    Parameters
    ----------
    address : scheduler address (``tcp://host:8786``); None starts a LocalCluster.
    n_workers : workers of the LocalCluster (one thread each).
    processes : LocalCluster workers are processes (True) or threads of this process (False;
        fine for the point-only kinds, not for rendering).
    threads : Dr.Jit threads per task (default: cores / workers).
    """

    name = "dask"

    def __init__(
        self,
        address: str | None = None,
        n_workers: int = 2,
        *,
        processes: bool = True,
        threads: int | None = None,
    ) -> None:
        try:
            from distributed import Client, LocalCluster
        except ModuleNotFoundError as err:  # pragma: no cover - optional dependency
            raise RuntimeError(
                "the Dask executor needs dask[distributed]: pip install 'boresim[bench]'"
            ) from err
        self._cluster: Any = None
        self._client: Any
        if address:
            self._client = Client(address)
            info = self._client.scheduler_info()
            self.workers = max(1, len(info.get("workers", {})))
        else:
            self._cluster = LocalCluster(
                n_workers=int(n_workers),
                threads_per_worker=1,
                processes=processes,
                dashboard_address=None,
            )
            self._client = Client(self._cluster)
            self.workers = int(n_workers)
        self.threads = threads or default_threads(self.workers)
        self.address = address or "LocalCluster"

    def map_unordered(
        self, fn: TaskFn, tasks: Sequence[dict[str, Any]]
    ) -> Iterator[dict[str, Any]]:
        from distributed import as_completed

        futures = [
            self._client.submit(fn, {**t, "threads": self.threads}, pure=False) for t in tasks
        ]
        try:
            for f in as_completed(futures):
                yield f.result()
        except BaseException:
            self._client.cancel(futures)
            raise

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def describe(self) -> str:
        return f"dask {self.address} ({self.workers} worker(s))"


def make_executor(
    workers: int | None = None,
    *,
    scheduler: str | None = None,
    dask_local: int | None = None,
    threads: int | None = None,
) -> Executor:
    """The executor the CLI options ask for: Dask (``scheduler`` or ``dask_local``), serial
    (``workers == 0``) or local processes (default: 2 workers, or the core count if less)."""
    if scheduler or dask_local:
        return DaskExecutor(scheduler, dask_local or 2, threads=threads)
    if workers == 0:
        return SerialExecutor(threads)
    n = workers if workers is not None else min(2, os.cpu_count() or 1)
    return LocalExecutor(n, threads)
