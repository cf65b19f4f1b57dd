"""``animtool convert``: the lossless round trip from the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import animtool


def _same_animation(a: animtool.Asset, b: animtool.Asset) -> None:
    assert [c.name for c in a.clips] == [c.name for c in b.clips]
    for ca, cb in zip(a.clips, b.clips, strict=True):
        for ta, tb in zip(ca.tracks, cb.tracks, strict=True):
            assert (ta.node, ta.path, ta.interpolation) == (tb.node, tb.path, tb.interpolation)
            assert np.array_equal(ta.times, tb.times)
            assert np.array_equal(ta.values, tb.values)


def test_convert_glb_to_gltf_and_back(run, shared_gltf: Path, tmp_path: Path) -> None:
    src = shared_gltf / "Fox.glb"
    res = run("convert", src, "-o", tmp_path / "fox.gltf")
    assert res.code == 0, res.err
    assert (tmp_path / "fox.bin").is_file()
    res = run("convert", tmp_path / "fox.gltf", "-o", tmp_path / "fox.glb", "--quiet")
    assert res.code == 0 and res.err == ""
    original = animtool.load(src)
    _same_animation(original, animtool.load(tmp_path / "fox.gltf"))
    _same_animation(original, animtool.load(tmp_path / "fox.glb"))
    doc = json.loads((tmp_path / "fox.gltf").read_text())
    assert doc["asset"]["copyright"].startswith("CC-BY 4.0 Model by PixelMannen")


def test_convert_refuses_to_overwrite_input(run, shared_gltf: Path, tmp_path: Path) -> None:
    copy = tmp_path / "fox.glb"
    copy.write_bytes((shared_gltf / "Fox.glb").read_bytes())
    before = copy.read_bytes()
    res = run("convert", copy, "-o", copy)
    assert res.code == 2 and "refusing to overwrite the input" in res.err
    assert copy.read_bytes() == before
    res = run("convert", copy, "-o", copy, "--in-place")
    assert res.code == 0, res.err


def test_convert_rejects_unknown_extension(run, shared_gltf: Path, tmp_path: Path) -> None:
    res = run("convert", shared_gltf / "Fox.glb", "-o", tmp_path / "fox.obj")
    assert res.code == 2 and "expected a path ending in .glb or .gltf" in res.err
    assert not (tmp_path / "fox.obj").exists()


def test_convert_bad_input_writes_nothing(run, tmp_path: Path) -> None:
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00\xff\xff\x00\x00")
    res = run("convert", bad, "-o", tmp_path / "out.glb")
    assert res.code == 2 and len(res.err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.glb"]


def test_convert_missing_output_folder(run, shared_gltf: Path, tmp_path: Path) -> None:
    res = run("convert", shared_gltf / "Fox.glb", "-o", tmp_path / "no" / "such" / "fox.glb")
    assert res.code == 2 and "does not exist" in res.err
    assert not (tmp_path / "no").exists()


FBX_RIG = Path("/usr/share/assimp/models/FBX/animation_with_skeleton.fbx")


def test_convert_max_influences_is_for_fbx_only(run, tmp_path: Path) -> None:
    sample = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"
    res = run("convert", sample, "-o", tmp_path / "x.glb", "--max-influences", "8")
    assert res.code == 2 and len(res.err.strip().splitlines()) == 1
    assert "FBX input only" in res.err
    assert not (tmp_path / "x.glb").exists()


@pytest.mark.skipif(not FBX_RIG.is_file(), reason=f"{FBX_RIG} not found (assimp-testmodels)")
def test_convert_fbx_max_influences(run, tmp_path: Path) -> None:
    pytest.importorskip("ufbx", reason="ufbx not installed (pip install 'animtool[fbx]')")
    four, eight = tmp_path / "four.glb", tmp_path / "eight.glb"
    res = run("convert", FBX_RIG, "-o", four)
    assert res.code == 0, res.err
    assert "more than 4 influences" in res.err and "--max-influences 8" in res.err
    res = run("convert", FBX_RIG, "-o", eight, "--max-influences", "8")
    assert res.code == 0, res.err
    attrs = [set(p["attributes"]) for m in animtool.load(four).source.document["meshes"]
             for p in m["primitives"]]
    assert all("JOINTS_0" in a and "JOINTS_1" not in a for a in attrs)
    attrs = [set(p["attributes"]) for m in animtool.load(eight).source.document["meshes"]
             for p in m["primitives"]]
    assert any({"JOINTS_1", "WEIGHTS_1"} <= a for a in attrs)
