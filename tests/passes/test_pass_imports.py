"""The layer rule for passes, read from the source: a pass imports only animtool.core,
animtool.metrics, animtool.units, animtool.errors and animtool.options, never another pass."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PASSES = Path(__file__).resolve().parents[2] / "animtool" / "passes"


def _imports(path: Path) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            out += [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            out += [a.name for a in node.names]
    return out


def _pass_of(path: Path) -> str:
    """The pass a source file belongs to: its module, or its package (look_at, foot_lock)."""
    return path.stem if path.parent == PASSES else path.parent.name


FILES = sorted([*PASSES.glob("*.py"), *PASSES.glob("*/*.py")])


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(PASSES)))
def test_no_pass_imports_another_pass(path: Path) -> None:
    own = f"animtool.passes.{_pass_of(path)}"
    others = [m for m in _imports(path) if m.startswith("animtool.passes")
              and m != "animtool.passes" and m != own and not m.startswith(own + ".")]
    assert others == [], f"{path.relative_to(PASSES)} imports another pass: {others}"


def test_the_packages_are_checked() -> None:
    assert {"look_at", "foot_lock"} <= {_pass_of(p) for p in FILES if p.parent != PASSES}


def test_the_check_sees_a_pass_import(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("from animtool.passes import transition as tx\n", encoding="utf-8")
    assert "animtool.passes.transition" in _imports(bad)
