"""Mesh geometry of a loaded asset for drawing: triangles, bind-pose positions, skin weights.

Read from the asset's own glTF document and buffers through :class:`AccessorReader` (sparse
accessors, strides, normalized integers and meshopt views included), so the vertex order is the
order of ``JOINTS_n`` / ``WEIGHTS_n``. Morph targets are not applied (the base shape is read).
Only triangle primitives (modes 4, 5, 6) are read; points and lines are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core.asset import Asset
from animtool.errors import InputError
from animtool.io.accessors import UNSIGNED_BYTE, UNSIGNED_SHORT, AccessorReader

TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN = 4, 5, 6
MAX_INFLUENCE_SETS = 8  # JOINTS_0..JOINTS_7: more than any exporter writes
WEIGHT_SUM_MIN = 1e-6  # a vertex whose weights sum under this has no influence (dropped)


@dataclass(frozen=True, eq=False)
class MeshPart:
    """One triangle primitive of a mesh instanced on a node.

    Attributes:
        name: ``<mesh name>/<primitive index>``.
        node: the glTF node that instances the mesh.
        skin: the glTF skin index of that node, or ``None`` for a rigid mesh.
        positions: ``(V, 3)`` POSITION, scene units (bind space for a skinned mesh, else the
            node's local space).
        triangles: ``(T, 3)`` vertex indices; triangles touching a vertex without influence
            are left out.
        joints: ``(V, K)`` indices into the skin's ``joints`` (``K = 4 x sets``); ``None`` when
            rigid.
        weights: ``(V, K)`` weights, each row summing to 1; ``None`` when rigid.
    """

    name: str
    node: int
    skin: int | None
    positions: NDArray[np.float64]
    triangles: NDArray[np.int64]
    joints: NDArray[np.int64] | None = None
    weights: NDArray[np.float64] | None = None


def _triangles(indices: NDArray[np.int64], mode: int) -> NDArray[np.int64]:
    """``(T, 3)`` triangles of an index list in ``mode`` (4 list, 5 strip, 6 fan)."""
    if mode == TRIANGLES:
        n = len(indices) // 3 * 3
        return indices[:n].reshape(-1, 3)
    if len(indices) < 3:
        return np.zeros((0, 3), dtype=np.int64)
    k = np.arange(len(indices) - 2)
    if mode == TRIANGLE_STRIP:  # every other triangle flips to keep the winding
        odd = k % 2 == 1
        a, b = np.where(odd, k + 1, k), np.where(odd, k, k + 1)
        return np.stack([indices[a], indices[b], indices[k + 2]], axis=1)
    return np.stack([np.full_like(k, indices[0]), indices[k + 1], indices[k + 2]], axis=1)


def _attribute(reader: AccessorReader, attrs: dict[str, Any], key: str, ptr: str,
               count: int | None, raw: bool = False) -> NDArray[Any]:
    index = reader.check_index(attrs[key], f"{ptr}/attributes/{key}")
    _, _, n, _ = reader.header(index)
    if count is not None and n != count:
        raise InputError(f"Expected {key} to have {count} elements like POSITION, got {n}",
                         f"{ptr}/attributes/{key}")
    return reader.read_raw(index) if raw else reader.read(index)


def _read_primitive(reader: AccessorReader, prim: dict[str, Any], ptr: str,
                    skin_joints: int | None) -> tuple[NDArray[Any], ...] | None:
    attrs = prim.get("attributes")
    mode = prim.get("mode", TRIANGLES)
    if not isinstance(attrs, dict) or "POSITION" not in attrs or mode not in (
            TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN):
        return None
    positions = _attribute(reader, attrs, "POSITION", ptr, None)
    if positions.shape[1] != 3:
        raise InputError(f"Expected POSITION of type VEC3, got {positions.shape[1]} components",
                         f"{ptr}/attributes/POSITION")
    v = len(positions)
    if "indices" in prim:
        ii = reader.check_index(prim["indices"], f"{ptr}/indices")
        indices = reader.read_raw(ii).reshape(-1).astype(np.int64)
        if len(indices) and (indices.min() < 0 or indices.max() >= v):
            raise InputError(f"Expected vertex indices in 0..{v - 1}, got {int(indices.max())}",
                             f"{ptr}/indices")
    else:
        indices = np.arange(v, dtype=np.int64)
    tris = _triangles(indices, int(mode))
    if skin_joints is None:
        return positions, tris, None, None
    sets = [k for k in range(MAX_INFLUENCE_SETS) if f"JOINTS_{k}" in attrs]
    if not sets or any(f"WEIGHTS_{k}" not in attrs for k in sets):
        raise InputError("Expected JOINTS_n and WEIGHTS_n pairs on a skinned mesh, got "
                         f"{sorted(a for a in attrs if a.startswith(('JOINTS', 'WEIGHTS')))}",
                         f"{ptr}/attributes")
    joints, weights = [], []
    for k in sets:
        j_ptr = f"{ptr}/attributes/JOINTS_{k}"
        ctype = reader.header(reader.check_index(attrs[f"JOINTS_{k}"], j_ptr))[0]
        if ctype not in (UNSIGNED_BYTE, UNSIGNED_SHORT):
            raise InputError(f"Expected JOINTS_{k} of UNSIGNED_BYTE or UNSIGNED_SHORT, got "
                             f"componentType {ctype}", j_ptr)
        joints.append(_attribute(reader, attrs, f"JOINTS_{k}", ptr, v, raw=True).astype(np.int64))
        weights.append(_attribute(reader, attrs, f"WEIGHTS_{k}", ptr, v))
    j = np.concatenate(joints, axis=1)
    w = np.concatenate(weights, axis=1)
    if j.shape[1] != w.shape[1]:
        raise InputError(f"Expected JOINTS_n and WEIGHTS_n of the same type, got {j.shape[1]} "
                         f"and {w.shape[1]} components", f"{ptr}/attributes")
    used = w > 0
    if np.any(used & ((j < 0) | (j >= skin_joints))):
        bad = int(j[used].max())
        raise InputError(f"Expected joint indices in 0..{skin_joints - 1} (the skin's joints), "
                         f"got {bad}", f"{ptr}/attributes/JOINTS_{sets[0]}")
    w = np.where(used, w, 0.0)
    j = np.where(used, j, 0)
    total = w.sum(axis=1)
    live = total > WEIGHT_SUM_MIN
    w = np.where(live[:, None], w / np.where(live, total, 1.0)[:, None], 0.0)
    tris = tris[live[tris].all(axis=1)]
    return positions, tris, j, w


def read_meshes(asset: Asset) -> tuple[MeshPart, ...]:
    """Every triangle primitive instanced on a node of ``asset``, in node order.

    Empty for an asset without a glTF document (built in code). Raises :class:`InputError` for
    a malformed primitive (index or joint out of range, mismatched attribute counts).
    """
    src = asset.source
    document = getattr(src, "document", None)
    if not isinstance(document, dict):
        return ()
    reader = AccessorReader(document, src.buffers)
    meshes = document.get("meshes", [])
    skins = document.get("skins", [])
    parts: list[MeshPart] = []
    for ni, node in enumerate(document.get("nodes", [])):
        mi = node.get("mesh")
        if isinstance(mi, bool) or not isinstance(mi, int) or not 0 <= mi < len(meshes):
            continue
        si = node.get("skin")
        skin = si if isinstance(si, int) and not isinstance(si, bool) and 0 <= si < len(
            skins) else None
        count = len(skins[skin].get("joints", [])) if skin is not None else None
        mesh = meshes[mi]
        for pi, prim in enumerate(mesh.get("primitives", [])):
            if not isinstance(prim, dict):
                continue
            got = _read_primitive(reader, prim, f"/meshes/{mi}/primitives/{pi}", count)
            if got is None or len(got[1]) == 0:
                continue
            positions, tris, j, w = got
            parts.append(MeshPart(f"{mesh.get('name') or f'mesh_{mi}'}/{pi}", ni, skin,
                                  positions.astype(np.float64), tris, j, w))
    return tuple(parts)

