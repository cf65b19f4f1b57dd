"""The README's benchmark figures come from results files made at a commit of this history.

Every bullet of the README's ``## Benchmarks`` section cites a results file
(``benchmarks/results/NAME.txt``); every number on the bullet must appear in that file, and the
file must name the commit it was made at (``commit: <sha>``, or compress_vs_peers'
``animtool_git=<sha>``), a commit that is in this repository's history when git can tell.
Elsewhere in the README, every sentence that cites a results file obeys the same rule, and no
sentence quotes a time, a size or a rate from a benchmark script without citing its results.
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


SENTENCE_END = re.compile(r"(?<=[a-z0-9)`])\.\s+(?=[A-Z`(])")
RESULTS = re.compile(r"`(benchmarks/results/[\w.]+)`")
SCRIPT = re.compile(r"`benchmarks/(?!results/)[\w.]+\.py`")
MEASURE = re.compile(r"\d(?:\.\d+)? ?(?:s|ms|MB|MiB|GB|frames/s)\b")


def _passages() -> list[str]:
    """Every paragraph and bullet of the README outside ``## Benchmarks``, one line each."""
    text = README.read_text(encoding="utf-8")
    before, rest = text.split("\n## Benchmarks\n", 1)
    after = rest.split("\n## ", 1)[1] if "\n## " in rest else ""
    passages: list[str] = []
    for block in re.split(r"\n\s*\n", before + "\n\n" + after):
        for part in re.split(r"\n(?=- )", block):
            passages.append(" ".join(line.strip() for line in part.splitlines()))
    return passages


def _cited_sentences() -> list[str]:
    return [s for p in _passages() for s in SENTENCE_END.split(p) if RESULTS.search(s)]


def _numbers(text: str) -> set[str]:
    return {n.replace(",", "") for n in NUMBER.findall(text)}


BULLETS = _bullets()


def test_the_section_has_figures() -> None:
    assert len(BULLETS) >= 3


SENTENCES = _cited_sentences()


@pytest.mark.parametrize("bullet", BULLETS, ids=[b[:40] for b in BULLETS])
def test_every_figure_is_in_the_cited_results_file(bullet: str) -> None:
    cited = RESULTS.findall(bullet)
    assert len(cited) == 1, f"cite one results file: {bullet}"
    _check_figures(bullet, cited[0])


@pytest.mark.parametrize("sentence", SENTENCES, ids=[s[:40] for s in SENTENCES])
def test_every_figure_elsewhere_is_in_the_results_file_its_sentence_cites(sentence: str) -> None:
    cited = RESULTS.findall(sentence)
    assert len(cited) == 1, f"cite one results file per sentence: {sentence}"
    _check_figures(sentence, cited[0])


def test_no_sentence_quotes_a_benchmark_script_without_its_results() -> None:
    bad = [s for p in _passages() for s in SENTENCE_END.split(p)
           if SCRIPT.search(s) and MEASURE.search(s) and not RESULTS.search(s)]
    assert not bad, "cite the results file (benchmarks/results/NAME.txt): " + " | ".join(bad)


def _check_figures(passage: str, cited: str) -> None:
    path = REPO / cited
    text = path.read_text(encoding="utf-8")
    figures = _numbers(passage.replace(cited, ""))
    missing = sorted(figures - _numbers(text))
    assert not missing, f"{cited} does not have {missing}"
    commit = COMMIT.search(text)
    assert commit, f"{cited} names no commit"
    if shutil.which("git") and (REPO / ".git").exists():
        known = subprocess.run(["git", "cat-file", "-e", f"{commit.group(1)}^{{commit}}"],
                               cwd=REPO, capture_output=True)
        assert known.returncode == 0, f"{cited}: commit {commit.group(1)} is not here"
