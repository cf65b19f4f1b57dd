"""Fixtures every test folder may use (``run`` runs ``animtool`` in-process and captures the
exit code and output), and the CI skip policy's hooks (tests/skip_policy.py)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from pictures import run_cli
from skip_policy import (  # noqa: F401 (pytest finds hooks by name)
    pytest_collectreport,
    pytest_runtest_logreport,
    pytest_sessionfinish,
    pytest_terminal_summary,
)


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
