"""animtool.synth: the humanoid document, its clips, the sample assets, and chain_rig."""

from __future__ import annotations

import importlib.util
import struct
from pathlib import Path

import khronos
import numpy as np
import pytest

import animtool
from animtool import synth
from animtool.core import quat, transform

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "sample_assets"
SAMPLE_FILES = ("humanoid.glb", "humanoid.gltf", "humanoid.bin")
FPS = 30.0  # Hz


def _load_make_samples():
    spec = importlib.util.spec_from_file_location("make_samples", SAMPLES / "make_samples.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def asset() -> animtool.Asset:
    return synth.humanoid_asset()


@pytest.fixture(scope="module")
def skeleton(asset) -> animtool.Skeleton:
    return asset.skeletons[0]


def _world(skeleton, clip, rate=FPS):
    times = animtool.uniform_times(clip.start, clip.end, rate)
    pose = clip.sample(skeleton, times)
    return times, skeleton.world_matrices(pose.translation, pose.rotation, pose.scale)


def _yaw(matrices):
    """Heading about +Y (rad) of world matrices ``(F, 4, 4)``: the angle of their +Z axis."""
    fwd = matrices[:, :3, 2]
    return np.arctan2(fwd[:, 0], fwd[:, 2])


# ---------------------------------------------------------------------------- the document
def test_document_structure():
    doc, binary = synth.humanoid_document()
    names = [n["name"] for n in doc["nodes"]]
    assert names[0] == "Armature"
    assert names[1:24] == list(synth.HUMANOID_BONES)
    assert {"Hips", "Spine", "Spine1", "Spine2", "Neck", "Head", "HeadTop_End", "LeftShoulder",
            "LeftArm", "LeftForeArm", "LeftHand", "RightHand", "LeftUpLeg", "LeftLeg",
            "LeftFoot", "LeftToeBase", "RightToeBase"} <= set(names)
    assert not any(n.startswith("mixamorig") for n in names)
    skin = doc["skins"][0]
    assert len(doc["skins"]) == 1
    assert 0 not in skin["joints"]  # the Armature is not a joint
    assert [names[j] for j in skin["joints"]] == list(synth.HUMANOID_BONES)
    mesh_node = names.index("Body")
    assert set(doc["scenes"][0]["nodes"]) == {0, mesh_node}
    assert all(mesh_node not in n.get("children", []) for n in doc["nodes"])
    assert len(binary) % 4 == 0 and doc["buffers"][0]["byteLength"] == len(binary)
    assert all(v["byteOffset"] % 4 == 0 for v in doc["bufferViews"])


def test_inverse_bind_matrices_invert_rest_world(skeleton):
    binding = skeleton.skins[0]
    rest_world = skeleton.rest_world_matrices()[binding.joints]
    np.testing.assert_allclose(binding.inverse_bind @ rest_world,
                               np.tile(np.eye(4), (len(binding.joints), 1, 1)), atol=1e-6)


def test_mesh_attributes():
    doc, binary = synth.humanoid_document()
    prim = doc["meshes"][0]["primitives"][0]

    def read(index, dtype, width):
        acc = doc["accessors"][index]
        view = doc["bufferViews"][acc["bufferView"]]
        raw = binary[view["byteOffset"]:view["byteOffset"] + view["byteLength"]]
        return np.frombuffer(raw, dtype=dtype).reshape(acc["count"], width), acc

    pos, pos_acc = read(prim["attributes"]["POSITION"], "<f4", 3)
    np.testing.assert_array_equal(pos.min(axis=0), pos_acc["min"])
    np.testing.assert_array_equal(pos.max(axis=0), pos_acc["max"])
    assert pos[:, 1].min() >= 0.0  # on the ground, not below it
    assert 1.6 < pos[:, 1].max() < 1.9  # m
    normals, _ = read(prim["attributes"]["NORMAL"], "<f4", 3)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=-1), 1.0, atol=1e-6)
    weights, _ = read(prim["attributes"]["WEIGHTS_0"], "<f4", 4)
    np.testing.assert_allclose(weights.sum(axis=-1), 1.0, atol=1e-7)
    joints, acc = read(prim["attributes"]["JOINTS_0"], "<u1", 4)
    assert acc["componentType"] == 5121
    assert joints.max() < len(doc["skins"][0]["joints"])
    indices, acc = read(prim["indices"], "<u2", 1)
    assert acc["componentType"] == 5123 and indices.max() < len(pos)


@khronos.requires_validator
def test_document_passes_khronos_validator(tmp_path):
    path = tmp_path / "humanoid_rig.glb"
    path.write_bytes(synth.humanoid_glb())
    report = khronos.validate(path)
    assert not khronos.issue_codes(report), khronos.format_issues(report)
    assert report["info"]["hasSkins"] is True


