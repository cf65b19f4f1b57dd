"""The humanoid profile found on every humanoid rig in ../shared/assets, by name and by shape."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from core.retarget_assets import BVH, HUMANOIDS, SHARED, load, rig_of

from animtool.core.humanoid_map import (
    PROFILE,
    MapError,
    bone_side,
    map_humanoid,
    map_to_toml,
    parse_map,
    stem,
)

# roles each rig really has no bone for (checked by eye on the rest pose)
ABSENT = {
    "sample": set(),
    "mannequiny": set(),
    "cesiumman": {"left_shoulder", "right_shoulder"},  # arm chains start at the upper arm
    "wizard": {"left_foot", "right_foot", "left_toes", "right_toes"},  # feet are IK controls
    "greenman": {"neck", "left_shoulder", "right_shoulder", "left_upper_arm", "right_upper_arm",
                 "left_lower_arm", "right_lower_arm", "left_foot", "right_foot", "left_toes",
                 "right_toes"},  # a blob: hands on the body, one-bone legs below a hip
    "kenney": {"neck", "left_shoulder", "right_shoulder", "left_lower_arm", "right_lower_arm",
               "left_hand", "right_hand", "left_lower_leg", "right_lower_leg", "left_foot",
               "right_foot", "left_toes", "right_toes"},  # one node per limb
    "knight": {"neck", "left_shoulder", "right_shoulder"},
    "kaykit_manny": {"neck", "left_shoulder", "right_shoulder"},
}
EXPECT = {  # a few roles per rig, by hand
    "sample": {"hips": ["Hips"], "left_upper_leg": ["LeftUpLeg"], "spine": ["Spine", "Spine1",
                                                                            "Spine2"],
               "right_hand": ["RightHand"], "neck": ["Neck"], "head": ["Head"]},
    "mannequiny": {"hips": ["pelvis"], "left_lower_leg": ["calf.l"], "left_toes": ["ball.l"],
                   "right_shoulder": ["clavicle.r"], "spine": ["spine_01", "spine_02"]},
    "cesiumman": {"hips": ["Skeleton_torso_joint_1"], "left_foot": ["leg_joint_L_3"],
                  "right_upper_arm": ["Skeleton_arm_joint_R"],
                  "spine": ["Skeleton_torso_joint_2", "torso_joint_3"]},
    "wizard": {"hips": ["Body"], "spine": ["Hips", "Abdomen", "Torso"], "left_hand": ["Fist.L"]},
    "knight": {"left_hand": ["wrist.l"], "spine": ["spine", "chest"], "left_toes": ["toes.l"]},
    "kenney": {"hips": ["root"], "left_upper_leg": ["leg-left"], "right_upper_arm": ["arm-right"],
               "spine": ["torso"]},
}


@pytest.mark.parametrize("rig", sorted(HUMANOIDS))
def test_auto_maps_every_shared_humanoid(rig: str) -> None:
    sk = rig_of(load(HUMANOIDS[rig]))
    m = map_humanoid(sk)
    assert set(m.missing()) == ABSENT[rig]
    assert not m.unplaced["other"]
    # what is left unplaced is fingers, end sites, head accessories, links, helpers, roots
    for role, names in EXPECT.get(rig, {}).items():
        assert m.names(sk)[role] == names, role
    # every role's bones are in parent order: a limb segment below the one before it
    for side in ("left", "right"):
        for chain in (("upper_leg", "lower_leg", "foot", "toes"),
                      ("shoulder", "upper_arm", "lower_arm", "hand")):
            bones = [m.bone(f"{side}_{r}") for r in chain if m.bone(f"{side}_{r}") is not None]
            for a, b in itertools.pairwise(bones):
                assert a in sk.chain(b)[1:]


@pytest.mark.parametrize("path", BVH, ids=lambda p: p.name)
def test_auto_maps_cmu_bvh(path) -> None:
    sk = rig_of(load(path))
    m = map_humanoid(sk)
    assert m.missing() == []
    names = m.names(sk)
    if path.name.startswith("131"):  # LHipJoint > LeftHip > LeftKnee; LeftCollar > LeftShoulder
        assert names["spine"] == ["lowerback", "Chest", "Chest2"]
        assert names["left_upper_leg"] == ["LeftHip"] and names["left_lower_leg"] == ["LeftKnee"]
        assert names["left_shoulder"] == ["LeftCollar"]
        assert names["left_upper_arm"] == ["LeftShoulder"]
        assert names["right_hand"] == ["RightWrist"]
        links = {"LHipJoint", "RHipJoint"}
    else:
        assert names["spine"] == ["LowerBack", "Spine", "Spine1"]
        assert names["neck"] == ["Neck", "Neck1"]
        assert names["left_upper_leg"] == ["LeftUpLeg"]
        assert names["right_toes"] == ["RightToeBase"]
        links = {"LHipJoint", "RHipJoint"}
    assert {sk.names[b] for b in m.unplaced["link"]} == links


def test_names_of_the_common_conventions() -> None:
    cases = {
        "mixamorig:LeftUpLeg": ("upleg", "left"), "thigh.L": ("thigh", "left"),
        "thigh_l": ("thigh", "left"), "upperleg.l": ("upperleg", "left"),
        "leftUpperLeg": ("upperleg", "left"), "lfemur": ("femur", "left"),
        "Armature|RightForeArm": ("forearm", "right"), "DEF-upper_arm.R": ("upperarm", "right"),
        "calf_r": ("calf", "right"), "b_LeftLeg01_015": ("leg", "left"),
        "rhumerus": ("humerus", "right"), "Skeleton_arm_joint_L__3_": ("arm", "left"),
    }
    for name, (s, side) in cases.items():
        assert (stem(name), bone_side(name)) == (s, side), name


def test_shape_alone_maps_a_rig_without_names() -> None:
    """Bones renamed n00, n01 ...: hips, legs, spine, arms by topology and rest geometry."""
    sk = rig_of(load(HUMANOIDS["sample"]))
    anon = dataclasses.replace(sk, names=tuple(f"n{i:02d}" for i in range(sk.bone_count)))
    m = map_humanoid(anon)
    want = map_humanoid(sk)
    assert m.roles == want.roles


def test_left_and_right_by_side_when_names_have_none() -> None:
    """Mirror the sample humanoid (x -> -x) with side-less names: the sides swap with it."""
    sk = rig_of(load(HUMANOIDS["sample"]))
    anon = dataclasses.replace(sk, names=tuple(f"n{i:02d}" for i in range(sk.bone_count)),
                               rest_translation=sk.rest_translation * [-1.0, 1.0, 1.0])
    m = map_humanoid(anon)
    assert sk.names[m.bone("left_upper_leg")] == "RightUpLeg"
    assert sk.names[m.bone("left_hand")] == "RightHand"


@pytest.mark.parametrize("name", ["Fox.glb", "rigged_simple.gltf", "SimpleSkin.gltf"])
def test_a_rig_auto_cannot_map_is_one_line_naming_the_bones(name: str) -> None:
    sk = rig_of(load(SHARED / "gltf" / name))
    with pytest.raises(MapError) as err:
        map_humanoid(sk)
    text = str(err.value)
    assert "\n" not in text
    if name == "Fox.glb":
        assert "b_Tail01_012" in text and "not upright" in text


def test_toml_round_trip() -> None:
    sk = rig_of(load(HUMANOIDS["sample"]))
    names = map_humanoid(sk).names(sk)
    pairs = {r: (tuple(names.get(r, [])), tuple(names.get(r, []))) for r in PROFILE}
    text = map_to_toml(pairs)
    import tomllib

    back = parse_map(tomllib.loads(text))
    assert back == pairs
    with pytest.raises(ValueError, match=r"map\.hips"):
        parse_map({"hips": ["Hips"]})
    with pytest.raises(ValueError, match="only spine and neck are chains"):
        parse_map({"hips": {"source": ["a", "b"], "target": ["c"]}})


def test_rest_geometry_used_is_the_one_given() -> None:
    sk = rig_of(load(HUMANOIDS["sample"]))
    pos = sk.rest_world_matrices()[:, :3, 3]
    assert map_humanoid(sk, pos).roles == map_humanoid(sk).roles
    assert np.isfinite(pos).all()
