"""animtool.core.legs: legs found by structure alone (no names used) on the shared assets, a
quadruped and an IK-controller rig the tests build, and the toe of a foot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import animtool
from animtool.core.legs import lowest_heights, merge_legs, structural_legs, toe_of
from animtool.core.rig import rig_height

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "assets"


def _poses(asset) -> np.ndarray:
    sk = asset.scene
    parts = []
    for clip in asset.clips:
        t = np.linspace(clip.start, clip.end, max(2, int(clip.duration * 20) + 1))
        pose = clip.sample(sk, t)
        parts.append(sk.world_matrices(pose.translation, pose.rotation, pose.scale))
    return np.concatenate(parts)


def _load(relative: str):
    path = SHARED / relative if not relative.startswith("sample") else ROOT / relative
    if not path.is_file():
        pytest.skip(f"asset not found: {path}")
    return animtool.load(path)


@pytest.mark.parametrize(("asset", "legs"), [
    ("sample_assets/humanoid.glb", {"LeftFoot": ("LeftUpLeg", "LeftLeg"),
                                    "RightFoot": ("RightUpLeg", "RightLeg")}),
    ("gltf/Fox.glb", {"b_LeftFoot01_017": ("b_LeftLeg01_015", "b_LeftLeg02_016"),
                      "b_RightFoot01_021": ("b_RightLeg01_019", "b_RightLeg02_020"),
                      "b_LeftHand_011": ("b_LeftUpperArm_09", "b_LeftForeArm_010"),
                      "b_RightHand_08": ("b_RightUpperArm_06", "b_RightForeArm_07")}),
    ("multi/kaykit_animations/Med_MovementBasic.glb",
     {"foot.l": ("upperleg.l", "lowerleg.l"), "foot.r": ("upperleg.r", "lowerleg.r")}),
    ("rigs/mannequiny/mannequiny-0.3.0.glb", {"foot.l": ("thigh.l", "calf.l"),
                                              "foot.r": ("thigh.r", "calf.r")}),
    ("bvh/131_01.bvh", {"LeftAnkle": ("LeftHip", "LeftKnee"),
                        "RightAnkle": ("RightHip", "RightKnee")}),
])
def test_legs_by_structure_alone(asset: str, legs: dict[str, tuple[str, str]]) -> None:
    a = _load(asset)
    sk = a.scene
    found = structural_legs(sk, _poses(a), rig_height(a))
    assert {sk.names[g.foot]: tuple(g.chain.names) for g in found} == legs
    assert not any(g.controller for g in found)


def test_foot_controllers_under_the_root(tmp_path: Path) -> None:
    from passes.foot_lock_rigs import controller_biped, quadruped

    a = animtool.load(controller_biped(tmp_path / "c.glb"))
    found = structural_legs(a.scene, _poses(a), rig_height(a))
    assert {a.scene.names[g.foot]: (tuple(g.chain.names), g.controller) for g in found} == {
        "Fiz": (("Zig", "Zag"), True), "Fuz": (("Zog", "Zug"), True)}
    q = animtool.load(quadruped(tmp_path / "q.glb"))
    assert len(structural_legs(q.scene, _poses(q), rig_height(q))) == 4


def test_named_legs_win_and_structure_adds_the_others() -> None:
    from animtool.core.legs import find_legs

    a = _load("gltf/Fox.glb")
    named, _ = find_legs(a.scene, ())
    assert len(named) == 2  # the humanoid finder: the hind feet only
    merged = merge_legs(named, structural_legs(a.scene, _poses(a), rig_height(a)), a.scene)
    assert [a.scene.names[g.foot] for g in merged][:2] == [a.scene.names[g.foot] for g in named]
    assert len(merged) == 4


def test_the_toe_is_the_foots_lowest_child() -> None:
    a = _load("bvh/09_01.bvh")
    sk = a.scene
    low = lowest_heights(_poses(a))
    assert sk.names[toe_of(sk, sk.find("LeftFoot"), low)] == "LeftToeBase"  # not its end site
    assert toe_of(sk, sk.find("LeftToeBase_End"), low) is None
