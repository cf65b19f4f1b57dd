"""animtool.diff: clip errors of one asset against another, with the compress metric."""

from __future__ import annotations

import numpy as np
import pytest
from pictures import HAS_MATPLOTLIB

from animtool.core.clip import Track
from animtool.diff import bone_group, default_shell, diff, group_curves, remap_clip
from animtool.passes import compress
from animtool.synth import humanoid_asset
from animtool.units import Length


@pytest.fixture(scope="module")
def asset():
    return humanoid_asset()


def _perturbed(asset, clip_name: str, bone: str, offset: float):
    """``asset`` with ``bone``'s translation in ``clip_name`` moved by ``offset`` on x over the
    middle key (one key, so the error peaks at that key's time)."""
    clip = asset.clip(clip_name)
    node = int(asset.scene.nodes[asset.scene.find(bone)])
    tr = clip.track(node, "translation")
    if tr is None:
        bone_index = asset.scene.find(bone)
        rest = asset.scene.rest_translation[bone_index]
        times = clip.key_times()
        tr = Track(node, "translation", times, np.repeat(rest[None], len(times), axis=0))
    values = np.array(tr.values)
    k = len(tr.times) // 2
    values[k, 0] += offset
    new = Track(node, "translation", tr.times, values, tr.interpolation)
    tracks = [t for t in clip.tracks if not (t.node == node and t.path == "translation")]
    return asset.replace_clip(clip_name, clip.with_tracks([*tracks, new])), float(tr.times[k])


def test_identical_assets_have_zero_error(asset) -> None:
    report = diff(asset, asset, max_error=Length(1e-9))
    assert [c.name for c in report.clips] == [c.name for c in asset.clips]
    assert report.max == 0.0 and report.failed == []
    for c in report.clips:
        assert c.bone is None and c.p99 == 0.0 and all(b.max == 0.0 for b in c.bones)
    assert report.only_in_a == report.only_in_b == []
    assert report.shell == pytest.approx(default_shell(asset))


def test_compressed_matches_the_compress_report(asset) -> None:
    compressed, rep = compress.run(asset)
    report = diff(asset, compressed, max_error=rep.max_error)
    assert report.failed == []
    assert report.shell == pytest.approx(rep.shell)
    for c, r in zip(report.clips, rep.clips, strict=True):
        assert c.max == pytest.approx(r.max_error, rel=0.01)
        assert c.p99 == pytest.approx(r.p99_error, rel=0.01)
        assert 0 < c.max <= rep.max_error
        assert c.bones[0].max == c.max and c.bones[0].name == c.bone
        assert all(b.p99 <= b.max for b in c.bones)


def test_perturbed_clip_reports_bone_and_time(asset) -> None:
    other, when = _perturbed(asset, "Walk", "LeftForeArm", 0.05)
    report = diff(asset, other, max_error=Length(0.001))
    walk = next(c for c in report.clips if c.name == "Walk")
    assert walk.over and [c.name for c in report.failed] == ["Walk"]
    assert walk.time == pytest.approx(when)
    # the forearm moves, and with it its children; the worst is one of them
    assert walk.bone in ("LeftForeArm", "LeftHand")
    assert walk.max >= 0.05 * 0.99
    assert all(c.max == 0 for c in report.clips if c.name != "Walk")
    curves = group_curves(walk)
    assert curves["left arm"].max() == pytest.approx(walk.max)
    assert curves["right leg"].max() == 0.0


def test_relative_bound_resolves_against_rig_height(asset) -> None:
    other, _ = _perturbed(asset, "Run", "Head", 0.01)
    height = compress.rig_height(asset)
    assert diff(asset, other, max_error=Length(0.1, relative=True)).failed == []
    report = diff(asset, other, max_error=Length(0.001, relative=True))
    assert report.max_error == pytest.approx(0.001 * height)
    assert [c.name for c in report.failed] == ["Run"]


def test_missing_clips_on_either_side(asset) -> None:
    fewer = asset.remove_clip("Run")
    report = diff(asset, fewer)
    assert report.only_in_a == ["Run"] and report.only_in_b == []
    assert "Run" not in [c.name for c in report.clips]
    report = diff(fewer, asset)
    assert report.only_in_b == ["Run"] and report.only_in_a == []
    data = report.as_dict()
    assert data["only_in_b"] == ["Run"] and data["max"] == 0.0


def test_remap_by_node_name(asset) -> None:
    clip = asset.clip("Walk")
    names = asset.node_names
    # the candidate's nodes in reverse order, plus an unknown name
    reversed_names = tuple(reversed(names))
    moved = clip.with_tracks([Track(len(names) - 1 - t.node, t.path, t.times, t.values,
                                    t.interpolation) for t in clip.tracks])
    back, missing = remap_clip(moved, reversed_names, names)
    assert missing == []
    assert {(t.node, t.path) for t in back.tracks} == {(t.node, t.path) for t in clip.tracks}
    renamed = tuple("Extra" if n == "Head" else n for n in names)
    _, missing = remap_clip(clip, renamed, names)
    head = asset.node_names.index("Head")
    assert missing == (["Extra"] if clip.track(head, "rotation") is not None
                       or clip.track(head, "translation") is not None else [])


@pytest.mark.parametrize(("name", "group"), [
    ("LeftHand", "left arm"), ("RightForeArm", "right arm"), ("LeftToeBase", "left leg"),
    ("RightUpLeg", "right leg"), ("mixamorig:Spine1", "spine/head"), ("Armature", "spine/head"),
    ("hand_r", "right arm"), ("foot.L", "left leg"),
])
def test_bone_groups(name: str, group: str) -> None:
    assert bone_group(name) == group


@pytest.mark.skipif(not HAS_MATPLOTLIB, reason="matplotlib not installed (animtool[plot])")
@pytest.mark.parametrize("name, clip, bone", [("Fox.glb", "Walk", "b_LeftForeArm_010"),
                                              ("CesiumMan.glb", None,
                                               "Skeleton_arm_joint_L__3_")])
def test_diff_picture_shared_asset(capsys, tmp_path, name: str, clip: str | None,
                                   bone: str) -> None:
    from pictures import pixels, png_size, run_cli, shared_gltf

    from animtool.io import save
    from animtool.io.anyformat import load_any

    path = shared_gltf(name)
    a = load_any(path)
    clip = clip or a.clips[0].name
    height = a.skeletons[0].rig_height()
    b, when = _perturbed(a, clip, bone, 0.05 * height)
    moved = tmp_path / "moved.glb"
    save(b, moved)
    out = tmp_path / "diff.png"
    code, stdout, err = run_cli(capsys, "diff", path, moved, "-o", out, "--max-error", "1%")
    assert code == 1 and "over --max-error" in err, err  # the gate fails, the picture is drawn
    assert f"at {when:.4g}s" in stdout and bone in stdout  # when and where it peaks
    png = out.read_bytes()
    w, h = png_size(png)
    assert w == 1000 and h == 260 * len(a.clips)  # one 2.6 in row per clip at 100 dpi
    img = pixels(png)[..., :3]
    assert img.std() > 0.05
    # the --max-error bound is drawn as a red dashed line
    assert ((img[..., 0] > 0.8) & (img[..., 1] < 0.3) & (img[..., 2] < 0.3)).sum() > 100
    code, _, err = run_cli(capsys, "diff", path, moved, "-o", tmp_path / "no" / "d.png")
    assert code == 2 and "does not exist" in err and len(err.strip().splitlines()) == 1
