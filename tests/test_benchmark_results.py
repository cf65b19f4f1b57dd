"""The README's benchmark figures come from results files made at a commit of this history.

Every bullet of the README's ``## Benchmarks`` section cites a results file
(``benchmarks/results/NAME.txt``); every number on the bullet must appear in that file, and the
file must name the commit it was made at (``commit: <sha>``, or compress_vs_peers'
``animtool_git=<sha>``), a commit that is in this repository's history when git can tell.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
NUMBER = re.compile(r"(?<![\w.])\d[\d,]*(?:\.\d+)?")
COMMIT = re.compile(r"(?:commit: |animtool_git=)([0-9a-f]{7,40})")


def _bullets() -> list[str]:
    text = README.read_text(encoding="utf-8")
    section = text.split("\n## Benchmarks\n", 1)[1].split("\n## ", 1)[0]
    bullets, current = [], None
    for line in section.splitlines():
        if line.startswith("- "):
            current = line[2:]
            bullets.append(current)
        elif current is not None and line.startswith("  "):
            bullets[-1] += " " + line.strip()
        else:
            current = None
    return bullets


def _numbers(text: str) -> set[str]:
    return {n.replace(",", "") for n in NUMBER.findall(text)}


BULLETS = _bullets()


def test_the_section_has_figures() -> None:
    assert len(BULLETS) >= 3


@pytest.mark.parametrize("bullet", BULLETS, ids=[b[:40] for b in BULLETS])
def test_every_figure_is_in_the_cited_results_file(bullet: str) -> None:
    cited = re.findall(r"`(benchmarks/results/[\w.]+)`", bullet)
    assert len(cited) == 1, f"cite one results file: {bullet}"
    path = REPO / cited[0]
    text = path.read_text(encoding="utf-8")
    figures = _numbers(bullet.replace(cited[0], ""))
    missing = sorted(figures - _numbers(text))
    assert not missing, f"{cited[0]} does not have {missing}"
    commit = COMMIT.search(text)
    assert commit, f"{cited[0]} names no commit"
    if shutil.which("git") and (REPO / ".git").exists():
        known = subprocess.run(["git", "cat-file", "-e", f"{commit.group(1)}^{{commit}}"],
                               cwd=REPO, capture_output=True)
        assert known.returncode == 0, f"{cited[0]}: commit {commit.group(1)} is not here"
