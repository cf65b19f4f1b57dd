"""core.ragdoll: the body model (capsules, masses, roles, limits, MJCF), hand-computed cases."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import animtool
from animtool.core import quat
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track
from animtool.core.ragdoll import (
    DEFAULT_LIMIT,
    LIMIT_MARGIN,
    SkinMesh,
    bone_roles,
    build_model,
    capsule_volume,
    default_mass,
    hinge_angle,
    log_map,
    mean_rotation,
    physical_bones,
)
from animtool.core.skeleton import Skeleton, SkinBinding

HUMANOID = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"


def _skeleton(names: tuple[str, ...], parents: list[int], offsets: list[list[float]],
              skin: bool = True) -> Skeleton:
    b = len(names)
    t = np.asarray(offsets, dtype=float)
    r = np.tile([0.0, 0.0, 0.0, 1.0], (b, 1))
    sk = Skeleton(names, np.asarray(parents), np.arange(b), t, r, np.ones((b, 3)))
    if not skin:
        return sk
    ibm = np.linalg.inv(sk.rest_world_matrices())
    return Skeleton(names, np.asarray(parents), np.arange(b), t, r, np.ones((b, 3)),
                    (SkinBinding(0, "skin", np.arange(b), ibm),))


def _still(sk: Skeleton, duration: float = 1.0) -> Clip:
    times = np.array([0.0, duration])
    return Clip("Still", tuple(Track(i, "rotation", times, np.tile(sk.rest_rotation[i], (2, 1)))
                               for i in range(sk.bone_count)))


def test_masses_share_the_total_by_volume_and_default_mass_scales_with_height() -> None:
    assert math.isclose(default_mass(1.75), 70.0)
    assert math.isclose(default_mass(0.875), 70.0 / 8)
    asset = animtool.load(HUMANOID)
    sk, clip = asset.skeletons[0], asset.clip("Walk")
    model = build_model(sk, clip, 0.5, asset.clips, total_mass=80.0)
    masses = np.array([b.mass for b in model.bodies])
    assert math.isclose(masses.sum(), 80.0)
    assert model.total_mass == 80.0
    vol = np.array([b.volume for b in model.bodies])
    big = masses > 1.01 * masses.min()  # bodies above the floor share by volume
    ratio = masses[big] / vol[big]
    assert np.allclose(ratio, ratio[0])
    default = build_model(sk, clip, 0.5, asset.clips)
    assert math.isclose(default.total_mass, default_mass(sk.rig_height()))


def test_capsule_volume() -> None:
    assert math.isclose(capsule_volume(1.0, 0.0), 4.0 / 3.0 * math.pi)
    assert math.isclose(capsule_volume(0.5, 2.0), math.pi * 0.25 * 2 + 4 / 3 * math.pi / 8)


def test_radius_from_skinned_vertices_on_a_cylinder() -> None:
    """Vertices on a cylinder of radius 0.1 around a 1 m bone give a 0.1 capsule radius."""
    sk = _skeleton(("a", "b", "c"), [-1, 0, 1], [[0, 0, 0], [0, 1.0, 0], [0, 1.0, 0]])
    ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ys = np.linspace(0.05, 0.95, 10)
    ring = np.stack([0.1 * np.cos(ang), np.zeros_like(ang), 0.1 * np.sin(ang)], axis=1)
    pts = np.concatenate([ring + np.array([0.0, y, 0.0]) for y in ys])
    mesh = SkinMesh(0, pts, np.zeros((len(pts), 4), dtype=np.int64),
                    np.tile([1.0, 0, 0, 0], (len(pts), 1)))
    clip = _still(sk)
    model = build_model(sk, clip, 0.0, [clip], meshes=(mesh,))
    a = model.bodies[model.body_of_bone(0)]
    assert a.radius_source == "skin" and math.isclose(a.radius, 0.1, rel_tol=1e-9)
    seg = a.segment
    assert np.allclose(seg[0], [0, 0.1, 0]) and np.allclose(seg[1], [0, 0.9, 0])  # inside
    b = model.bodies[model.body_of_bone(1)]
    assert b.radius_source == "bone length"  # no vertex of its own


def test_fingers_face_and_end_sites_are_not_simulated() -> None:
    names = ("Hips", "Spine", "Head", "HeadTop_End", "LeftEye", "Jaw", "LeftHand",
             "LeftHandIndex1", "LeftHandIndex2")
    sk = _skeleton(names, [-1, 0, 1, 2, 2, 2, 1, 6, 7],
                   [[0, 1, 0], [0, .2, 0], [0, .4, 0], [0, .2, 0], [.03, .1, .08],
                    [0, -.05, .05], [.5, .2, 0], [.08, 0, 0], [.03, 0, 0]])
    phys = physical_bones(sk)
    assert [n for n, p in zip(names, phys, strict=True) if p] == ["Hips", "Spine", "Head",
                                                                   "LeftHand"]


def test_roles_of_the_sample_humanoid() -> None:
    sk = animtool.load(HUMANOID).skeletons[0]
    roles = {sk.names[i]: r for i, r in bone_roles(sk).items()}
    assert roles["LeftForeArm"] == "elbow" and roles["RightLeg"] == "knee"
    assert roles["LeftUpLeg"] == "upper_leg" and roles["LeftArm"] == "upper_arm"
    assert roles["Spine1"] == "spine" and roles["Head"] == "head"


def test_limits_hold_the_clips_poses_and_default_for_still_joints() -> None:
    asset = animtool.load(HUMANOID)
    sk = asset.skeletons[0]
    for name, at in (("Walk", 0.7), ("Run", 0.3), ("Idle", 1.0)):
        clip = asset.clip(name)
        model = build_model(sk, clip, at, asset.clips)
        pose = clip.sample(sk, np.linspace(clip.start, clip.end, 31))
        w = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
        from animtool.core.transform import matrix_to_trs

        rq = matrix_to_trs(w)[1]
        for b in model.bodies:
            if b.joint == "free":
                continue
            p = model.bodies[b.parent].bone
            off = quat.mul(quat.conj(b.reference), quat.mul(quat.conj(rq[:, p]), rq[:, b.bone]))
            if b.joint == "ball":
                assert quat.angle(off).max() <= b.limit[0] - LIMIT_MARGIN + 1e-6 or \
                    b.limit_source != "clips", b.name
            else:
                th = hinge_angle(off, b.axis)
                assert b.limit[0] + LIMIT_MARGIN - 1e-6 <= th.min(), b.name
                assert th.max() <= b.limit[1] - LIMIT_MARGIN + 1e-6, b.name
    still = _skeleton(("x", "y", "z"), [-1, 0, 1], [[0, 1, 0], [0, .5, 0], [0, .5, 0]], False)
    clip = _still(still)
    model = build_model(still, clip, 0.0, [clip])
    assert [b.limit for b in model.bodies[1:]] == [(DEFAULT_LIMIT,), (DEFAULT_LIMIT,)]
    assert [b.limit_source for b in model.bodies[1:]] == ["default", "default"]


def test_mjcf_is_deterministic_and_loads() -> None:
    mujoco = pytest.importorskip("mujoco")
    asset = animtool.load(HUMANOID)
    sk, clip = asset.skeletons[0], asset.clip("Walk")
    a = build_model(sk, clip, 0.7, asset.clips).mjcf(1 / 600)
    b = build_model(sk, clip, 0.7, asset.clips).mjcf(1 / 600)
    assert a == b and a.startswith("<mujoco")
    model = mujoco.MjModel.from_xml_string(a)
    assert model.nbody == 1 + sum(physical_bones(sk))
    odd = _skeleton(('a"<b', "c&d"), [-1, 0], [[0, 1, 0], [0, .5, 0]], False)
    clip = _still(odd)
    text = build_model(odd, clip, 0.0, [clip]).mjcf(0.002)
    assert mujoco.MjModel.from_xml_string(text).body('a"<b').id == 1


def test_hub_bones_above_the_legs_are_carriers() -> None:
    """Wizard-like: ``Root`` (at the feet) carries ``Body`` from which the legs hang."""
    names = ("Root", "Body", "Hips", "Spine", "UpperLeg.L", "LowerLeg.L", "UpperLeg.R",
             "LowerLeg.R")
    sk = _skeleton(names, [-1, 0, 1, 2, 1, 4, 1, 6],
                   [[0, 0, 0], [0, 1, 0], [0, .05, 0], [0, .3, 0], [.1, 0, 0], [0, -.5, 0],
                    [-.1, 0, 0], [0, -.5, 0]])
    phys = physical_bones(sk)
    assert not phys[0] and phys[1:].all()


@settings(max_examples=60, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(-1, 1), st.floats(-1, 1), st.floats(0.1, 1))
def test_hinge_angle_and_log_map(theta: float, x: float, y: float, z: float) -> None:
    axis = np.array([x, y, z]) / np.linalg.norm([x, y, z])
    q = quat.from_axis_angle(axis, theta)
    assert math.isclose(float(hinge_angle(q, axis)), theta, abs_tol=1e-9)
    assert math.isclose(float(hinge_angle(-q, axis)), theta, abs_tol=1e-9)
    assert np.allclose(log_map(q), axis * theta, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3))
def test_mean_rotation_is_double_cover_aware(v: list[float]) -> None:
    base = quat.from_axis_angle([0.0, 1.0, 0.0], 0.7)
    small = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.asarray(v))  # (3, 4)
    samples = quat.mul(base, np.concatenate([small, quat.conj(small)]))
    samples[::2] *= -1  # flip signs: the same rotations
    m = mean_rotation(samples)
    assert float(quat.angle(m, base)) < 1e-9
    assert Asset is not None  # the data model stays importable beside the physics
