"""root_motion: lossless extraction, hips in place, travel and turn preserved, robust yaw.

Checked on the humanoid sample (Walk travels 2.8 m along +Z, Run 7.35 m, TurnLeft turns 90
degrees), on the shared assets (Fox, Wizard with its Body joint and IK feet, CesiumMan), on
written files with the Khronos validator, and by a property test on random rigs and motions.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import khronos
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from passes.root_motion_helpers import (
    AXES,
    SAMPLES,
    SHARED_GLTF,
    check_times,
    heading,
    hips_in_root,
    joint_world_error,
    motion,
    path_length,
    shared,
    top_of,
    world,
)

import animtool
from animtool.core import quat, root_path
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track
from animtool.core.humanoid import (
    find_hips,
    find_humanoid,
    hips_candidates,
    is_hips_name,
    is_leg_name,
    name_tokens,
)
from animtool.core.skeleton import Skeleton
from animtool.errors import PassError, UsageError
from animtool.io.build import new_asset
from animtool.passes import root_motion as rm
from animtool.passes.root_motion import RootMotionOptions, run, twist_angle
from animtool.synth import humanoid_asset, turn_left_clip, walk_clip

LOSSLESS = 1e-6  # x rig height: world change allowed with --output node (issue 4)
IN_PLACE = 0.01  # x rig height: hips ground-plane drift allowed relative to the root
TRAVEL = 1e-6  # x rig height: root travel vs hips travel
TURN_DEG = 0.5  # degrees: extracted yaw vs the authored turn


@pytest.fixture(scope="module")
def humanoid() -> Asset:
    return humanoid_asset()


@pytest.fixture(scope="module")
def humanoid_result(humanoid: Asset) -> tuple[Asset, rm.RootMotionReport]:
    return run(humanoid)


def _need(path: Path) -> Path:
    if not path.is_file():
        pytest.skip(f"shared asset not found: {path} (expected under {SHARED_GLTF})")
    return path


# ---------------------------------------------------------------------------- humanoid sample
@pytest.mark.parametrize("name", ["Idle", "Walk", "Run", "TurnLeft"])
def test_humanoid_lossless_every_key_and_120hz(humanoid, humanoid_result, name) -> None:
    result, report = humanoid_result
    sk = humanoid.skeletons[0]
    before, after = humanoid.clip(name), result.clip(name)
    times = check_times(before, after)
    err = joint_world_error(sk, before, after, times)
    height = sk.rig_height()
    assert err <= LOSSLESS * height, f"{name}: world change {err:.3g} > {LOSSLESS} x {height}"
    cr = next(c for c in report.clips if c.name == name)
    assert cr.status == "extracted" and cr.root == "Armature" and cr.source == "Hips"
    assert cr.compensated == ["Hips"]
    assert cr.max_world_error == pytest.approx(err, rel=0.05, abs=1e-12)


@pytest.mark.parametrize("name", ["Walk", "Run", "TurnLeft"])
def test_humanoid_hips_stay_in_place(humanoid, humanoid_result, name) -> None:
    result, report = humanoid_result
    sk = humanoid.skeletons[0]
    hips = sk.find("Hips")
    after = result.clip(name)
    times = check_times(humanoid.clip(name), after)
    rel = hips_in_root(sk, after, times, hips)[:, :3, 3]
    rest = sk.rest_world_matrices()[hips, :3, 3]
    drift = np.linalg.norm((rel - rest)[:, [0, 2]], axis=-1).max()
    assert drift <= IN_PLACE * sk.rig_height(), f"{name}: hips drift {drift:.3g}"
    # with LINEAR keys the in-place hips sit exactly on their rest ground position at the keys
    keys = after.track(int(sk.nodes[hips]), "translation").times
    rel_keys = hips_in_root(sk, after, keys, hips)[:, :3, 3]
    assert np.abs((rel_keys - rest)[:, [0, 2]]).max() < 1e-12
    cr = next(c for c in report.clips if c.name == name)
    assert cr.hips_drift == pytest.approx(drift, abs=1e-12)


def test_humanoid_walk_travel_moves_to_the_root(humanoid, humanoid_result) -> None:
    result, report = humanoid_result
    sk = humanoid.skeletons[0]
    hips, top = sk.find("Hips"), sk.find("Armature")
    before, after = humanoid.clip("Walk"), result.clip("Walk")
    root_track = after.track(int(sk.nodes[top]), "translation")
    assert root_track is not None, "the top node should carry the motion"
    times = root_track.times
    m = motion(sk, after, times, top)
    net = m[-1, :3, 3] - m[0, :3, 3]
    assert net == pytest.approx([0.0, 0.0, 2.8], abs=1e-9)  # 2 s at 1.4 m/s along +Z
    # the hips' own translation track no longer travels
    hips_t = after.track(int(sk.nodes[hips]), "translation").values
    assert np.ptp(hips_t[:, 2]) < 0.05 and np.ptp(hips_t[:, 0]) < 0.05
    assert np.ptp(before.track(int(sk.nodes[hips]), "translation").values[:, 2]) > 2.7
    cr = next(c for c in report.clips if c.name == "Walk")
    assert cr.distance == pytest.approx(2.8, abs=1e-9)
    assert cr.average_speed == pytest.approx(1.4, rel=0.01)
    assert cr.displacement == pytest.approx([0.0, 0.0, 2.8], abs=1e-9)
    assert cr.moved == ["translation xz", "yaw"]


@pytest.mark.parametrize("name", ["Walk", "Run", "TurnLeft"])
def test_root_travel_equals_hips_travel(humanoid, humanoid_result, name) -> None:
    result, _ = humanoid_result
    sk = humanoid.skeletons[0]
    hips = sk.find("Hips")
    top = top_of(sk, hips)
    before, after = humanoid.clip(name), result.clip(name)
    times = after.track(int(sk.nodes[top]), "translation").times
    p0 = sk.rest_world_matrices()[hips, :3, 3]
    pivot = (motion(sk, after, times, top) @ np.append(p0, 1.0))[:, :3]
    hips_p = world(sk, before, times)[:, hips, :3, 3] * AXES["xz"] + p0 * (1 - AXES["xz"])
    tol = TRAVEL * sk.rig_height()
    assert np.linalg.norm((pivot[-1] - pivot[0]) - (hips_p[-1] - hips_p[0])) <= tol
    assert abs(path_length(pivot) - path_length(hips_p)) <= tol


def test_turn_left_yaw_matches_the_turn(humanoid, humanoid_result) -> None:
    result, report = humanoid_result
    sk = humanoid.skeletons[0]
    top = sk.find("Armature")
    after = result.clip("TurnLeft")
    times = after.track(int(sk.nodes[top]), "rotation").times
    yaw = heading(motion(sk, after, times, top)[:, :3, :3])
    assert np.degrees(yaw[-1] - yaw[0]) == pytest.approx(90.0, abs=TURN_DEG)
    cr = next(c for c in report.clips if c.name == "TurnLeft")
    assert cr.total_turn == pytest.approx(90.0, abs=TURN_DEG)
    assert cr.distance < 1e-9  # turning on the spot


@pytest.mark.parametrize("degrees", [179.0, 180.0, 181.0, 450.0, -270.0])
def test_turns_through_180_do_not_flip(humanoid, degrees) -> None:
    sk = humanoid.skeletons[0]
    clip = turn_left_clip(sk, angle=np.radians(degrees), name="Turn")
    asset = humanoid.with_clips([clip])
    result, report = run(asset)
    top = sk.find("Armature")
    rot = result.clip("Turn").track(int(sk.nodes[top]), "rotation")
    dots = np.sum(rot.values[1:] * rot.values[:-1], axis=-1)
    assert dots.min() > 0.9, "consecutive root rotation keys must share a hemisphere"
    yaw = heading(quat.to_matrix(rot.values))
    assert np.degrees(yaw[-1] - yaw[0]) == pytest.approx(degrees, abs=TURN_DEG)
    assert np.abs(np.diff(np.degrees(yaw))).max() < 30.0  # no jump of 360 or 180
    assert report.clips[0].total_turn == pytest.approx(degrees, abs=TURN_DEG)
    err = joint_world_error(sk, clip, result.clip("Turn"), check_times(clip, result.clip("Turn")))
    assert err <= LOSSLESS * sk.rig_height()


def test_twist_angle_known_values_and_unwrapping() -> None:
    y = np.radians([0.0, 30.0, 170.0, 190.0, 350.0, 400.0, 500.0])  # steps < 180
    tilt = quat.from_axis_angle(np.tile([1.0, 0.0, 0.0], (len(y), 1)), np.full(len(y), 0.3))
    q = quat.mul(quat.from_axis_angle(np.tile([0.0, 1.0, 0.0], (len(y), 1)), y), tilt)
    assert np.degrees(twist_angle(q)) == pytest.approx(np.degrees(y), abs=1e-9)
    assert np.degrees(twist_angle(-q)) == pytest.approx(np.degrees(y), abs=1e-9)  # double cover
    # a swing of exactly 180 degrees has no twist: it takes the previous frame's angle
    flip = np.array([[1.0, 0.0, 0.0, 0.0]])
    q2 = np.concatenate([q[:2], flip, q[3:4]])
    assert twist_angle(q2)[2] == pytest.approx(twist_angle(q2)[1])


# ---------------------------------------------------------------------------- modes
def test_reference_first_starts_at_identity(humanoid) -> None:
    result, _ = run(humanoid, RootMotionOptions(clips=("Walk",), reference="first"))
    sk = humanoid.skeletons[0]
    top = sk.find("Armature")
    after = result.clip("Walk")
    m = motion(sk, after, np.array([after.start]), top)[0]
    assert np.abs(m - np.eye(4)).max() < 1e-12
    # rest reference: the walk starts off the rest spot, so the root does too
    rest_result, _ = run(humanoid, RootMotionOptions(clips=("Walk",)))
    m_rest = motion(sk, rest_result.clip("Walk"), np.array([after.start]), top)[0]
    assert np.abs(m_rest[:3, 3]).max() > 1e-4
    hips = sk.find("Hips")
    first_hips = world(sk, humanoid.clip("Walk"), np.array([after.start]))[0, hips, :3, 3]
    times = check_times(humanoid.clip("Walk"), after)
    rel = hips_in_root(sk, after, times, hips)[:, :3, 3]
    assert np.linalg.norm((rel - first_hips)[:, [0, 2]], axis=-1).max() <= \
        IN_PLACE * sk.rig_height()


def test_position_xyz_takes_the_bob_and_full_takes_the_tilt(humanoid) -> None:
    sk = humanoid.skeletons[0]
    hips, top = sk.find("Hips"), sk.find("Armature")
    rest = sk.rest_world_matrices()[hips]
    result, report = run(humanoid, RootMotionOptions(clips=("Walk",), position="xyz",
                                                     rotation="full"))
    before, after = humanoid.clip("Walk"), result.clip("Walk")
    keys = after.track(int(sk.nodes[top]), "translation").times
    rel = hips_in_root(sk, after, keys, hips)
    assert np.abs(rel[:, :3, 3] - rest[:3, 3]).max() < 1e-12  # fully in place
    assert np.abs(rel[:, :3, :3] - rest[:3, :3]).max() < 1e-12  # no rotation left
    times = check_times(before, after)
    assert joint_world_error(sk, before, after, times) <= LOSSLESS * sk.rig_height()
    assert report.clips[0].moved == ["translation xyz", "rotation"]


def test_rotation_none_keeps_rotation_tracks_and_needs_no_subframes(humanoid) -> None:
    sk = humanoid.skeletons[0]
    hips = sk.find("Hips")
    result, report = run(humanoid, RootMotionOptions(clips=("Walk",), rotation="none"))
    before, after = humanoid.clip("Walk"), result.clip("Walk")
    node = int(sk.nodes[hips])
    assert after.track(node, "rotation") is before.track(node, "rotation")
    assert after.track(int(sk.nodes[sk.find("Armature")]), "rotation") is None
    assert report.clips[0].max_subdivisions == 1  # pure translation interpolates exactly
    assert len(after.track(node, "translation").times) == len(before.key_times())
    err = joint_world_error(sk, before, after, check_times(before, after))
    assert err <= 1e-12 * sk.rig_height() + 1e-15


def test_untouched_clips_stay_the_same_objects(humanoid) -> None:
    result, report = run(humanoid, RootMotionOptions(clips=("Walk",)))
    assert [c.name for c in report.clips] == ["Walk"]
    for name in ("Idle", "Run", "TurnLeft"):
        assert result.clip(name) is humanoid.clip(name)
    assert humanoid.clip("Walk") is not result.clip("Walk")  # the input is never changed
    assert humanoid.clip("Walk").track(1, "translation").values[-1, 2] > 2.7


@pytest.mark.parametrize("mode", ["extras", "none"])
def test_in_place_outputs(tmp_path, mode) -> None:
    sample = SAMPLES / "humanoid.glb"
    asset = animtool.load(sample)
    sk = asset.skeletons[0]
    hips, top = sk.find("Hips"), sk.find("Armature")
    result, report = run(asset, RootMotionOptions(clips=("Walk",), output=mode))
    after = result.clip("Walk")
    assert after.track(int(sk.nodes[top]), "translation") is None  # the root does not move
    times = check_times(asset.clip("Walk"), after)
    hips_world = world(sk, after, times)[:, hips, :3, 3]
    rest = sk.rest_world_matrices()[hips, :3, 3]
    assert np.linalg.norm((hips_world - rest)[:, [0, 2]], axis=-1).max() <= \
        IN_PLACE * sk.rig_height()
    cr = report.clips[0]
    assert cr.root is None and cr.max_world_error is None
    assert cr.distance == pytest.approx(2.8, abs=1e-6)
    out = tmp_path / f"walk_{mode}.glb"
    animtool.save(result, out)
    doc = animtool.load(out).source.document
    walk = next(a for a in doc["animations"] if a["name"] == "Walk")
    extras = walk.get("extras", {}).get(rm.EXTRAS_KEY)
    if mode == "none":
        assert extras is None
        return
    n = len(extras["times"])
    assert n == len(asset.clip("Walk").key_times())
    assert np.shape(extras["translation"]) == (n, 3) == np.shape(extras["velocity"])
    assert len(extras["yaw"]) == len(extras["yawRate"]) == n
    tr = np.asarray(extras["translation"])
    assert tr[-1] - tr[0] == pytest.approx([0.0, 0.0, 2.8], abs=1e-6)
    assert np.asarray(extras["delta"]).sum(axis=0) == pytest.approx(tr[-1] - tr[0], abs=1e-9)
    assert np.mean(np.asarray(extras["velocity"])[:, 2]) == pytest.approx(1.4, rel=0.02)
    assert extras["source"] == "Hips" and extras["position"] == "xz"


def test_loop_makes_last_pose_equal_first_and_keeps_travel(humanoid) -> None:
    sk = humanoid.skeletons[0]
    top = sk.find("Armature")
    # one and a half gait cycles: the legs end swapped, a clip that does not loop by itself
    walk = walk_clip(sk, cycles=2, name="HalfWalk")
    keep = 46  # frames 0..45 of 61: 1.5 s
    tracks = [Track(t.node, t.path, t.times[:keep], t.values[:keep], t.interpolation)
              for t in walk.tracks]
    clip = Clip("HalfWalk", tuple(tracks))
    asset = humanoid.with_clips([clip])
    plain, rep_plain = run(asset)
    looped, rep_loop = run(asset, RootMotionOptions(loop=True))
    before, after = rep_loop.clips[0].loop_error_before, rep_loop.clips[0].loop_error_after
    assert before > 0.05 * sk.rig_height()
    assert after < 1e-9 * sk.rig_height()
    assert rep_plain.clips[0].loop_error_after == pytest.approx(before)
    node = int(sk.nodes[top])
    assert np.array_equal(looped.clip("HalfWalk").track(node, "translation").values,
                          plain.clip("HalfWalk").track(node, "translation").values), \
        "the root keeps the full travel"
    assert rep_loop.clips[0].displacement[2] == pytest.approx(1.4 * 1.5, abs=1e-9)
    # independently: in root space every joint ends where it started
    times = np.array([clip.start, clip.end])
    w = world(sk, looped.clip("HalfWalk"), times)
    m = motion(sk, looped.clip("HalfWalk"), times, top)
    rel = np.linalg.inv(m)[:, None] @ w
    assert np.abs(rel[1] - rel[0]).max() < 1e-9


# ---------------------------------------------------------------------------- bad input
def test_options_problems_are_listed_together() -> None:
    bad = RootMotionOptions(position="up", rotation="roll", reference="middle", output="file",
                            max_subdivisions=0, rate=-1.0)
    problems = bad.problems()
    assert len(problems) == 6, problems
    assert RootMotionOptions(position="none", rotation="none").problems() == [
        "position and rotation are both 'none': there is nothing to extract"]
    with pytest.raises(UsageError, match=r"^root_motion: position: .*; rotation: .*"):
        run(humanoid_asset(), bad)


def test_unknown_clip_and_bone_listed_with_candidates(humanoid) -> None:
    with pytest.raises(UsageError) as exc:
        run(humanoid, RootMotionOptions(clips=("Walk", "Jog"), source="Pelvis"))
    msg = str(exc.value)
    assert "\n" not in msg
    assert "no clip named 'Jog'; the asset has 'Idle', 'Walk', 'Run', 'TurnLeft'" in msg
    assert "no bone named 'Pelvis'; candidates: Hips" in msg


def test_rig_without_hips_lists_candidates() -> None:
    sk = Skeleton(names=("Armature", "Bone", "Bone.001"), parents=np.array([-1, 0, 1]),
                  nodes=np.arange(3), rest_translation=np.array([[0, 0, 0], [0, 1, 0], [0, 1, 0]]),
                  rest_rotation=np.tile(quat.IDENTITY, (3, 1)), rest_scale=np.ones((3, 3)))
    clip = Clip("Wave", (Track(1, "translation", [0.0, 1.0], [[0, 1, 0], [1, 1, 0]]),))
    asset = new_asset(sk, [clip], skin=False)
    with pytest.raises(PassError, match=r"no recognisable hips bone; candidates: .*Bone"):
        run(asset)
    _, report = run(asset, RootMotionOptions(source="Bone"))  # named, it works
    assert report.clips[0].status == "extracted" and report.clips[0].root == "Armature"


def test_top_joint_gets_a_new_root_node(humanoid, tmp_path) -> None:
    """When the hips are the top joint, a "Root" node is inserted above them (appended, so no
    index moves) and carries the motion; the skin stays valid and nothing moves in world
    space."""
    sk = humanoid.skeletons[0]
    bones = list(range(1, sk.bone_count))  # drop the Armature: Hips become the top joint
    sub = Skeleton(names=tuple(sk.names[b] for b in bones),
                   parents=np.maximum(sk.parents[bones] - 1, -1), nodes=np.arange(len(bones)),
                   rest_translation=sk.rest_translation[bones],
                   rest_rotation=sk.rest_rotation[bones], rest_scale=sk.rest_scale[bones])
    walk = humanoid.clip("Walk")
    clip = Clip("Walk", tuple(Track(t.node - 1, t.path, t.times, t.values) for t in walk.tracks))
    asset = new_asset(sub, [clip], skin=True)
    src = tmp_path / "bare.glb"
    animtool.save(asset, src)
    asset = animtool.load(src)
    result, report = run(asset)
    entry = report.clips[0]
    assert entry.status == "extracted" and entry.root == "Root"
    root = len(asset.node_names)
    assert result.node_names[root] == "Root"
    assert result.skeletons[0].names[0] == "Root"
    assert entry.max_world_error is not None
    assert entry.max_world_error < 1e-6 * report.rig_height
    assert abs(entry.distance - 2.8) < 1e-3
    out = tmp_path / "out.glb"
    animtool.save(result, out)
    if khronos.validator_available()[0]:
        assert khronos.new_problems(khronos.validate(src), khronos.validate(out)) == []
    back = animtool.load(out)
    joints = result.skeletons[0].skins[0].joints.tolist()
    assert back.skeletons[0].skins[0].joints.tolist() == joints
    asset = new_asset(sub, [clip], skin=True)
    result, report = run(asset, RootMotionOptions(output="none"))  # in place works anyway
    assert report.clips[0].compensated == ["Hips"]
    hips_t = result.clip("Walk").track(0, "translation").values
    assert np.ptp(hips_t[:, 2]) < 0.05


def test_named_clip_that_does_not_move_fails_and_all_clips_skip_it(humanoid) -> None:
    opts = RootMotionOptions(clips=("TurnLeft",), rotation="none")
    with pytest.raises(PassError, match="clip 'TurnLeft': the clip does not move the hips"):
        run(humanoid, opts)
    result, report = run(humanoid, RootMotionOptions(rotation="none"))
    by_name = {c.name: c for c in report.clips}
    assert by_name["TurnLeft"].status == "skipped"
    assert result.clip("TurnLeft") is humanoid.clip("TurnLeft")
    assert by_name["Walk"].status == "extracted"


def test_extras_on_a_clip_built_in_memory(humanoid, tmp_path) -> None:
    """``--output extras`` works on clips that never came from a file: the motion rides on
    ``Clip.extras`` and the writer puts it in the animation's extras."""
    result, _ = run(humanoid, RootMotionOptions(clips=("Walk",), output="extras"))
    data = result.clip("Walk").extras[rm.EXTRAS_KEY]
    out = tmp_path / "extras.glb"
    animtool.save(result, out)
    doc = animtool.load(out).source.document
    walk = next(a for a in doc["animations"] if a["name"] == "Walk")
    assert walk["extras"][rm.EXTRAS_KEY].keys() == data.keys()


