"""``animtool split``, and split -> merge round trips on Fox, Wizard and the sample humanoid.

The round trip is measured with core sampling + forward kinematics (every node's world
position, at every key and on a 120 Hz grid) against the source file's own clips; the sizes
from the source document's buffer views; validity with the Khronos validator.
"""

from __future__ import annotations

from pathlib import Path

import khronos
import numpy as np
import pytest

import animtool
from animtool.passes.merge import MergeOptions
from animtool.passes.merge import run as merge

REPO = Path(__file__).resolve().parents[2]
GLTF = REPO.parent / "shared" / "assets" / "gltf"
CASES = [GLTF / "Fox.glb", GLTF / "Wizard.glb", REPO / "sample_assets" / "humanoid.glb"]


def _need(path: Path) -> Path:
    if not path.is_file():
        pytest.skip(f"asset missing: {path}")
    return path


def _positions(asset, clip, times):
    pose = clip.sample(asset.scene, times)
    return asset.scene.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]


def _mesh_and_image_bytes(doc) -> int:
    """Bytes of the buffer views that only meshes and images use in ``doc``."""
    mesh_acc = set()
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            mesh_acc |= set(prim.get("attributes", {}).values())
            if "indices" in prim:
                mesh_acc.add(prim["indices"])
            for target in prim.get("targets", []):
                mesh_acc |= set(target.values())
    other_acc = set(range(len(doc.get("accessors", [])))) - mesh_acc
    other_views = {doc["accessors"][i].get("bufferView") for i in other_acc}
    views = {doc["accessors"][i].get("bufferView") for i in mesh_acc} - other_views
    views |= {img["bufferView"] for img in doc.get("images", []) if "bufferView" in img}
    return sum(doc["bufferViews"][v]["byteLength"] for v in views if v is not None)


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.name)
def test_split_then_merge_reproduces_every_clip(run, tmp_path, path):
    _need(path)
    out = tmp_path / "parts"
    res = run("split", path, "--out-dir", out, "--per-clip", "--animation-only")
    assert res.code == 0, res.err
    src = animtool.load(path)
    files = sorted(out.glob("*.glb"))
    assert len(files) == len(src.clips)
    parts = tuple(animtool.load(f) for f in files)
    for part in parts:
        assert "meshes" not in part.source.document and "images" not in part.source.document
    base = src.with_clips(())
    merged, _ = merge(base, MergeOptions(clips=parts))
    written = tmp_path / f"merged{path.suffix}"
    animtool.save(merged, written)
    back = animtool.load(written)
    h = max(sk.rig_height() for sk in src.skeletons)
    worst = 0.0
    for clip in src.clips:
        times = np.unique(np.concatenate([clip.key_times(),
                                          np.linspace(clip.start, clip.end, 121)]))
        a = _positions(src, clip, times)
        b = _positions(back, back.clip(clip.name), times)
        worst = max(worst, float(np.linalg.norm(a - b, axis=-1).max()))
    print(f"{path.name}: split -> merge worst joint error {worst / h:.3g} x rig height")
    assert worst <= 1e-6 * h
    assert sorted(c.name for c in back.clips) == sorted(c.name for c in src.clips)


@pytest.mark.parametrize("path", CASES[:2], ids=lambda p: p.name)
def test_animation_only_is_smaller_by_the_mesh_and_image_bytes(run, tmp_path, path):
    _need(path)
    res = run("split", path, "--out-dir", tmp_path, "--animation-only")
    assert res.code == 0, res.err
    out = tmp_path / f"{path.stem}.animations.glb"
    part = animtool.load(out)
    doc = animtool.load(path).source.document
    for key in ("meshes", "images", "materials", "textures"):
        assert key not in part.source.document
    assert all("mesh" not in n for n in part.source.document["nodes"])
    saved = path.stat().st_size - out.stat().st_size
    print(f"{path.name}: {path.stat().st_size} -> {out.stat().st_size} bytes; mesh + image "
          f"bytes {_mesh_and_image_bytes(doc)}")
    assert saved >= _mesh_and_image_bytes(doc)
    assert len(part.clips) == len(doc["animations"])
    if khronos.validator_available()[0]:
        report = khronos.validate(out)
        assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0


def test_per_clip_keeps_the_mesh(run, tmp_path):
    path = _need(CASES[2])
    res = run("split", path, "--out-dir", tmp_path, "--per-clip", "--clip", "Walk")
    assert res.code == 0, res.err
    part = animtool.load(tmp_path / "humanoid.Walk.glb")
    assert [c.name for c in part.clips] == ["Walk"]
    assert "meshes" in part.source.document


@pytest.mark.parametrize("args,match", [
    ((), "--per-clip and/or --animation-only"),
    (("--per-clip", "--clip", "Nope"), "No clip named 'Nope'"),
])
def test_bad_input_one_line_nothing_written(run, tmp_path, args, match):
    path = _need(CASES[2])
    out = tmp_path / "out"
    res = run("split", path, "--out-dir", out, *args)
    assert res.code == 2
    assert match in res.err and len(res.err.strip().splitlines()) == 1
    assert not out.exists()


def test_unreadable_input(run, tmp_path):
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"not a glb")
    res = run("split", bad, "--out-dir", tmp_path / "out", "--per-clip")
    assert res.code == 2 and len(res.err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()
