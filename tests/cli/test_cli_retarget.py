"""``animtool retarget SOURCE TARGET -o OUT``: the command generated from the pass's
declarations. Skipped until the pass has its registry line (arch-pipeline's generated
commands); every test here then states the expected behaviour."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "assets"
SAMPLE = REPO / "sample_assets" / "humanoid.glb"
WALK = SHARED / "bvh" / "09_01.bvh"
FOX = SHARED / "gltf" / "Fox.glb"


pytestmark = pytest.mark.skipif(not WALK.exists(), reason="shared BVH not available")


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


def test_retarget_writes_the_target_with_the_clips(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    r = run("retarget", WALK, SAMPLE, "-o", out)
    assert r.code == 0, r.err
    import animtool

    back = animtool.load(out)
    assert [c.name for c in back.clips] == ["09_01"]
    assert "09_01" in r.out


def test_a_fox_is_exit_2_one_line_and_nothing_written(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    r = run("retarget", WALK, FOX, "-o", out)
    assert r.code == 2
    assert "b_Tail01_012" in _one_line(r.err)
    assert not out.exists()


def test_print_map_then_map_file(run, tmp_path: Path) -> None:
    map_path = tmp_path / "map.toml"
    r = run("retarget", WALK, SAMPLE, "--print-map", map_path, "-o", tmp_path / "a.glb")
    assert r.code == 0, r.err
    table = tomllib.loads(map_path.read_text())
    assert table["map"]["left_upper_leg"] == {"source": ["LeftUpLeg"], "target": ["LeftUpLeg"]}
    r = run("retarget", WALK, SAMPLE, "--map", map_path, "-o", tmp_path / "b.glb")
    assert r.code == 0, r.err


def test_options_in_help(run) -> None:
    r = run("retarget", "--help")
    for name in ("--clip", "--map", "--source-rest", "--target-rest", "--no-scale-travel",
                 "--foot-lock", "--plot"):
        assert name in r.out


def test_foot_lock_runs_the_foot_lock_pass_after(run, tmp_path: Path) -> None:
    """--foot-lock: the pipeline runs foot-lock on the result (a pass never imports another);
    its report, over the retargeted clip, comes back inside retarget's."""
    import json

    out = tmp_path / "locked.glb"
    r = run("retarget", WALK, SAMPLE, "-o", out, "--foot-lock", "--format", "json")
    assert r.code == 0, r.err
    data = json.loads(r.out)
    assert data["then"] == ["foot_lock"]
    locked = data["then_reports"]["foot-lock"]
    assert [c["name"] for c in locked["clips"]] == ["09_01"]
    assert {f["foot"] for f in locked["feet"]} == {"LeftFoot", "RightFoot"}
