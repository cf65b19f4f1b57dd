"""Independent pieces of one job (a file's clips) spread over forked processes.

A pass whose work splits into independent items (compress: one clip's search never reads
another's) calls :func:`map_forked`. The workers are forked, so they start at once with the
caller's state already in memory (nothing but the item index goes in, and each result comes
back pickled); results come back in the items' order and equal a serial run's.

Forking is only done where it is safe and pays: on platforms with ``fork``, from a process
that runs one Python thread (a Dask worker's task thread, or a program with threads, runs
serially), and not inside a worker process (a batch run's pool already spreads files over
the cores; a file's clips there run serially).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

Item = TypeVar("Item")
Result = TypeVar("Result")

_TASK: tuple[Callable[[Any, Any], Any], Any, Sequence[Any]] | None = None  # set while mapping


def usable_cores() -> int:
    """Cores this process may run on (its affinity where the OS tells it, else all)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def can_fork() -> bool:
    """True when :func:`map_forked` would fork: ``fork`` exists, this process is not a
    worker of another pool, and it runs a single Python thread."""
    return ("fork" in multiprocessing.get_all_start_methods()
            and multiprocessing.parent_process() is None
            and threading.active_count() == 1)


def auto_jobs(items: int, work: float, min_work: float) -> int:
    """Processes worth using for ``items`` pieces totalling ``work`` (any unit): one when
    the work is under ``min_work`` (forking and sending results back would cost more than
    it saves) or forking is not possible, else up to one per usable core."""
    if items < 2 or work < min_work or not can_fork():
        return 1
    return min(items, usable_cores())


def map_forked(fn: Callable[[Any, Item], Result], state: Any, items: Sequence[Item],
               jobs: int, cost: Sequence[float] | None = None) -> list[Result]:
    """``[fn(state, item) for item in items]``, computed by up to ``jobs`` forked processes.

    Each worker inherits ``state`` and ``items`` as they are at the call (a copy: what ``fn``
    changes in them stays in that worker, so per-worker caches work) and takes items one at
    a time, the costliest first when ``cost`` gives each item's expected cost, so a long item
    does not start last. Serial (in this process) when ``jobs`` <= 1, there is one item, or
    :func:`can_fork` says no. An exception in ``fn`` is raised here; on Ctrl-C the caller
    gets the KeyboardInterrupt and the workers (which ignore it) are stopped.
    """
    global _TASK
    jobs = min(jobs, len(items))
    if jobs <= 1 or not can_fork():
        return [fn(state, item) for item in items]
    order = sorted(range(len(items)), key=lambda i: -cost[i]) if cost is not None else range(
        len(items))
    results: list[Any] = [None] * len(items)
    _TASK = (fn, state, items)
    try:
        with multiprocessing.get_context("fork").Pool(jobs, initializer=_ignore_interrupts) as pool:
            for index, result in pool.imap_unordered(_run_item, order, chunksize=1):
                results[index] = result
    finally:
        _TASK = None
    return results


def _ignore_interrupts() -> None:
    """In a worker: Ctrl-C is the caller's to handle (it stops the pool, and its workers with
    it); a worker that took it too would print a traceback of its own."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_item(index: int) -> tuple[int, Any]:
    """In a worker: item ``index`` of the task the worker was forked with."""
    assert _TASK is not None, "a worker runs only inside map_forked"
    fn, state, items = _TASK
    return index, fn(state, items[index])
