"""Test helper around the Khronos glTF-Validator (npm package ``gltf-validator``).

The validation itself runs in Node through ``tests/khronos_validate.cjs``; this
module only finds the tools, runs the script and reads its JSON report.

A report looks like::

    {"uri": ..., "mimeType": ..., "validatorVersion": "2.0.0-dev.3.10",
     "issues": {"numErrors": 0, "numWarnings": 0, "numInfos": 0, "numHints": 0,
                "truncated": False,
                "messages": [{"code": ..., "message": ..., "severity": 0..3,
                              "pointer": "/accessors/0"}]},   # or "offset" for GLB
     "info": {...}}                                           # absent if unparseable

Severities: 0 error, 1 warning, 2 info, 3 hint.

Import it from tests as ``import khronos`` (pytest has ``pythonpath = ["tests"]``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pytest

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parent
SCRIPT = TESTS_DIR / "khronos_validate.cjs"
ENV_VAR = "ANIMTOOL_GLTF_VALIDATOR"
TIMEOUT_S = 120

ERROR = 0
WARNING = 1
INFO = 2
HINT = 3

_FALLBACK_DIRS = (
    Path("/opt/peers/node_modules/gltf-validator"),
    REPO_ROOT / ".ci" / "cache" / "node" / "node_modules" / "gltf-validator",
)


class ValidatorError(RuntimeError):
    """The validator could not produce a report for a file."""


def package_dir() -> Path | None:
    """The gltf-validator package folder the Node script will use, or None.

    Mirrors the lookup in ``khronos_validate.cjs``: ``$ANIMTOOL_GLTF_VALIDATOR``
    when set (and then only that), else /opt/peers, else the repo's CI cache.
    """
    from_env = os.environ.get(ENV_VAR)
    candidates = (Path(from_env),) if from_env else _FALLBACK_DIRS
    for candidate in candidates:
        if (candidate / "package.json").is_file():
            return candidate.resolve()
    return None


def validator_available() -> tuple[bool, str]:
    """(True, "") when node and the gltf-validator package can be used, else (False, why)."""
    if shutil.which("node") is None:
        return False, "node is not on PATH"
    if not SCRIPT.is_file():
        return False, f"{SCRIPT} is missing"
    if package_dir() is None:
        from_env = os.environ.get(ENV_VAR)
        if from_env:
            return False, f"{ENV_VAR}={from_env} is not a gltf-validator package folder"
        tried = ", ".join(str(p) for p in _FALLBACK_DIRS)
        return False, f"npm package gltf-validator not found (set {ENV_VAR}; tried {tried})"
    return True, ""


def validate(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Validate one .gltf/.glb file and return the parsed report.

    Raises ValidatorError when the file cannot be read or validated at all. A
    report that lists errors is returned normally.
    """
    node = shutil.which("node")
    if node is None:
        raise ValidatorError("node is not on PATH")
    cmd = [node, str(SCRIPT), os.fspath(path)]
    try:
        proc = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
            stdin=subprocess.DEVNULL,
            check=False,
        )
    except subprocess.TimeoutExpired as exc:
        raise ValidatorError(f"validator timed out after {TIMEOUT_S} s on {path}") from exc
    if proc.returncode != 0:
        raise ValidatorError(f"validator exited {proc.returncode} on {path}: {proc.stderr.strip()}")
    try:
        report = json.loads(proc.stdout)
    except json.JSONDecodeError as exc:
        raise ValidatorError(f"validator printed no JSON report for {path}") from exc
    if not isinstance(report, dict) or "issues" not in report:
        raise ValidatorError(f"unexpected validator output for {path}: {proc.stdout[:200]}")
    return report


def _messages(report: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    return list(report.get("issues", {}).get("messages", []))


def _where(message: Mapping[str, Any]) -> str:
    if "pointer" in message:
        return str(message["pointer"])
    if "offset" in message:
        return f"@{message['offset']}"
    return ""


def issue_codes(
    report: Mapping[str, Any],
    severities: Iterable[int] = (ERROR, WARNING),
    *,
    with_pointer: bool = False,
) -> Counter:
    """Count the report's issues whose severity is in ``severities``.

    Keys are the issue codes, or ``(code, pointer)`` pairs with ``with_pointer``
    (GLB-level issues have a byte offset instead, given as ``"@<offset>"``).
    """
    wanted = set(severities)
    counts: Counter = Counter()
    for message in _messages(report):
        if message.get("severity") in wanted:
            code = message["code"]
            counts[(code, _where(message)) if with_pointer else code] += 1
    return counts


def new_problems(before: Mapping[str, Any], after: Mapping[str, Any]) -> list[str]:
    """Error/warning codes that ``after`` has more of than ``before``, sorted.

    Only counts per code are compared (pointers are ignored, since indices move
    when a file is rewritten). An empty list means the written file has no
    error or warning the input did not already have.
    """
    old = issue_codes(before)
    new = issue_codes(after)
    return sorted(code for code, n in new.items() if n > old.get(code, 0))


def format_issues(
    report: Mapping[str, Any],
    codes: Iterable[str] | None = None,
    severities: Iterable[int] = (ERROR, WARNING),
) -> str:
    """Readable lines for the report's issues (for assertion messages)."""
    names = {ERROR: "error", WARNING: "warning", INFO: "info", HINT: "hint"}
    wanted = set(severities)
    only = set(codes) if codes is not None else None
    lines = []
    for message in _messages(report):
        if message.get("severity") not in wanted:
            continue
        if only is not None and message["code"] not in only:
            continue
        severity = names.get(message.get("severity"), str(message.get("severity")))
        lines.append(
            f"{severity} {message['code']} {_where(message)}: {message.get('message', '')}"
        )
    return "\n".join(lines)


_AVAILABLE, _WHY = validator_available()
requires_validator = pytest.mark.skipif(
    not _AVAILABLE, reason=f"Khronos glTF-Validator unavailable: {_WHY}"
)
