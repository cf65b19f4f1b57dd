"""The foot_lock pass: contacts, skate cut on travelling and in-place clips (synthetic, BVH,
Fox, Wizard's foot controllers, a baked transition), nothing above the hips moves, untouched
frames outside the blends, continuous knees, validator-clean output, legs named by hand,
refusals."""

from __future__ import annotations

from pathlib import Path

import khronos
import numpy as np
import pytest
from passes import stance_measure
from passes.foot_lock_helpers import LEFT_LEG, RIGHT_LEG, SAMPLE, renamed_humanoid

import animtool
from animtool.core import quat
from animtool.core.clip import Clip, Track, uniform_times
from animtool.errors import PassError, UsageError
from animtool.passes import root_motion
from animtool.passes.foot_lock import FootLockOptions, run
from animtool.synth import chain_rig, humanoid_asset
from animtool.units import Length

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "assets"
CUT = 0.9  # the issue: foot-lock removes at least 90% of the skate during contacts


@pytest.fixture(scope="module")
def asset():
    return humanoid_asset()


def _sliding(asset, factor: float):
    """Walk and Run with the hips travelling ``factor`` x as far: the planted feet slide."""
    hips = int(asset.scene.nodes[asset.scene.find("Hips")])
    clips = []
    for c in asset.clips:
        tracks = []
        for t in c.tracks:
            if t.node == hips and t.path == "translation" and c.name in ("Walk", "Run"):
                v = t.values.copy()
                v[:, 2] *= factor
                t = Track(t.node, t.path, t.times, v, t.interpolation)
            tracks.append(t)
        clips.append(c.with_tracks(tracks))
    return asset.with_clips(clips)


def _assert_measured_cut(src, out, clip: str, feet=stance_measure.FEET["humanoid"]) -> None:
    """The tests' own stance measure: each foot's skate inside stance cut by CUT (or to
    none worth the name, 0.002 x rig height)."""
    for foot in stance_measure.skate(src, out, clip, feet):
        assert foot.after_h <= 0.002 or foot.cut >= CUT, (clip, foot)


def _world(asset, clip: Clip, times: np.ndarray) -> np.ndarray:
    pose = clip.sample(asset.scene, times)
    return asset.scene.world_matrices(pose.translation, pose.rotation, pose.scale)


def test_sample_walk_and_run_travel_and_hold_planted_feet(asset):
    out, report = run(asset, FootLockOptions(clips=("Walk", "Run")))
    walk, run_ = report.clips
    assert walk.mode == run_.mode == "travel"
    # Walk: 2 steps per foot and the right foot's toe-off at 0 s (the clip starts mid-stance:
    # the independent step count has it too); Run: 3 per foot
    assert len(walk.contacts) == 5 and len(run_.contacts) == 6
    for c in (walk, run_):
        assert c.skate_before > 0 and c.skate_after < c.skate_before
        _assert_measured_cut(asset, out, c.name)
        assert {x.foot for x in c.contacts} == {"LeftFoot", "RightFoot"}
        assert all(x.end > x.start for x in c.contacts)
    assert report.feet[0] == {"foot": "LeftFoot", "leg": ["LeftUpLeg", "LeftLeg"],
                              "controller": False}


def test_sliding_feet_are_held_still(asset):
    """The hips run 8% ahead of the feet: holding the feet needs the legs to reach further
    than they can at the ends of each stance; --adjust-hips lowers the hips there. Measured by
    the tests' own stance measure."""
    src = _sliding(asset, 1.08)
    out, report = run(src, FootLockOptions(clips=("Walk", "Run"), adjust_hips=True))
    for c in report.clips:
        assert 0 < c.hips_lowered < 0.05 * report.rig_height
        for foot in stance_measure.skate(src, out, c.name, stance_measure.FEET["humanoid"]):
            assert foot.before_h > 0.01  # the hips run ahead, the feet slide with them
            assert foot.cut >= CUT, (c.name, foot)
    # without it the feet are held where the legs reach, and eased out (never popped straight)
    _, plain = run(src, FootLockOptions(clips=("Walk",)))
    assert plain.clips[0].hips_lowered == 0.0


