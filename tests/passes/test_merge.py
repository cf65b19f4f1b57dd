"""merge pass on the KayKit packs (one rig, clips in other files), a rest-pose mismatch built
from a real asset, bone-map overrides and bad input.

Measured independently: skinned vertices with ``core.skinning`` from core sampling + forward
kinematics of the merged clip on the base rig, against the same vertices driven by the source
clip played on its own file's rig (joint world matrices matched by name); world rotation
changes from rest per bone for the rest-pose case; the Khronos validator on the written file.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import khronos
import numpy as np
import pytest
from passes.cliplib_helpers import HUMANOID, MULTI, load, world

import animtool
from animtool.core import quat
from animtool.core.skinning import joint_matrices, linear_blend_skinning
from animtool.errors import UsageError
from animtool.io.meshes import read_meshes
from animtool.passes import merge as merge_pass
from animtool.passes.merge import MergeOptions, run

ANIMS = ("Med_General.glb", "Med_MovementBasic.glb")


def _clip_files():
    return tuple(load(MULTI / "kaykit_animations" / n).with_origin(n) for n in ANIMS)


def _vertex_error(base, merged_clip, src, src_clip, only_matched=False):
    """Largest distance between the base's skinned vertices under ``merged_clip`` (on the base
    rig) and under ``src_clip`` played on ``src``'s rig (joints taken by name)."""
    times = np.unique(np.concatenate([src_clip.key_times(),
                                      np.linspace(src_clip.start, src_clip.end, 31)]))
    w_base = world(base.scene, merged_clip, times)
    w_src = world(src.scene, src_clip, times)
    worst = 0.0
    for part in read_meshes(base):
        if part.skin is None:
            continue
        skin = next(s for sk in base.skeletons for s in sk.skins if s.index == part.skin)
        sk = next(sk for sk in base.skeletons if skin in sk.skins)
        nodes = sk.nodes[skin.joints]
        names = [base.node_names[n] for n in nodes]
        a_world = w_base[:, [base.scene.bone_of_node(n) for n in nodes]]
        have = [src.scene.get(n) is not None for n in names]
        b_world = a_world.copy()
        for k, n in enumerate(names):
            if have[k]:
                b_world[:, k] = w_src[:, src.scene.find(n)]
        keep = np.ones(len(part.positions), bool)
        if only_matched:
            usable = np.asarray(have)[part.joints] | (part.weights == 0)
            keep = usable.all(axis=1)
        elif not all(have):
            raise AssertionError(f"base joints missing from the source: "
                                 f"{[n for n, h in zip(names, have, strict=True) if not h]}")
        va = linear_blend_skinning(part.positions[keep], part.joints[keep], part.weights[keep],
                                   joint_matrices(a_world, skin.inverse_bind))
        vb = linear_blend_skinning(part.positions[keep], part.joints[keep], part.weights[keep],
                                   joint_matrices(b_world, skin.inverse_bind))
        if keep.any():
            worst = max(worst, float(np.linalg.norm(va - vb, axis=-1).max()))
    return worst


@pytest.fixture(scope="module")
def manny_merged(tmp_path_factory):
    base = load(MULTI / "kaykit_animations" / "manny_med_mod.gltf")
    files = _clip_files()
    out, rep = run(base, MergeOptions(clips=files, prefix="file"))
    path = tmp_path_factory.mktemp("merge") / "manny_all.glb"
    animtool.save(out, path)
    return base, files, out, rep, path


def test_manny_every_clip_poses_every_vertex(manny_merged):
    base, files, _out, rep, path = manny_merged
    loaded = animtool.load(path)
    h = base.skeletons[0].rig_height()
    assert len(loaded.clips) == sum(len(f.clips) for f in files)
    worst = 0.0
    for f in files:
        for clip in f.clips:
            name = f"{f.source_stem}|{clip.name}"
            worst = max(worst, _vertex_error(loaded, loaded.clip(name), f, clip))
    print(f"manny: worst skinned-vertex error {worst / h:.3g} x rig height")
    assert worst <= 1e-6 * h
    assert all(c["mode"] == "remapped" for fr in rep.as_dict()["files"] for c in fr["clips"])


