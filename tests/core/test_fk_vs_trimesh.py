"""Rest-pose world matrices from animtool's forward kinematics against trimesh's scene graph.

trimesh (``trimesh.load(path, force="scene")``) names each glTF node's frame after the node's
``name`` (``str(index)`` when unnamed), made unique with ``_1``, ``_2`` ... suffixes, and only
walks the default scene (``scene``, else scene 0) from its base frame ``world``; camera nodes are
left out. A node is compared when its trimesh frame can be identified without guessing: its name
(or ``str(index)``) is unique among all the file's nodes, is a frame of the graph, and the node
hangs under the default scene.

Two differences of trimesh's that are not errors, and how the comparison allows for them:

- ``SceneGraph.get`` "repairs" nearly rigid results (``repair_rigid``: re-orthonormalises a
  matrix whose scale is within ~1e-5 of 1), which drops Wizard.glb's real 0.999995 joint scales;
  it is switched off here so the raw product of the node matrices is compared.
- trimesh normalises node quaternions; animtool (like three.js) uses them as stored, and float32
  quaternions are unit to ~1e-7. So the 3x3 block is compared relative to its own magnitude,
  the translation relative to the rig size.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from core.core_helpers import asset_params, node_parents, read_document, rig_scale

import animtool

trimesh = pytest.importorskip("trimesh")


def assert_matrix_close(got: np.ndarray, expected: np.ndarray, scale: float, msg: str) -> None:
    """1e-6 relative: the 3x3 block against its magnitude, translation against the rig size."""
    lin = max(1.0, float(np.abs(expected[:3, :3]).max()))
    np.testing.assert_allclose(got[:3, :3], expected[:3, :3], rtol=1e-6, atol=1e-6 * lin,
                               err_msg=msg)
    np.testing.assert_allclose(got[:3, 3], expected[:3, 3], rtol=1e-6, atol=1e-6 * scale,
                               err_msg=msg)
    np.testing.assert_array_equal(got[3], [0.0, 0.0, 0.0, 1.0], err_msg=msg)


def default_scene_nodes(doc: dict) -> set[int]:
    scenes = doc.get("scenes", [])
    if not scenes:
        return set()
    roots = scenes[doc.get("scene", 0)].get("nodes", [])
    out: set[int] = set()
    stack = list(roots)
    while stack:
        n = stack.pop()
        if n in out:
            continue
        out.add(n)
        stack.extend(doc["nodes"][n].get("children", []))
    return out


def comparable_frames(doc: dict, graph_frames: set[str]) -> dict[int, str]:
    """glTF node index -> trimesh frame name, for the nodes that can be matched safely."""
    nodes = doc.get("nodes", [])
    candidates = [n.get("name", str(i)) for i, n in enumerate(nodes)]
    counts = Counter(candidates)
    in_scene = default_scene_nodes(doc)
    parents = node_parents(doc)
    cameras = {i for i, n in enumerate(nodes) if "camera" in n}
    out = {}
    for i, name in enumerate(candidates):
        if counts[name] != 1 or name not in graph_frames or name == "world" or i not in in_scene:
            continue
        k, blocked = i, False
        while k != -1:  # a camera node is dropped by trimesh, and so is its subtree's anchor
            blocked |= k in cameras
            k = parents[k]
        if not blocked:
            out[i] = name
    return out


@pytest.fixture(scope="module")
def scenes():
    cache: dict[Path, tuple] = {}

    def get(path: Path):
        if path not in cache:
            doc, _ = read_document(path)
            tm_scene = trimesh.load(path, force="scene")
            if hasattr(tm_scene.graph, "repair_rigid"):
                tm_scene.graph.repair_rigid = None
            cache[path] = (animtool.load(path), tm_scene, doc)
        return cache[path]

    return get


@pytest.mark.parametrize("path", asset_params())
def test_rest_world_matches_trimesh(path, scenes):
    asset, tm_scene, doc = scenes(path)
    frames = comparable_frames(doc, {str(f) for f in tm_scene.graph.nodes})
    if not frames:
        pytest.skip(f"{path.name}: no node could be matched to a trimesh frame")
    world = asset.scene.rest_world_matrices()
    scale = rig_scale(world[:, :3, 3])  # scene units
    in_scene = default_scene_nodes(doc)
    compared = 0
    for node, frame in frames.items():
        expected, _geometry = tm_scene.graph.get(frame)
        got = world[asset.scene.bone_of_node(node)]
        assert_matrix_close(got, expected, scale, f"{path.name}: node {node} ({frame!r})")
        compared += 1
    # most of the default scene is comparable: the matching did not silently skip everything
    assert compared >= 0.8 * len(in_scene), (compared, len(in_scene))


@pytest.mark.parametrize("path", asset_params())
def test_skin_skeleton_world_matches_trimesh(path, scenes):
    """Each skin's skeleton carries the ancestors up to the scene root, so its rest world
    matrices are the scene graph's too (armature transforms such as Z_UP included)."""
    asset, tm_scene, doc = scenes(path)
    if not asset.skeletons:
        pytest.skip(f"{path.name}: no skin")
    frames = comparable_frames(doc, {str(f) for f in tm_scene.graph.nodes})
    for sk in asset.skeletons:
        world = sk.rest_world_matrices()
        scale = rig_scale(world[:, :3, 3])
        joints = set(sk.nodes[sk.joint_bones()].tolist())
        checked = 0
        for bone, node in enumerate(sk.nodes):
            if node not in frames:
                continue
            expected, _ = tm_scene.graph.get(frames[node])
            assert_matrix_close(world[bone], expected, scale,
                                f"{path.name}: bone {sk.names[bone]!r}")
            checked += node in joints
        assert checked >= 0.8 * len(joints), f"{path.name}: only {checked} of {len(joints)} joints"
