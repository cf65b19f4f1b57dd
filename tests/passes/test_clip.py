"""clip pass: exact cuts (including the ends), re-time, resample, rename, delete, reorder.

Measured with core sampling and forward kinematics on the source and the result.
"""

from __future__ import annotations

import numpy as np
import pytest
from passes.cliplib_helpers import GLTF, HUMANOID, joint_positions, load

from animtool.core import clip_edit
from animtool.core.clip import Clip, Track
from animtool.errors import UsageError
from animtool.passes import clip as clip_pass
from animtool.passes.clip import ClipOptions, parse_range, run

INTERP = GLTF / "InterpolationTest" / "interpolation_test.gltf"


@pytest.mark.parametrize("path,name,rng", [
    (HUMANOID, "Walk", "0.13:0.71"),
    (GLTF / "Fox.glb", "Survey", "0.5:2.21"),
    (GLTF / "Wizard.glb", "Idle", "f10:f50"),
])
def test_range_equals_source_on_the_range(path, name, rng):
    asset = load(path)
    out, _ = run(asset, ClipOptions(clip=name, range=rng))
    src, cut = asset.clip(name), out.clip(name)
    start, end = parse_range(rng).seconds(src)
    assert cut.start == pytest.approx(0.0) and cut.end == pytest.approx(end - start)
    for sk in asset.skeletons:
        h = sk.rig_height()
        t = np.unique(np.concatenate([[start, end], np.linspace(start, end, 301),
                                      src.key_times()[(src.key_times() >= start)
                                                      & (src.key_times() <= end)]]))
        a = joint_positions(sk, src, t)
        b = joint_positions(sk, cut, t - start)
        err = np.linalg.norm(a - b, axis=-1).max() / h
        assert err <= 1e-6, err
        # the ends themselves
        ends = np.linalg.norm(joint_positions(sk, src, np.array([start, end]))
                              - joint_positions(sk, cut, np.array([0.0, end - start])),
                              axis=-1).max() / h
        assert ends <= 1e-6


@pytest.mark.parametrize("name", ["CubicSpline Rotation", "CubicSpline Scale", "Step Rotation",
                                  "Linear Rotation", "Step Scale"])
def test_cut_each_interpolation_is_the_same_curve(name):
    asset = load(INTERP)
    src = asset.clip(name)
    start = src.start + 0.37 * src.duration
    end = src.start + 0.81 * src.duration
    cut = clip_edit.cut(src, start, end)
    t = np.linspace(start, end, 997)
    for a, b in zip(src.tracks, cut.tracks, strict=True):
        assert b.interpolation == a.interpolation
        va, vb = a.sample(t), b.sample(t - start)
        if a.path == "rotation":
            d = np.minimum(np.abs(va - vb).max(-1), np.abs(va + vb).max(-1)).max()
        else:
            d = np.abs(va - vb).max()
        assert d <= 1e-8, (a.path, d)


def test_cubic_cut_tangents_hand_case():
    # p(t) = t^3 on [0, 2] as one Hermite interval: p0=0, p1=8, m0=0, m1=12 (per second)
    tr = Track(0, "translation", [0.0, 2.0],
               np.array([[[0, 0, 0], [0, 0, 0], [0, 0, 0]], [[12, 0, 0], [8, 0, 0], [0, 0, 0]]],
                        float), "CUBICSPLINE")
    cut = clip_edit.cut(Clip("c", (tr,)), 0.5, 1.5).tracks[0]
    # new keys: value t^3, tangent 3 t^2, at t = 0.5 and 1.5
    assert np.allclose(cut.values[0, :, 0], [0.75, 0.125, 0.75])
    assert np.allclose(cut.values[-1, :, 0], [6.75, 3.375, 6.75])
    t = np.linspace(0, 1, 11)
    assert np.allclose(cut.sample(t)[:, 0], (t + 0.5) ** 3)


