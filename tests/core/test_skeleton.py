"""animtool.core.skeleton: validation, tree queries, and skeletons built from the shared assets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from core.core_helpers import (
    PROP,
    asset_params,
    asset_path,
    node_local_matrix,
    node_parents,
    parent_arrays,
    read_document,
    read_float_accessor,
    rig_scale,
)
from hypothesis import given
from hypothesis import strategies as st

import animtool
from animtool.core import quat
from animtool.core.skeleton import Skeleton, SkinBinding


def make_skeleton(parents, names=None, skins=()) -> Skeleton:
    parents = np.asarray(parents, dtype=np.int64)
    b = len(parents)
    return Skeleton(
        names=tuple(names) if names is not None else tuple(f"bone{i}" for i in range(b)),
        parents=parents,
        nodes=np.arange(b) + 10,  # node indices differ from bone indices on purpose
        rest_translation=np.tile([0.0, 1.0, 0.0], (b, 1)),
        rest_rotation=np.tile(quat.IDENTITY, (b, 1)),
        rest_scale=np.ones((b, 3)),
        skins=skins,
    )


def descendants(parents, i) -> set[int]:
    out = {i}
    for k in range(len(parents)):  # parents[k] < k: one forward pass suffices
        if parents[k] in out:
            out.add(k)
    return out


# ------------------------------------------------------------------------- validation
@pytest.mark.parametrize(("parents", "bad", "value"), [
    ([0], 0, 0),
    ([-1, 1], 1, 1),
    ([-1, 0, 3, 1], 2, 3),
    ([-1, 0, 1, 5, 0, 0], 3, 5),
])
def test_rejects_parent_not_before_child(parents, bad, value):
    with pytest.raises(ValueError, match=rf"Expected depth-first order \(parents\[i\] < i\), "
                                         rf"got parents\[{bad}\] = {value}"):
        make_skeleton(parents)


def test_rejects_bad_shapes_and_duplicate_names():
    with pytest.raises(ValueError, match=r"Expected parents of shape \(3,\), got \(2,\)"):
        Skeleton(names=("a", "b", "c"), parents=[-1, 0], nodes=[0, 1, 2],
                 rest_translation=np.zeros((3, 3)), rest_rotation=np.tile(quat.IDENTITY, (3, 1)),
                 rest_scale=np.ones((3, 3)))
    with pytest.raises(ValueError, match="Expected unique bone names"):
        make_skeleton([-1, 0], names=("a", "a"))
    with pytest.raises(ValueError, match=r"Expected rest_rotation of shape \(2, 4\), got \(2, 3\)"):
        Skeleton(names=("a", "b"), parents=[-1, 0], nodes=[0, 1],
                 rest_translation=np.zeros((2, 3)), rest_rotation=np.zeros((2, 3)),
                 rest_scale=np.ones((2, 3)))


def test_arrays_are_read_only_copies():
    parents = np.array([-1, 0, 1])
    sk = make_skeleton(parents)
    parents[2] = 0
    assert sk.parents[2] == 1
    for name in ("parents", "nodes", "rest_translation", "rest_rotation", "rest_scale"):
        with pytest.raises(ValueError):
            getattr(sk, name)[0] = 0
    binding = SkinBinding(0, "s", [0, 1], np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(ValueError):
        binding.joints[0] = 1
    with pytest.raises(ValueError):
        binding.inverse_bind[0, 0, 0] = 2.0


def test_empty_skeleton():
    sk = make_skeleton(np.zeros(0, dtype=np.int64))
    assert len(sk) == 0 and sk.depth == 0
    assert sk.rest_world_matrices().shape == (0, 4, 4)


# ------------------------------------------------------------------------- queries
@PROP
@given(parent_arrays(max_bones=16), st.data())
def test_subtree_is_the_descendant_slice(parents, data):
    sk = make_skeleton(parents)
    i = data.draw(st.integers(0, len(parents) - 1))
    sl = sk.subtree(i)
    assert set(range(len(parents))[sl]) == descendants(parents, i)


def test_non_depth_first_order_is_rejected_or_subtree_is_still_right():
    """parents [-1, 0, 0, 1] satisfies parents[i] < i but is not depth-first: bone 3 (a child of
    bone 1) comes after bone 2 (a child of 0), so bone 1's subtree {1, 3} is no slice. A Skeleton
    must refuse this order, or its subtree() must still be right."""
    parents = [-1, 0, 0, 1]
    try:
        sk = make_skeleton(parents)
    except ValueError:
        return
    for i in range(len(parents)):
        got = set(range(len(parents))[sk.subtree(i)])
        assert got == descendants(parents, i), f"subtree({i}) = {sk.subtree(i)}"


@PROP
@given(parent_arrays(max_bones=16), st.data())
def test_children_chain_and_levels(parents, data):
    sk = make_skeleton(parents)
    b = len(parents)
    i = data.draw(st.integers(0, b - 1))
    np.testing.assert_array_equal(sk.children(i), [k for k in range(b) if parents[k] == i])
    chain = sk.chain(i)
    assert chain[0] == i and parents[chain[-1]] == -1
    assert all(parents[chain[k]] == chain[k + 1] for k in range(len(chain) - 1))
    ancestor = int(data.draw(st.sampled_from(chain.tolist())))
    partial = sk.chain(i, ancestor)
    np.testing.assert_array_equal(partial, chain[: chain.tolist().index(ancestor) + 1])
    np.testing.assert_array_equal(sk.roots, np.flatnonzero(parents < 0))
    assert sk.depth == max(len(sk.chain(k)) for k in range(b))
    assert len(sk) == sk.bone_count == b


def test_chain_rejects_non_ancestor():
    sk = make_skeleton([-1, 0, 1, 0], names=("root", "a", "a_tip", "b"))
    np.testing.assert_array_equal(sk.chain(2), [2, 1, 0])
    np.testing.assert_array_equal(sk.chain(2, 1), [2, 1])
    np.testing.assert_array_equal(sk.chain(2, 2), [2])
    with pytest.raises(ValueError, match=r"Bone 'b' is not an ancestor of 'a_tip'"):
        sk.chain(2, 3)


def test_find_get_and_similar_names():
    sk = make_skeleton([-1, 0, 1, 1], names=("mixamorig:Hips", "mixamorig:Spine", "LeftHip",
                                              "RightHip"))
    assert sk.find("mixamorig:Spine") == 1
    assert sk.get("LeftHip") == 2
    assert sk.get("nope") is None
    with pytest.raises(KeyError, match=r"No bone named 'hip'; similar: mixamorig:Hips, LeftHip, "
                                       r"RightHip"):
        sk.find("hip")
    with pytest.raises(KeyError, match=r"No bone named 'Tail'") as exc:
        sk.find("Tail")
    assert "similar" not in str(exc.value)


def test_bone_of_node():
    sk = make_skeleton([-1, 0, 0])
    assert [sk.bone_of_node(n) for n in (10, 11, 12)] == [0, 1, 2]
    assert sk.bone_of_node(np.int64(11)) == 1
    assert sk.bone_of_node(0) is None and sk.bone_of_node(13) is None


def test_bones_not_from_a_file_have_no_node():
    sk = Skeleton(names=("a", "b"), parents=[-1, 0], nodes=[-1, -1],
                  rest_translation=np.zeros((2, 3)), rest_rotation=np.tile(quat.IDENTITY, (2, 1)),
                  rest_scale=np.ones((2, 3)))
    assert sk.bone_of_node(-1) is None


def test_rest_world_matrices_of_a_chain():
    sk = make_skeleton([-1, 0, 1, 0])
    world = sk.rest_world_matrices()
    np.testing.assert_allclose(world[:, :3, 3], [[0, 1, 0], [0, 2, 0], [0, 3, 0], [0, 2, 0]])
    pose = sk.world_matrices(sk.rest_translation[None], sk.rest_rotation[None],
                             sk.rest_scale[None])
    np.testing.assert_allclose(pose[0], world, atol=1e-15)


# ------------------------------------------------------------------------- shared assets
@pytest.fixture(scope="module")
def loaded():
    cache: dict[Path, tuple] = {}

    def get(path: Path):
        if path not in cache:
            cache[path] = (animtool.load(path), *read_document(path))
        return cache[path]

    return get


def all_skeletons(asset):
    return [("scene", asset.scene)] + [(f"skeleton{i}", s) for i, s in enumerate(asset.skeletons)]


@pytest.mark.parametrize("path", asset_params())
def test_asset_skeletons_are_depth_first(path, loaded):
    asset, _, _ = loaded(path)
    for label, sk in all_skeletons(asset):
        b = len(sk)
        assert np.all(sk.parents < np.arange(b)), label
        for i in range(b):  # depth-first: every subtree is the slice subtree() returns
            assert set(range(b)[sk.subtree(i)]) == descendants(sk.parents, i), (label, i)
        assert len(set(sk.nodes.tolist())) == b, label
        for i, node in enumerate(sk.nodes):
            assert sk.bone_of_node(node) == i


@pytest.mark.parametrize("path", asset_params())
def test_asset_hierarchy_and_rest_pose_match_the_json(path, loaded):
    asset, doc, _ = loaded(path)
    nodes = doc.get("nodes", [])
    jparent = node_parents(doc)
    scene = asset.scene
    assert sorted(scene.nodes.tolist()) == list(range(len(nodes)))
    scale = rig_scale(scene.rest_world_matrices()[:, :3, 3])
    for label, sk in all_skeletons(asset):
        sk_local = sk.rest_local_matrices()
        for i, node in enumerate(sk.nodes):
            want_parent = jparent[node]
            got_parent = -1 if sk.parents[i] < 0 else int(sk.nodes[sk.parents[i]])
            assert got_parent == want_parent, (label, i)
            np.testing.assert_allclose(sk_local[i], node_local_matrix(nodes[node]), rtol=1e-9,
                                       atol=1e-9 * scale, err_msg=f"{label} node {node}")
    for i, node in enumerate(scene.nodes):
        name = nodes[node].get("name")
        if name and [n.get("name") for n in nodes].count(name) == 1:
            assert scene.names[i] == name
        elif not name:
            assert scene.names[i].startswith(f"node_{node}")
        assert asset.node_names[node] == scene.names[i]


@pytest.mark.parametrize("path", asset_params())
def test_asset_skins_map_back_to_the_file(path, loaded):
    asset, doc, buffers = loaded(path)
    skins = doc.get("skins", [])
    jparent = node_parents(doc)
    bound = sorted(b.index for sk in asset.skeletons for b in sk.skins)
    assert bound == list(range(len(skins))), "every skin belongs to exactly one skeleton"
    scene_world = asset.scene.rest_world_matrices()
    scale = rig_scale(scene_world[:, :3, 3])
    for sk in asset.skeletons:
        members = set(sk.nodes.tolist())
        world = sk.rest_world_matrices()
        for binding in sk.skins:
            skin = skins[binding.index]
            np.testing.assert_array_equal(sk.nodes[binding.joints], skin["joints"])
            j = len(skin["joints"])
            if "inverseBindMatrices" in skin:
                raw = read_float_accessor(doc, buffers, skin["inverseBindMatrices"])
                want = raw.reshape(-1, 4, 4).transpose(0, 2, 1)[:j]  # column-major in glTF
            else:
                want = np.tile(np.eye(4), (j, 1, 1))
            np.testing.assert_array_equal(binding.inverse_bind, want)
            assert binding.skeleton_node == skin.get("skeleton")
            for node in skin["joints"]:  # joints and every ancestor up to the scene root
                k = node
                while k != -1:
                    assert k in members, f"ancestor node {k} of joint {node} missing"
                    k = jparent[k]
        # the skeleton's roots are scene roots, so its world space is the scene's
        assert all(jparent[n] == -1 for n in sk.nodes[sk.roots])
        for i, node in enumerate(sk.nodes):
            np.testing.assert_allclose(world[i], scene_world[asset.scene.bone_of_node(node)],
                                       rtol=1e-12, atol=1e-12 * scale)


@pytest.mark.parametrize("name", ["Wizard.glb", "CesiumMan.glb"])
def test_rig_contains_every_ancestor_of_every_joint(name, loaded):
    asset, doc, _ = loaded(asset_path(name))
    jparent = node_parents(doc)
    assert len(asset.skeletons) == 1
    sk = asset.skeletons[0]
    joints = set(doc["skins"][0]["joints"])
    expected = set()
    for node in joints:
        while node != -1:
            expected.add(node)
            node = jparent[node]
    assert set(sk.nodes.tolist()) == expected
    assert expected > joints  # both rigs have non-joint ancestors (armature / Z_UP nodes)


def test_wizard_foot_controller_hangs_off_the_root():
    """DESIGN.md 9: Wizard's Foot.L is a child of Root beside the leg chain, Body sits above
    Hips. The chain from Foot.L to the root must not pass through the leg."""
    asset = animtool.load(asset_path("Wizard.glb"))
    sk = asset.skeletons[0]
    names = [sk.names[i] for i in sk.chain(sk.find("Foot.L"))]
    assert names == ["Foot.L", "Root", "CharacterArmature"]
    assert sk.names[sk.parents[sk.find("Hips")]] == "Body"


# ------------------------------------------------------------------------- identity IBM
def test_simple_skin_without_inverse_bind_matrices_gets_identity():
    path = asset_path("SimpleSkin.gltf")
    doc = json.loads(path.read_text())
    with_ibm = animtool.load(path).skeletons[0].skins[0]
    assert not np.allclose(with_ibm.inverse_bind, np.eye(4))  # the file's own are not identity
    del doc["skins"][0]["inverseBindMatrices"]
    asset = animtool.load_bytes(json.dumps(doc).encode(), source_name="SimpleSkin-noibm.gltf")
    (sk,) = asset.skeletons
    (binding,) = sk.skins
    assert binding.inverse_bind.shape == (2, 4, 4)
    np.testing.assert_array_equal(binding.inverse_bind, np.tile(np.eye(4), (2, 1, 1)))
    np.testing.assert_array_equal(sk.nodes[binding.joints], [1, 2])
    np.testing.assert_array_equal(sk.nodes, [0, 1, 2])  # mesh node 0 is the joints' parent


def test_minimal_document_without_buffers():
    doc = {
        "asset": {"version": "2.0"},
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "root", "children": [1]},
                  {"name": "tip", "translation": [0.0, 2.0, 0.0]}],
        "skins": [{"joints": [1, 0]}],
    }
    asset = animtool.load_bytes(json.dumps(doc).encode())
    (sk,) = asset.skeletons
    assert sk.names == ("root", "tip")
    np.testing.assert_array_equal(sk.skins[0].joints, [1, 0])
    np.testing.assert_array_equal(sk.skins[0].inverse_bind, np.tile(np.eye(4), (2, 1, 1)))
    np.testing.assert_allclose(sk.rest_world_matrices()[1, :3, 3], [0.0, 2.0, 0.0])
