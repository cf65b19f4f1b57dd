"""``animtool info``: text and JSON summaries, and one-line errors with exit 2."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest


def test_info_json_fox(run, shared_gltf: Path) -> None:
    res = run("info", shared_gltf / "Fox.glb", "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert [c["name"] for c in data["clips"]] == ["Survey", "Walk", "Run"]
    walk = data["clips"][1]
    assert walk["channels_by_path"] == {"rotation": 20, "translation": 1}
    assert walk["interpolations"] == {"LINEAR": 21}
    assert walk["bytes"] > 0 and walk["duration"] == pytest.approx(0.7083333, abs=1e-6)
    sk = data["skeletons"][0]
    assert sk["joints"] == 24 and sk["bones"] == 25 and sk["roots"] == ["root"]
    assert sk["rig_height"] > 10  # Fox is authored in centimetre-like units
    mesh = data["meshes"][0]
    assert mesh["skinned"] and mesh["vertices"] == 1728 and mesh["faces"] == 576


def test_info_text_and_tree(run, shared_gltf: Path) -> None:
    res = run("info", shared_gltf / "CesiumMan.glb", "--tree")
    assert res.code == 0, res.err
    assert "Skeletons: 1" in res.out
    assert "Skeleton_torso_joint_1" in res.out
    assert "Z_UP  (node)" in res.out  # non-joint ancestors are part of the tree
    assert "Cesium_Man" in res.out and "skinned" in res.out


def test_info_lists_the_extensions(run, shared_gltf: Path, tmp_path: Path) -> None:
    """A file's extensions, the required ones marked: here KHR_meshopt_compression, which
    compress writes with --meshopt-extension khr."""
    pytest.importorskip("meshopt", reason="meshopt extra not installed")
    out = tmp_path / "fox.glb"
    res = run("compress", shared_gltf / "Fox.glb", "-o", out, "--meshopt",
              "--meshopt-extension", "khr")
    assert res.code == 0, res.err
    res = run("info", out)
    assert res.code == 0, res.err
    assert res.out.splitlines()[1] == "Extensions: KHR_meshopt_compression (required)"
    data = json.loads(run("info", out, "--format", "json").out)
    assert data["extensions_used"] == data["extensions_required"] == ["KHR_meshopt_compression"]
    plain = run("info", shared_gltf / "Fox.glb", "--format", "json")
    assert json.loads(plain.out)["extensions_used"] == []
    assert "Extensions:" not in run("info", shared_gltf / "Fox.glb").out


def test_info_morph_targets(run, shared_gltf: Path) -> None:
    res = run("info", shared_gltf / "AnimatedMorphCube.glb", "--format", "json")
    data = json.loads(res.out)
    assert data["morph_targets"] == [{"node": 0, "name": "AnimatedMorphCube", "targets": 2}]
    assert data["clips"][0]["channels_by_path"] == {"weights": 1}


def test_info_gltf_with_external_bin(run, shared_gltf: Path) -> None:
    res = run("info", shared_gltf / "InterpolationTest" / "interpolation_test.gltf",
              "--format", "json")
    assert res.code == 0, res.err
    interps = {c["name"]: c["interpolations"] for c in json.loads(res.out)["clips"]}
    assert interps["Step Scale"] == {"STEP": 1}
    assert interps["CubicSpline Rotation"] == {"CUBICSPLINE": 1}


def _assert_one_line_exit_2(res, *needles: str) -> None:
    assert res.code == 2
    assert res.out == ""
    lines = res.err.strip().splitlines()
    assert len(lines) == 1, res.err
    assert lines[0].startswith("animtool: error: ")
    assert "Traceback" not in res.err
    for needle in needles:
        assert needle in lines[0], lines[0]


def test_missing_bin(run, shared_gltf: Path, tmp_path: Path) -> None:
    shutil.copy(shared_gltf / "InterpolationTest" / "interpolation_test.gltf", tmp_path)
    res = run("info", tmp_path / "interpolation_test.gltf")
    _assert_one_line_exit_2(res, "Missing buffer file 'interpolation_test.bin'", "/buffers/0/uri")


def test_not_gltf(run, tmp_path: Path) -> None:
    bad = tmp_path / "notes.glb"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n not a model")
    _assert_one_line_exit_2(run("info", bad), "not a glTF file")


def test_accessor_index_out_of_range(run, shared_gltf: Path, tmp_path: Path) -> None:
    doc = json.loads((shared_gltf / "SimpleSkin.gltf").read_text())
    doc["animations"][0]["samplers"][0]["input"] = 99
    bad = tmp_path / "bad.gltf"
    bad.write_text(json.dumps(doc))
    _assert_one_line_exit_2(run("info", bad), "accessor index", "got 99",
                            "/animations/0/samplers/0/input")


def test_truncated_glb(run, shared_gltf: Path, tmp_path: Path) -> None:
    data = (shared_gltf / "Fox.glb").read_bytes()
    bad = tmp_path / "cut.glb"
    bad.write_bytes(data[: len(data) // 2])
    _assert_one_line_exit_2(run("info", bad), "truncated GLB")


def test_missing_file_and_bad_option(run, tmp_path: Path) -> None:
    _assert_one_line_exit_2(run("info", tmp_path / "nope.glb"), "does not exist")
    (tmp_path / "x.glb").write_bytes(b"")
    _assert_one_line_exit_2(run("info", tmp_path / "x.glb", "--format", "yaml"), "'yaml'")


def test_debug_shows_traceback(run, tmp_path: Path) -> None:
    bad = tmp_path / "bad.gltf"
    bad.write_text("[1, 2]")
    with pytest.raises(Exception, match="not a glTF file"):
        run("--debug", "info", bad)