# ---------------------------------------------------------------------------- written files
@khronos.requires_validator
def test_written_sample_validates_and_round_trips(tmp_path) -> None:
    sample = SAMPLES / "humanoid.glb"
    asset = animtool.load(sample)
    result, _ = run(asset)
    out = tmp_path / "humanoid_rm.glb"
    animtool.save(result, out)
    assert khronos.new_problems(khronos.validate(sample), khronos.validate(out)) == []
    loaded = animtool.load(out)
    sk = asset.skeletons[0]
    for name in ("Walk", "Run", "TurnLeft"):
        before, after = asset.clip(name), loaded.clip(name)
        err = joint_world_error(sk, before, after, check_times(before, after))
        assert err <= LOSSLESS * sk.rig_height(), f"{name}: {err:.3g} in the written file"


SHARED = ["Fox.glb", "Wizard.glb", "CesiumMan.glb"]


@dataclass
class Shared:
    src: Path
    asset: Asset
    report: rm.RootMotionReport
    out: Path
    loaded: Asset
    seconds: float


@pytest.fixture(scope="module")
def shared_results(tmp_path_factory):
    out_dir = tmp_path_factory.mktemp("root_motion_shared")
    cache: dict[str, Shared] = {}

    def get(name: str) -> Shared:
        if name not in cache:
            src = _need(shared(name))
            asset = animtool.load(src)
            start = time.perf_counter()
            result, report = run(asset)
            seconds = time.perf_counter() - start
            out = out_dir / f"{src.stem}.rm{src.suffix}"
            animtool.save(result, out)
            cache[name] = Shared(src, asset, report, out, animtool.load(out), seconds)
        return cache[name]

    return get