@khronos.requires_validator
def test_manny_merged_passes_the_validator(manny_merged, tmp_path):
    base, _, _, _, path = manny_merged
    source = tmp_path / "manny.glb"
    animtool.save(base, source)  # the base as this writer writes it, for "no new issues"
    new = khronos.new_problems(khronos.validate(source), khronos.validate(path))
    assert not new, new


def test_identical_accessors_are_shared(manny_merged):
    _, _, _, _, path = manny_merged
    loaded = animtool.load(path)
    doc, data = loaded.source.document, loaded.source.buffers[0]
    used = sorted({s[k] for a in doc["animations"] for s in a["samplers"]
                   for k in ("input", "output")})
    size = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}
    blobs = set()
    for i in used:
        acc = doc["accessors"][i]
        view = doc["bufferViews"][acc["bufferView"]]
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        width = {5126: 4, 5122: 2, 5123: 2, 5120: 1, 5121: 1}[acc["componentType"]]
        blob = (acc["type"], acc["componentType"],
                bytes(data[start:start + acc["count"] * size[acc["type"]] * width]))
        assert blob not in blobs, f"accessor {i} duplicates another"
        blobs.add(blob)
    for a in doc["animations"]:
        keys = [(s["input"], s["interpolation"], s["output"]) for s in a["samplers"]]
        assert len(keys) == len(set(keys))


def test_knight_rest_differs_vertices_and_rotations(tmp_path):
    base = load(MULTI / "kaykit_adventurers" / "Knight.glb")
    files = _clip_files()
    out, _rep = run(base, MergeOptions(clips=files, prefix="file"))
    path = tmp_path / "knight_all.glb"
    animtool.save(out, path)
    loaded = animtool.load(path)
    h = base.skeletons[0].rig_height()
    worst = 0.0
    for f in files:
        for clip in f.clips[:6]:
            merged = loaded.clip(f"{f.source_stem}|{clip.name}")
            worst = max(worst, _vertex_error(loaded, merged, f, clip, only_matched=True))
    print(f"knight: worst skinned-vertex error (matched joints) {worst / h:.3g} x rig height")
    assert worst <= 1e-6 * h
    assert len(loaded.clips) == 76 + sum(len(f.clips) for f in files)
    if khronos.validator_available()[0]:
        source = tmp_path / "knight.glb"
        animtool.save(base, source)
        assert not khronos.new_problems(khronos.validate(source), khronos.validate(path))


def _bind_changes(asset, skel, clip, names, times):
    """World rotation change from the bind pose (inverse bind matrices) of joints ``names``."""
    w = world(skel, clip, times)
    skin = asset.skeletons[0].skins[0]
    joints = asset.skeletons[0]
    bind = {joints.names[j]: np.linalg.inv(m) for j, m in zip(skin.joints, skin.inverse_bind,
                                                              strict=True)}
    out = {}
    for n in names:
        m = w[:, skel.find(n), :3, :3]
        q = quat.from_matrix(m / np.cbrt(np.linalg.det(m))[:, None, None])
        r = quat.from_matrix(bind[n][:3, :3] / np.cbrt(np.linalg.det(bind[n][:3, :3])))
        out[n] = quat.mul(q, quat.conj(r))
    return out


def _rebound(src, turn, longer):
    """``src`` with another rest and bind pose: local rest rotations turned, a bone longer,
    inverse bind matrices recomputed from the new rest (the mesh bound in the new pose)."""
    sk, scene = src.skeletons[0], src.scene

    def moved(s):
        rot, trans = s.rest_rotation.copy(), s.rest_translation.copy()
        for n, (axis, ang) in turn.items():
            b = s.find(n)
            rot[b] = quat.mul(rot[b], quat.from_axis_angle(np.array(axis, float), ang))
        trans[s.find(longer)] *= 1.3
        return dataclasses.replace(s, rest_rotation=rot, rest_translation=trans)

    new_sk = moved(sk)
    rest = new_sk.rest_world_matrices()
    skins = tuple(dataclasses.replace(k, inverse_bind=np.linalg.inv(rest[k.joints]))
                  for k in sk.skins)
    new_sk = dataclasses.replace(new_sk, skins=skins)
    return dataclasses.replace(src, skeletons=(new_sk,), scene=moved(scene), clips=(),
                               source_clips=())