@khronos.requires_validator
@pytest.mark.parametrize("name", ["humanoid.glb", "humanoid.gltf"])
def test_sample_assets_pass_khronos_validator(name):
    report = khronos.validate(SAMPLES / name)
    assert not khronos.issue_codes(report), khronos.format_issues(report)
    assert report["info"]["animationCount"] == 4


def test_rig_height(skeleton):
    assert 1.6 <= skeleton.rig_height() <= 1.9  # m
    rest = skeleton.rest_world_matrices()[:, :3, 3]
    assert rest[:, 1].min() >= 0.0  # standing on y = 0
    # faces +Z: the toes are ahead of the ankles; its left is +X
    assert rest[skeleton.find("LeftToeBase"), 2] > rest[skeleton.find("LeftFoot"), 2]
    assert rest[skeleton.find("LeftHand"), 0] > 0 > rest[skeleton.find("RightHand"), 0]


# ---------------------------------------------------------------------------- sample assets
def test_committed_samples_match_a_fresh_run(tmp_path):
    written = _load_make_samples().write_samples(tmp_path)
    assert sorted(p.name for p in written) == sorted(SAMPLE_FILES)
    for name in SAMPLE_FILES:
        committed = SAMPLES / name
        assert committed.is_file(), f"{committed} missing: run python sample_assets/make_samples.py"
        assert (tmp_path / name).read_bytes() == committed.read_bytes(), (
            f"{name} differs from a fresh run: regenerate with python sample_assets/make_samples.py"
        )


def test_samples_are_small_and_load():
    for name in SAMPLE_FILES:
        assert (SAMPLES / name).stat().st_size < 500_000  # bytes
    for name in ("humanoid.glb", "humanoid.gltf"):
        loaded = animtool.load(SAMPLES / name)
        assert [c.name for c in loaded.clips] == ["Idle", "Walk", "Run", "TurnLeft"]
        assert loaded.skeletons[0].names[1:] == synth.HUMANOID_BONES


def test_glb_is_well_formed():
    data = (SAMPLES / "humanoid.glb").read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data)
    assert (magic, version, length) == (b"glTF", 2, len(data))


# ---------------------------------------------------------------------------- clips
def test_clip_names_rates_and_tracks(asset, skeleton):
    assert [c.name for c in asset.clips] == ["Idle", "Walk", "Run", "TurnLeft"]
    hips_node = int(skeleton.nodes[skeleton.find("Hips")])
    still = {int(skeleton.nodes[skeleton.find(n)]) for n in ("Armature", "HeadTop_End")}
    for clip in asset.clips:
        assert clip.start == 0.0
        keys = clip.key_times()
        np.testing.assert_allclose(np.diff(keys), 1.0 / FPS, atol=1e-9)
        for tr in clip.tracks:
            assert tr.interpolation == "LINEAR"
            assert tr.path in ("translation", "rotation")
            assert tr.path == "rotation" or tr.node == hips_node
            assert tr.node not in still
        assert clip.track(hips_node, "translation") is not None


def test_clip_durations(asset):
    durations = {c.name: c.duration for c in asset.clips}
    assert durations == pytest.approx({"Idle": 2.0, "Walk": 2.0, "Run": 2.1, "TurnLeft": 1.5})


@pytest.mark.parametrize(("name", "speed"), [("Walk", 1.4), ("Run", 3.5)])
def test_walk_and_run_travel_forward_and_stay_level(asset, skeleton, name, speed):
    times, world = _world(skeleton, asset.clip(name))
    hips = world[:, skeleton.find("Hips"), :3, 3]
    travel = hips[-1] - hips[0]
    assert travel[2] > 1.0  # m along +Z
    assert travel[2] / (times[-1] - times[0]) == pytest.approx(speed, rel=0.05)  # m/s
    assert abs(travel[0]) < 0.05 and abs(travel[1]) < 0.05  # m
    assert np.ptp(hips[:, 0]) < 0.1 and np.ptp(hips[:, 1]) < 0.12  # m: sway and bob only
    rest_y = skeleton.rest_world_matrices()[skeleton.find("Hips"), 1, 3]
    assert np.all(np.abs(hips[:, 1] - rest_y) < 0.15)  # m
    assert np.all(np.abs(_yaw(world[:, skeleton.find("Hips")])) < np.radians(15.0))


def test_run_is_faster_than_walk(asset, skeleton):
    _, walk = _world(skeleton, asset.clip("Walk"))
    _, run = _world(skeleton, asset.clip("Run"))
    hips = skeleton.find("Hips")
    assert run[-1, hips, 2, 3] - run[0, hips, 2, 3] > walk[-1, hips, 2, 3] - walk[0, hips, 2, 3]


