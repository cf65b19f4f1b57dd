"""The look_at pass: gaze reached, limits hard, weights shaping the spread, moving targets,
smooth blends, no flips behind the character, the rig's forward axis, Fox, the validator.

Measurements are independent of the pass: the output is sampled with ``Clip.sample`` and put
through the numpy forward kinematics of the whole skeleton.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import khronos
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import animtool
from animtool.core import quat, transform
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Skeleton, Track, uniform_times
from animtool.errors import PassError, UsageError
from animtool.io import load_bytes
from animtool.io.build import new_asset
from animtool.io.container import glb_bytes
from animtool.passes import look_at as la
from animtool.synth import humanoid_asset, humanoid_document, idle_clip

SHARED_GLTF = Path(__file__).resolve().parents[3] / "shared" / "assets" / "gltf"
CHAIN = ["Head", "Neck", "Spine2", "Spine1"]
FRONT_SIDE = (0.8, 1.7, 2.0)  # m: in front of the humanoid (+Z) and to its left (+X)


@pytest.fixture(scope="module")
def human() -> Asset:
    return humanoid_asset()


def _shared(name: str) -> Path:
    path = SHARED_GLTF / name
    if not path.is_file():
        pytest.skip(f"shared asset not found: {path}")
    return path


def _world(sk: Skeleton, clip: Clip, times: np.ndarray) -> np.ndarray:
    pose = clip.sample(sk, times)
    return transform.forward_kinematics_trs(sk.parents, pose.translation, pose.rotation,
                                            pose.scale, compiled=False)


def _gaze_residual(sk: Skeleton, clip: Clip, times: np.ndarray, target: np.ndarray,
                   head: str = "Head", forward=(0.0, 0.0, 1.0), eye=(0.0, 0.0, 0.0)
                   ) -> np.ndarray:
    """Degrees between the head's forward axis and the eye-to-target line, per time."""
    w = _world(sk, clip, times)[:, sk.find(head)]
    eye_w = w[:, :3, 3] + w[:, :3, :3] @ np.asarray(eye, float)
    fwd = w[:, :3, :3] @ np.asarray(forward, float)
    to = np.broadcast_to(target, eye_w.shape) - eye_w
    cos = np.sum(fwd * to, -1) / np.linalg.norm(fwd, axis=-1) / np.linalg.norm(to, axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _added(sk: Skeleton, before: Clip, after: Clip, times: np.ndarray, names) -> dict:
    """Per bone, ``(F,)`` degrees between the new and the original local rotation."""
    a = before.sample(sk, times).rotation
    b = after.sample(sk, times).rotation
    return {n: np.degrees(quat.angle(b[:, sk.find(n)], a[:, sk.find(n)])) for n in names}


def _dense(clip: Clip, rate: float = 120.0) -> np.ndarray:
    keys = clip.key_times()
    return np.unique(np.concatenate([keys, 0.5 * (keys[1:] + keys[:-1]),
                                     uniform_times(clip.start, clip.end, rate)]))


def _save_load(asset: Asset, path: Path) -> Asset:
    animtool.save(asset, path)
    return animtool.load(path)


# ---------------------------------------------------------------------------- reaching
def test_fixed_target_in_front_and_to_the_side_is_reached(human: Asset, tmp_path: Path) -> None:
    out, report = la.run(human, la.LookAtOptions(clip="Idle", target=FRONT_SIDE))
    c = report.clips[0]
    assert c.chain == CHAIN and c.forward_label == "+z"
    assert sum(c.limit_bound.values()) == 0 and c.faded_frames == 0
    assert c.residual_max < 1e-6 and c.residual_between_max < 0.01
    assert c.full_weight_frames == c.frames
    # independently, after float32 storage: every key, the midpoints and a 120 Hz grid
    loaded = _save_load(out, tmp_path / "idle.glb")
    sk = loaded.skeletons[0]
    clip = loaded.clip("Idle")
    res = _gaze_residual(sk, clip, _dense(clip), np.asarray(FRONT_SIDE))
    assert res.max() < 0.5, res.max()
    before = _gaze_residual(sk, human.clip("Idle"), _dense(clip), np.asarray(FRONT_SIDE))
    assert before.min() > 20.0  # the head did not already look there


def test_bones_outside_the_chain_are_bit_identical(human: Asset) -> None:
    out, _ = la.run(human, la.LookAtOptions(clip="Walk", target=FRONT_SIDE))
    sk = human.skeletons[0]
    src, new = human.clip("Walk"), out.clip("Walk")
    times = _dense(src)
    a, b = src.sample(sk, times), new.sample(sk, times)
    chain = {sk.find(n) for n in CHAIN}
    others = [i for i in range(sk.bone_count) if i not in chain]
    assert np.array_equal(a.rotation[:, others], b.rotation[:, others])
    assert np.array_equal(a.translation, b.translation) and np.array_equal(a.scale, b.scale)
    assert (new.start, new.end) == (src.start, src.end)
    chain_nodes = {int(sk.nodes[i]) for i in chain}
    old = {(t.node, t.path): t for t in src.tracks}
    for tr in new.tracks:
        if not (tr.path == "rotation" and tr.node in chain_nodes):
            assert tr is old[(tr.node, tr.path)]
        else:
            assert tr.interpolation == "LINEAR"
            assert set(src.key_times()) <= set(tr.times)


def test_as_writes_a_new_clip_and_keeps_the_original(human: Asset) -> None:
    out, report = la.run(human, la.LookAtOptions(clip="Idle", target=FRONT_SIDE,
                                                 new_name="IdleLook"))
    assert [c.name for c in out.clips] == ["Idle", "Walk", "Run", "TurnLeft", "IdleLook"]
    assert out.clip("Idle") is human.clip("Idle")
    assert out.clip("IdleLook").duration == human.clip("Idle").duration
    assert report.clips[0].output_name == "IdleLook"


# ---------------------------------------------------------------------------- limits
def test_limits_hold_exactly_and_are_reported(human: Asset, tmp_path: Path) -> None:
    out, report = la.run(human, la.LookAtOptions(clip="Walk", target=(2.0, 1.2, 1.0),
                                                 max_angle=10.0, new_name="WalkLook"))
    c = report.clips[0]
    assert c.limit_bound["Head"] > 0 and c.frames_limited > 0
    assert c.residual_max > 1.0  # the limits keep the head from reaching the target
    assert all(v <= 10.0 for v in c.max_added.values())
    loaded = _save_load(out, tmp_path / "limited.glb")
    sk = loaded.skeletons[0]
    new = loaded.clip("WalkLook")
    added = _added(sk, loaded.clip("Walk"), new, _dense(new), CHAIN)
    for name, a in added.items():
        assert a.max() <= 10.0, (name, a.max() - 10.0)  # hard: stored float32, between keys
    assert added["Head"].max() > 9.99  # and they bind


def test_per_joint_limits(human: Asset) -> None:
    opts = la.LookAtOptions(clip="Idle", target=(-2.0, 1.6, 1.0),
                            limits={"Head": 20.0, "Neck": 5.0})
    out, report = la.run(human, opts)
    c = report.clips[0]
    assert c.limits == pytest.approx([20.0, 5.0, 60.0, 60.0])
    sk = human.skeletons[0]
    added = _added(sk, human.clip("Idle"), out.clip("Idle"), _dense(out.clip("Idle")), CHAIN)
    assert added["Neck"].max() <= 5.0 and added["Head"].max() <= 20.0
    assert c.limit_bound["Neck"] == c.frames and c.limit_bound["Head"] == c.frames
    assert c.limit_bound["Spine2"] == 0


# ---------------------------------------------------------------------------- weights
def test_weights_shape_the_distribution(human: Asset) -> None:
    far = (50.0, 1.6, 86.6)  # 100 m away, 30 degrees to the left: no parallax
    _, report = la.run(human, la.LookAtOptions(clip="Idle", target=far))
    c = report.clips[0]
    added = [c.mean_added[n] for n in CHAIN]
    assert added[0] > added[1] > added[2] > added[3] > 0
    total = sum(added)
    shares = np.asarray(c.shares)
    assert shares == pytest.approx(np.array([1.0, 0.6, 0.3, 0.15]) / 2.05)
    assert np.abs(np.asarray(added) / total - shares).max() < 0.01 * shares.min()
    assert c.share_error < 1e-6
    # a target 2 m away: the shares stay exact despite the parallax (the turn is solved for)
    out, report = la.run(human, la.LookAtOptions(clip="Idle", target=FRONT_SIDE))
    c = report.clips[0]
    assert c.share_error < 1e-6
    sk = human.skeletons[0]
    times = out.clip("Idle").key_times()
    added = np.stack(list(_added(sk, human.clip("Idle"), out.clip("Idle"), times,
                                 CHAIN).values()), axis=-1)  # (F, 4) degrees, independently
    assert np.abs(added / added.sum(axis=1, keepdims=True) - shares).max() < 0.01 * shares.min()
    # equal weights, equal shares
    _, report = la.run(human, la.LookAtOptions(clip="Idle", target=far,
                                               weights=(1.0, 1.0, 1.0, 1.0)))
    added = np.asarray([report.clips[0].mean_added[n] for n in CHAIN])
    assert added / added.sum() == pytest.approx([0.25] * 4, abs=0.005)


def test_global_weight_scales_the_gaze(human: Asset) -> None:
    _, full = la.run(human, la.LookAtOptions(clip="Idle", target=(50.0, 1.6, 86.6)))
    _, half = la.run(human, la.LookAtOptions(clip="Idle", target=(50.0, 1.6, 86.6),
                                             weight=0.5))
    for n in CHAIN:
        assert half.clips[0].mean_added[n] == pytest.approx(0.5 * full.clips[0].mean_added[n],
                                                            rel=0.01)
    _, zero = la.run(human, la.LookAtOptions(clip="Idle", target=FRONT_SIDE, weight=0.0))
    assert max(zero.clips[0].max_added.values()) < 1e-6


# ---------------------------------------------------------------------------- moving targets
def _with_moving_target() -> tuple[Asset, np.ndarray, np.ndarray]:
    """The humanoid with a ``Target`` node (scene root) swinging side to side in front of it,
    animated by the clip ``Watch`` (the idle plus the target's translation)."""
    doc, binary = humanoid_document()
    index = len(doc["nodes"])
    doc["nodes"].append({"name": "Target", "translation": [0.0, 1.6, 2.0]})
    doc["scenes"][0]["nodes"].append(index)
    asset = load_bytes(glb_bytes(doc, binary), source_name="<humanoid+target>")
    sk = asset.skeletons[0]
    idle = idle_clip(sk)
    times = idle.key_times()
    points = np.stack([1.5 * np.sin(np.pi * times), 1.6 + 0.3 * np.cos(np.pi * times),
                       np.full_like(times, 2.0)], axis=-1)
    watch = Clip("Watch", (*idle.tracks, Track(index, "translation", times, points)))
    return asset.with_clips([watch]), times, points


def test_moving_target_node_is_followed(tmp_path: Path) -> None:
    asset, times, points = _with_moving_target()
    out, report = la.run(asset, la.LookAtOptions(clip="Watch", target_node="Target"))
    c = report.clips[0]
    assert c.residual_max < 1e-6 and c.target == "node 'Target'"
    loaded = _save_load(out, tmp_path / "watch.glb")
    sk = loaded.skeletons[0]
    clip = loaded.clip("Watch")
    res = _gaze_residual(sk, clip, times, points)
    assert res.max() < 0.5
    fwd = _world(sk, clip, times)[:, sk.find("Head"), :3, 2]  # the head's +Z in world
    side = np.abs(points[:, 0]) > 0.3
    assert np.all(np.sign(fwd[side, 0]) == np.sign(points[side, 0]))  # it turns both ways


def test_target_track_is_followed(human: Asset) -> None:
    track = la.TargetTrack([0.0, 1.0, 2.0], [[-1.0, 1.7, 2.0], [1.0, 1.2, 2.0],
                                             [0.0, 2.5, 1.0]])
    out, report = la.run(human, la.LookAtOptions(clip="Idle", target_track=track))
    assert report.clips[0].residual_max < 1e-6
    times = _dense(out.clip("Idle"))
    res = _gaze_residual(human.skeletons[0], out.clip("Idle"), times, track.sample(times))
    assert res.max() < 0.5


# ---------------------------------------------------------------------------- continuity
def _angular_velocity(q: np.ndarray, dt: float) -> np.ndarray:
    """``(F-1, n, 3)`` rad/s between consecutive rotations ``(F, n, 4)``."""
    d = quat.ensure_positive_w(quat.mul(q[1:], quat.conj(q[:-1])))
    s = np.linalg.norm(d[..., :3], axis=-1, keepdims=True)
    ang = 2.0 * np.arctan2(s, d[..., 3:4])
    return np.where(s > 1e-12, d[..., :3] / np.where(s > 1e-12, s, 1.0), 0.0) * ang / dt


def _velocity_jump(sk: Skeleton, clip: Clip, start: float, end: float) -> float:
    dt = 1.0 / 120.0
    times = np.arange(start, end + 1e-9, dt)
    q = clip.sample(sk, times).rotation[:, [sk.find(n) for n in CHAIN]]
    w = _angular_velocity(q, dt)
    return float(np.linalg.norm(np.diff(w, axis=0), axis=-1).max())


def test_blend_in_and_out_are_smooth(human: Asset) -> None:
    target = (1.0, 1.7, 1.5)
    opts = la.LookAtOptions(clip="Idle", target=target, start=0.3, end=1.7, blend_in=0.5,
                            blend_out=0.5)
    out, report = la.run(human, opts)
    c = report.clips[0]
    sk = human.skeletons[0]
    clip = out.clip("Idle")
    jump = _velocity_jump(sk, clip, 0.0, 2.0)
    source_jump = _velocity_jump(sk, human.clip("Idle"), 0.0, 2.0)
    assert jump < source_jump + 1.0, (jump, source_jump)  # rad/s per 1/120 s sample
    # an abrupt start (no blend) is what the measure catches
    abrupt, _ = la.run(human, la.LookAtOptions(clip="Idle", target=target, start=0.3))
    assert _velocity_jump(sk, abrupt.clip("Idle"), 0.0, 2.0) > 3.0
    # no gaze outside the window, full gaze between the ramps
    outside = np.array([0.0, 0.1, 0.2, 1.8, 1.9, 2.0])
    added = _added(sk, human.clip("Idle"), clip, outside, CHAIN)
    assert max(a.max() for a in added.values()) < 1e-6
    inside = np.linspace(0.8, 1.2, 13)
    assert _gaze_residual(sk, clip, inside, np.asarray(target)).max() < 0.5
    assert c.full_weight_frames > 0 and c.residual_max < 1e-6
    w = la.blend_weights(np.array([0.3, 0.55, 0.8, 1.2, 1.45, 1.7]), 0.3, 1.7, 0.5, 0.5)
    assert w == pytest.approx([0.0, 0.5, 1.0, 1.0, 0.5, 0.0])


def test_target_circling_behind_never_flips(human: Asset) -> None:
    for steps in (72, 360):  # 5 and 1 degrees per frame
        times = np.linspace(0.0, 2.0, steps + 1)
        ang = np.linspace(0.0, 2.0 * np.pi, steps + 1)
        points = np.stack([2 * np.sin(ang), np.full_like(ang, 1.62), 2 * np.cos(ang)], -1)
        opts = la.LookAtOptions(clip="Idle", target_track=la.TargetTrack(times, points),
                                rate=steps / 2.0)
        out, report = la.run(human, opts)
        c = report.clips[0]
        assert c.faded_frames > 0  # the target went behind
        step = 360.0 / steps
        sk = human.skeletons[0]
        q = out.clip("Idle").sample(sk, times).rotation[:, [sk.find(n) for n in CHAIN]]
        jumps = np.degrees(quat.angle(q[1:], q[:-1])).max(axis=0)
        assert np.all(jumps <= step + 1.0), (step, jumps)
        assert max(c.max_step.values()) <= step + 1.0
        # in front (within the limits) the target is reached
        front = np.abs((np.degrees(ang) + 180.0) % 360.0 - 180.0) < 90.0
        res = _gaze_residual(sk, out.clip("Idle"), times[front], points[front])
        assert res.max() < 0.5


def test_target_passing_over_the_head_is_continuous(human: Asset) -> None:
    a = np.linspace(0.0, np.pi, 91)  # 2 degrees per frame, front, up, behind
    times = np.linspace(0.0, 2.0, 91)
    points = np.stack([np.full_like(a, 0.02), 1.6 + 3 * np.sin(a), 3 * np.cos(a)], -1)
    out, _ = la.run(human, la.LookAtOptions(
        clip="Idle", target_track=la.TargetTrack(times, points), rate=45.0))
    sk = human.skeletons[0]
    q = out.clip("Idle").sample(sk, times).rotation[:, [sk.find(n) for n in CHAIN]]
    assert np.all(np.isfinite(q))
    jumps = np.degrees(quat.angle(q[1:], q[:-1])).max(axis=0)
    assert np.all(jumps <= 2.0 + 1.0), jumps
    up = np.abs(np.degrees(a) - 90.0) < 20.0  # near the up axis, within the reach
    assert _gaze_residual(sk, out.clip("Idle"), times[up], points[up]).max() < 0.5


# ---------------------------------------------------------------------------- the rig
def test_head_forward_axis_is_detected_as_plus_z(human: Asset) -> None:
    sk = human.skeletons[0]
    fwd, label = la.detect_forward(sk, sk.find("Head"))
    assert label == "+z" and np.array_equal(fwd, [0.0, 0.0, 1.0])
    assert [sk.names[b] for b in la.find_chain(sk)] == CHAIN


def test_fox_auto_chain_reaches_the_target(tmp_path: Path) -> None:
    src = _shared("Fox.glb")
    fox = animtool.load(src)
    sk = fox.skeletons[0]
    assert [sk.names[b] for b in la.find_chain(sk)] == \
        ["b_Head_05", "b_Neck_04", "b_Spine02_03", "b_Spine01_02"]
    fwd, _ = la.detect_forward(sk, sk.find("b_Head_05"))
    rest = sk.rest_world_matrices()[sk.find("b_Head_05"), :3, :3]
    assert rest @ fwd == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)  # facing +Z at rest
    target = np.array([60.0, 70.0, 200.0])  # scene units: the fox is ~60 tall, facing +Z
    out, report = la.run(fox, la.LookAtOptions(clip="Walk", target=tuple(target)))
    c = report.clips[0]
    assert sum(c.limit_bound.values()) == 0 and c.residual_max < 1e-3
    loaded = _save_load(out, tmp_path / "fox.glb")
    clip = loaded.clip("Walk")
    res = _gaze_residual(loaded.skeletons[0], clip, _dense(clip), target, "b_Head_05", fwd)
    assert res.max() < 0.5, res.max()
    assert clip.duration == fox.clip("Walk").duration


