"""validate.nodes (stage 2e): the node tree (one parent per node, no loops), node transforms,
node references to meshes and skins; scenes' root lists.

Later stages rely on what this stage leaves in the state: ``parents``/``children`` form a
forest (loops are reported and broken), ``trs`` holds every node's rest transform.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from animtool.core import quat, transform
from animtool.validate.common import TRS_LEN, fmt, is_int, is_num, show
from animtool.validate.meshes import weights_ok
from animtool.validate.rules import ROTATION_UNIT_TOLERANCE
from animtool.validate.state import State, ref


def check_hierarchy(st: State) -> None:
    """Stage: ``st.parents`` and ``st.children`` from the nodes' children lists."""
    nodes = st.col["nodes"]
    n = len(nodes)
    parents = [-1] * n
    children: list[list[int]] = [[] for _ in range(n)]
    for i, node in enumerate(nodes):
        if node is None:
            continue
        kids = node.get("children", [])
        if not isinstance(kids, list):
            st.add("TYPE_MISMATCH", f"Expected children to be an array, got {show(kids)}",
                   f"/nodes/{i}/children")
            continue
        for j, c in enumerate(kids):
            cptr = f"/nodes/{i}/children/{j}"
            if not is_int(c) or not 0 <= c < n:
                st.add("UNRESOLVED_REFERENCE" if is_int(c) else "TYPE_MISMATCH",
                       f"Expected a node index in 0..{n - 1}, got {show(c)}", cptr)
                continue
            if c == i:
                st.add("NODE_LOOP", f"Node {i} lists itself as a child", cptr)
                continue
            if parents[c] != -1:
                st.add("NODE_PARENT_OVERRIDE", f"Node {c} is already a child of node "
                                               f"{parents[c]}", cptr)
                continue
            parents[c] = i
            children[i].append(c)
    _break_loops(st, parents, children)
    st.parents = parents
    st.children = children
    st.node_ok = [nd is not None for nd in nodes]


def _break_loops(st: State, parents: list[int], children: list[list[int]]) -> None:
    """Report and cut every loop, in place, so later stages see a forest.

    With one parent per node, a loop is a walk up that never reaches a root.
    """
    n = len(parents)
    state = [0] * n  # 0 unseen, 1 on the current walk, 2 done
    for i in range(n):
        walk = []
        k = i
        while k != -1 and state[k] == 0:
            state[k] = 1
            walk.append(k)
            k = parents[k]
        if k != -1 and state[k] == 1:  # found a loop through k
            st.add("NODE_LOOP", f"Node {k} is its own ancestor", f"/nodes/{k}")
            p = parents[k]
            children[p].remove(k)
            parents[k] = -1
        for w in walk:
            state[w] = 2


def check_transforms(st: State) -> None:
    """Stage: ``st.trs`` (rest translation (N, 3), rotation (N, 4) xyzw, scale (N, 3)) and
    ``st.has_matrix``; malformed transforms clear ``st.node_ok``."""
    nodes = st.col["nodes"]
    n = len(nodes)
    t = np.zeros((n, 3))
    r = np.tile(quat.IDENTITY, (n, 1))
    s = np.ones((n, 3))
    st.has_matrix = [False] * n
    for i, node in enumerate(nodes):
        if node is None:
            continue
        ptr = f"/nodes/{i}"
        vals = {}
        for key, width in TRS_LEN.items():
            if key in node:
                arr = _numbers(st, node[key], width, f"{ptr}/{key}")
                if arr is None:
                    st.node_ok[i] = False
                vals[key] = arr
        if "matrix" in node:
            st.has_matrix[i] = True
            if any(k in node for k in ("translation", "rotation", "scale")):
                st.add("NODE_MATRIX_TRS", "Expected either 'matrix' or translation/"
                                          "rotation/scale, got both", ptr)
            if vals["matrix"] is not None:
                t[i], r[i], s[i] = _matrix_trs(st, vals["matrix"], ptr)
            continue
        if vals.get("translation") is not None:
            t[i] = vals["translation"]
        if vals.get("rotation") is not None:
            q = vals["rotation"]
            length = float(np.linalg.norm(q))
            if abs(length - 1.0) > ROTATION_UNIT_TOLERANCE:
                st.add("ROTATION_NON_UNIT", f"Expected a unit quaternion, got length "
                                            f"{fmt(length)}", f"{ptr}/rotation")
            r[i] = q / length if length > 0 else quat.IDENTITY
        if vals.get("scale") is not None:
            s[i] = vals["scale"]
    st.trs = (t, r, s)