@pytest.mark.parametrize("name", SHARED)
def test_shared_lossless_on_written_file(shared_results, name) -> None:
    r = shared_results(name)
    sk = r.asset.skeletons[0]
    height = r.report.rig_height
    extracted = [c for c in r.report.clips if c.status == "extracted"]
    assert extracted, f"{name}: nothing extracted"
    for cr in r.report.clips:
        before, after = r.asset.clip(cr.name), r.loaded.clip(cr.name)
        err = joint_world_error(sk, before, after, check_times(before, after))
        assert err <= LOSSLESS * height, f"{name} {cr.name}: world change {err / height:.3g} x h"
    assert r.seconds < 30.0


@pytest.mark.parametrize("name", SHARED)
def test_shared_validator_no_new_problems(shared_results, name) -> None:
    if not khronos.validator_available()[0]:
        pytest.skip(khronos.validator_available()[1])
    r = shared_results(name)
    problems = khronos.new_problems(khronos.validate(r.src), khronos.validate(r.out))
    assert problems == [], f"{name}: {problems}"


def test_shared_fox_hips_and_root(shared_results) -> None:
    r = shared_results("Fox.glb")
    assert {c.source for c in r.report.clips} == {"b_Hip_01"}
    assert {c.root for c in r.report.clips} == {"root"}
    assert {tuple(c.compensated) for c in r.report.clips} == {("_rootJoint",)}


