"""animtool.core.parallel: forked maps return what a serial loop returns, in order."""

from __future__ import annotations

import multiprocessing
import os
import threading

import pytest

from animtool.core import parallel

pytestmark = pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(),
                                reason="no fork on this platform")


def _square_with_pid(state: dict, item: int) -> tuple[int, int]:
    state["seen"] = state.get("seen", 0) + 1  # a worker's own copy: the caller's stays empty
    return item * item + state["offset"], os.getpid()


def test_results_in_order_and_computed_in_other_processes(forking: None) -> None:
    state = {"offset": 3}
    items = list(range(7))
    out = parallel.map_forked(_square_with_pid, state, items, jobs=2,
                              cost=[1, 9, 2, 8, 3, 7, 4])
    assert [v for v, _ in out] == [i * i + 3 for i in items]
    assert os.getpid() not in {pid for _, pid in out}
    assert "seen" not in state


def test_serial_when_one_job_or_one_item() -> None:
    state = {"offset": 0}
    out = parallel.map_forked(_square_with_pid, state, [1, 2], jobs=1)
    assert {pid for _, pid in out} == {os.getpid()}
    out = parallel.map_forked(_square_with_pid, state, [5], jobs=4)
    assert out == [(25, os.getpid())]


def _fail_on_three(_: object, item: int) -> int:
    if item == 3:
        raise ValueError("item 3 is bad")
    return item


def test_an_exception_in_a_worker_is_raised_by_the_caller() -> None:
    with pytest.raises(ValueError, match="item 3 is bad"):
        parallel.map_forked(_fail_on_three, None, [1, 2, 3, 4], jobs=2)


def test_no_fork_while_other_threads_run() -> None:
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        assert not parallel.can_fork()
        assert parallel.auto_jobs(10, 1e9, 1.0) == 1
        out = parallel.map_forked(_square_with_pid, {"offset": 0}, [1, 2, 3], jobs=2)
        assert {pid for _, pid in out} == {os.getpid()}
    finally:
        stop.set()
        thread.join()


def test_auto_jobs_only_for_enough_work(forking: None) -> None:
    assert parallel.auto_jobs(1, 1e9, 1.0) == 1
    assert parallel.auto_jobs(5, 10.0, 100.0) == 1
    assert parallel.auto_jobs(5, 1e9, 100.0) == min(5, parallel.usable_cores())
