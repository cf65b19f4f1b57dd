"""validate.skins (stage 2f): skins' joints, skeleton roots, inverse bind matrices (decoded:
finite, affine, invertible), and JOINTS_n indices of the meshes they skin."""

from __future__ import annotations

from typing import Any

import numpy as np

from animtool.io.accessors import FLOAT, UNSIGNED_BYTE, UNSIGNED_SHORT
from animtool.validate.accessors import decode
from animtool.validate.common import esc, is_int, show, vec
from animtool.validate.rules import IBM_SINGULAR_RATIO
from animtool.validate.state import SkinInfo, State, has_stride, node_label, ref


def check(st: State) -> None:
    """Stage: ``st.skins`` (the sound skins) and the meshes' joint indices."""
    st.skins = _check_skins(st)
    _check_joint_indices(st)


def _check_skins(st: State) -> list[SkinInfo]:
    """The structurally sound skins, with their inverse bind matrices when usable."""
    top = _top_nodes(st)
    out = []
    for si, skin in enumerate(st.col["skins"]):
        if skin is None:
            continue
        ptr = f"/skins/{si}"
        joints = skin.get("joints")
        if not isinstance(joints, list) or not joints:
            st.add("SKIN_JOINTS_INVALID", f"Expected a non-empty 'joints' array, got "
                                          f"{show(joints)}", f"{ptr}/joints")
            continue
        good = True
        for j, node in enumerate(joints):
            if ref(st, node, "nodes", f"{ptr}/joints/{j}") is None:
                good = False
        if not good:
            continue
        if len(set(joints)) != len(joints):
            seen: set[int] = set()
            dup = next(j for j in joints if j in seen or seen.add(j))
            st.add("DUPLICATE_ELEMENTS", f"Expected unique joints, node {dup} is listed "
                                         f"{joints.count(dup)} times", f"{ptr}/joints")
            continue
        ibm = _skin_ibm(st, skin, si, len(joints))
        skel = skin.get("skeleton")
        if skel is not None:
            skel = ref(st, skel, "nodes", f"{ptr}/skeleton")
        tops = {top[j] for j in joints}
        if len(tops) > 1:
            st.add("SKIN_NO_COMMON_ROOT", f"Expected the joints under one root node, they "
                                          f"hang under {len(tops)} roots: "
                                          f"{sorted(tops)[:8]}", f"{ptr}/joints")
            skel = None
        elif skel is not None and not all(_is_ancestor(st, skel, j) for j in joints):
            bad = next(j for j in joints if not _is_ancestor(st, skel, j))
            st.add("SKIN_SKELETON_INVALID", f"Expected skeleton node {skel} to be an "
                                            f"ancestor of every joint, it is not one of "
                                            f"{node_label(st, bad)}", f"{ptr}/skeleton")
        out.append(SkinInfo(si, list(joints), ibm, skel))
    return out


def _check_joint_indices(st: State) -> None:
    """JOINTS_n of skinned meshes stay below their skin's joint count (once per pair)."""
    joint_count = {skin.index: len(skin.joints) for skin in st.skins}
    done: set[tuple[int, int]] = set()
    for i, node in enumerate(st.col["nodes"]):
        mi, si = st.node_mesh[i], node.get("skin") if node is not None else None
        if mi is None or not is_int(si) or si not in joint_count \
                or st.col["meshes"][mi] is None:
            continue
        prims = st.col["meshes"][mi].get("primitives")
        for pi, prim in enumerate(prims if isinstance(prims, list) else []):
            attrs = prim.get("attributes") if isinstance(prim, dict) else None
            for name, ai in (attrs.items() if isinstance(attrs, dict) else ()):
                if not (isinstance(name, str) and name.startswith("JOINTS_")) or \
                        not is_int(ai) or not 0 <= ai < len(st.acc_ok) or \
                        not st.acc_ok[ai] or (ai, si) in done:
                    continue
                done.add((ai, si))
                acc = st.col["accessors"][ai]
                if acc["componentType"] not in (UNSIGNED_BYTE, UNSIGNED_SHORT) or \
                        acc["type"] != "VEC4":
                    continue
                values = decode(st, ai, f"{name} of mesh {mi}")
                if values is None or not values.size:
                    continue
                high = values.max(axis=1)
                bad = high >= joint_count[si]
                if bad.any():
                    k = int(np.flatnonzero(bad)[0])
                    st.add("ACCESSOR_JOINTS_INDEX_OOB",
                           f"Expected joint indices < {joint_count[si]} (skin {si}'s "
                           f"joints), vertex {k} uses {int(high[k])} "
                           f"({int(bad.sum())} such vertices)",
                           f"/meshes/{mi}/primitives/{pi}/attributes/{esc(name)}")