@khronos.requires_validator
def test_outputs_pass_the_validator(human: Asset, tmp_path: Path) -> None:
    src = tmp_path / "human.glb"
    animtool.save(human, src)
    out, _ = la.run(animtool.load(src), la.LookAtOptions(clip="Walk", target=FRONT_SIDE,
                                                         new_name="WalkLook", blend_in=0.3))
    dst = tmp_path / "human_look.glb"
    animtool.save(out, dst)
    assert khronos.new_problems(khronos.validate(src), khronos.validate(dst)) == []
    if (SHARED_GLTF / "Fox.glb").is_file():
        fox = SHARED_GLTF / "Fox.glb"
        out, _ = la.run(animtool.load(fox), la.LookAtOptions(clip="Survey",
                                                             target=(0.0, 60.0, 200.0)))
        dst = tmp_path / "fox_look.glb"
        animtool.save(out, dst)
        assert khronos.new_problems(khronos.validate(fox), khronos.validate(dst)) == []


SHARED_CASES = [  # file, clip, target (scene units: in front and to the side), head chain
    ("Fox.glb", "Survey", (0.0, 60.0, 150.0),
     ["b_Head_05", "b_Neck_04", "b_Spine02_03", "b_Spine01_02"]),
    ("Wizard.glb", "Idle", (1.0, 2.2, 2.0), ["Head", "Neck", "Torso", "Abdomen"]),
    ("CesiumMan.glb", "animation_0", (0.5, 1.3, 2.0),
     ["Skeleton_neck_joint_2", "Skeleton_neck_joint_1", "torso_joint_3",
      "Skeleton_torso_joint_2"]),
]


