"""Shared humanoid rigs and BVH clips for the retarget tests (paths into ../shared/assets)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "assets"
SAMPLE = REPO / "sample_assets" / "humanoid.glb"

HUMANOIDS = {
    "sample": SAMPLE,
    "cesiumman": SHARED / "gltf" / "CesiumMan.glb",
    "wizard": SHARED / "gltf" / "Wizard.glb",
    "greenman": SHARED / "gltf" / "greenman.glb",
    "mannequiny": SHARED / "rigs" / "mannequiny" / "mannequiny-0.3.0.glb",
    "kenney": SHARED / "rigs" / "kenney_character" / "character.glb",
    "knight": SHARED / "multi" / "kaykit_adventurers" / "Knight.glb",
    "kaykit_manny": SHARED / "multi" / "kaykit_animations" / "manny_med_mod.gltf",
}
# the retarget targets of the acceptance figures (issue 17)
TARGETS = ("sample", "cesiumman", "mannequiny", "kenney", "knight")
BVH = sorted((SHARED / "bvh").glob("*.bvh"))


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"{path} not available")
    return path


@cache
def load(path: Path):
    from animtool.io.anyformat import load_any

    return load_any(need(path))


def rig_of(asset):
    """The skeleton a retarget uses: the largest skin's, or the scene for node-animated rigs."""
    return max(asset.skeletons, key=lambda s: s.bone_count) if asset.skeletons else asset.scene


# hand-picked joints per rig naming, per side: shoulder-joint, elbow, wrist, hip-joint, knee, ankle
JOINTS = {
    "cmu": {"left": ("LeftArm", "LeftForeArm", "LeftHand", "LeftUpLeg", "LeftLeg", "LeftFoot"),
            "right": ("RightArm", "RightForeArm", "RightHand", "RightUpLeg", "RightLeg",
                      "RightFoot")},
    "cmu131": {"left": ("LeftShoulder", "LeftElbow", "LeftWrist", "LeftHip", "LeftKnee",
                        "LeftAnkle"),
               "right": ("RightShoulder", "RightElbow", "RightWrist", "RightHip", "RightKnee",
                         "RightAnkle")},
    "mannequiny": {x: (f"upperarm.{x[0]}", f"lowerarm.{x[0]}", f"hand.{x[0]}", f"thigh.{x[0]}",
                       f"calf.{x[0]}", f"foot.{x[0]}") for x in ("left", "right")},
    "knight": {x: (f"upperarm.{x[0]}", f"lowerarm.{x[0]}", f"wrist.{x[0]}", f"upperleg.{x[0]}",
                   f"lowerleg.{x[0]}", f"foot.{x[0]}") for x in ("left", "right")},
    "cesiumman": {"left": ("Skeleton_arm_joint_L__4_", "Skeleton_arm_joint_L__3_",
                           "Skeleton_arm_joint_L__2_", "leg_joint_L_1", "leg_joint_L_2",
                           "leg_joint_L_3"),
                  "right": ("Skeleton_arm_joint_R", "Skeleton_arm_joint_R__2_",
                            "Skeleton_arm_joint_R__3_", "leg_joint_R_1", "leg_joint_R_2",
                            "leg_joint_R_3")},
}
JOINTS["sample"] = JOINTS["cmu"]


def limb_pairs(naming: str) -> list[tuple[str, str]]:
    """(bone, child) of upper arm, forearm, thigh, shin on both sides, in one order."""
    if naming not in JOINTS:
        return []
    out = []
    for side in ("left", "right"):
        j = JOINTS[naming][side]
        out += [(j[0], j[1]), (j[1], j[2]), (j[3], j[4]), (j[4], j[5])]
    return out
