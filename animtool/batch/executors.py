"""Where a batch runs: in this process, a process pool (one file per worker), or Dask."""

from __future__ import annotations

import importlib.util
import multiprocessing
import os
import signal
import uuid
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

from animtool.batch.job import FileResult, failed_result, process_job
from animtool.batch.plan import Job
from animtool.errors import UsageError

DASK_HINT = "install the dask extra: pip install 'animtool[dask]'"


OnResult = Callable[[FileResult], None]


def run_serial(data: dict[str, Any], jobs: Sequence[Job], on_result: OnResult) -> None:
    for job in jobs:
        on_result(process_job(data, job))


def _init_worker() -> None:
    """Pool workers leave Ctrl-C to the parent, which lets them finish the file they hold."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _mp_context() -> Any:
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:
        # never fork this (maybe threaded) process: workers fork from a server process that
        # imported animtool once, so they start fast
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["animtool.batch"])
        return ctx
    return multiprocessing.get_context("spawn")


# One worker per core and one file per worker: BLAS thread pools in the workers would only
# oversubscribe the cores (21 files, 2 jobs on 2 cores: 1.28x over 1 job with them, 1.83x
# without).
_WORKER_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def _single_threaded_workers() -> Iterator[None]:
    """Workers (and the fork server) started inside get one BLAS thread, unless the user set
    the variables; the parent's environment is restored afterwards."""
    added = [k for k in _WORKER_ENV if k not in os.environ]
    for key in added:
        os.environ[key] = "1"
    try:
        yield
    finally:
        for key in added:
            os.environ.pop(key, None)


def run_pool(data: dict[str, Any], jobs: Sequence[Job], workers: int,
              on_result: OnResult, log: Callable[[str], None]) -> None:
    with _single_threaded_workers():
        _run_pool_inner(data, jobs, workers, on_result, log)


def _run_pool_inner(data: dict[str, Any], jobs: Sequence[Job], workers: int,
                    on_result: OnResult, log: Callable[[str], None]) -> None:
    """Up to ``2 x workers`` files in flight; a pool that breaks (a worker killed) is replaced,
    and the files it held are tried once more before they count as failed."""
    queue: deque[tuple[Job, int]] = deque((j, 0) for j in jobs)
    while queue:
        broken: list[tuple[Job, int]] = []
        executor = ProcessPoolExecutor(workers, mp_context=_mp_context(),
                                       initializer=_init_worker)
        flight: dict[Future[FileResult], tuple[Job, int]] = {}
        try:
            while queue or flight:
                while queue and len(flight) < 2 * workers and not broken:
                    job, tries = queue.popleft()
                    try:
                        flight[executor.submit(process_job, data, job)] = (job, tries)
                    except BrokenProcessPool:  # broke before a future could tell
                        broken.append((job, tries))
                if not flight:
                    break
                done, _ = wait(flight, return_when=FIRST_COMPLETED)
                for fut in done:
                    job, tries = flight.pop(fut)
                    try:
                        on_result(fut.result())
                    except BrokenProcessPool:
                        broken.append((job, tries))
                if broken and not flight:
                    break
        except KeyboardInterrupt:
            log(f"interrupted: letting {len(flight)} file(s) in progress finish; the rest "
                "are not started (rerun with --skip-existing to resume)")
            executor.shutdown(wait=True, cancel_futures=True)
            raise
        finally:
            executor.shutdown(wait=True, cancel_futures=True)
        for job, tries in reversed(broken):
            if tries >= 1:
                on_result(failed_result(job, "worker", "the worker process died while processing "
                                                 "this file (killed or crashed), twice"))
            else:
                queue.appendleft((job, tries + 1))
        if broken:
            log(f"a worker process died; retrying {sum(t == 0 for _, t in broken)} file(s) in "
                "a new pool")


def require_dask() -> Any:
    """The ``distributed`` module, or a one-line UsageError telling which extra to install."""
    if importlib.util.find_spec("distributed") is None:
        raise UsageError(f"--scheduler needs Dask distributed; {DASK_HINT}")
    import distributed

    return distributed


def run_dask(data: dict[str, Any], jobs: Sequence[Job], scheduler: Any,
              on_result: OnResult, log: Callable[[str], None]) -> None:
    distributed = require_dask()
    own = not isinstance(scheduler, distributed.Client)
    if own:
        try:
            client = distributed.Client(scheduler, timeout="20s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise UsageError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    else:
        client = scheduler
    batch = uuid.uuid4().hex[:8]
    futures: dict[Any, Job] = {}
    try:
        for job in jobs:
            fut = client.submit(process_job, data, job, pure=False,
                                key=f"animtool-batch-{batch}-{job.index}")
            futures[fut] = job
        for fut in distributed.as_completed(list(futures), loop=client.loop):
            job = futures[fut]
            try:
                result = fut.result()
            except Exception as exc:  # the task itself never raises: a worker was lost
                result = failed_result(job, "worker", f"Dask task failed: {type(exc).__name__}: "
                                                f"{exc}")
            on_result(result)
    except KeyboardInterrupt:
        log("interrupted: cancelling the files not finished on the cluster")
        client.cancel(list(futures))
        raise
    finally:
        if own:
            client.close()