@pytest.mark.parametrize(("name", "clip_name", "target", "chain"), SHARED_CASES)
def test_shared_rigs(name: str, clip_name: str, target, chain, tmp_path: Path) -> None:
    src = _shared(name)
    asset = animtool.load(src)
    out, report = la.run(asset, la.LookAtOptions(clip=clip_name, target=target,
                                                 new_name="Look"))
    c = report.clips[0]
    assert c.chain == chain
    assert sum(c.limit_bound.values()) == 0 and c.share_error < 1e-4
    loaded = _save_load(out, tmp_path / name.replace(".glb", "_look.glb"))
    sk = loaded.skeletons[0]
    new, src_clip = loaded.clip("Look"), loaded.clip(clip_name)
    times = _dense(new)
    res = _gaze_residual(sk, new, times, np.asarray(target), chain[0], c.forward)
    assert res.max() < 0.5, res.max()
    added = _added(sk, src_clip, new, new.key_times(), chain)
    a = np.stack([added[n] for n in chain], axis=-1)
    turned = a.sum(axis=1) > 1.0
    assert np.abs(a[turned] / a[turned].sum(axis=1, keepdims=True) - c.shares).max() < \
        0.01 * min(c.shares)  # within 1% of each weight share, after float32 storage
    assert new.duration == src_clip.duration
    chain_nodes = {int(sk.nodes[sk.find(n)]) for n in chain}
    pa, pb = src_clip.sample(sk, times), new.sample(sk, times)
    others = [i for i in range(sk.bone_count) if int(sk.nodes[i]) not in chain_nodes]
    assert np.array_equal(pa.rotation[:, others], pb.rotation[:, others])
    assert np.array_equal(pa.translation, pb.translation) and np.array_equal(pa.scale, pb.scale)


