"""CONTRIBUTING.md's "adding a pass" recipe, built as written: the throw-away pass module from
the file goes into tmp_path, one extra registry line names it, and it appears in the generated
command, the pipeline and ``passes --reference`` with no other file touched."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import animtool
from animtool import pipeline as pl
from animtool.cli import main as cli_main

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_assets" / "humanoid.glb"


def _recipe() -> str:
    text = (REPO / "CONTRIBUTING.md").read_text(encoding="utf-8")
    block = re.search(r"<!-- recipe:begin -->\n```python\n(.*?)```\n<!-- recipe:end -->", text,
                      re.S)
    assert block, "CONTRIBUTING.md has no recipe block"
    return block.group(1)


def _status() -> str:
    try:
        return subprocess.run(["git", "status", "--porcelain"], cwd=REPO, text=True,
                              capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return ""


@pytest.fixture
def recipe_registry(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    (tmp_path / "retime.py").write_text(_recipe(), encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("retime", None)
    reg = pl.Registry(pl.PASSES, extra=("retime",))  # the one extra registry line
    cli_main.use_registry(reg)
    yield reg
    cli_main.use_registry(None)
    sys.modules.pop("retime", None)


def test_the_recipe_pass_is_in_the_cli_the_pipeline_and_the_reference(
        recipe_registry: pl.Registry, run, tmp_path: Path) -> None:
    before = _status()
    reg = recipe_registry
    assert reg.names[-1] == "retime"

    # the generated command: listed, its declared options in --help, and it runs
    res = run("--help")
    assert res.code == 0 and re.search(r"^\s+retime\s+retime: play clips faster", res.out, re.M)
    res = run("retime", "--help")
    assert res.code == 0, res.err
    assert "--clip NAME" in res.out and "--speed" in res.out and "[default: 1.0]" in res.out
    out = tmp_path / "fast.glb"
    res = run("retime", SAMPLE, "-o", out, "--clip", "Walk", "--speed", "2")
    assert res.code == 0, res.err
    assert "retimed Walk at speed 2" in res.out
    src, got = animtool.load(SAMPLE), animtool.load(out)
    for a, b in zip(src.clip("Walk").tracks, got.clip("Walk").tracks, strict=True):
        np.testing.assert_allclose(b.times, a.times / 2.0, rtol=0, atol=1e-6)  # float32 times
    res = run("retime", SAMPLE, "-o", tmp_path / "bad.glb", "--speed", "0")
    assert res.code == 2 and "--speed" in res.err and not (tmp_path / "bad.glb").exists()

    # the pipeline: a TOML using it parses and runs
    p = pl.loads_pipeline('[[pass]]\nname = "retime"\nspeed = 0.5\nclip = ["Run"]\n',
                          registry_=reg)
    result, steps = pl.run_pipeline(src, p)
    np.testing.assert_allclose(result.clip("Run").tracks[0].times,
                               src.clip("Run").tracks[0].times * 2.0, atol=1e-6)
    assert steps[0].report_dict() == {"clips": ["Run"], "speed": 0.5}
    with pytest.raises(pl.PipelineError, match=r"pass\[0\]\.speed: expected > 0"):
        pl.loads_pipeline('[[pass]]\nname = "retime"\nspeed = -1\n', registry_=reg)

    # the reference
    ref = pl.reference_toml(reg)
    assert 'name = "retime"' in ref and "\nspeed = 1.0\n" in ref and '# clip = ["Walk"]' not in ref
    res = run("passes", "--reference")
    assert res.out == ref

    assert _status() == before  # no file of the repository touched


@pytest.mark.parametrize("jobs", [1, 2])
def test_the_recipe_pass_runs_in_a_batch(recipe_registry: pl.Registry, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch, jobs: int) -> None:
    """A pass registered only through ``Registry(extra=...)`` is found by batch workers too."""
    from animtool.batch import run_batch

    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), *sys.path]))
    p = pl.loads_pipeline('[[pass]]\nname = "retime"\nspeed = 2.0\nclip = ["Walk"]\n',
                          registry_=recipe_registry)
    inputs = []
    for i in range(2):
        inputs.append(tmp_path / f"in{i}.glb")
        inputs[-1].write_bytes(SAMPLE.read_bytes())
    report = run_batch(p, inputs, tmp_path / "out", jobs=jobs, quiet=True)
    assert [f.status for f in report.files] == ["ok", "ok"], [f.error for f in report.files]
    src = animtool.load(SAMPLE)
    got = animtool.load(tmp_path / "out" / "in0.glb")
    np.testing.assert_allclose(got.clip("Walk").tracks[0].times,
                               src.clip("Walk").tracks[0].times / 2.0, atol=1e-6)