@pytest.mark.parametrize("clip", ["Death", "PickUp", "Punch"])
def test_shared_wizard_travelling_clips_in_place(shared_results, clip) -> None:
    r = shared_results("Wizard.glb")
    sk = r.asset.skeletons[0]
    hips = sk.find("Hips")
    cr = next(c for c in r.report.clips if c.name == clip)
    # Blender IK rig: the compensation lands on Root (the top's child), so Body, Hips and the
    # Foot.L/Foot.R controllers beside the legs all keep their world transforms
    assert cr.source == "Hips" and cr.root == "CharacterArmature" and cr.compensated == ["Root"]
    before, after = r.asset.clip(clip), r.loaded.clip(clip)
    times = check_times(before, after)
    rel = hips_in_root(sk, after, times, hips)[:, :3, 3]
    rest = sk.rest_world_matrices()[hips, :3, 3]
    drift = np.linalg.norm((rel - rest)[:, [0, 2]], axis=-1).max()
    original = np.linalg.norm((world(sk, before, times)[:, hips, :3, 3] - rest)[:, [0, 2]],
                              axis=-1).max()
    assert original > 0.05 * r.report.rig_height, "the clip should travel before extraction"
    assert drift <= IN_PLACE * r.report.rig_height, f"{clip}: drift {drift:.3g}"
    for foot in ("Foot.L", "Foot.R", "Body"):
        b = sk.find(foot)
        d = np.linalg.norm(world(sk, before, times)[:, b, :3, 3] - world(sk, after, times)[:, b,
                                                                                           :3, 3],
                           axis=-1).max()
        assert d <= LOSSLESS * r.report.rig_height, foot