def _matrix_trs(st: State, m: np.ndarray, ptr: str) -> tuple[np.ndarray, np.ndarray,
                                                             np.ndarray]:
    """TRS of a node matrix (16 numbers, column-major); NODE_MATRIX_NON_TRS when it is not
    decomposable (shear, projection) within 1e-4 x its largest entry."""
    mat = m.reshape(4, 4).T
    ti, ri, si = transform.matrix_to_trs(mat)
    back = transform.trs_to_matrix(ti, ri, si)
    scale = max(1.0, float(np.abs(mat).max()))
    if not np.allclose(back, mat, rtol=0, atol=1e-4 * scale):
        st.add("NODE_MATRIX_NON_TRS", "Expected a matrix composed of translation, rotation and "
                                      "scale (no shear or projection)", f"{ptr}/matrix")
    return ti, ri, si


def check_references(st: State) -> None:
    """Stage: ``st.node_mesh`` (mesh index or None per node), skin references, morph weights,
    and ``st.node_names`` (the loader's naming, for messages)."""
    nodes = st.col["nodes"]
    meshes = st.col["meshes"]
    st.node_mesh = [None] * len(nodes)
    for i, node in enumerate(nodes):
        if node is None:
            continue
        ptr = f"/nodes/{i}"
        if "mesh" in node:
            mi = ref(st, node["mesh"], "meshes", f"{ptr}/mesh")
            st.node_mesh[i] = mi
            if mi is not None and "weights" in node:
                weights_ok(st, node["weights"], st.mesh_info[mi][0], f"{ptr}/weights")
            if mi is not None and "skin" in node and not st.mesh_info[mi][1] \
                    and meshes[mi] is not None:
                st.add("NODE_SKIN_WITH_NON_SKINNED_MESH",
                       f"Expected mesh {mi} to have JOINTS_0 and WEIGHTS_0 for skin "
                       f"{show(node['skin'])}", ptr)
        if "skin" in node:
            ref(st, node["skin"], "skins", f"{ptr}/skin")
    st.node_names = [
        nd.get("name") if nd is not None and isinstance(nd.get("name"), str)
        and nd.get("name") else f"node_{i}" for i, nd in enumerate(nodes)
    ]


def _numbers(st: State, value: Any, width: int, ptr: str) -> np.ndarray | None:
    if (not isinstance(value, list) or len(value) != width
            or not all(is_num(v) for v in value)):
        st.add("NODE_TRANSFORM_INVALID", f"Expected an array of {width} numbers, got "
                                         f"{show(value)}", ptr)
        return None
    try:
        arr = np.asarray(value, dtype=np.float64)
    except OverflowError:
        arr = np.array([math.inf])
    if not np.all(np.isfinite(arr)):
        st.add("NODE_TRANSFORM_INVALID", f"Expected finite numbers, got {show(value)}",
               ptr)
        return None
    return arr


def check_scenes(st: State) -> None:
    """Stage: every scene's root nodes and the default scene resolve."""
    for si, scene in enumerate(st.col["scenes"]):
        if scene is None:
            continue
        roots = scene.get("nodes", [])
        if not isinstance(roots, list):
            st.add("TYPE_MISMATCH", "Expected 'nodes' to be an array", f"/scenes/{si}/nodes")
            continue
        for j, ni in enumerate(roots):
            ref(st, ni, "nodes", f"/scenes/{si}/nodes/{j}")
    if "scene" in st.doc:
        ref(st, st.doc["scene"], "scenes", "/scene")
