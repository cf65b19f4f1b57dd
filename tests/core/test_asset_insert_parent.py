"""``Asset.insert_parent``: a new node above a rig, kept in the Asset and written by io.

The reference is independent of the operation: the same edit made by hand on the glTF JSON
(append the node, put it in its child's place) and loaded by the reader. The in-memory Asset
must equal it, the written file must load back to it, and the Khronos validator must find
nothing new in the output.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import khronos
import numpy as np
import pytest

from animtool.core.asset import NewNode
from animtool.errors import UsageError
from animtool.io import container, load_bytes, save, to_bytes
from animtool.io.gltf import load

GLTF = Path(__file__).resolve().parents[2].parent / "shared" / "assets" / "gltf"


def _by_hand(asset, node: int, name: str):
    """The reference: the node added to the JSON directly, then loaded by the reader."""
    doc = copy.deepcopy(asset.source.document)
    nodes = doc["nodes"]
    new = len(nodes)
    nodes.append({"name": name, "children": [node]})
    for holder, key in [(n, "children") for n in nodes[:new]] + [
            (s, "nodes") for s in doc.get("scenes", [])]:
        if node in holder.get(key, []):
            holder[key] = [new if i == node else i for i in holder[key]]
    blob = asset.source.buffers[0]
    return load_bytes(container.glb_bytes(doc, blob)) if asset.source.container == "glb" \
        else load_bytes(json.dumps(doc).encode(), base_dir=asset.source.base_dir)


def _same_tree(a, b) -> None:
    assert a.node_names == b.node_names
    assert a.morph_target_counts == b.morph_target_counts
    assert a.default_weights == b.default_weights
    for x, y in zip((a.scene, *a.skeletons), (b.scene, *b.skeletons), strict=True):
        assert x.names == y.names
        assert x.parents.tolist() == y.parents.tolist()
        assert x.nodes.tolist() == y.nodes.tolist()
        for got, want in ((x.rest_translation, y.rest_translation),
                          (x.rest_rotation, y.rest_rotation), (x.rest_scale, y.rest_scale)):
            np.testing.assert_array_equal(got, want)
        assert [s.joints.tolist() for s in x.skins] == [s.joints.tolist() for s in y.skins]


@pytest.mark.parametrize("name", ["CesiumMan.glb", "Fox.glb", "SimpleSkin.gltf"])
@pytest.mark.parametrize("where", ["top", "joint"])
def test_insert_parent_matches_the_json_edit(name: str, where: str, tmp_path) -> None:
    asset = load(GLTF / name)
    sk = asset.skeletons[0]
    node = int(sk.nodes[0] if where == "top" else sk.nodes[sk.skins[0].joints[0]])
    out = asset.insert_parent(node, "Root")
    assert out.new_nodes == (NewNode(len(asset.node_names), "Root", node),)
    assert asset.new_nodes == () and len(asset.node_names) + 1 == len(out.node_names)
    reference = _by_hand(asset, node, "Root")
    _same_tree(out, reference)
    _same_tree(load_bytes(to_bytes(out)), reference)
    assert [c is d for c, d in zip(out.clips, asset.clips, strict=True)] == [True] * len(out.clips)
    has_mesh = "mesh" in asset.source.document["nodes"][node]  # a skinned mesh under a new
    if khronos.validator_available()[0] and not has_mesh:  # parent is a warning, by design
        src, dst = tmp_path / "in.glb", tmp_path / "out.glb"
        save(asset, src)
        save(out, dst)
        assert khronos.new_problems(khronos.validate(src), khronos.validate(dst)) == []


def test_insert_parent_twice_and_name_taken() -> None:
    asset = load(GLTF / "CesiumMan.glb")
    taken = asset.node_names[0]
    once = asset.insert_parent(0, taken)
    assert once.node_names[-1] == taken + "_"
    twice = once.insert_parent(0, "Root")
    reference = _by_hand(_by_hand(asset, 0, taken + "_"), 0, "Root")
    _same_tree(twice, reference)
    _same_tree(load_bytes(to_bytes(twice)), reference)


def test_insert_parent_bad_node() -> None:
    asset = load(GLTF / "SimpleSkin.gltf")
    with pytest.raises(UsageError, match=r"Expected node index in 0\.\.\d+, got 99"):
        asset.insert_parent(99, "Root")