# ---------------------------------------------------------------------------- properties
@settings(max_examples=25, deadline=None)
@given(yaw=st.floats(-100.0, 100.0), pitch=st.floats(-60.0, 60.0),
       distance=st.floats(1.0, 8.0), offset=st.booleans())
def test_reachable_targets_are_reached(human: Asset, yaw: float, pitch: float,
                                       distance: float, offset: bool) -> None:
    y, p = math.radians(yaw), math.radians(pitch)
    direction = np.array([math.sin(y) * math.cos(p), math.sin(p), math.cos(y) * math.cos(p)])
    target = tuple(np.array([0.0, 1.62, 0.05]) + distance * direction)
    eye = (0.0, 0.08, 0.1) if offset else (0.0, 0.0, 0.0)
    _, report = la.run(human, la.LookAtOptions(clip="Idle", target=target, max_angle=180.0,
                                               eye_offset=eye))
    c = report.clips[0]
    assert sum(c.limit_bound.values()) == 0 and c.unreachable_frames == 0
    assert c.residual_max < 1e-6, (target, c.residual_max)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-5.0, 5.0), min_size=12, max_size=12))
def test_aim_rotation_puts_the_eye_line_through_the_goal(v: list[float]) -> None:
    pivot, eye, fwd, goal = (np.asarray(v[i:i + 3])[None] for i in range(0, 12, 3))
    if np.linalg.norm(fwd) < 0.1:
        return
    fwd = fwd / np.linalg.norm(fwd)
    rot, ok = la.aim_rotation(pivot, eye, fwd, goal)
    if not ok[0]:
        return
    e2 = pivot + quat.rotate(rot, eye - pivot)
    f2 = quat.rotate(rot, fwd)
    to = goal - e2
    if np.linalg.norm(to) < 1e-6:
        return
    along = np.sum(to * f2) / np.linalg.norm(to)
    assert along == pytest.approx(1.0, abs=1e-9)