@pytest.mark.parametrize("name", ["Walk", "Run", "Idle", "TurnLeft"])
def test_feet_stay_planted_on_the_ground(asset, skeleton, name):
    """A toe joint resting on the ground does not slide (foot-skate), and no foot sinks."""
    _, world = _world(skeleton, asset.clip(name))
    rest_toe_y = skeleton.rest_world_matrices()[skeleton.find("LeftToeBase"), 1, 3]
    for side in ("Left", "Right"):
        toe = world[:, skeleton.find(f"{side}ToeBase"), :3, 3]
        foot = world[:, skeleton.find(f"{side}Foot"), :3, 3]
        assert toe[:, 1].min() > rest_toe_y - 0.005  # m
        assert foot[:, 1].min() > 0.0
        down = (toe[:-1, 1] < rest_toe_y + 0.002) & (toe[1:, 1] < rest_toe_y + 0.002)
        assert down.any()
        slide = np.linalg.norm(np.diff(toe[:, [0, 2]], axis=0), axis=-1)[down] * FPS  # m/s
        assert slide.max() < 0.05


def test_legs_alternate_and_arms_counter_swing(asset, skeleton):
    _, world = _world(skeleton, asset.clip("Walk"))
    pos = world[..., :3, 3]
    hips_z = pos[:, skeleton.find("Hips"), 2]
    left_foot = pos[:, skeleton.find("LeftFoot"), 2] - hips_z
    right_foot = pos[:, skeleton.find("RightFoot"), 2] - hips_z
    left_hand = pos[:, skeleton.find("LeftHand"), 2] - hips_z
    assert np.corrcoef(left_foot, right_foot)[0, 1] < -0.8
    assert np.corrcoef(left_foot, left_hand)[0, 1] < -0.8  # the arm swings against its leg


def test_idle_stays_in_place(asset, skeleton):
    _, world = _world(skeleton, asset.clip("Idle"))
    hips = world[:, skeleton.find("Hips"), :3, 3]
    rest = skeleton.rest_world_matrices()[skeleton.find("Hips"), :3, 3]
    assert np.abs(hips - rest).max() < 0.02  # m
    assert np.abs(_yaw(world[:, skeleton.find("Hips")])).max() < np.radians(5.0)


def test_turn_left_yaws_hips_by_plus_90_degrees(asset, skeleton):
    _, world = _world(skeleton, asset.clip("TurnLeft"))
    hips = world[:, skeleton.find("Hips")]
    yaw = _yaw(hips)
    assert yaw[0] == pytest.approx(0.0, abs=np.radians(2.0))
    assert yaw[-1] == pytest.approx(np.pi / 2, abs=np.radians(3.0))  # +Y: to the left
    # the character now faces +X, its own left
    np.testing.assert_allclose(hips[-1, :3, 2] / np.linalg.norm(hips[-1, :3, 2]), [1, 0, 0],
                               atol=0.06)
    pos = hips[:, :3, 3]
    assert np.abs(pos[:, [0, 2]]).max() < 0.05  # m: turns on the spot
    # both feet end turned with it
    for side in ("Left", "Right"):
        assert _yaw(world[-1:, skeleton.find(f"{side}Foot")])[0] == pytest.approx(
            np.pi / 2, abs=np.radians(3.0))


def test_head_chain_moves_only_subtly(asset, skeleton):
    for clip in asset.clips:
        pose = clip.sample(skeleton, clip.key_times())
        for name in ("Neck", "Head"):
            local = pose.rotation[:, skeleton.find(name)]
            assert np.degrees(quat.angle(local)).max() < 5.0, (clip.name, name)


def test_clip_parameters(skeleton):
    walk = synth.walk_clip(skeleton, speed=1.0, cycle=1.2, cycles=3, fps=25.0, name="Slow")
    assert walk.name == "Slow"
    assert walk.duration == pytest.approx(3.6)
    assert len(walk.key_times()) == round(3.6 * 25) + 1
    _, world = _world(skeleton, walk, 25.0)
    hips = skeleton.find("Hips")
    assert world[-1, hips, 2, 3] - world[0, hips, 2, 3] == pytest.approx(3.6, rel=0.02)
    turn = synth.turn_left_clip(skeleton, duration=2.0, angle=-np.pi / 4)
    _, world = _world(skeleton, turn)
    assert _yaw(world[-1:, hips])[0] == pytest.approx(-np.pi / 4, abs=np.radians(3.0))
    assert synth.idle_clip(skeleton, duration=3.0).duration == pytest.approx(3.0)


