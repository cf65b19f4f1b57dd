"""The normalize pass, through its Python API, measured independently (``core/rig_measure``:
joint worlds from Clip.sample + Skeleton.world_matrices, skinned vertices from the mesh data
and inverse binds read from the written files) and by the Khronos validator.

Needs the registry line (arch-pipeline) before the CLI tests can run: ``animtool normalize``.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import khronos
import numpy as np
import pytest
import threejs
from core.rig_measure import compare, document_of

from animtool.core import quat
from animtool.core.clip import Clip, Track
from animtool.core.rig_bake import apply_similarity, wrapper_nodes
from animtool.errors import OutputError, PassError, UsageError
from animtool.io import container, load_bytes, save, to_bytes
from animtool.io.gltf import load
from animtool.options import declared_options
from animtool.passes import foot_lock, root_motion
from animtool.passes import normalize as nz
from animtool.units import Length

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "assets"
RIGS = sorted([*SHARED.glob("gltf/**/*.gl*"), *SHARED.glob("multi/*/*.gl*"),
               *SHARED.glob("rigs/*/*.glb")])
KAYKIT = SHARED / "multi" / "kaykit_animations" / "Med_General.glb"
TOL = 1e-6


def _height(asset) -> float:
    return max((sk.rig_height() for sk in asset.skeletons), default=1.0) or 1.0


def _joint_positions(asset) -> np.ndarray:
    """Rest joint world positions by plain matrix products over the node tree (no FK code)."""
    scene = asset.scene
    world = {}
    for b, n in enumerate(scene.nodes.tolist()):
        local = np.eye(4)
        local[:3, :3] = quat.to_matrix(scene.rest_rotation[b]) * scene.rest_scale[b]
        local[:3, 3] = scene.rest_translation[b]
        p = int(scene.parents[b])
        world[n] = local if p < 0 else world[int(scene.nodes[p])] @ local
    joints = {int(sk.nodes[j]) for sk in asset.skeletons for s in sk.skins for j in s.joints}
    return np.array([world[n][:3, 3] for n in sorted(joints)])


def _check_unmoved(asset, out, g=None, names=None) -> None:
    src, dst = to_bytes(asset), to_bytes(out)
    err = compare(asset, src, load_bytes(dst), dst, g=g, clip_names=names)
    h = _height(asset)
    assert err.position <= TOL * h, err
    assert err.rotation <= TOL, err
    assert err.vertex <= TOL * h, err


def test_options_are_declared_once() -> None:
    specs = {s.key: s for s in declared_options(nz.NormalizeOptions)}
    assert list(specs) == ["apply_transforms", "up", "units", "height", "strip_prefix",
                           "dedupe_clips", "drop_constant", "keep_rest_tracks"]
    assert specs["apply_transforms"].kind == "bool" and specs["apply_transforms"].default is True
    assert specs["up"].choices == ("y", "z") and specs["units"].choices == ("m", "cm", "mm", "in")
    assert specs["height"].kind == "length"


@pytest.mark.parametrize("path", RIGS, ids=[p.name for p in RIGS])
def test_default_moves_nothing_and_clears_the_wrappers(path: Path) -> None:
    asset = load(path)
    out, report = nz.run(asset, nz.NormalizeOptions())
    _check_unmoved(asset, out)
    kept = {k.node for k in report.kept}
    assert kept == set()
    result = load_bytes(to_bytes(out))
    for n in wrapper_nodes(result):
        b = result.scene.bone_of_node(n)
        assert not np.any(result.scene.rest_translation[b])
        assert np.array_equal(result.scene.rest_rotation[b], [0, 0, 0, 1])
        assert np.array_equal(result.scene.rest_scale[b], [1, 1, 1])
        for c in result.clips:  # a baked wrapper's tracks hold the identity
            for tr in c.tracks:
                if tr.node == n and tr.path == "rotation":
                    assert np.abs(tr.key_values - [0, 0, 0, 1]).max() == 0


@pytest.mark.parametrize("name", ["gltf/CesiumMan.glb", "gltf/rigged_simple.gltf",
                                  "multi/kaykit_animations/Med_General.glb",
                                  "multi/kaykit_adventurers/Knight.glb"])
def test_output_passes_the_validator(name: str, tmp_path: Path) -> None:
    ok, why = khronos.validator_available()
    if not ok:
        pytest.skip(why)
    asset = load(SHARED / name)
    out, _ = nz.run(asset, nz.NormalizeOptions(units="cm", strip_prefix="auto",
                                               drop_constant=True))
    src, dst = tmp_path / "in.glb", tmp_path / "out.glb"
    save(asset, src)
    save(out, dst)
    assert khronos.new_problems(khronos.validate(src), khronos.validate(dst)) == []


def test_kaykit_turns_cancel_and_names_are_stripped() -> None:
    asset = load(KAYKIT)
    out, report = nz.run(asset, nz.NormalizeOptions(strip_prefix="auto"))
    names = {c.name: c.name.split("|", 1)[1] for c in asset.clips}
    _check_unmoved(asset, out, names=names)
    result = load_bytes(to_bytes(out))
    sk = result.skeletons[0]
    assert float(quat.angle(sk.rest_rotation[sk.find("root")])) <= 1e-6
    assert [c.name for c in result.clips] == list(names.values())
    assert [b.name for b in report.baked] == ["Rig_Medium"]


def test_a_moving_wrapper_is_kept_and_reported() -> None:
    asset = load(SHARED / "gltf" / "CesiumMan.glb")
    clip = asset.clips[0]
    turn = np.stack([quat.from_axis_angle([0.0, 1.0, 0.0], a) for a in (0.0, 0.5, 1.0)])
    spin = Track(0, "rotation", [0.0, 0.5, 1.0], quat.mul(asset.scene.rest_rotation[0], turn))
    moving = asset.replace_clip(clip.name, clip.with_tracks((*clip.tracks, spin)))
    out, report = nz.run(moving, nz.NormalizeOptions())
    assert [k.name for k in report.kept] == ["Z_UP"]
    assert any(line.startswith("kept Z_UP: animated")
               for line in nz.report_lines(report.as_dict()))
    _check_unmoved(moving, out)


NORMAL = ["gltf/Fox.glb", "gltf/Wizard.glb", "gltf/greenman.glb", "gltf/SimpleSkin.gltf",
          "gltf/AnimatedMorphCube.glb", "gltf/InterpolationTest/interpolation_test.gltf",
          "multi/kaykit_adventurers/Knight.glb", "rigs/mannequiny/mannequiny-0.3.0.glb",
          "rigs/kenney_character/character.glb"]


@pytest.mark.parametrize("name", NORMAL)
def test_normal_file_comes_back_byte_identical(name: str) -> None:
    path = SHARED / name
    asset = load(path)
    out, report = nz.run(asset, nz.NormalizeOptions(dedupe_clips=True))
    assert report.baked == () and report.absorbed == () and report.deduped == ()
    assert to_bytes(out) == to_bytes(asset)
    if name == "gltf/Fox.glb":  # the writer keeps this file byte for byte
        assert to_bytes(out) == path.read_bytes()


def _z_up_robot():
    """CesiumMan under a new 'RobotArmature' node at scale 100 with a -90 deg turn about X."""
    asset = load(SHARED / "gltf" / "CesiumMan.glb")
    top = int(asset.skeletons[0].nodes[0])
    built = asset.insert_parent(top, "RobotArmature")
    n = len(asset.node_names)
    r = quat.from_axis_angle([1.0, 0.0, 0.0], -np.pi / 2)
    built = built.with_node_transforms({n: (np.zeros(3), r, np.full(3, 100.0))})
    return load_bytes(to_bytes(built)), n


def test_100x_armature_with_a_turn_is_baked() -> None:
    asset, n = _z_up_robot()
    assert asset.scene.rest_scale[asset.scene.bone_of_node(n)].tolist() == [100.0] * 3
    out, report = nz.run(asset, nz.NormalizeOptions())
    _check_unmoved(asset, out)
    assert report.baked[0].name == "RobotArmature" and report.baked[0].scale == (100.0,) * 3
    assert abs(report.baked[0].turn - 90.0) < 1e-9
    assert [a.scale for a in report.absorbed] == [pytest.approx(100.0, rel=1e-12)]
    result = load_bytes(to_bytes(out))
    sk = result.skeletons[0]
    assert np.abs(sk.rest_scale - 1.0).max() <= 1e-6  # every joint at scale 1
    # and in metres: --units cm on the same rig gives CesiumMan's own size
    metres, _ = nz.run(asset, nz.NormalizeOptions(units="cm"))
    _check_unmoved(asset, metres, g=np.diag([0.01, 0.01, 0.01, 1.0]))


def test_up_and_units_stand_the_rig_on_y_at_the_stated_height() -> None:
    fox = load(SHARED / "gltf" / "Fox.glb")
    # a Z-up Fox in centimetres: the same rig turned +90 deg about X (+Y onto +Z)
    lying = load_bytes(to_bytes(apply_similarity(fox, 1.0, quat.from_axis_angle(
        [1.0, 0.0, 0.0], np.pi / 2))))
    out, report = nz.run(lying, nz.NormalizeOptions(up="z", units="cm"))
    _check_unmoved(fox, out, g=np.diag([0.01, 0.01, 0.01, 1.0]))
    p = _joint_positions(load_bytes(to_bytes(out)))
    height = float(p[:, 1].max() - p[:, 1].min())
    want = 0.01 * float(np.ptp(_joint_positions(fox)[:, 1]))
    assert abs(height - want) <= 1e-9 * want
    assert abs(report.height_after - height) <= 1e-9 * height
    assert report.up_after == "+y" and abs(report.turn_degrees - 90) < 1e-9


def test_height_scales_to_the_stated_height() -> None:
    asset = load(SHARED / "gltf" / "Fox.glb")
    out, report = nz.run(asset, nz.NormalizeOptions(height=Length(1.8)))
    p = _joint_positions(load_bytes(to_bytes(out)))
    assert abs(float(np.ptp(p[:, 1])) - 1.8) <= 1e-9
    assert abs(report.height_after - 1.8) <= 1e-9


def test_strip_prefix_rules() -> None:
    assert nz.strip_name("Rig_Medium|Walking_A", "auto") == "Walking_A"
    assert nz.strip_name("Armature|mixamo.com|Layer0", "auto") == "mixamo.com"
    assert nz.strip_name("Walk", "auto") == "Walk"
    assert nz.strip_name("Rig_Medium|Walk", "Rig_Medium|") == "Walk"


def _with_clip(asset, clip: Clip):
    return asset.add_clip(clip)


def test_prefix_collision_is_one_line() -> None:
    asset = load(KAYKIT)
    first = asset.clips[0]
    other = "Other|" + first.name.split("|", 1)[1]
    clash = _with_clip(asset, first.with_tracks(first.tracks, name=other))
    with pytest.raises(PassError) as info:
        nz.run(clash, nz.NormalizeOptions(strip_prefix="auto"))
    text = str(info.value)
    assert "\n" not in text and first.name in text and other in text
    assert text.startswith("normalize: ")


def test_dedupe_drops_the_copy_only() -> None:
    asset = load(SHARED / "gltf" / "Fox.glb")
    walk = asset.clip("Walk")
    doubled = asset.add_clip(walk.with_tracks(walk.tracks, name="Walk copy"))
    out, report = nz.run(doubled, nz.NormalizeOptions(dedupe_clips=True))
    assert [c.name for c in out.clips] == ["Survey", "Walk", "Run"]
    assert report.deduped == (("Walk copy", "Walk"),)
    # a copy moved by 1e-4 of the rig height on one key is not a duplicate
    tr = next(t for t in walk.tracks if t.path == "translation")
    values = tr.values.copy()
    values[len(values) // 2] += 1e-4 * _height(asset)
    nudged = Track(tr.node, tr.path, tr.times, values, tr.interpolation)
    near = asset.add_clip(walk.with_tracks([nudged if t is tr else t for t in walk.tracks],
                                           name="Walk nudged"))
    out, report = nz.run(near, nz.NormalizeOptions(dedupe_clips=True))
    assert report.deduped == () and len(out.clips) == 4


@pytest.mark.parametrize("name", ["gltf/CesiumMan.glb", "gltf/Fox.glb",
                                  "multi/kaykit_animations/Med_MovementBasic.glb"])
def test_drop_constant_stays_within_the_bound(name: str) -> None:
    asset = load(SHARED / name)
    out, report = nz.run(asset, nz.NormalizeOptions(apply_transforms=False,
                                                    drop_constant=True))
    src, dst = to_bytes(asset), to_bytes(out)
    err = compare(asset, src, load_bytes(dst), dst)
    h = _height(asset)
    # joints within the bound; a vertex farther out than the shell may move by its lever
    assert err.position <= 1e-4 * h and err.rotation <= 1e-4 / nz.SHELL, err
    assert err.vertex <= 1e-3 * h, err
    assert [(c.start, c.end) for c in out.clips] == [(c.start, c.end) for c in asset.clips]
    counted = sum(len(c.tracks) for c in out.clips)
    assert counted == report.tracks_before - report.dropped_tracks
    keep, kept_report = nz.run(asset, nz.NormalizeOptions(apply_transforms=False,
                                                          drop_constant=True,
                                                          keep_rest_tracks=True))
    assert sum(len(c.tracks) for c in keep.clips) == sum(len(c.tracks) for c in asset.clips)
    assert kept_report.dropped_tracks == 0


def test_cesium_drop_constant_drops_rest_tracks() -> None:
    asset = load(SHARED / "gltf" / "CesiumMan.glb")
    out, report = nz.run(asset, nz.NormalizeOptions(drop_constant=True))
    assert report.dropped_tracks > 0
    assert sum(len(c.tracks) for c in out.clips) < sum(len(c.tracks) for c in asset.clips)


def test_non_uniform_scale_above_a_rotating_child_is_refused() -> None:
    asset = load(SHARED / "gltf" / "CesiumMan.glb")
    bad = asset.with_node_transforms({0: (np.zeros(3), asset.scene.rest_rotation[0],
                                          np.array([1.0, 2.0, 1.0]))})
    with pytest.raises(PassError) as info:
        nz.run(bad, nz.NormalizeOptions())
    assert "\n" not in str(info.value) and "non-uniform scale" in str(info.value)


def test_sheared_armature_is_refused_and_nothing_written(tmp_path: Path) -> None:
    asset = load(SHARED / "gltf" / "CesiumMan.glb")
    doc, buffers = document_of(to_bytes(asset))
    doc = copy.deepcopy(doc)
    m = np.array(doc["nodes"][0]["matrix"], dtype=float).reshape(4, 4).T
    shear = np.eye(4)
    shear[0, 1] = 0.3
    doc["nodes"][0]["matrix"] = (m @ shear).T.reshape(-1).tolist()
    sheared = load_bytes(container.glb_bytes(doc, buffers[0]))
    target = tmp_path / "out.glb"
    # the loader reads the shear as a non-uniform scale, which the pass refuses: one line
    with pytest.raises(PassError) as info:
        save(nz.run(sheared, nz.NormalizeOptions())[0], target)
    assert "\n" not in str(info.value) and "/nodes/0" in str(info.value)
    # baked anyway (the children told not to rotate), the writer refuses the matrix
    asset_only = sheared.with_node_transforms({0: (np.zeros(3), quat.IDENTITY, np.ones(3))})
    with pytest.raises(OutputError) as info:
        save(asset_only, target)
    assert "shear" in str(info.value) and "/nodes/0/matrix" in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_bad_options_are_every_reason_in_one_line() -> None:
    asset = load(SHARED / "gltf" / "Fox.glb")
    with pytest.raises(UsageError) as info:
        nz.run(asset, nz.NormalizeOptions(up="x", units="cm", height=Length(0.5, True),
                                          keep_rest_tracks=True))
    text = str(info.value)
    assert "\n" not in text and text.startswith("normalize: ")
    for word in ("up:", "height:", "keep_rest_tracks:"):
        assert word in text


def test_report_is_json_and_has_lines() -> None:
    asset = load(SHARED / "gltf" / "CesiumMan.glb")
    _, report = nz.run(asset, nz.NormalizeOptions(units="cm", drop_constant=True))
    data = json.loads(json.dumps(report.as_dict()))
    lines = nz.report_lines(data)
    assert any(line.startswith("baked Z_UP") for line in lines)
    assert any("height" in line for line in lines)


def test_root_motion_and_foot_lock_run_on_a_normalized_kaykit_file() -> None:
    asset = load(SHARED / "multi" / "kaykit_animations" / "Med_MovementBasic.glb")
    out, _ = nz.run(asset, nz.NormalizeOptions(strip_prefix="auto"))
    normal = load_bytes(to_bytes(out))
    moved, _ = root_motion.run(normal, root_motion.RootMotionOptions())
    locked, _ = foot_lock.run(normal, foot_lock.FootLockOptions())
    assert len(moved.clips) == len(normal.clips) and len(locked.clips) == len(normal.clips)


def _three(path: Path, out: Path) -> dict:
    return threejs.play(path, out, "--all-nodes", "--n", "7", timeout=120)


@pytest.mark.parametrize("name", ["gltf/CesiumMan.glb", "gltf/rigged_simple.gltf",
                                  "multi/kaykit_animations/Med_MovementBasic.glb"])
def test_threejs_plays_the_output_as_the_source(name: str, tmp_path: Path) -> None:
    asset = load(SHARED / name)
    out, _ = nz.run(asset, nz.NormalizeOptions(strip_prefix="auto"))
    src, dst = tmp_path / "in.glb", tmp_path / "out.glb"
    save(asset, src)
    save(out, dst)
    a, b = _three(src, tmp_path / "a.json"), _three(dst, tmp_path / "b.json")
    joints = {int(sk.nodes[j]) for sk in asset.skeletons for s in sk.skins for j in s.joints}
    cols = [i for i, e in enumerate(a["nodes"]) if e["node"] in joints]
    assert cols and a["clips"]
    assert [a["nodes"][i]["node"] for i in cols] == [b["nodes"][i]["node"] for i in cols]
    h = _height(asset)
    for ca, cb in zip(a["clips"], b["clips"], strict=True):
        assert ca["times"] == cb["times"]
        pa = np.asarray(ca["positions"])[:, cols]
        pb = np.asarray(cb["positions"])[:, cols]
        assert np.abs(pa - pb).max() <= 1e-5 * h  # three.js works in float32
