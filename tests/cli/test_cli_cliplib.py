"""The generated ``clip``, ``loop`` and ``merge`` commands (from the passes' declarations).

These need the registry lines for the passes (arch-pipeline's generated CLI); until the
commands exist they are skipped. What they check: the written file against the source with
core sampling, bad input as one line with exit 2 and nothing written.
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
import pytest

import animtool
from animtool.cli.main import cli

REPO = Path(__file__).resolve().parents[2]
HUMANOID = REPO / "sample_assets" / "humanoid.glb"
KAYKIT = REPO.parent / "shared" / "assets" / "multi" / "kaykit_animations"


def need_command(name: str) -> None:
    assert cli.get_command(click.Context(cli), name) is not None, f"no command {name}"


def _positions(asset, clip, times):
    pose = clip.sample(asset.scene, times)
    return asset.scene.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]


def test_clip_range(run, tmp_path):
    need_command("clip")
    out = tmp_path / "cut.glb"
    res = run("clip", HUMANOID, "-o", out, "--clip", "Walk", "--range", "0.2:0.9", "--as",
              "Step")
    assert res.code == 0, res.err
    src, got = animtool.load(HUMANOID), animtool.load(out)
    t = np.linspace(0.2, 0.9, 71)
    err = np.abs(_positions(src, src.clip("Walk"), t)
                 - _positions(got, got.clip("Step"), t - 0.2)).max()
    assert err <= 1e-6 * src.skeletons[0].rig_height()


@pytest.mark.parametrize("command,args,match", [
    ("clip", ("--clip", "Walk", "--range", "0:99"), "outside clip"),
    ("loop", ("--clip", "Walk", "--blend", "9"), "shorter than its blend"),
])
def test_bad_input_one_line(run, tmp_path, command, args, match):
    need_command(command)
    out = tmp_path / "out.glb"
    res = run(command, HUMANOID, "-o", out, *args)
    assert res.code == 2 and match in res.err and len(res.err.strip().splitlines()) == 1
    assert not out.exists()


def test_loop_writes(run, tmp_path):
    need_command("loop")
    out = tmp_path / "loop.glb"
    res = run("loop", HUMANOID, "-o", out, "--clip", "Walk")
    assert res.code == 0, res.err
    assert "seam pose jump" in res.out + res.err


def test_merge_files_as_arguments(run, tmp_path):
    need_command("merge")
    base = KAYKIT / "manny_med_mod.gltf"
    if not base.is_file():
        pytest.skip("KayKit pack missing")
    out = tmp_path / "all.glb"
    res = run("merge", base, KAYKIT / "Med_General.glb", KAYKIT / "Med_MovementBasic.glb",
              "-o", out, "--prefix", "file")
    assert res.code == 0, res.err
    got = animtool.load(out)
    assert len(got.clips) == 26 and all(c.name.startswith("Med_") for c in got.clips)


def test_merge_zero_matched_bones(run, tmp_path):
    need_command("merge")
    bvh = REPO.parent / "shared" / "assets" / "gltf" / "AnimatedMorphCube.glb"
    out = tmp_path / "x.glb"
    res = run("merge", HUMANOID, bvh, "-o", out)
    assert res.code == 2 and len(res.err.strip().splitlines()) == 1
    assert not out.exists()
