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


@pytest.mark.parametrize("path", sorted(PASSES.glob("*.py")), ids=lambda p: p.name)
def test_no_pass_imports_another_pass(path: Path) -> None:
    others = [m for m in _imports(path) if m.startswith("animtool.passes")
              and m not in ("animtool.passes", f"animtool.passes.{path.stem}")]
    assert others == [], f"{path.name} imports another pass: {others}"


def test_the_check_sees_a_pass_import(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("from animtool.passes import transition as tx\n", encoding="utf-8")
    assert "animtool.passes.transition" in _imports(bad)
