"""Fixtures every test folder may use (``run`` runs ``animtool`` in-process and captures the
exit code and output), the CI skip policy's hooks (tests/skip_policy.py), and Hypothesis's CI
profile: with ``CI`` set, property tests run derandomized (the same examples on every run, so
CI's verdict is the commit's, not the draw's); elsewhere they explore new examples each run,
and a case they find is kept in its test as an ``@example``."""

from __future__ import annotations

import os
from dataclasses import dataclass

import pytest
from hypothesis import settings
from pictures import run_cli
from skip_policy import (  # noqa: F401 (pytest finds hooks by name)
    pytest_collectreport,
    pytest_runtest_logreport,
    pytest_sessionfinish,
    pytest_terminal_summary,
)

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@dataclass
class Result:
    code: int
    out: str
    err: str


@pytest.fixture
def run(capsys: pytest.CaptureFixture[str]):
    def _run(*args: str) -> Result:
        return Result(*run_cli(capsys, *args))

    return _run


@pytest.fixture
def forking() -> None:
    """Skip when this process may not fork now: a thread an earlier test left running (Dask's
    offload thread after the batch tests) keeps ``core.parallel.map_forked`` serial, as it
    should; the tests that need real workers then say so instead of passing serially."""
    from animtool.core import parallel

    if not parallel.can_fork():
        pytest.skip("a thread left by an earlier test keeps this process from forking")
