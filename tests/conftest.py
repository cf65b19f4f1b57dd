"""Fixtures every test folder may use (``run`` runs ``animtool`` in-process and captures the
exit code and output), and the CI skip policy's hooks (tests/skip_policy.py)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from skip_policy import (  # noqa: F401 (pytest finds hooks by name)
    pytest_collectreport,
    pytest_runtest_logreport,
    pytest_sessionfinish,
    pytest_terminal_summary,
)

from animtool.cli.main import main


@dataclass
class Result:
    code: int
    out: str
    err: str


@pytest.fixture
def run(capsys: pytest.CaptureFixture[str]):
    def _run(*args: str) -> Result:
        capsys.readouterr()
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as exc:
            code = int(exc.code or 0)
        captured = capsys.readouterr()
        return Result(code, captured.out, captured.err)

    return _run