def test_reach_and_fade() -> None:
    assert math.degrees(la.reach([1.0, 0.6, 0.3, 0.15], np.radians([60.0] * 4))) == \
        pytest.approx(60.0 * 2.05, rel=1e-9)
    assert la.reach([1.0, 1.0], np.radians([180.0, 180.0])) == math.pi
    theta = np.linspace(0.0, math.pi, 1001)
    h = la.fade_angle(theta, math.radians(120.0))
    assert h[-1] == 0.0 and np.all(np.abs(np.diff(h)) <= 2.0 * np.diff(theta) + 1e-12)
    assert np.array_equal(h[theta <= math.radians(120.0)], theta[theta <= math.radians(120.0)])


# ---------------------------------------------------------------------------- performance
def test_solver_speed_on_10000_frames(human: Asset) -> None:
    sk = human.skeletons[0]
    long = idle_clip(sk, duration=9999 / 30.0, fps=30.0, name="Long")
    asset = human.add_clip(long)
    times = np.linspace(0.0, long.end, 50)
    points = np.stack([2 * np.sin(times), np.full_like(times, 1.7), 2 + np.cos(times)], -1)
    began = time.perf_counter()
    _, report = la.run(asset, la.LookAtOptions(clip="Long",
                                               target_track=la.TargetTrack(times, points)))
    seconds = time.perf_counter() - began
    c = report.clips[0]
    print(f"look_at solver: {c.frames} frames in {c.solve_seconds * 1e3:.1f} ms "
          f"({c.solve_fps:.0f} frames/s); whole pass {seconds:.2f} s")
    assert c.frames >= 10000 and c.residual_max < 1e-6  # speed: benchmarks/bench_look_at.py