def test_in_place_clips_glide_at_the_ground_speed(asset):
    inplace, _ = root_motion.run(asset, root_motion.RootMotionOptions(
        clips=("Walk", "Run"), output="none"))
    out, report = run(inplace, FootLockOptions(clips=("Walk", "Run")))
    for c, speed in zip(report.clips, (1.4, 3.5), strict=True):
        assert c.mode == "in-place"
        assert c.ground_speed == pytest.approx(speed, rel=0.15)
        np.testing.assert_allclose(c.ground_direction, [0.0, 0.0, -1.0], atol=0.05)
        _assert_measured_cut(inplace, out, c.name)
    given_out, given = run(inplace, FootLockOptions(clips=("Walk",), speed=Length(1.4)))
    assert given.clips[0].ground_speed == pytest.approx(1.4)
    _assert_measured_cut(inplace, given_out, "Walk")


def test_a_baked_transition(asset):
    from animtool.passes import transition

    mixed, _ = transition.run(asset, transition.TransitionOptions(
        from_clip="Walk", to_clip="Run", at=1.0, duration=0.5))
    out, report = run(mixed, FootLockOptions(clips=("Walk_to_Run",)))
    assert report.clips[0].contacts
    _assert_measured_cut(mixed, out, "Walk_to_Run")


def test_nothing_above_the_hips_moves_and_frames_outside_blends_are_kept(asset):
    src = _sliding(asset, 1.08)
    options = FootLockOptions(clips=("Walk",))
    out, report = run(src, options)
    old, new = src.clip("Walk"), out.clip("Walk")
    legs = {"LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot"}
    sk = src.scene
    changed = {sk.names[sk.bone_of_node(t.node)] for t in new.tracks
               if t is not old.track(t.node, t.path)}
    assert changed <= legs and report.clips[0].changed
    times = uniform_times(old.start, old.end, 120.0)
    a, b = _world(src, old, times), _world(out, new, times)
    moved = np.linalg.norm(a[..., :3, 3] - b[..., :3, 3], axis=-1)  # (T, B)
    upper = [i for i, n in enumerate(sk.names) if n not in legs | {"LeftToeBase",
                                                                    "RightToeBase"}]
    assert moved[:, upper].max() == 0.0
    height = report.rig_height
    for side in ("Left", "Right"):  # each leg: untouched outside its own foot's blend windows
        bones = [sk.find(f"{side}{n}") for n in ("UpLeg", "Leg", "Foot", "ToeBase")]
        near = np.zeros(len(times), dtype=bool)
        for c in report.clips[0].contacts:
            if c.foot == f"{side}Foot":
                near |= (times >= c.start - options.blend - 1e-9) \
                    & (times <= c.end + options.blend + 1e-9)
        assert (~near).sum() > 20
        assert moved[~near][:, bones].max() <= 1e-6 * height
        assert moved[near][:, bones].max() > 0.01  # and the contacts did change


def _knee_angles(asset, clip: Clip, times: np.ndarray, side: str) -> np.ndarray:
    """``(F,)`` degrees between thigh and shin at the knee."""
    w = _world(asset, clip, times)[..., :3, 3]
    hip, knee, foot = (w[:, asset.scene.find(f"{side}{n}")] for n in ("UpLeg", "Leg", "Foot"))
    u = (hip - knee) / np.linalg.norm(hip - knee, axis=-1, keepdims=True)
    v = (foot - knee) / np.linalg.norm(foot - knee, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(u * v, axis=-1), -1.0, 1.0)))


def test_knees_stay_continuous(asset):
    """No knee jump above 5 degrees between 120 Hz samples (this synthetic walk's own knee
    moves up to 4.7 degrees per sample; the hold may add a little to that, not a pop)."""
    src = _sliding(asset, 1.08)
    out, _ = run(src, FootLockOptions(clips=("Walk",), adjust_hips=True))
    times = uniform_times(0.0, 2.0, 120.0)
    for side in ("Left", "Right"):
        before = np.abs(np.diff(_knee_angles(src, src.clip("Walk"), times, side))).max()
        after = np.abs(np.diff(_knee_angles(out, out.clip("Walk"), times, side))).max()
        assert after <= max(5.0, 1.3 * before), (side, before, after)
    knee = src.scene.find("LeftLeg")
    turn_a = quat.angle(src.clip("Walk").sample(src.scene, times).rotation[1:, knee],
                        src.clip("Walk").sample(src.scene, times).rotation[:-1, knee]).max()
    rot_b = out.clip("Walk").sample(out.scene, times).rotation[:, knee]
    assert quat.angle(rot_b[1:], rot_b[:-1]).max() <= 1.5 * turn_a


