"""The import contract (pyproject.toml ``[tool.importlinter]``): arrows point down only.

``lint-imports`` (import-linter) checks the layers (cli > batch > reports > pipeline >
passes | io > metrics > core), that passes are independent of each other, and what core,
metrics, units, errors, options and io must never import. The first test runs it on this tree;
the others copy the package to a temporary folder, break one arrow there, and show that the
contract names it (so a broken arrow fails CI rather than passing unnoticed).
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# lint-imports, run by this interpreter (so the venv's import-linter, whatever PATH says)
LINT_IMPORTS = [sys.executable, "-c", "import sys; from importlinter.cli import "
                "lint_imports_command as run; sys.exit(run())", "--no-cache", "--no-logo"]


def lint_imports(root: Path) -> subprocess.CompletedProcess[str]:
    """``lint-imports`` on the ``animtool`` package and ``pyproject.toml`` under ``root``."""
    # not a skip: the contract is what CI checks, and the test extra installs import-linter
    assert importlib.util.find_spec("importlinter") is not None, (
        "import-linter is missing: pip install '.[test]'")
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run(LINT_IMPORTS, cwd=root, env=env, capture_output=True, text=True,
                          timeout=300)


def test_the_import_contract_holds() -> None:
    res = lint_imports(REPO)
    assert res.returncode == 0, res.stdout + res.stderr
    assert re.search(r"Contracts: [1-9]\d* kept, 0 broken\.", res.stdout), res.stdout


BROKEN_ARROWS = [
    # (file to edit, the import added, the contract that must break, the arrow it reports)
    ("passes/compress/search.py", "from animtool.passes import transition",
     "A pass never imports another pass",
     "animtool.passes.compress.search -> animtool.passes.transition"),
    ("passes/look_at/__init__.py", "from animtool.io import accessors",
     "A pass imports only core, metrics, units, errors and options",
     "animtool.passes.look_at -> animtool.io.accessors"),
    ("core/quat.py", "from animtool.io import accessors",
     "core, metrics, units, errors and options import no io", "animtool.core.quat -> animtool.io"),
    ("io/writer.py", "from animtool import pipeline",
     "io imports no passes, pipeline, batch or cli", "animtool.io.writer -> animtool.pipeline"),
    ("batch/report.py", "from animtool.cli import reports",
     "Layers: cli > viewer > batch", "animtool.batch.report -> animtool.cli.reports"),
]


@pytest.mark.parametrize(("module", "line", "contract", "arrow"), BROKEN_ARROWS,
                         ids=[m for m, *_ in BROKEN_ARROWS])
def test_a_broken_arrow_fails_the_contract(tmp_path: Path, module: str, line: str,
                                           contract: str, arrow: str) -> None:
    shutil.copytree(REPO / "animtool", tmp_path / "animtool",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    target = tmp_path / "animtool" / module
    text = target.read_text()
    head, sep, rest = text.partition("\nfrom __future__ import annotations\n")
    assert sep, f"{module} has no 'from __future__ import annotations' line to follow"
    target.write_text(f"{head}{sep}{line}  # noqa: F401  (the broken arrow)\n{rest}")
    res = lint_imports(tmp_path)
    out = " ".join(res.stdout.split())  # the report wraps long names
    assert res.returncode != 0, res.stdout
    # (a long contract name runs into BROKEN without a space)
    assert re.search(re.escape(contract) + r"(?:(?!KEPT).)*?BROKEN", out), res.stdout
    assert arrow in out, res.stdout
    assert re.search(r"Contracts: \d+ kept, [1-9]\d* broken\.", out), res.stdout
