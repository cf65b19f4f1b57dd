"""skip_policy: in CI, a skipped test must be an intentional one (a pytest plugin).

With ``CI=true`` (as ``.ci/run`` runs), every skip is checked against
``tests/allowed_skips.toml``: each entry names a test (an ``fnmatch`` pattern on the node id)
and the skip reason it may give (a regular expression), with a sentence on why that skip is
intentional. Any other skip (a peer that was not installed, a reference package that failed to
import, a shared asset that is missing) is listed at the end and fails the run (exit 1), so a
group CI is meant to run cannot quietly disappear. Outside CI skips are reported as usual.

``tests/conftest.py`` loads it for the suite; ``pytest -p skip_policy`` loads it elsewhere.
"""

from __future__ import annotations

import fnmatch
import os
import re
import tomllib
from pathlib import Path

import pytest

ALLOWED_SKIPS = Path(__file__).with_name("allowed_skips.toml")
_skips: list[tuple[str, str]] = []


def in_ci() -> bool:
    """True when the run is CI's (``CI`` set to anything but empty, 0 or false)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def allowed_skips(path: Path = ALLOWED_SKIPS) -> list[dict[str, str]]:
    """The entries of the allow-list: ``test`` (node id pattern), ``reason`` (regex), ``why``."""
    entries = tomllib.loads(path.read_text(encoding="utf-8")).get("skip", [])
    for i, entry in enumerate(entries):
        missing = {"test", "reason", "why"} - set(entry)
        if missing:
            raise ValueError(f"{path}: skip[{i}] lacks {', '.join(sorted(missing))}")
    return entries


def unexpected(skips: list[tuple[str, str]], entries: list[dict[str, str]]
               ) -> list[tuple[str, str]]:
    """The ``(node id, reason)`` skips that no entry allows."""
    def allowed(nodeid: str, reason: str) -> bool:
        return any(fnmatch.fnmatchcase(nodeid, e["test"]) and re.search(e["reason"], reason)
                   for e in entries)

    return [(n, r) for n, r in skips if not allowed(n, r)]


def _reason(report: pytest.TestReport) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.skipped and not hasattr(report, "wasxfail"):
        _skips.append((report.nodeid, _reason(report)))


def pytest_collectreport(report: pytest.CollectReport) -> None:
    if report.skipped:  # a whole module skipped at import (importorskip at module level)
        _skips.append((report.nodeid, _reason(report)))  # type: ignore[arg-type]


def _bad() -> list[tuple[str, str]]:
    return unexpected(_skips, allowed_skips()) if in_ci() else []


def pytest_terminal_summary(terminalreporter) -> None:  # type: ignore[no-untyped-def]
    bad = _bad()
    if bad:
        terminalreporter.section("skips CI does not allow (tests/allowed_skips.toml)", red=True)
        for nodeid, reason in bad:
            terminalreporter.write_line(f"{nodeid}: {reason}")


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if exitstatus == 0 and _bad():
        session.exitstatus = 1