@khronos.requires_validator
def test_output_passes_the_validator(asset, tmp_path: Path):
    src = tmp_path / "in.glb"
    animtool.save(_sliding(asset, 1.08), src)
    out, _ = run(animtool.load(src))
    dst = tmp_path / "out.glb"
    animtool.save(out, dst)
    assert khronos.new_problems(khronos.validate(src), khronos.validate(dst)) == []


def _shared(relative: str) -> Path:
    p = SHARED / relative
    if not p.is_file():
        pytest.skip(f"shared asset not found: {p}")
    return p


def test_cmu_walk_after_bvh_import():
    from animtool.io.anyformat import load_any

    asset = load_any(_shared("bvh/131_01.bvh"))
    out, report = run(asset)
    c = report.clips[0]
    assert c.mode == "travel" and len(c.contacts) >= 8
    _assert_measured_cut(asset, out, c.name, (("LeftAnkle", "LeftToe"),
                                              ("RightAnkle", "RightToe")))


def test_fox_walk_and_run_in_place():
    asset = animtool.load(_shared("gltf/Fox.glb"))
    out, report = run(asset, FootLockOptions(clips=("Walk", "Run")))
    for c in report.clips:
        assert c.mode == "in-place" and c.contacts and c.ground_speed > 50  # Fox: ~60 tall
        _assert_measured_cut(asset, out, c.name, stance_measure.FEET["fox"])


def test_wizard_foot_controllers_beside_the_leg():
    asset = animtool.load(_shared("gltf/Wizard.glb"))
    out, report = run(asset, FootLockOptions(clips=("Walk",)))
    assert [f["controller"] for f in report.feet] == [True, True]
    assert report.feet[0]["leg"] == ["UpperLeg.L", "LowerLeg.L"]
    c = report.clips[0]
    assert c.contacts
    _assert_measured_cut(asset, out, "Walk", (("Foot.L", None), ("Foot.R", None)))
    assert set(c.changed) <= {"UpperLeg.L", "LowerLeg.L", "Foot.L", "UpperLeg.R", "LowerLeg.R",
                              "Foot.R"}


def test_refusals(asset):
    with pytest.raises(UsageError, match="foot_lock: no clip named 'Jog'"):
        run(asset, FootLockOptions(clips=("Jog",)))
    with pytest.raises(UsageError, match="foot_lock: no bone named 'LeftPaw'"):
        run(asset, FootLockOptions(feet=("LeftPaw",)))
    with pytest.raises(UsageError, match="mode: expected one of auto, travel, in-place"):
        run(asset, FootLockOptions(mode="float"))
    with pytest.raises(UsageError, match="speed: a ground speed applies to in-place clips"):
        run(asset, FootLockOptions(mode="travel", speed=Length(1.0)))
    sk, clip = chain_rig(6, 10)
    from animtool.io.build import new_asset

    with pytest.raises(PassError, match="foot_lock: no feet found"):
        run(new_asset(sk, [clip]))


# ---------------------------------------------------------------------------- named legs
def _same_clips(a, b) -> None:
    for ca, cb in zip(a.clips, b.clips, strict=True):
        for ta, tb in zip(ca.tracks, cb.tracks, strict=True):
            assert (ta.node, ta.path) == (tb.node, tb.path)
            np.testing.assert_array_equal(ta.times, tb.times)
            np.testing.assert_array_equal(ta.values, tb.values)