def test_rest_pose_mismatch_keeps_world_rotation_changes():
    """The humanoid with another bind pose (arms lowered, spine bent, hips turned, a longer
    thigh) as the base; the original file's clips merged onto it."""
    src = load(HUMANOID)
    turn = {"LeftArm": ([0, 0, 1], 0.9), "RightArm": ([0, 0, 1], -0.9),
            "Spine1": ([1, 0, 0], 0.3), "LeftUpLeg": ([0, 1, 0], 0.2), "Hips": ([0, 1, 0], 0.4)}
    base = _rebound(src, turn, "LeftLeg")
    out, rep = run(base, MergeOptions(clips=(src,)))
    assert all(c["mode"] == "reexpressed" for fr in rep.as_dict()["files"] for c in fr["clips"])
    joints = src.skeletons[0]
    names = [joints.names[j] for j in joints.skins[0].joints]
    worst = 0.0
    for clip in src.clips:
        t = np.unique(np.concatenate([clip.key_times(), np.linspace(clip.start, clip.end, 50)]))
        a = _bind_changes(src, src.scene, clip, names, t)
        b = _bind_changes(base, base.scene, out.clip(clip.name), names, t)
        for n in names:
            worst = max(worst, float(quat.angle(a[n], b[n]).max()))
        # bone lengths stay the base's
        wb = world(base.scene, out.clip(clip.name), t)
        sc = base.scene
        thigh = np.linalg.norm(wb[:, sc.find("LeftLeg"), :3, 3]
                               - wb[:, sc.find("LeftUpLeg"), :3, 3], axis=-1)
        assert np.allclose(thigh, np.linalg.norm(sc.rest_translation[sc.find("LeftLeg")]),
                           rtol=1e-9)
    print(f"rest mismatch: worst world rotation change difference {worst:.3g} rad")
    assert worst <= 1e-4


def test_map_override_and_prefix_names():
    src = load(HUMANOID)
    sc = src.scene
    clip_bones = {sc.bone_of_node(t.node) for c in src.clips for t in c.tracks}
    leaves = [i for i in range(sc.bone_count) if not len(sc.children(i)) and i in clip_bones]
    renamed = [f"tip{i}" if i in leaves else "mixamorig:" + n for i, n in enumerate(sc.names)]
    other = dataclasses.replace(src, scene=dataclasses.replace(sc, names=tuple(renamed)))
    other = other.with_origin("walks/mocap.glb")
    base = dataclasses.replace(src, clips=(), source_clips=())
    with pytest.raises(UsageError, match="min-match"):
        run(base, MergeOptions(clips=(other,)))  # the renamed tips are not matched
    out, rep = run(base, MergeOptions(clips=(other,), min_match="50%", prefix="file"))
    assert rep.files[0].match.unmatched_source == tuple(f"tip{i}" for i in leaves)
    bone_map = {f"tip{i}": sc.names[i] for i in leaves}
    out, rep = run(base, MergeOptions(clips=(other,), bone_map=bone_map, prefix="file"))
    assert [c.name for c in out.clips] == [f"mocap|{c.name}" for c in src.clips]
    # lossless: the very key arrays, moved to the same nodes
    for c in out.clips:
        orig = src.clip(c.name.split("|")[1])
        assert len(c.tracks) == len(orig.tracks)
        for tr in c.tracks:
            o = orig.track(tr.node, tr.path)
            assert np.array_equal(tr.values, o.values) and np.array_equal(tr.times, o.times)
            assert tr.interpolation == o.interpolation
    assert merge_pass.report_lines(rep.as_dict())


def test_conflicts():
    src = load(HUMANOID)
    out, _rep = run(src, MergeOptions(clips=(src,)))
    assert [c.name for c in out.clips][4:] == ["Idle_2", "Walk_2", "Run_2", "TurnLeft_2"]
    out, _ = run(src, MergeOptions(clips=(src,), on_conflict="replace"))
    assert len(out.clips) == 4
    with pytest.raises(UsageError, match="already taken"):
        run(src, MergeOptions(clips=(src,), on_conflict="error"))


