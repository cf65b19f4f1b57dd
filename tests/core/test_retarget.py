"""Retargeting math: identity, rotated rests, CMU mocap onto the shared humanoids.

Verdicts are measured twice: with :func:`animtool.metrics.retarget_direction_error` (what the
report uses) and independently, by sampling the baked result with ``Clip.sample`` and
``Skeleton.world_matrices`` and comparing world directions of hand-picked joint pairs (all these
rigs stand Y-up facing +Z, so no alignment is needed), hips path lengths against a leg-length
ratio computed here from bone lengths, and foot heights against the rest.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from core.retarget_assets import (
    BVH,
    HUMANOIDS,
    SAMPLE,
    TARGETS,
    limb_pairs,
    load,
    need,
    rig_of,
)
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

from animtool.core import quat, retarget
from animtool.core.clip import Clip, bake_tracks
from animtool.core.humanoid_map import map_humanoid
from animtool.core.skeleton import SkinBinding
from animtool.metrics import retarget_direction_error

TRUNK = {  # hips -> neck (or head top): the spine as a whole
    "cmu": ("Hips", "Neck1"), "cmu131": ("Hips", "Neck"), "sample": ("Hips", "Neck"),
    "mannequiny": ("pelvis", "neck_01"), "cesiumman": ("Skeleton_torso_joint_1",
                                                       "Skeleton_neck_joint_1"),
    "knight": ("hips", "head"), "kenney": ("root", "antenna"),
}
HEAD = {"cmu": ("Head", "Head_End"), "cmu131": ("Head", "Head_End"),
        "sample": ("Head", "HeadTop_End")}
FEET = {
    "sample": ["LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"],
    "mannequiny": ["foot.l", "foot.r", "ball.l", "ball.r"],
    "cesiumman": ["leg_joint_L_3", "leg_joint_R_3", "leg_joint_L_5", "leg_joint_R_5"],
    "knight": ["foot.l", "foot.r", "toes.l", "toes.r"], "kenney": ["leg-left", "leg-right"],
}
LEGS = {  # thigh, shin, foot (left) for the leg-length ratio
    "cmu": ("LeftUpLeg", "LeftLeg", "LeftFoot"), "cmu131": ("LeftHip", "LeftKnee", "LeftAnkle"),
    "sample": ("LeftUpLeg", "LeftLeg", "LeftFoot"), "mannequiny": ("thigh.l", "calf.l", "foot.l"),
    "cesiumman": ("leg_joint_L_1", "leg_joint_L_2", "leg_joint_L_3"),
    "knight": ("upperleg.l", "lowerleg.l", "foot.l"),
}
SOURCE_FEET = {"cmu": ["LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"],
               "cmu131": ["LeftAnkle", "RightAnkle", "LeftToe", "RightToe"]}
SHORT_BVH = [p for p in BVH if p.name in ("09_01.bvh", "16_30.bvh", "131_03.bvh")]


def _naming(path) -> str:
    return "cmu131" if path.name.startswith("131") else "cmu"


def _run(src_sk, clip: Clip, dst_sk, *, scale_travel: bool = True, src_base=None,
         dst_base=None):
    src_base = retarget.bind_world(src_sk) if src_base is None else src_base
    dst_base = retarget.bind_world(dst_sk) if dst_base is None else dst_base
    sm = map_humanoid(src_sk, src_base[:, :3, 3]).roles
    dm = map_humanoid(dst_sk, dst_base[:, :3, 3]).roles
    sr, dr, pairing = retarget.prepare(src_sk, sm, src_base, dst_sk, dm, dst_base)
    times = clip.key_times()
    pose = clip.sample(src_sk, times)
    sw = src_sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    res = retarget.retarget_pose(src_sk, sw, sr, dst_sk, dr, pairing, sm, dm, scale_travel)
    baked = Clip("out", tuple(bake_tracks(dst_sk, times, res.pose, bones=range(dst_sk.bone_count))))
    out = baked.sample(dst_sk, times)  # played back as a player would
    dw = dst_sk.world_matrices(out.translation, out.rotation, out.scale)
    return sw, dw, res, (sm, sr, dm, dr)


def _dirs(world: np.ndarray, sk, pairs) -> np.ndarray:
    idx = [(sk.find(a), sk.find(b)) for a, b in pairs]
    d = np.stack([world[:, b, :3, 3] - world[:, a, :3, 3] for a, b in idx], axis=1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


# ---------------------------------------------------------------------------- identity
def test_onto_its_own_rig_is_the_identity() -> None:
    asset = load(SAMPLE)
    sk = rig_of(asset)
    h = sk.rig_height()
    for clip in asset.clips:
        sw, dw, res, _ = _run(sk, clip, sk)
        assert res.ratio == pytest.approx(1.0, abs=1e-12)
        assert np.abs(dw[..., :3, 3] - sw[..., :3, 3]).max() <= 1e-6 * h, clip.name
        assert np.abs(dw[..., :3, :3] - sw[..., :3, :3]).max() <= 1e-6


UNREAL = {"Hips": "pelvis", "Spine": "spine_01", "Spine1": "spine_02", "Spine2": "spine_03",
          "Neck": "neck_01", "Head": "head", "HeadTop_End": "head_end"}
for _s, _x in (("Left", "l"), ("Right", "r")):
    UNREAL |= {f"{_s}Shoulder": f"clavicle_{_x}", f"{_s}Arm": f"upperarm_{_x}",
               f"{_s}ForeArm": f"lowerarm_{_x}", f"{_s}Hand": f"hand_{_x}",
               f"{_s}UpLeg": f"thigh_{_x}", f"{_s}Leg": f"calf_{_x}", f"{_s}Foot": f"foot_{_x}",
               f"{_s}ToeBase": f"ball_{_x}"}


def _rerested(sk, rotations: dict[str, np.ndarray]):
    """``sk`` renamed to Unreal names with world rotations applied to some bones' rest (their
    subtree follows), and inverse bind matrices re-made for the new rest."""
    world = sk.rest_world_matrices()
    rest = sk.rest_rotation.copy()
    for name, q in rotations.items():
        b = sk.find(name)
        p = int(sk.parents[b])
        wp = quat.from_matrix(world[p, :3, :3] / np.linalg.norm(world[p, :3, :3], axis=0))
        rest[b] = quat.mul(quat.mul(quat.conj(wp), quat.mul(q, wp)), rest[b])
    new = dataclasses.replace(sk, names=tuple(UNREAL.get(n, n) for n in sk.names),
                              rest_rotation=rest, skins=())
    new_world = new.rest_world_matrices()
    skins = tuple(SkinBinding(s.index, s.name, s.joints, np.linalg.inv(new_world[s.joints]),
                              s.skeleton_node) for s in sk.skins)
    return dataclasses.replace(new, skins=skins)


def test_onto_renamed_rig_with_shoulders_rotated_30_degrees() -> None:
    """A-pose shoulders (30 degrees down about the forward axis): the source's world pose, joint
    positions and bone rotations, comes back within 1e-4 x rig height."""
    asset = load(SAMPLE)
    sk = rig_of(asset)
    h = sk.rig_height()
    down = np.radians(30.0)
    target = _rerested(sk, {"LeftShoulder": quat.from_axis_angle([0, 0, 1], -down),
                            "RightShoulder": quat.from_axis_angle([0, 0, 1], down)})
    assert target.names[target.find("clavicle_l")] == "clavicle_l"
    moved = target.rest_world_matrices()[target.find("hand_l"), :3, 3]
    assert moved[1] < sk.rest_world_matrices()[sk.find("LeftHand"), 1, 3] - 0.2  # really A-pose
    for clip in asset.clips:
        sw, dw, _, _ = _run(sk, clip, target)
        assert np.abs(dw[..., :3, 3] - sw[..., :3, 3]).max() <= 1e-4 * h, clip.name
        assert np.abs(dw[..., :3, :3] - sw[..., :3, :3]).max() <= 1e-4, clip.name


def test_onto_rig_with_shoulders_rotated_about_any_axis_keeps_joint_positions() -> None:
    asset = load(SAMPLE)
    sk = rig_of(asset)
    h = sk.rig_height()
    q = quat.from_axis_angle([0.3, 0.5, 0.8], np.radians(30.0))
    target = _rerested(sk, {"LeftShoulder": q, "RightShoulder": quat.conj(q)})
    sw, dw, _, _ = _run(sk, asset.clip("Walk"), target)
    assert np.abs(dw[..., :3, 3] - sw[..., :3, 3]).max() <= 1e-4 * h


@settings(max_examples=8, deadline=None, phases=[Phase.generate])
@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1),
                          st.floats(0.0, 60.0)), min_size=5, max_size=5))
def test_any_rest_rotation_of_upper_body_bones_is_compensated(rots) -> None:
    """Random rests (up to 60 degrees about any axis on the arms, 20 on the spine and neck) on
    arm, spine and neck bones: joint positions of the source's pose come back (rotations differ
    only by twist about the bones). (The spine and neck stay within 20 degrees each: a rest
    whose head leans more than 45 degrees from its hips is no humanoid the profile accepts,
    by design. Legs are left out: a rest with a bent knee lifts the foot off the ground the
    clearance is measured from.)"""
    asset = load(SAMPLE)
    sk = rig_of(asset)
    bones = ["LeftArm", "RightForeArm", "Spine1", "Neck", "LeftShoulder"]
    upright = {"Spine1", "Neck"}
    given_rots = {}
    for name, (x, y, z, deg) in zip(bones, rots, strict=True):
        axis = np.array([x, y, z])
        if np.linalg.norm(axis) < 1e-3:
            continue
        limit = deg / 3.0 if name in upright else deg
        given_rots[name] = quat.from_axis_angle(axis, np.radians(limit))
    target = _rerested(sk, given_rots)
    sw, dw, _, _ = _run(sk, asset.clip("Walk"), target)
    assert np.abs(dw[..., :3, 3] - sw[..., :3, 3]).max() <= 1e-4 * sk.rig_height()


def test_spread_maps_equal_chains_bone_for_bone_and_halves_between() -> None:
    rng = np.random.default_rng(3)
    d = quat.normalize(rng.normal(size=(7, 3, 4)))
    u = np.array([0.2, 0.5, 0.8])
    assert np.allclose(np.abs(quat.dot(retarget._spread(d, u, u), d)), 1.0)
    mid = retarget._spread(d, u, np.array([0.35]))[:, 0]
    assert np.allclose(quat.angle(mid, d[:, 0]), quat.angle(mid, d[:, 1]), atol=1e-9)


# ---------------------------------------------------------------------------- CMU onto rigs
def _pairs():
    return [(p, t) for p in SHORT_BVH for t in TARGETS
            if p.name != "131_03.bvh" or t in ("sample", "mannequiny")]


@pytest.mark.parametrize(("bvh", "rig"), _pairs(), ids=lambda v: getattr(v, "stem", v))
def test_cmu_onto_shared_humanoids(bvh, rig: str) -> None:
    src = load(need(bvh))
    src_sk = rig_of(src)
    dst_sk = rig_of(load(HUMANOIDS[rig]))
    sw, dw, _, (sm, sr, dm, dr) = _run(src_sk, src.clips[0], dst_sk)
    naming = _naming(bvh)
    h_t = dst_sk.rig_height()
    # 1. the metric the report uses
    pairs = retarget.direction_pairs(sm, sr, dm, dr)
    err = retarget_direction_error(sw, sr.axes, dw, dr.axes, pairs)
    for group in ("limbs", "spine"):
        if group in err:
            assert err[group]["median"] <= 2.0 and err[group]["p99"] <= 8.0, (group, err)
    assert "spine" in err and ("limbs" in err or rig == "kenney")
    # 2. independently: world directions of hand-picked joint pairs, and the trunk
    if limb_pairs(rig):
        a = _angles(_dirs(sw, src_sk, limb_pairs(naming)), _dirs(dw, dst_sk, limb_pairs(rig)))
        assert np.median(a) <= 2.0 and np.percentile(a, 99) <= 8.0, (np.median(a),
                                                                      np.percentile(a, 99))
    # the trunk (hips to neck) is a line over a bent spine, not a bone: each rig's spine curve
    # at rest shows in it, so it gets twice the bones' bound; the head is a bone
    trunk = _angles(_dirs(sw, src_sk, [TRUNK[naming]]), _dirs(dw, dst_sk, [TRUNK[rig]]))
    assert np.median(trunk) <= 4.0 and np.percentile(trunk, 99) <= 8.0
    if rig in HEAD:
        head = _angles(_dirs(sw, src_sk, [HEAD[naming]]), _dirs(dw, dst_sk, [HEAD[rig]]))
        assert np.median(head) <= 2.0 and np.percentile(head, 99) <= 8.0
    # 3. travel: hips path = source's x leg-length ratio (computed here from bone lengths)
    ratio = _leg(dst_sk, rig) / _leg(src_sk, naming) if rig in LEGS else \
        dst_sk.rig_height() / src_sk.rig_height()
    hs, ht = src_sk.find(TRUNK[naming][0]), dst_sk.find(TRUNK[rig][0])
    path_s = np.linalg.norm(np.diff(sw[:, hs, :3, 3], axis=0), axis=-1).sum()
    path_t = np.linalg.norm(np.diff(dw[:, ht, :3, 3], axis=0), axis=-1).sum()
    assert path_t == pytest.approx(path_s * ratio, rel=0.01)
    # 4. feet: not below the ground by more than 1% of rig height where the source's were not
    src_feet = [src_sk.find(n) for n in SOURCE_FEET[naming]]
    above = sw[:, src_feet, 1, 3].min(axis=1) >= 0.0
    feet = [dst_sk.find(n) for n in FEET[rig]]
    rest_h = retarget.bind_world(dst_sk)[feet, 1, 3]
    sink = (dw[:, feet, 1, 3] - np.maximum(rest_h, 0.0)).min(axis=1)
    assert sink[above].min() >= -0.01 * h_t, sink[above].min() / h_t


def _leg(sk, naming: str) -> float:
    w = retarget.bind_world(sk)[:, :3, 3]
    a, b, c = (sk.find(n) for n in LEGS[naming])
    return float(np.linalg.norm(w[b] - w[a]) + np.linalg.norm(w[c] - w[b]))


def test_no_scale_travel_keeps_the_source_path() -> None:
    src = load(need(SHORT_BVH[0]))
    src_sk = rig_of(src)
    dst_sk = rig_of(load(HUMANOIDS["knight"]))
    sw, dw, res, _ = _run(src_sk, src.clips[0], dst_sk, scale_travel=False)
    hs, ht = src_sk.find("Hips"), dst_sk.find("hips")
    flat_s = np.linalg.norm(np.diff(sw[:, hs, :3, 3][:, [0, 2]], axis=0), axis=-1).sum()
    flat_t = np.linalg.norm(np.diff(dw[:, ht, :3, 3][:, [0, 2]], axis=0), axis=-1).sum()
    assert flat_t == pytest.approx(flat_s, rel=1e-6)
    assert res.ratio < 0.6
