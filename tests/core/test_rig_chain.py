"""The rig (animtool.core.rig), chains (animtool.core.chain) and legs (animtool.core.legs) on
the synthetic humanoid, whose bones and rest pose are known by construction, and the clip
helpers of animtool.core.clip (sampling a few bones, key rate, distinct times)."""

from __future__ import annotations

import numpy as np
import pytest

from animtool.core.chain import chain_frames, chain_problems, head_chain, scale_problem
from animtool.core.clip import (
    Track,
    dense_tracks,
    distinct_times,
    key_rate,
    replace_tracks,
    sample_bones,
)
from animtool.core.legs import find_legs, named_leg
from animtool.core.rig import Rig, animated_paths, rig_height, tallest
from animtool.synth import humanoid_asset


@pytest.fixture(scope="module")
def asset():
    return humanoid_asset()


def test_rig_height_and_the_rig(asset) -> None:
    sk = asset.skeletons[0]
    assert rig_height(asset) == sk.rig_height() > 1.0  # a 1.7 m humanoid
    assert tallest(()) == 1.0 and tallest((), asset.scene) == asset.scene.rig_height()
    rig = Rig.of(sk, sk.find("Hips"), asset.scene)
    assert rig.height == rig_height(asset)
    assert [sk.names[b] for b in rig.hips_chain] == ["Armature", "Hips"]
    assert sk.names[rig.top] == "Armature"
    assert [sk.names[f] for f in rig.feet] == ["LeftFoot", "RightFoot"]
    walk = asset.clip("Walk")
    paths = animated_paths(sk, (walk,))
    assert "rotation" in paths[sk.find("LeftUpLeg")]


def test_chains_by_length_root_and_their_errors(asset) -> None:
    sk = asset.skeletons[0]
    chain, why = chain_problems(sk, "LeftHand", None, 2)
    assert why == [] and chain.names == ["LeftArm", "LeftForeArm"]
    chain, _ = chain_problems(sk, "LeftHand", "LeftShoulder", 2)
    assert chain.names == ["LeftShoulder", "LeftArm", "LeftForeArm"]
    assert chain_problems(sk, "LeftHnd", None, 2)[1][0].startswith("no bone named 'LeftHnd'")
    assert "not below root 'RightArm'" in chain_problems(sk, "LeftHand", "RightArm", 2)[1][0]
    assert "has only" in chain_problems(sk, "Hips", None, 5)[1][0]
    assert [sk.names[b] for b in head_chain(sk)] == ["Head", "Neck", "Spine2", "Spine1"]


def test_chain_frames_put_the_effector_where_forward_kinematics_does(asset) -> None:
    sk = asset.skeletons[0]
    walk = asset.clip("Walk")
    chain, _ = chain_problems(sk, "LeftFoot", None, 2)
    times = np.linspace(0.0, 2.0, 13)
    pose = walk.sample(sk, times)
    world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    frames = chain_frames(chain, pose, world)
    assert scale_problem(chain, pose) is None
    assert np.allclose(frames.effector_world(frames.rotations),
                       world[:, sk.find("LeftFoot"), :3, 3], atol=1e-9)
    assert frames.bend_axes() is not None  # the walk bends its knees


def test_legs_found_by_structure_and_by_name(asset) -> None:
    sk = asset.skeletons[0]
    legs, why = find_legs(sk, ())
    assert why == [] and [leg.chain.names for leg in legs] == [["LeftUpLeg", "LeftLeg"],
                                                               ["RightUpLeg", "RightLeg"]]
    assert not legs[0].controller and legs[0].side is not None
    bad = named_leg(sk, ("LeftUpLeg", "RightLeg", "RightFoot"))
    assert isinstance(bad, str) and "is not a child of 'LeftUpLeg'" in bad


def test_clip_helpers(asset) -> None:
    sk = asset.skeletons[0]
    walk = asset.clip("Walk")
    times = np.array([0.0, 0.37, 1.9])
    bones = [sk.find("Hips"), sk.find("LeftLeg")]
    t, r, _ = sample_bones(sk, walk, bones, times)
    pose = walk.sample(sk, times)
    assert np.allclose(r, pose.rotation[:, bones]) and np.allclose(t, pose.translation[:, bones])
    assert key_rate([walk]) == 30.0
    assert np.array_equal(distinct_times(np.array([0.0, 1e-7, 0.5, 0.5 + 1e-9, 1.0])),
                          [0.0, 0.5, 1.0])
    tracks = dense_tracks(sk, {bones[1]: {"rotation"}}, times, pose.translation,
                          pose.rotation, pose.scale)
    assert len(tracks) == 1 and tracks[0].node == int(sk.nodes[bones[1]])
    new = replace_tracks(walk, [*tracks, Track(999, "weights", times, np.zeros((3, 1)))])
    assert len(new.tracks) == len(walk.tracks) + 1
    assert new.track(tracks[0].node, "rotation") is tracks[0]