def test_shared_wizard_death_travel(shared_results) -> None:
    r = shared_results("Wizard.glb")
    cr = next(c for c in r.report.clips if c.name == "Death")
    assert cr.distance == pytest.approx(0.986, abs=0.002)  # falls back about a metre
    assert cr.displacement[2] < -0.98 and abs(cr.displacement[1]) < 1e-12


# ---------------------------------------------------------------------------- property test
_unit = st.floats(-1.0, 1.0, allow_nan=False)
UP_NUDGE = np.array([0.0, 1e-3, 0.0])  # keeps random axes away from zero length
HIPS_UP = np.array([0.0, 1.0, 0.0])  # m: the random hips ride 1 m above the top node


@st.composite
def _rigs(draw):
    f = draw(st.integers(2, 24))
    times = np.cumsum(np.r_[0.0, draw(st.lists(st.floats(0.01, 0.2), min_size=f - 1,
                                               max_size=f - 1))])
    yaw0 = draw(st.floats(-np.pi, np.pi))
    steps = np.asarray(draw(st.lists(st.floats(-2.5, 2.5), min_size=f - 1, max_size=f - 1)))
    yaw = yaw0 + np.r_[0.0, np.cumsum(steps)]  # turns past 180 degrees and several times round
    tilt_amp = draw(st.sampled_from([0.0, 0.3, 1.2]))
    tilt = tilt_amp * np.asarray(draw(st.lists(_unit, min_size=2 * f, max_size=2 * f))
                                 ).reshape(f, 2)
    pos = np.cumsum(np.asarray(draw(st.lists(_unit, min_size=3 * f, max_size=3 * f))
                               ).reshape(f, 3), axis=0) * draw(st.sampled_from([0.1, 1.0, 50.0]))
    top_axis = draw(st.sampled_from([None, (0.0, 1.0, 0.0)]))  # None: a random axis
    if top_axis is None:
        top_axis = np.asarray(draw(st.lists(_unit, min_size=3, max_size=3))) + UP_NUDGE
    top_rot = quat.from_axis_angle(top_axis, draw(st.floats(-np.pi, np.pi)))
    top_scale = draw(st.sampled_from([1.0, 0.01, 3.0]))
    middle = draw(st.booleans())
    opts = RootMotionOptions(
        source="hips",
        position=draw(st.sampled_from(rm.POSITION_MODES)),
        rotation=draw(st.sampled_from(rm.ROTATION_MODES)),
        reference=draw(st.sampled_from(rm.REFERENCES)),
        max_subdivisions=4,
        verify=False,
    )
    if opts.position == "none" and opts.rotation == "none":
        opts = RootMotionOptions(source="hips", max_subdivisions=4, verify=False)
    return times, yaw, tilt, pos, top_rot, top_scale, middle, opts