def _top_nodes(st: State) -> list[int]:
    n = len(st.parents)
    top = [-1] * n
    for i in range(n):
        walk = []
        k = i
        while top[k] == -1 and st.parents[k] != -1:
            walk.append(k)
            k = st.parents[k]
        root = top[k] if top[k] != -1 else k
        top[k] = root
        for w in walk:
            top[w] = root
    # interval labels for ancestor tests
    st.tin = [0] * n
    st.tout = [0] * n
    clock = 0
    for root in (i for i in range(n) if st.parents[i] == -1):
        stack = [(root, False)]
        while stack:
            node, done = stack.pop()
            if done:
                st.tout[node] = clock
                clock += 1
                continue
            st.tin[node] = clock
            clock += 1
            stack.append((node, True))
            stack.extend((c, False) for c in reversed(st.children[node]))
    return top


def _is_ancestor(st: State, a: int, b: int) -> bool:
    """``a`` is ``b`` or an ancestor of ``b``."""
    return st.tin[a] <= st.tin[b] and st.tout[b] <= st.tout[a]


def _skin_ibm(st: State, skin: dict[str, Any], si: int,
              joints: int) -> np.ndarray | None:
    ptr = f"/skins/{si}/inverseBindMatrices"
    if "inverseBindMatrices" not in skin:
        return np.tile(np.eye(4), (joints, 1, 1))
    ai = ref(st, skin["inverseBindMatrices"], "accessors", ptr)
    if ai is None or not st.acc_ok[ai]:
        return None
    acc = st.col["accessors"][ai]
    if acc["componentType"] != FLOAT or acc["type"] != "MAT4":
        st.add("SKIN_IBM_INVALID_FORMAT", f"Expected a FLOAT MAT4 accessor, got "
                                          f"{acc['type']} of componentType "
                                          f"{acc['componentType']}", ptr)
        return None
    if acc["count"] < joints:
        st.add("INVALID_IBM_ACCESSOR_COUNT", f"Expected at least {joints} matrices (one per "
                                             f"joint), got {acc['count']}", ptr)
        return None
    if acc["count"] > joints:
        st.add("SKIN_IBM_EXTRA_MATRICES", f"Expected {joints} matrices (one per joint), "
                                          f"got {acc['count']}", ptr)
    if has_stride(st, acc):
        st.add("SKIN_IBM_ACCESSOR_WITH_BYTESTRIDE", "Expected a bufferView without "
                                                    "byteStride", ptr)
    flat = decode(st, ai, f"inverse bind matrices of skin {si}")
    if flat is None:
        return None
    m = flat[:joints].reshape(-1, 4, 4).transpose(0, 2, 1)
    finite = np.isfinite(m).all(axis=(1, 2))
    if not finite.all():
        k = int(np.flatnonzero(~finite)[0])
        st.add("VALUE_NON_FINITE", f"Expected finite inverse bind matrices, matrix {k} "
                                   f"(joint {k}) holds NaN or infinity", f"/accessors/{ai}")
        return None
    last = np.abs(m[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
    if (last > 1e-5).any():
        k = int(np.flatnonzero(last > 1e-5)[0])
        st.add("SKIN_IBM_NOT_AFFINE", f"Expected the last row (0, 0, 0, 1), matrix {k} has "
                                      f"{vec(m[k, 3])}",
               f"/accessors/{ai}")
        return None
    sv = np.linalg.svd(m[:, :3, :3], compute_uv=False)
    singular = sv[:, 2] <= IBM_SINGULAR_RATIO * np.maximum(sv[:, 0], 1e-300)
    if singular.any():
        k = int(np.flatnonzero(singular)[0])
        st.add("SKIN_IBM_NON_INVERTIBLE", f"Expected invertible matrices, matrix {k} (joint "
                                          f"{k}) has singular values "
                                          f"{vec(sv[k])}",
               f"/accessors/{ai}")
        return None
    return m