# ---------------------------------------------------------------------------- bad input
def _usage(asset: Asset, **kw) -> str:
    with pytest.raises(UsageError) as exc:
        la.run(asset, la.LookAtOptions(**kw))
    return str(exc.value)


def test_bad_options_are_all_reported(human: Asset) -> None:
    msg = _usage(human, clip="Idle", target=FRONT_SIDE, target_node="Head", weight=1.5,
                 max_angle=0.0, blend_in=-1.0, forward="+w")
    assert msg.startswith("look_at: ")
    for part in ("target: expected exactly one of", "weight: expected a number in [0, 1]",
                 "max_angle: expected degrees in (0, 180]", "blend_in: expected seconds >= 0",
                 "forward: expected auto"):
        assert part in msg, msg
    assert "no clip named 'Jog'; the asset has 'Idle', 'Walk', 'Run', 'TurnLeft'" in \
        _usage(human, clip="Jog", target=FRONT_SIDE)
    assert "already has a clip named 'Walk'" in \
        _usage(human, clip="Idle", target=FRONT_SIDE, new_name="Walk")
    assert "start: expected seconds within the clip's range [0, 2], got 3" in \
        _usage(human, clip="Idle", target=FRONT_SIDE, start=3.0)
    assert "blend_in + blend_out: expected at most" in \
        _usage(human, clip="Idle", target=FRONT_SIDE, blend_in=1.5, blend_out=1.0)


