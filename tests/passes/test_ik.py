"""The ik pass on the synthetic humanoid: reaches on the leg and arm, limits, blends, the window,
the effector's world rotation, exact parent spaces, validator-clean output and every refusal."""

from __future__ import annotations

import math
from pathlib import Path

import khronos
import numpy as np
import pytest

import animtool
from animtool.core import quat
from animtool.core.clip import Clip, Track, uniform_times
from animtool.core.skeleton import Skeleton
from animtool.errors import PassError, UsageError
from animtool.io.build import new_asset
from animtool.passes import ik as ik_pass
from animtool.passes.ik import IKOptions, TargetTrack, run
from animtool.synth import humanoid_asset

REACH = 1e-4  # of chain length: the bound on residuals of reachable targets


@pytest.fixture(scope="module")
def asset():
    return humanoid_asset()


def _world(asset, clip: Clip, times: np.ndarray) -> np.ndarray:
    sk = asset.scene
    pose = clip.sample(sk, times)
    return sk.world_matrices(pose.translation, pose.rotation, pose.scale)


def _bone(asset, name: str) -> int:
    return asset.scene.find(name)


def _foot_lift_track(asset, clip_name: str, lift: np.ndarray) -> TargetTrack:
    clip = asset.clip(clip_name)
    times = uniform_times(clip.start, clip.end, 30.0)
    foot = _world(asset, clip, times)[:, _bone(asset, "LeftFoot"), :3, 3]
    return TargetTrack(times, foot + lift)


def test_two_bone_leg_follows_a_target_track(asset):
    """The walk's left foot lifted 8 cm and moved 3 cm out on every frame: reached within
    1e-4 x the leg length at every solved frame, only the leg's rotation tracks change."""
    track = _foot_lift_track(asset, "Walk", np.array([0.03, 0.08, 0.0]))
    out, report = run(asset, IKOptions(clip="Walk", effector="LeftFoot", target_track=track))
    assert report.solver == "two-bone" and report.chain == ["LeftUpLeg", "LeftLeg"]
    assert report.reached == report.frames and report.unreachable == 0
    assert report.residual_max_relative <= REACH
    new = out.clip("Walk")
    world = _world(out, new, track.times)
    np.testing.assert_allclose(world[:, _bone(asset, "LeftFoot"), :3, 3], track.points,
                               atol=REACH * report.chain_length)
    old = asset.clip("Walk")
    leg = {int(asset.scene.nodes[_bone(asset, n)]) for n in ("LeftUpLeg", "LeftLeg")}
    for a, b in zip(old.tracks, new.tracks, strict=True):
        if (a.node, a.path) in {(n, "rotation") for n in leg}:
            assert a is not b
        else:
            assert a is b  # every other track is the very same object


@pytest.mark.parametrize("degrees", [40.0, 25.0])
def test_ccd_arm_with_angle_limits_from_the_input(asset, degrees):
    """The hand 12 cm higher and 10 cm further forward, each arm bone turning at most
    ``degrees`` from the walk: 40 degrees reach it on every frame; 25 do not (the limits
    hold and the report says so)."""
    clip = asset.clip("Walk")
    hand = _bone(asset, "LeftHand")
    times = uniform_times(clip.start, clip.end, 30.0)
    w = _world(asset, clip, times)
    target = TargetTrack(times, w[:, hand, :3, 3] + np.array([0.0, 0.12, 0.1]))
    limit = math.radians(degrees)
    out, report = run(asset, IKOptions(clip="Walk", effector="LeftHand", target_track=target,
                                       chain_length=3, max_angle=limit))
    assert report.solver == "ccd"
    assert report.chain == ["LeftShoulder", "LeftArm", "LeftForeArm"]
    assert report.iterations_max <= 16
    if degrees == 40.0:
        assert report.reached == report.frames
        assert report.residual_max_relative <= REACH
    else:
        assert report.reached < report.frames and report.residual_max > 0.01
    before = clip.sample(asset.scene, times).rotation
    after = out.clip("Walk").sample(out.scene, times).rotation
    for name in report.chain:
        b = _bone(asset, name)
        assert quat.angle(after[:, b], before[:, b]).max() <= limit + 1e-6  # float32 storage


def test_window_blend_and_untouched_frames(asset):
    """Outside [start, end] every joint is where it was (1e-6 x rig height); inside, the
    reach eases in over the blend and holds fully between the blends."""
    opts = IKOptions(clip="Walk", effector="LeftHand", target=(0.35, 1.25, 1.2), start=0.6,
                     end=1.4, blend=0.2)
    out, report = run(asset, opts)
    old, new = asset.clip("Walk"), out.clip("Walk")
    times = uniform_times(old.start, old.end, 120.0)
    a, b = _world(asset, old, times), _world(out, new, times)
    moved = np.linalg.norm(a[..., :3, 3] - b[..., :3, 3], axis=-1).max(axis=1)
    outside = (times < 0.6 - 1e-9) | (times > 1.4 + 1e-9)
    assert moved[outside].max() <= 1e-6 * report.rig_height
    hand = _bone(asset, "LeftHand")
    dist = np.linalg.norm(b[:, hand, :3, 3] - np.array([0.35, 1.25, 1.2]), axis=-1)
    held = (times >= 0.8 + 1e-9) & (times <= 1.2 - 1e-9)
    reached = dist[held] <= 2e-3  # m: held frames between keys still interpolate slerps
    assert reached.mean() > 0.5 and report.reached > 0
    # the blend is monotone: the hand's distance to its input path grows, then shrinks
    path = np.linalg.norm(b[:, hand, :3, 3] - a[:, hand, :3, 3], axis=-1)
    ramp = path[(times >= 0.6) & (times <= 0.8)]
    assert np.all(np.diff(ramp) >= -1e-6)