def test_named_legs_on_a_rig_whose_leg_names_mean_nothing(tmp_path: Path):
    """The sample with its leg bones renamed to nonsense: the legs are found by structure (the
    branches ending at the lowest joints), the same as named by hand; the legs named by hand
    give exactly the original's result, planted feet held (skate ~0)."""
    renamed = animtool.load(renamed_humanoid(tmp_path / "renamed.glb"))
    clips = ("Walk", "Run")
    structural_out, structural = run(renamed, FootLockOptions(clips=clips))
    assert sorted(f["foot"] for f in structural.feet) == ["Whatsit", "Widget"]
    out, report = run(renamed, FootLockOptions(clips=clips, legs=(LEFT_LEG, RIGHT_LEG)))
    original_out, original = run(animtool.load(SAMPLE), FootLockOptions(clips=clips))
    assert report.feet == [{"foot": "Widget", "leg": ["Gadget", "Sprocket"], "controller": False},
                           {"foot": "Whatsit", "leg": ["Gizmo", "Doohickey"],
                            "controller": False}]
    for named, auto in zip(report.clips, original.clips, strict=True):
        assert [(c.start_frame, c.end_frame) for c in named.contacts] == \
            [(c.start_frame, c.end_frame) for c in auto.contacts]
        assert named.skate_before == auto.skate_before > 0.01  # m
        assert named.skate_after == auto.skate_after
        assert named.skate_after < 0.5 * named.skate_before  # the planted feet are held
        _assert_measured_cut(renamed, out, named.name, (("Widget", "Cog"), ("Whatsit",
                                                                           "Bauble")))
    _same_clips(out, original_out)
    _same_clips(structural_out, original_out)


def test_named_legs_equal_the_found_ones_on_wizard_foot_controllers():
    asset = animtool.load(_shared("gltf/Wizard.glb"))
    legs = (("UpperLeg.L", "LowerLeg.L", "Foot.L"), ("UpperLeg.R", "LowerLeg.R", "Foot.R"))
    out, report = run(asset, FootLockOptions(clips=("Walk",), legs=legs))
    auto_out, auto = run(asset, FootLockOptions(clips=("Walk",)))
    assert report.feet == auto.feet and [f["controller"] for f in report.feet] == [True, True]
    assert report.clips[0].skate_after == auto.clips[0].skate_after
    _same_clips(out, auto_out)


@pytest.mark.parametrize(("leg", "message"), [
    (("LeftUpLeg", "LeftLeg", "LeftPaw"), "leg 'LeftUpLeg,LeftLeg,LeftPaw': no bone named "
     "'LeftPaw'; children of 'LeftLeg': LeftFoot"),
    (("LeftUpLeg", "LeftFoot", "LeftToeBase"), "leg 'LeftUpLeg,LeftFoot,LeftToeBase': "
     "'LeftFoot' is not a child of 'LeftUpLeg' (a leg is a parent line thigh -> shin -> foot; "
     "children of 'LeftUpLeg': LeftLeg)"),
    (("LeftUpLeg", "LeftLeg", "LeftToeBase"), "leg 'LeftUpLeg,LeftLeg,LeftToeBase': "
     "'LeftToeBase' is not a child of 'LeftLeg' nor a foot controller beside the leg "
     "(children of 'LeftLeg': LeftFoot)"),
    (("LeftUpLeg", "LeftLeg", "Hips"), "'Hips' is not a child of 'LeftLeg' nor a foot "
     "controller"),
])
def test_a_bad_named_leg_is_a_usage_error_naming_the_bone(leg, message):
    asset = animtool.load(SAMPLE)
    with pytest.raises(UsageError) as info:
        run(asset, FootLockOptions(legs=(("RightUpLeg", "RightLeg", "RightFoot"), leg)))
    assert str(info.value).startswith("foot_lock: ")
    assert message in str(info.value)


def test_named_legs_option_checks():
    legs = (LEFT_LEG,)
    assert FootLockOptions(legs=[list(LEFT_LEG)]).legs == legs  # lists become tuples
    assert FootLockOptions(legs=legs, feet=("Widget",)).problems() == [
        "legs: the legs name their feet; give legs or feet, not both"]
    assert FootLockOptions(legs=(("a", "b"),)).problems()[0].startswith(
        "legs: expected (thigh, shin, foot) bone names per leg")
    assert FootLockOptions(legs=(LEFT_LEG, LEFT_LEG)).problems()[0].startswith(
        "legs: expected each bone in one leg once")