def _yaw_only(q: np.ndarray) -> bool:
    return bool(abs(q[0]) < 1e-15 and abs(q[2]) < 1e-15)


def _random_asset(times, yaw, tilt, pos, top_rot, top_scale, middle) -> Asset:
    names = ["top", *(["mid"] if middle else []), "hips", "leg", "prop"]
    ix = {n: i for i, n in enumerate(names)}
    parents = [-1] + ([0] if middle else []) + [ix["hips"] - 1, ix["hips"], 0]
    b = len(names)
    t = np.zeros((b, 3))
    r = np.tile(quat.IDENTITY, (b, 1))
    s = np.ones((b, 3))
    t[0], r[0], s[0] = [0.3, 0.0, -0.2], top_rot, top_scale
    if middle:
        t[1], r[1] = [0.0, 0.5, 0.1], quat.from_axis_angle([1.0, 0.0, 0.0], 0.4)
    t[ix["leg"]] = [0.1, -0.9, 0.0]
    t[ix["prop"]] = [1.0, 0.2, 0.0]
    sk = Skeleton(names=tuple(names), parents=np.asarray(parents), nodes=np.arange(b),
                  rest_translation=t, rest_rotation=r, rest_scale=s)
    f = len(times)
    up = np.tile([0.0, 1.0, 0.0], (f, 1))
    q = quat.mul(quat.from_axis_angle(up, yaw),
                 quat.mul(quat.from_axis_angle(np.tile([1.0, 0.0, 0.0], (f, 1)), tilt[:, 0]),
                          quat.from_axis_angle(np.tile([0.0, 0.0, 1.0], (f, 1)), tilt[:, 1])))
    h = ix["hips"]
    tracks = (Track(h, "translation", times, pos + HIPS_UP),
              Track(h, "rotation", times, quat.make_continuous(q)),
              Track(ix["leg"], "rotation", times, q[::-1].copy()))
    return new_asset(sk, [Clip("Random", tracks)], skin=False)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_rigs())