def test_bad_input_one_line():
    src = load(HUMANOID)
    names = tuple(f"zz{i}" for i in range(len(src.scene.names)))
    scene = dataclasses.replace(src.scene, names=names)
    stranger = dataclasses.replace(src, scene=scene, skeletons=())
    stranger = dataclasses.replace(stranger, scene=dataclasses.replace(
        scene, parents=np.full(len(scene.names), -1)))
    for opts, err, match in [
        (MergeOptions(clips=(stranger,)), UsageError, "no bone matches"),
        (MergeOptions(), UsageError, "no clip files"),
        (MergeOptions(clips=(src,), min_match=1.5), UsageError, "min-match"),
        (MergeOptions(clips=(src,), bone_map="Hips=Nowhere"), UsageError, "Nowhere"),
    ]:
        with pytest.raises(err, match=match) as exc:
            run(src, opts)
        assert "\n" not in str(exc.value) and str(exc.value).startswith("merge: ")


def test_threejs_plays_the_merged_file(manny_merged, tmp_path):
    """three.js (GLTFLoader + AnimationMixer) plays merged clips as the source files do."""
    import json
    import os
    import shutil
    import subprocess

    from passes.cliplib_helpers import SHARED

    peers = Path(os.environ.get("PEERS_PREFIX") or "/opt/peers")
    script = SHARED.parent / "tools" / "peers" / "threejs_sample.mjs"
    node = shutil.which("node")
    if node is None or not (peers / "node_modules" / "three").is_dir() or not script.is_file():
        pytest.skip("three.js peer not installed")
    base, files, _, _, path = manny_merged
    merged = animtool.load(path)
    picks = [0, 7, 15, 20]  # clips of both files
    out = tmp_path / "three.json"
    args = [node, str(script), str(path), "--all-nodes", "--n", "6", "--out", str(out)]
    for i in picks:
        args += ["--clip-index", str(i)]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300, check=False,
                          env={**os.environ, "PEERS_PREFIX": str(peers)})
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    h = base.skeletons[0].rig_height()
    by_stem = {f.source_stem: f for f in files}
    worst = 0.0
    for entry in result["clips"]:
        clip = merged.clips[entry["index"]]
        stem, name = clip.name.split("|", 1)
        src = by_stem[stem]
        times = np.asarray(entry["times"], dtype=np.float64)
        w = world(src.scene, src.clip(name), times)
        for k, n in enumerate(result["nodes"]):
            bone = src.scene.get(merged.node_names[n["node"]])
            if bone is None:
                continue
            got = np.asarray([entry["positions"][f][k] for f in range(len(times))])
            worst = max(worst, float(np.abs(got - w[:, bone, :3, 3]).max()))
    print(f"three.js: worst joint distance {worst / h:.3g} x rig height")
    assert worst <= 1e-4 * h  # three.js works in float32


@pytest.mark.parametrize("keep", [False, True])
def test_hips_travel_scaled_by_leg_length_ratio(keep):
    src = load(HUMANOID)
    base = _rebound(src, {}, "LeftLeg")  # the left thigh 1.3 x longer: longer legs
    out, _ = run(base, MergeOptions(clips=(src,), no_scale_travel=keep))

    def leg(asset):
        pos = asset.scene.rest_world_matrices()[:, :3, 3]
        hips = asset.scene.find("Hips")
        return pos[hips, 1] - pos[asset.scene.subtree(hips), 1].min()

    ratio = 1.0 if keep else leg(base) / leg(src)
    assert keep or ratio > 1.01
    walk = src.clip("Walk")
    ends = np.array([walk.start, walk.end])
    hips = src.scene.find("Hips")
    a = world(src.scene, walk, ends)[:, hips, :3, 3]
    b = world(base.scene, out.clip("Walk"), ends)[:, hips, :3, 3]
    travel_a, travel_b = (a[1] - a[0])[[0, 2]], (b[1] - b[0])[[0, 2]]
    assert np.allclose(travel_b, ratio * travel_a, rtol=1e-9, atol=1e-12)