def test_bad_chains_list_candidates(human: Asset) -> None:
    msg = _usage(human, clip="Idle", target=FRONT_SIDE, chain=("Head", "Nek"))
    assert "chain: no bone named 'Nek'; candidates:" in msg and "Neck" in msg
    msg = _usage(human, clip="Idle", target=FRONT_SIDE, chain=("Spine1", "Head"))
    assert "'Head' is not an ancestor of 'Spine1'" in msg
    msg = _usage(human, clip="Idle", target=FRONT_SIDE, chain=("Head", "Neck"),
                 weights=(1.0, 0.5, 0.2))
    assert "weights: expected one per chain joint (2)" in msg
    msg = _usage(human, clip="Idle", target=FRONT_SIDE, limits={"LeftHand": 10.0})
    assert "limits: 'LeftHand' not in the chain (Head, Neck, Spine2, Spine1)" in msg


def test_bad_target_nodes(human: Asset) -> None:
    assert "no node named 'Targt'" in _usage(human, clip="Idle", target_node="Targt")
    msg = _usage(human, clip="Idle", target_node="LeftHand")
    assert "'LeftHand' moves with the chain (it is below 'Spine1')" in msg


def test_rig_without_a_head_chain_fails_listing_candidates() -> None:
    sk = Skeleton(names=("Armature", "Bone", "Bone.001"), parents=np.array([-1, 0, 1]),
                  nodes=np.arange(3),
                  rest_translation=np.array([[0, 0, 0], [0, 1, 0], [0, 1, 0]], dtype=float),
                  rest_rotation=np.tile(quat.IDENTITY, (3, 1)), rest_scale=np.ones((3, 3)))
    wave = quat.from_axis_angle([[0.0, 1.0, 0.0]] * 2, [0.0, 0.2])
    asset = new_asset(sk, [Clip("Wave", (Track(1, "rotation", [0.0, 1.0], wave),))])
    with pytest.raises(PassError, match=r"no head chain found .*candidates: Armature, Bone, "
                                        r"Bone\.001"):
        la.run(asset, la.LookAtOptions(clip="Wave", target=(0.0, 1.0, 2.0)))
    _, report = la.run(asset, la.LookAtOptions(clip="Wave", target=(0.0, 1.0, 2.0),
                                               chain=("Bone.001", "Bone")))
    assert report.clips[0].residual_max < 1e-6


@pytest.mark.parametrize(("data", "message"), [
    ([1, 2], "expected an object with 'times' and 'points', got list"),
    ({"times": [0, 1]}, "missing 'points'"),
    ({"times": [0, "a"], "points": [[0, 0, 0], [1, 1, 1]]}, "'times' must be a list of numbers"),
    ({"times": [0, 1], "points": [[0, 0, 0], [1, 1]]}, "(point 1 is [1, 1])"),
    ({"times": [0, 1, 2], "points": [[0, 0, 0], [1, 1, 1]]},
     "expected as many points as times, got 2 points and 3 times"),
    ({"times": [1, 0], "points": [[0, 0, 0], [1, 1, 1]]},
     "expected non-decreasing times, got 1 then 0"),
    ({"times": [], "points": []}, "expected at least one time"),
    ({"times": [0, float("nan")], "points": [[0, 0, 0], [1, 1, 1]]},
     "expected finite times and points"),
])
def test_target_track_json_errors(data, message: str) -> None:
    with pytest.raises(UsageError) as exc:
        la.target_track_from_json(data)
    assert message in str(exc.value) and str(exc.value).startswith("look_at: target track")