def test_effector_keeps_its_world_rotation(asset):
    track = _foot_lift_track(asset, "Walk", np.array([0.0, 0.1, 0.05]))
    out, report = run(asset, IKOptions(clip="Walk", effector="LeftFoot", target_track=track,
                                       effector_rotation="world"))
    assert report.changed == ["LeftUpLeg", "LeftLeg", "LeftFoot"]
    foot = _bone(asset, "LeftFoot")
    before = quat.from_matrix(_world(asset, asset.clip("Walk"), track.times)[:, foot, :3, :3])
    after = quat.from_matrix(_world(out, out.clip("Walk"), track.times)[:, foot, :3, :3])
    assert quat.angle(after, before).max() <= 1e-6


def test_pole_decides_the_knee_side(asset):
    """Idle's left foot raised 30 cm: with a pole +Z the knee goes forward, with -X it goes
    out to the left... of its own side (the character's left is +X: -X points inward)."""
    track = _foot_lift_track(asset, "Idle", np.array([0.0, 0.3, 0.1]))
    times = track.times
    for pole, axis, sign in (((0.0, 0.0, 1.0), 2, 1.0), ((1.0, 0.0, 0.0), 0, 1.0)):
        out, report = run(asset, IKOptions(clip="Idle", effector="LeftFoot", target_track=track,
                                           pole=pole))
        assert report.reached == report.frames
        w = _world(out, out.clip("Idle"), times)
        hip, knee, foot = (w[:, _bone(asset, n), :3, 3] for n in ("LeftUpLeg", "LeftLeg",
                                                                   "LeftFoot"))
        line = (foot - hip) / np.linalg.norm(foot - hip, axis=-1, keepdims=True)
        rel = knee - hip
        perp = rel - np.sum(rel * line, axis=-1, keepdims=True) * line
        assert np.all(sign * perp[:, axis] > 0.01)


def test_scaled_parent_space_is_exact():
    """An armature scaled x2.5 and turned 30 degrees: the reach is exact in world space."""
    sk = _tiny_arm(scale=2.5, turn=math.radians(30.0))
    clip = Clip("Reach", (Track(2, "rotation", [0.0, 1.0],
                                quat.from_axis_angle(np.array([[0.0, 0, 1]] * 2),
                                                     np.array([0.2, 0.6]))),))
    a = new_asset(sk, [clip])
    target = (1.2, 1.4, 0.3)
    out, report = run(a, IKOptions(clip="Reach", effector="hand", target=target))
    assert report.reached == report.frames
    w = _world(out, out.clip("Reach"), np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(w[:, 4, :3, 3], np.broadcast_to(target, (3, 3)), atol=1e-6)


def _tiny_arm(scale: float = 1.0, turn: float = 0.0, upper_scale=(1.0, 1.0, 1.0)) -> Skeleton:
    r0 = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), turn)
    return Skeleton(
        names=("armature", "shoulder", "upper", "fore", "hand"),
        parents=np.array([-1, 0, 1, 2, 3]), nodes=np.arange(5),
        rest_translation=np.array([[0, 0, 0], [0, 0.5, 0], [0.1, 0, 0], [0.3, 0, 0],
                                   [0.3, 0, 0]], dtype=float),
        rest_rotation=np.stack([r0, quat.IDENTITY, quat.IDENTITY, quat.IDENTITY,
                                quat.IDENTITY]),
        rest_scale=np.array([[scale] * 3, [1, 1, 1], upper_scale, [1, 1, 1], [1, 1, 1]],
                            dtype=float))


def test_non_uniform_scale_on_the_chain_is_refused():
    sk = _tiny_arm(upper_scale=(1.0, 2.0, 1.0))
    clip = Clip("Reach", (Track(3, "rotation", [0.0, 1.0], np.tile(quat.IDENTITY, (2, 1))),))
    with pytest.raises(PassError, match="ik: bone 'upper' has a non-uniform scale"):
        run(new_asset(sk, [clip]), IKOptions(clip="Reach", effector="hand", target=(0, 1, 0)))


