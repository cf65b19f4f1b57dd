"""Every command's ``--help`` and ``animtool passes --reference`` against golden files, so a
change to a declaration, a hook or a hand-written command shows up as a reviewed diff.

Regenerate (then review ``git diff tests/cli/golden``):
``ANIMTOOL_REGEN_GOLDEN=1 PYTHONPATH=$PWD python -m pytest tests/cli/test_cli_golden.py -q``
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import click
import pytest

from animtool.cli.main import cli

GOLDEN = Path(__file__).resolve().parent / "golden"
COMMANDS = sorted(cli.list_commands(click.Context(cli)))


def _normalised(text: str) -> str:
    # batch's help names this machine's CPU count (wherever click wraps the line)
    return re.sub(r"(the CPU count,\s+)\d+(\s+here)", r"\g<1>N\g<2>", text)


def _check(name: str, text: str) -> None:
    path = GOLDEN / name
    text = _normalised(text)
    if os.environ.get("ANIMTOOL_REGEN_GOLDEN"):
        path.write_text(text, encoding="utf-8")
    assert path.is_file(), f"no golden file {path.name}: regenerate (see the module docstring)"
    assert text == path.read_text(encoding="utf-8"), \
        f"{name} differs from its golden file: regenerate and review (see the module docstring)"


@pytest.fixture(autouse=True)
def _width(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", "80")


@pytest.mark.parametrize("command", ["", *COMMANDS])
def test_help_is_the_golden_text(run, command: str) -> None:
    res = run(*([command] if command else []), "--help")
    assert res.code == 0, res.err
    _check(f"{command or 'main'}.txt", res.out)


def test_passes_reference_is_the_golden_text(run) -> None:
    res = run("passes", "--reference")
    assert res.code == 0, res.err
    _check("passes_reference.toml", res.out)


def test_no_golden_file_without_a_command() -> None:
    names = {p.stem for p in GOLDEN.glob("*.txt")}
    assert names == {"main", *COMMANDS}, names
