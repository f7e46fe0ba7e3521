"""Where the cases run: a local process pool (:mod:`concurrent.futures`) or a Dask cluster
(:mod:`distributed`). Both map :func:`~maglev_tools.sweep.case.run_batch` with the sweep's
:class:`~maglev_tools.sweep.case.CaseRunner` over batches of cases and yield rows as the
batches finish, with a bounded number in flight (memory does not grow with the number of
cases). A case's row depends on the spec and the case only, so the engine and the worker
count do not change the results.
"""
from __future__ import annotations

import itertools
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from contextlib import AbstractContextManager
from typing import Any

from .case import CaseRunner, run_batch
from .cases import Case

BATCH = 4          # cases per task: ~0.5 s of work, few round trips
# one BLAS thread per worker process: the workers are the parallelism (Dask's nanny sets
# the same); OpenBLAS's own threads would spin against the other workers on every eigvals
ONE_THREAD = {'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1'}


class SweepEngineError(ValueError):
    """An engine that cannot start (names the address or the count and the fix)."""


def _ignore_sigint() -> None:
    """A worker's start: a Ctrl-C at the terminal reaches the whole process group; only the
    sweeping process decides (it lets the running batches finish)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _never() -> bool:
    return False


def batches(items: Iterable[Case], size: int = BATCH) -> Iterator[list[Case]]:
    it = iter(items)
    while chunk := list(itertools.islice(it, size)):
        yield chunk


def in_flight(executor: Executor, runner: Any, todo: Iterable[Case], depth: int,
              stop: Callable[[], bool] = _never, cancel_queued: bool = True
              ) -> Iterator[dict[str, Any]]:
    """The rows of ``todo`` run in batches on ``executor`` (a :mod:`concurrent.futures`
    executor: the local pool, or a Dask client's) with ``depth`` batches in flight, as
    they finish. Once ``stop()`` is true no new batch starts, the queued ones are
    cancelled (``cancel_queued``) and the running ones are waited for (nothing done is
    lost)."""
    work = batches(todo)
    pending = {executor.submit(run_batch, runner, chunk)
               for chunk in itertools.islice(work, depth)}
    while pending:
        finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
        if stop() and cancel_queued:
            pending = {f for f in pending if not f.cancel()}    # the queued ones go
        for f in finished:
            chunk = None if stop() else next(work, None)
            if chunk is not None:
                pending.add(executor.submit(run_batch, runner, chunk))
            if not f.cancelled():
                yield from f.result()


class LocalPool(AbstractContextManager):
    """``workers`` processes on this machine (default: one per core)."""

    def __init__(self, workers: int | None = None) -> None:
        n = workers or os.cpu_count() or 1
        if n < 1:
            raise SweepEngineError(f'--workers {workers}: give at least 1')
        self.workers = n
        for k, v in ONE_THREAD.items():       # inherited by the workers spawned from here
            os.environ.setdefault(k, v)
        self._pool = ProcessPoolExecutor(n, mp_context=multiprocessing.get_context('spawn'),
                                         initializer=_ignore_sigint)

    def describe(self) -> str:
        return f'{self.workers} local worker process(es)'

    def rows(self, runner: CaseRunner, todo: Iterable[Case],
             stop: Callable[[], bool] = _never) -> Iterator[dict[str, Any]]:
        """Rows as batches finish; once ``stop()`` is true, no new batch starts and the
        running ones are waited for (their rows are yielded: nothing done is lost)."""
        return in_flight(self._pool, runner, todo, 2 * self.workers, stop)

    def __exit__(self, *exc) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskCluster(AbstractContextManager):
    """A ``dask.distributed`` scheduler at ``address`` (``tcp://host:port``), or ``local``:
    a LocalCluster of ``workers`` processes on 127.0.0.1 started for this sweep."""

    def __init__(self, address: str, workers: int | None = None) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:
            raise SweepEngineError(f'--scheduler needs dask.distributed ({exc}); install '
                                   'the pinned requirements (make build)') from None
        self._cluster = None
        try:
            if address == 'local':
                self._cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                             threads_per_worker=1, processes=True,
                                             host='127.0.0.1', dashboard_address=None)
                address = self._cluster.scheduler_address
            self._client = Client(address, timeout=30)
        except (OSError, TimeoutError) as exc:
            if self._cluster is not None:
                self._cluster.close()
            raise SweepEngineError(f'--scheduler {address}: no Dask scheduler answered '
                                   f'({exc}); start one (`dask scheduler`) or give '
                                   f'--scheduler local') from None
        self.address = address
        self.workers = max(1, sum(w.get('nthreads', 1) for w in
                                  self._client.scheduler_info()['workers'].values()))

    def describe(self) -> str:
        return f'the Dask scheduler at {self.address} ({self.workers} worker thread(s))'

    def rows(self, runner: CaseRunner, todo: Iterable[Case],
             stop: Callable[[], bool] = _never) -> Iterator[dict[str, Any]]:
        """As :meth:`LocalPool.rows` (the runner is shipped to every worker once)."""
        shipped = self._client.scatter(runner, broadcast=True)
        # no cancelling: a Dask future does not tell a queued batch from a running one
        return in_flight(self._client.get_executor(pure=False), shipped, todo,
                         2 * self.workers, stop, cancel_queued=False)

    def __exit__(self, *exc) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def engine(workers: int | None = None, scheduler: str | None = None
           ) -> LocalPool | DaskCluster:
    """The engine the command line asks for."""
    return LocalPool(workers) if scheduler is None else DaskCluster(scheduler, workers)
