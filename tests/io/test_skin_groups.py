"""Several skins: skins that share joints make one skeleton, a separate rig makes another."""

from __future__ import annotations

import copy

import numpy as np

import animtool
from animtool import synth
from animtool.io.container import glb_bytes


def _two_rigs() -> tuple[dict, bytes]:
    doc, binary = synth.humanoid_document()
    doc = copy.deepcopy(doc)
    nodes = doc["nodes"]
    names = [n.get("name") for n in nodes]
    upper = [names.index(n) for n in ("Spine2", "Neck", "Head", "LeftArm", "LeftForeArm")]
    doc["skins"].append({"name": "upper", "joints": upper})  # shares joints with skin 0
    # a second character: a two-bone prop rig under its own scene root, with an animation
    base = len(nodes)
    nodes += [{"name": "PropRoot", "children": [base + 1], "translation": [2.0, 0.0, 0.0]},
              {"name": "PropBone", "translation": [0.0, 0.5, 0.0]}]
    doc["scenes"][0]["nodes"].append(base)
    doc["skins"].append({"name": "prop", "joints": [base + 1]})
    return doc, binary


def test_shared_joints_one_skeleton_separate_rig_another() -> None:
    doc, binary = _two_rigs()
    asset = animtool.load_bytes(glb_bytes(doc, binary))
    assert len(asset.skeletons) == 2
    human, prop = asset.skeletons
    assert [s.name for s in human.skins] == [doc["skins"][0].get("name", "Armature"), "upper"]
    assert [s.name for s in prop.skins] == ["prop"]
    # each binding maps back to the skin's own joint order
    for sk in asset.skeletons:
        for binding in sk.skins:
            assert sk.nodes[binding.joints].tolist() == doc["skins"][binding.index]["joints"]
            assert np.allclose(binding.inverse_bind, np.eye(4)) or binding.index == 0
    # the prop's skeleton holds its non-joint root, so world space is exact
    assert prop.names == ("PropRoot", "PropBone")
    assert np.allclose(prop.rest_world_matrices()[1, :3, 3], [2.0, 0.5, 0.0])
    assert all(p < i for i, p in enumerate(human.parents))