def test_property_extracted_motion_reconstructs_model_space_hips(case) -> None:
    times, yaw, tilt, pos, top_rot, top_scale, middle, opts = case
    asset = _random_asset(times, yaw, tilt, pos, top_rot, top_scale, middle)
    sk = asset.scene
    hips, top = sk.find("hips"), sk.find("top")
    result, report = run(asset, opts)
    cr = report.clips[0]
    if cr.status == "skipped":
        return
    before, after = asset.clip("Random"), result.clip("Random")
    keys = after.track(int(sk.nodes[top]), "translation").times
    w0 = world(sk, before, keys)
    w1 = world(sk, after, keys)
    scale = max(1.0, float(np.abs(w0[..., :3, 3]).max()))
    # 1. root . (hips remainder) is the original model-space hips (and every node below the
    # root: the root itself is the one node that moves)
    below = [b for b in range(sk.bone_count) if b != top]
    assert np.abs(w1[:, below] - w0[:, below]).max() <= 1e-9 * scale
    # 2. the remainder is in place along the extracted axes
    rest = sk.rest_world_matrices()[hips]
    ref = rest if opts.reference == "rest" else w0[0, hips]
    m = w1[:, top] @ np.linalg.inv(sk.rest_world_matrices()[top])
    rel = np.linalg.inv(m) @ w0[:, hips]
    axes = AXES[opts.position]
    solid = np.ones(len(keys), dtype=bool)
    if opts.rotation == "full" and 0 < axes.sum() < 3:  # well-posed only below ~60 deg of tilt
        lin = m[:, :3, :3] / np.linalg.norm(m[:, :3, :3], axis=-2)[:, None]
        cols = np.where(axes[None, None, :] > 0, np.eye(3)[None], lin)
        solid = np.abs(np.linalg.det(cols)) >= root_path.FULL_BLEND[1]
    assert np.abs((rel[solid, :3, 3] - ref[:3, 3]) * axes).max(initial=0.0) <= 1e-9 * scale
    rel_q = quat.from_matrix(rel[:, :3, :3] / np.linalg.norm(rel[:, :3, :3], axis=-2)[:, None])
    ref_q = quat.from_matrix(ref[:3, :3] / np.linalg.norm(ref[:3, :3], axis=-2))
    left = quat.mul(rel_q, quat.conj(ref_q))
    if opts.rotation == "yaw":
        twist = twist_angle(left)
        assert np.abs(twist - 2 * np.pi * np.round(twist / (2 * np.pi))).max() <= 1e-9
    elif opts.rotation == "full":
        assert quat.angle(left).max() <= 1e-9
    # 3. the root's yaw is continuous and follows the hips' yaw (exactly when not tilted)
    if opts.rotation == "yaw":
        rot = after.track(int(sk.nodes[top]), "rotation").values
        assert np.sum(rot[1:] * rot[:-1], axis=-1).min() > 0.0
        if not tilt.any() and not middle and _yaw_only(top_rot) and len(keys) == len(times):
            # hips world yaw = top yaw + authored yaw; the rest hips carry the top's yaw, so the
            # root turns by exactly the authored yaw (minus the first frame's, for "first")
            root_yaw = twist_angle(quat.mul(rot, quat.conj(sk.rest_rotation[top])))
            expect = yaw - (0.0 if opts.reference == "rest" else yaw[0])
            wrap = np.round((root_yaw[0] - expect[0]) / (2 * np.pi)) * 2 * np.pi
            assert np.abs(root_yaw - wrap - expect).max() <= 1e-9


