"""The CI skip policy (tests/skip_policy.py): an unlisted skip fails a CI run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from skip_policy import ALLOWED_SKIPS, allowed_skips, unexpected

TESTS = Path(__file__).resolve().parent

_SKIPPING = '''
import pytest

def test_peer():
    pytest.skip("three.js not installed")

def test_fine():
    pass
'''


def _run(tmp_path: Path, ci: str) -> subprocess.CompletedProcess[str]:
    (tmp_path / "test_sample.py").write_text(_SKIPPING)
    env = {**os.environ, "CI": ci, "PYTHONPATH": str(TESTS)}
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "skip_policy", "-q",
                           "-p", "no:cacheprovider", "--rootdir", str(tmp_path), "-c",
                           os.devnull, str(tmp_path / "test_sample.py")],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)


def test_an_unlisted_skip_fails_a_ci_run_and_is_named(tmp_path: Path) -> None:
    proc = _run(tmp_path, "true")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "skips CI does not allow" in proc.stdout
    assert "test_peer: three.js not installed" in proc.stdout


def test_outside_ci_a_skip_is_only_reported(tmp_path: Path) -> None:
    proc = _run(tmp_path, "")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 passed, 1 skipped" in proc.stdout


def test_allow_list_entries_match_on_test_and_reason() -> None:
    entries = [{"test": "tests/x.py::*", "reason": "^only this$", "why": "a reason"}]
    skips = [("tests/x.py::a", "only this"), ("tests/x.py::b", "other"),
             ("tests/y.py::a", "only this")]
    assert unexpected(skips, entries) == [("tests/x.py::b", "other"), ("tests/y.py::a",
                                                                        "only this")]


def test_the_repo_allow_list_is_well_formed() -> None:
    entries = allowed_skips(ALLOWED_SKIPS)
    assert all(e["why"].strip() for e in entries)