def test_spliced_tracks_keep_the_input_keys_outside_the_window(asset):
    out, _ = run(asset, IKOptions(clip="Run", effector="RightHand", target=(-0.3, 1.2, 2.0),
                                  start=0.7, end=1.1, blend=0.1))
    node = int(asset.scene.nodes[_bone(asset, "RightForeArm")])
    old, new = asset.clip("Run").track(node, "rotation"), out.clip("Run").track(node, "rotation")
    outside = (old.times < 0.7) | (old.times > 1.1)
    keep = (new.times < 0.7) | (new.times > 1.1)
    np.testing.assert_array_equal(new.times[keep], old.times[outside])
    np.testing.assert_allclose(quat.angle(new.values[keep], old.values[outside]), 0.0,
                               atol=1e-12)


@khronos.requires_validator
def test_output_passes_the_validator(asset, tmp_path: Path):
    src = tmp_path / "in.glb"
    animtool.save(asset, src)
    track = _foot_lift_track(asset, "Walk", np.array([0.0, 0.05, 0.0]))
    out, _ = run(animtool.load(src), IKOptions(clip="Walk", effector="LeftFoot",
                                               target_track=track, effector_rotation="world"))
    dst = tmp_path / "out.glb"
    animtool.save(out, dst)
    assert khronos.new_problems(khronos.validate(src), khronos.validate(dst)) == []


@pytest.mark.parametrize(("options", "message"), [
    ({"clip": "Jog", "effector": "LeftHand", "target": (0, 1, 0)},
     "no clip named 'Jog'; the asset has 'Idle', 'Walk', 'Run', 'TurnLeft'"),
    ({"clip": "Walk", "effector": "LeftPaw", "target": (0, 1, 0)}, "no bone named 'LeftPaw'"),
    ({"clip": "Walk", "effector": "LeftHand", "root": "RightArm", "target": (0, 1, 0)},
     "effector 'LeftHand' is not below root 'RightArm': the chain must be a parent line"),
    ({"clip": "Walk", "effector": "LeftHand", "root": "LeftHand", "target": (0, 1, 0)},
     "root 'LeftHand' is the effector itself"),
    ({"clip": "Walk", "effector": "LeftHand", "chain_length": 12, "target": (0, 1, 0)},
     "chain_length 12: effector 'LeftHand' has only 8 bone(s) above it"),
    ({"clip": "Walk", "effector": "Armature", "target": (0, 1, 0)},
     "effector 'Armature' is a root: it has no parent bone to turn"),
    ({"clip": "Walk", "effector": "LeftHand", "target_node": "LeftHand"},
     "target node 'LeftHand' moves with the chain (it is below 'LeftArm')"),
    ({"clip": "Walk", "effector": "LeftHand", "target_node": "Nowhere"}, "no node named 'Nowhere'"),
    ({"clip": "Walk", "effector": "LeftHand"},
     "expected exactly one of target, target_node and target_track, got none"),
    ({"clip": "Walk", "effector": "LeftHand", "target": (0, 1, 0), "target_node": "Head"},
     "got target, target_node"),
    ({"clip": "Walk", "effector": "LeftHand", "target": (0, 1, 0), "chain_length": 3,
          "solver": "two-bone"}, "solver two-bone: expected a chain of 2 bones"),
    ({"clip": "Walk", "effector": "LeftHand", "target": (0, 1, 0), "max_angle": 0.5,
          "solver": "two-bone"}, "max_angle: joint limits need the ccd solver"),
    ({"clip": "Walk", "effector": "LeftHand", "target": (0, 1, 0), "pole": (0, 0, 1),
      "solver": "ccd"},
     "pole: a pole vector needs the two-bone solver"),
    ({"clip": "Walk", "effector": "LeftHand", "target": (0, 1, 0), "start": 1.5, "end": 0.5},
     "start (1.5 s) is after end (0.5 s)"),
    ({"clip": "Walk", "effector": "LeftHand", "target": (0, 1, 0), "start": -1.0},
     "start -1 s is outside the clip 'Walk' [0, 2] s"),
    ({"clip": "Walk", "effector": "LeftHand", "target": (0, 1, 0), "start": 0.5, "end": 1.0,
      "blend": 0.3},
     "blend 0.3 s is longer than half the window"),
    ({"clip": "Walk", "effector": "LeftHand", "target": (0, 1, 0), "weight": 1.5},
     "weight: expected a number in [0, 1], got 1.5"),
    ({"clip": "Walk", "effector": "LeftHand", "target": (0, float("nan"), 0)},
     "target: expected 3 finite numbers"),
])
def test_refusals_are_usage_errors_with_every_reason(asset, options, message):
    with pytest.raises(UsageError, match=None) as info:
        run(asset, IKOptions(**options))
    assert str(info.value).startswith("ik: ")
    assert message in str(info.value)


def test_every_reason_at_once(asset):
    with pytest.raises(UsageError) as info:
        run(asset, IKOptions(clip="Jog", effector="LeftPaw", target=(0, 1, 0), weight=2.0,
                             solver="fast"))
    text = str(info.value)
    for part in ("solver: expected one of", "weight:", "no clip named 'Jog'",
                 "no bone named 'LeftPaw'"):
        assert part in text


def test_default_options_document_their_units():
    doc = ik_pass.IKOptions.__doc__ or ""
    for word in ("scene units", "radians", "seconds", "Hz", "rig height"):
        assert word in doc