# ---------------------------------------------------------------------------- humanoid lookup
@pytest.mark.parametrize("name, hips", [
    ("mixamorig:Hips", True), ("Hips", True), ("pelvis", True), ("b_Hip_01", True),
    ("Bip01 Pelvis", True), ("Armature|Hips", True), ("hip_L", False), ("LeftHip", False),
    ("HipsCtrl", False), ("Spine", False),
])
def test_hips_names(name, hips) -> None:
    assert is_hips_name(name) is hips


def test_name_tokens_and_legs() -> None:
    assert name_tokens("mixamorig:LeftUpLeg") == ["left", "up", "leg"]
    assert name_tokens("b_Hip_01") == ["b", "hip", "01"]
    assert all(is_leg_name(n) for n in ("LeftUpLeg", "UpperLeg.L", "leg_joint_R_1", "hip_L",
                                        "Thigh_R", "b_LeftLeg01_015"))
    assert not any(is_leg_name(n) for n in ("Hips", "Spine", "LeftArm", "Foot.L"))


def test_humanoid_lookup_on_sample(humanoid) -> None:
    sk = humanoid.skeletons[0]
    hm = find_humanoid(sk)
    names = hm.names(sk)
    assert names == {"hips": "Hips", "legs_root": "Hips", "neck": "Neck", "head": "Head",
                     "left_foot": "LeftFoot", "right_foot": "RightFoot"}
    assert [sk.names[b] for b in hm.spine] == ["Spine", "Spine1", "Spine2"]
    assert hm.foot_in_leg == {"left": True, "right": True}
    over = find_humanoid(sk, {"hips": "Spine"})
    assert sk.names[over.hips] == "Spine"
    with pytest.raises(KeyError):
        find_humanoid(sk, {"tail": "Spine"})


@pytest.mark.parametrize("asset, hips, legs_root, feet_in_leg", [
    ("Fox.glb", "b_Hip_01", "b_Hip_01", True),
    ("Wizard.glb", "Hips", "Body", False),  # Body between root and hips; IK feet beside legs
    ("CesiumMan.glb", "Skeleton_torso_joint_1", "Skeleton_torso_joint_1", True),
])
def test_humanoid_lookup_on_shared(asset, hips, legs_root, feet_in_leg) -> None:
    sk = animtool.load(_need(shared(asset))).skeletons[0]
    hm = find_humanoid(sk)
    assert sk.names[hm.hips] == hips
    assert sk.names[hm.legs_root] == legs_root
    assert hm.foot_in_leg == {"left": feet_in_leg, "right": feet_in_leg}
    assert hm.left_foot is not None and hm.right_foot is not None
    assert find_hips(sk) == hm.hips
    assert hips in hips_candidates(sk)


def test_hips_by_shape_without_names() -> None:
    names = ("n0", "n1", "n2", "n3", "n4", "n5", "n6")
    parents = np.array([-1, 0, 1, 1, 3, 1, 5])
    t = np.array([[0, 0, 0], [0, 1, 0], [0, 0.5, 0], [0.1, 0, 0], [0, -0.9, 0], [-0.1, 0, 0],
                  [0, -0.9, 0]], dtype=float)
    sk = Skeleton(names=names, parents=parents, nodes=np.arange(7), rest_translation=t,
                  rest_rotation=np.tile(quat.IDENTITY, (7, 1)), rest_scale=np.ones((7, 3)))
    assert find_hips(sk) == 1


# ---------------------------------------------------------------------------- benchmark
def test_benchmark_10000_frames(humanoid) -> None:
    sk = humanoid.skeletons[0]
    clip = walk_clip(sk, cycles=334, fps=30.0, name="Long")  # 10,021 frames, 467.6 m
    asset = humanoid.with_clips([clip])
    start = time.perf_counter()
    _, report = run(asset, RootMotionOptions(verify=False))
    seconds = time.perf_counter() - start
    cr = report.clips[0]
    assert len(clip.key_times()) >= 10_000
    assert cr.distance == pytest.approx(1.4 * 334, rel=1e-12)
    assert seconds < 20.0, f"10,000-frame extraction took {seconds:.1f} s"
    print(f"\nroot_motion: 10,021-frame walk extracted in {seconds:.2f} s "
          f"({cr.frames} baked frames, keys {cr.keys_before}->{cr.keys_after})")
