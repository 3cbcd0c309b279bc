"""Where a campaign's trials run: a local process pool (default) or a Dask cluster.

An executor takes the one trial function (:func:`robustgait.validation.runner.run_trial`)
and a list of tasks, and yields the results in completion order. It never decides what a
trial's outcome is, so every executor gives the same records (the campaign loop stores each
(controller, seed) once, whichever worker returned it first).

``ProcessExecutor``
    ``concurrent.futures`` with ``spawn``ed workers (default: one per core). When a worker
    dies (killed, out of memory), the pool breaks; the executor starts a new pool and resubmits
    the tasks that had not returned, at most :data:`MAX_POOL_RESTARTS` times.
``DaskExecutor``
    ``distributed``: attach to a running scheduler (``--scheduler tcp://HOST:PORT``) or start a
    ``LocalCluster`` (``--cluster local``). Dask reschedules a task whose worker was lost
    (up to :data:`DASK_RETRIES` more times); task keys name the campaign, controller and seed.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from robustgait.errors import UserError

__all__ = ["DaskExecutor", "Executor", "ExecutorError", "ProcessExecutor", "make_executor"]

MAX_POOL_RESTARTS = 3  # a pool broken more often than this is a bug, not bad luck
DASK_RETRIES = 2  # extra attempts per task after a worker loss or a task error
SCHEDULER_TIMEOUT_S = 5.0  # waiting for --scheduler to answer


class ExecutorError(UserError, RuntimeError):
    """An executor that cannot be started (the message names the option and the fix)."""


class Executor(Protocol):
    workers: int
    name: str

    def map_unordered(
        self, fn: Callable[[Any], Any], tasks: Iterable[Any], key: Callable[[Any], str]
    ) -> Iterator[Any]: ...

    def close(self) -> None: ...


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1)


class ProcessExecutor:
    """A local process pool of ``workers`` spawned processes."""

    name = "process pool"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = default_workers() if workers is None else workers
        if self.workers < 1:
            raise ExecutorError(f"--workers {self.workers}: need at least one worker")
        self._ctx = multiprocessing.get_context("spawn")
        self.restarts = 0

    def map_unordered(self, fn, tasks, key):
        pending = {key(t): t for t in tasks}
        while pending:
            pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=self._ctx)
            futs: dict[Future, str] = {pool.submit(fn, t): k for k, t in pending.items()}
            broken = False
            try:
                while futs:
                    done, _ = wait(futs, return_when=FIRST_COMPLETED)
                    for f in done:
                        k = futs.pop(f)
                        try:
                            result = f.result()
                        except BrokenProcessPool:
                            broken = True
                            continue
                        pending.pop(k, None)
                        yield result
                    if broken:
                        break
            finally:
                pool.shutdown(wait=not broken, cancel_futures=True)
            if broken:
                self.restarts += 1
                if self.restarts > MAX_POOL_RESTARTS:
                    raise ExecutorError(
                        f"the process pool broke {self.restarts} times (workers killed); "
                        "rerun the command to resume, or use fewer --workers"
                    )

    def close(self) -> None:
        pass


class DaskExecutor:
    """Tasks on a Dask ``distributed`` cluster: ``address`` attaches, else a LocalCluster."""

    name = "dask"

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ExecutorError(
                "--scheduler/--cluster need Dask: pip install -e '.[dask]' (dask, distributed)"
            ) from None
        self._cluster = None
        if address is None:
            n = default_workers() if workers is None else workers
            if n < 1:
                raise ExecutorError(f"--workers {n}: need at least one worker")
            self._cluster = LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None
            )
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(address, timeout=SCHEDULER_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError) as exc:
                first = (str(exc).splitlines() or [type(exc).__name__])[0]
                raise ExecutorError(
                    f"--scheduler {address}: no Dask scheduler answers ({first}); start one "
                    "with `dask scheduler` or use --cluster local"
                ) from None
        self.workers = max(1, len(self._client.scheduler_info().get("workers", {})))

    def map_unordered(self, fn, tasks, key):
        from distributed import as_completed

        futs = [
            self._client.submit(fn, t, key=key(t), pure=False, retries=DASK_RETRIES) for t in tasks
        ]
        try:
            for f in as_completed(futs):
                yield f.result()
                f.release()
        finally:
            for f in futs:
                f.cancel()

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_executor(
    workers: int | None = None, scheduler: str | None = None, cluster: str | None = None
) -> Executor:
    """The executor the CLI options ask for (one of them at most)."""
    if workers is not None and workers < 1:
        raise ExecutorError(f"--workers {workers}: need at least one worker")
    if scheduler and cluster:
        raise ExecutorError("--scheduler and --cluster exclude each other: pick one")
    if cluster is not None:
        if cluster != "local":
            raise ExecutorError(f"--cluster {cluster}: the only cluster is 'local' (LocalCluster)")
        return DaskExecutor(None, workers)
    if scheduler is not None:
        return DaskExecutor(scheduler)
    return ProcessExecutor(workers)