def test_clip_factories_default_to_the_humanoid():
    clip = synth.run_clip(cycles=1)
    assert clip.name == "Run" and clip.duration == pytest.approx(0.7)


def test_bad_parameters_are_rejected(skeleton):
    with pytest.raises(ValueError, match=r"walk_clip: expected positive finite values, got speed="):
        synth.walk_clip(skeleton, speed=0.0)
    with pytest.raises(ValueError, match="idle_clip"):
        synth.idle_clip(skeleton, duration=float("nan"))
    chain, _ = synth.chain_rig(5, 3)
    with pytest.raises(ValueError, match="missing Hips"):
        synth.walk_clip(chain)


def test_clips_are_deterministic(skeleton):
    a = synth.walk_clip(skeleton)
    b = synth.walk_clip(skeleton)
    for ta, tb in zip(a.tracks, b.tracks, strict=True):
        assert (ta.node, ta.path) == (tb.node, tb.path)
        np.testing.assert_array_equal(ta.values, tb.values)


# ---------------------------------------------------------------------------- chain_rig
def test_chain_rig_shapes_and_order():
    skel, clip = synth.chain_rig(100, 10_000)
    assert skel.bone_count == 100
    parents = skel.parents
    assert parents[0] == -1 and np.all(parents[1:] >= 0)
    assert np.all(parents < np.arange(100))
    np.testing.assert_array_equal(skel.nodes, np.arange(100))
    assert skel.depth > 3 and len(skel.roots) == 1
    assert any(len(skel.children(i)) > 1 for i in range(100))  # it branches
    for i in range(100):  # depth-first: every subtree is a contiguous slice
        sub = skel.subtree(i)
        inside = np.zeros(100, dtype=bool)
        inside[sub] = True
        for j in range(100):
            k = j
            while k >= 0 and k != i:
                k = parents[k]
            assert (k == i) == inside[j]
    offsets = np.linalg.norm(skel.rest_translation[1:], axis=-1)
    np.testing.assert_allclose(offsets, 0.1)  # m
    rotation_nodes = sorted(t.node for t in clip.tracks if t.path == "rotation")
    assert rotation_nodes == list(range(100))
    assert [t.node for t in clip.tracks if t.path == "translation"] == [0]
    for tr in clip.tracks:
        assert tr.times.shape == (10_000,)
        assert tr.values.shape == (10_000, 4 if tr.path == "rotation" else 3)
    np.testing.assert_allclose(clip.duration, 9_999 / 30.0)
    pose = clip.sample(skel, clip.key_times()[:50])
    assert pose.rotation.shape == (50, 100, 4)
    np.testing.assert_allclose(quat.norm(pose.rotation), 1.0, atol=1e-12)
    world = skel.world_matrices(pose.translation, pose.rotation, pose.scale)
    assert world.shape == (50, 100, 4, 4)
    ref = transform.forward_kinematics(
        parents, transform.trs_to_matrix(pose.translation, pose.rotation, pose.scale))
    np.testing.assert_allclose(world, ref, atol=1e-12)


def test_chain_rig_is_deterministic_and_smooth():
    s1, c1 = synth.chain_rig(30, 200, seed=7)
    s2, c2 = synth.chain_rig(30, 200, seed=7)
    _, c3 = synth.chain_rig(30, 200, seed=8)
    np.testing.assert_array_equal(s1.parents, s2.parents)
    np.testing.assert_array_equal(s1.rest_translation, s2.rest_translation)
    for a, b in zip(c1.tracks, c2.tracks, strict=True):
        np.testing.assert_array_equal(a.values, b.values)
    assert not all(np.array_equal(a.values, b.values) for a, b in zip(c1.tracks, c3.tracks,
                                                                        strict=False))
    for tr in c1.tracks:
        if tr.path == "rotation":
            step = quat.angle(tr.values[1:], tr.values[:-1])
            # rad per frame at 30 Hz: two sinusoids of <= 0.5 rad at <= 2 Hz move at most
            # 2 * 0.5 * 2 pi * 2 / 30 = 0.42 rad a frame
            assert step.max() < 0.42


@pytest.mark.parametrize(("bones", "frames"), [(1, 1), (2, 5), (7, 2)])
def test_chain_rig_small(bones, frames):
    skel, clip = synth.chain_rig(bones, frames, fps=60.0)
    assert skel.bone_count == bones
    assert all(tr.key_count == frames for tr in clip.tracks)


def test_chain_rig_rejects_bad_sizes():
    with pytest.raises(ValueError, match="bones >= 1"):
        synth.chain_rig(0, 10)
    with pytest.raises(ValueError, match="frames >= 1"):
        synth.chain_rig(3, 0)