def test_speed_and_fps():
    asset = load(HUMANOID)
    src = asset.clip("Walk")
    out, _ = run(asset, ClipOptions(clip="Walk", speed=2.0))
    fast = out.clip("Walk")
    assert fast.duration == pytest.approx(src.duration / 2)
    sk = asset.skeletons[0]
    t = np.linspace(src.start, src.end, 200)
    err = np.linalg.norm(joint_positions(sk, src, t)
                         - joint_positions(sk, fast, src.start + (t - src.start) / 2), axis=-1)
    assert err.max() <= 1e-9 * sk.rig_height()
    out, _ = run(asset, ClipOptions(clip="Walk", fps=10.0))
    slow = out.clip("Walk")
    assert all(np.allclose(np.diff(tr.times), 0.1, atol=1e-6) for tr in slow.tracks
               if tr.key_count > 2)
    keys = slow.tracks[0].times
    err = np.linalg.norm(joint_positions(sk, src, keys) - joint_positions(sk, slow, keys), axis=-1)
    assert err.max() <= 1e-9 * sk.rig_height()


def test_rename_delete_order_and_subclip():
    asset = load(HUMANOID)
    out, rep = run(asset, ClipOptions(clip="Walk", as_name="Stroll"))
    assert [c.name for c in out.clips] == ["Idle", "Stroll", "Run", "TurnLeft"]
    assert out.clip("Stroll").tracks == asset.clip("Walk").tracks
    out, _ = run(asset, ClipOptions(clip="Run", delete=True))
    assert [c.name for c in out.clips] == ["Idle", "Walk", "TurnLeft"]
    out, _ = run(asset, ClipOptions(order="TurnLeft,Walk"))
    assert [c.name for c in out.clips] == ["TurnLeft", "Walk", "Idle", "Run"]
    out, rep = run(asset, ClipOptions(clip="Walk", range="0.1:0.5", as_name="Step"))
    assert [c.name for c in out.clips][-1] == "Step" and out.clip("Walk") is asset.clip("Walk")
    assert clip_pass.report_lines(rep.as_dict())


@pytest.mark.parametrize("opts,match", [
    ({"clip": "Walk", "range": "0:99"}, "outside clip 'Walk'"),
    ({"clip": "Nope"}, "no clip named 'Nope'"),
    ({"clip": "Walk", "as_name": "Run", "speed": 2.0}, "already has a clip"),
    ({"order": "Walk,Zzz"}, "does not have: Zzz"),
    ({"clip": "Walk", "delete": True, "speed": 2.0}, "cannot be combined"),
    ({}, "nothing to do"),
])
def test_bad_input_one_line(opts, match):
    asset = load(HUMANOID)
    with pytest.raises(UsageError, match=match) as exc:
        run(asset, ClipOptions(**opts))
    assert "\n" not in str(exc.value) and str(exc.value).startswith("clip: ")


@pytest.mark.parametrize("text", ["1:0", "a:b", "f1:2", "-1:2", "1"])
def test_parse_range_rejects(text):
    with pytest.raises(ValueError):
        parse_range(text)


def test_parse_range_frames():
    r = parse_range("f120:f240")
    assert r.frames and (r.start, r.end) == (120, 240)


def test_written_cuts_pass_the_validator(tmp_path):
    import khronos

    import animtool

    if not khronos.validator_available()[0]:
        pytest.skip(khronos.validator_available()[1])
    asset = load(INTERP)
    out = asset
    for c in asset.clips:
        out, _ = run(out, ClipOptions(clip=c.name, range=f"{c.start + 0.1}:{c.end - 0.2}"))
    out, _ = run(out, ClipOptions(clip=asset.clips[0].name, fps=12.0, speed=1.5))
    before, after = tmp_path / "src.gltf", tmp_path / "cut.glb"
    animtool.save(asset, before)
    animtool.save(out, after)
    assert not khronos.new_problems(khronos.validate(before), khronos.validate(after))
