"""``animtool normalize``: the command generated from the pass's declaration
(``--no-apply-transforms`` for the bool defaulting to true, one-line errors, exit 2, nothing
written)."""

from __future__ import annotations

import json
from pathlib import Path

from animtool.io.gltf import load

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "assets"
KAYKIT = SHARED / "multi" / "kaykit_animations" / "Med_General.glb"


def test_help_lists_every_option(run) -> None:
    res = run("normalize", "--help")
    assert res.code == 0
    for name in ("--apply-transforms", "--no-apply-transforms", "--up", "--units", "--height",
                 "--strip-prefix", "--dedupe-clips", "--drop-constant", "--keep-rest-tracks"):
        assert name in res.out


def test_kaykit_names_and_wrappers(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("normalize", KAYKIT, "-o", out, "--strip-prefix", "auto", "--format", "json")
    assert res.code == 0, res.err
    names = [c.name for c in load(out).clips]
    assert names and all("|" not in n for n in names)
    assert json.loads(res.out)


def test_bad_value_is_one_line_exit_2_nothing_written(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("normalize", KAYKIT, "-o", out, "--up", "x")
    assert res.code == 2 and len(res.err.strip().splitlines()) == 1 and "--up" in res.err
    assert not out.exists()


def test_units_and_height_together_are_refused(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("normalize", KAYKIT, "-o", out, "--units", "cm", "--height", "1.8")
    assert res.code == 2 and "height" in res.err and not out.exists()
