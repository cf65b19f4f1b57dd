"""Independent measures for rig edits that must not move anything (normalize, rig_bake).

Joint worlds come from ``Clip.sample`` + ``Skeleton.world_matrices`` on the source and on the
result (read back from the written bytes); skinned vertices from the mesh data and inverse bind
matrices read from each file's JSON and buffers with plain numpy (``core_helpers``), moved with
``core/skinning.py``. Nothing here asks the code under test what it did.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from core.core_helpers import read_float_accessor

from animtool.core.clip import uniform_times
from animtool.core.skinning import joint_matrices, linear_blend_skinning

_DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_NORM = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def document_of(glb: bytes) -> tuple[dict[str, Any], list[bytes]]:
    """JSON and buffers of GLB bytes (plain struct parsing)."""
    (length,) = struct.unpack_from("<I", glb, 8)
    off, doc, binary = 12, None, b""
    while off + 8 <= length:
        clen, ctype = struct.unpack_from("<II", glb, off)
        chunk = glb[off + 8: off + 8 + clen]
        if ctype == 0x4E4F534A:
            doc = json.loads(chunk)
        elif ctype == 0x004E4942:
            binary = chunk
        off += 8 + clen
    assert doc is not None
    return doc, [binary]


def read_accessor(doc: dict[str, Any], buffers: list[bytes], index: int) -> np.ndarray:
    """Any non-sparse accessor as float64 ``(count, components)`` (normalized ints mapped)."""
    acc = doc["accessors"][index]
    if acc["componentType"] == 5126:
        return read_float_accessor(doc, buffers, index)
    n = _COMPONENTS[acc["type"]]
    dtype = np.dtype(_DTYPES[acc["componentType"]])
    view = doc["bufferViews"][acc["bufferView"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = view.get("byteStride", dtype.itemsize * n)
    raw = np.frombuffer(buffers[view["buffer"]], np.uint8)
    rows = np.stack([raw[start + k * stride: start + k * stride + dtype.itemsize * n]
                     for k in range(acc["count"])])
    out = rows.view(dtype).reshape(acc["count"], n).astype(np.float64)
    if acc.get("normalized"):
        out = np.maximum(out / _NORM[acc["componentType"]], -1.0)
    return out


@dataclass
class SkinnedMesh:
    node: int
    skin: int
    positions: np.ndarray  # (V, 3)
    joints: np.ndarray  # (V, 4)
    weights: np.ndarray  # (V, 4)


def skinned_meshes(doc: dict[str, Any], buffers: list[bytes],
                   limit: int = 400) -> list[SkinnedMesh]:
    out = []
    for n, node in enumerate(doc.get("nodes", [])):
        if "skin" not in node or "mesh" not in node:
            continue
        for prim in doc["meshes"][node["mesh"]]["primitives"]:
            attrs = prim["attributes"]
            if not {"POSITION", "JOINTS_0", "WEIGHTS_0"} <= set(attrs):
                continue
            pos = read_accessor(doc, buffers, attrs["POSITION"])
            step = max(1, len(pos) // limit)
            out.append(SkinnedMesh(n, node["skin"], pos[::step],
                                   read_accessor(doc, buffers, attrs["JOINTS_0"])[::step]
                                   .astype(np.int64),
                                   read_accessor(doc, buffers, attrs["WEIGHTS_0"])[::step]))
    return out


def inverse_binds(doc: dict[str, Any], buffers: list[bytes], skin: int) -> np.ndarray:
    s = doc["skins"][skin]
    if "inverseBindMatrices" not in s:
        return np.tile(np.eye(4), (len(s["joints"]), 1, 1))
    flat = read_float_accessor(doc, buffers, s["inverseBindMatrices"])
    return flat.reshape(-1, 4, 4).transpose(0, 2, 1)


def times_of(clip: Any, frames: int = 16) -> np.ndarray:
    keys = clip.key_times()
    grid = uniform_times(clip.start, clip.end, max(1.0, frames / max(clip.duration, 1e-3)))
    t = np.unique(np.concatenate([keys[:: max(1, len(keys) // frames)], grid, [clip.end]]))
    return t


def scene_worlds(asset: Any, clip: Any, times: np.ndarray) -> np.ndarray:
    """``(F, N, 4, 4)`` world matrix of every glTF node, by node index."""
    scene = asset.scene
    if clip is None:
        world = scene.rest_world_matrices()[None]
    else:
        pose = clip.sample(scene, times)
        world = scene.world_matrices(pose.translation, pose.rotation, pose.scale)
    out = np.empty_like(world)
    out[:, scene.nodes] = world
    return out


@dataclass
class Errors:
    position: float = 0.0  # scene units of the source
    rotation: float = 0.0  # rad
    vertex: float = 0.0  # scene units of the source

    def update(self, other: Errors) -> None:
        self.position = max(self.position, other.position)
        self.rotation = max(self.rotation, other.rotation)
        self.vertex = max(self.vertex, other.vertex)


def _rotations(world: np.ndarray) -> np.ndarray:
    lin = world[..., :3, :3]
    norms = np.linalg.norm(lin, axis=-2, keepdims=True)
    return lin / np.where(norms > 0, norms, 1.0)


def compare(source: Any, src_bytes: bytes, result: Any, out_bytes: bytes,
            g: np.ndarray | None = None, clip_names: dict[str, str] | None = None,
            nodes: list[int] | None = None, max_clips: int = 12) -> Errors:
    """Largest differences between ``G @ source`` and ``result`` over every clip (and rest).

    ``g``: the 4x4 similarity the result should differ by (identity by default); joint worlds
    are compared as ``G W_src G^-1``' positions/rotations vs the result's, skinned vertices as
    ``G v_src``. ``clip_names``: result clip name by source clip name (renamed clips).
    ``nodes``: which nodes' worlds to compare (every joint by default). ``max_clips``: the
    first clips compared (every clip shares the same transforms, so a sample is enough).
    """
    g = np.eye(4) if g is None else g
    k = float(np.cbrt(np.linalg.det(g[:3, :3])))
    gi = np.linalg.inv(g)
    if nodes is None:
        nodes = sorted({int(n) for sk in source.skeletons for b in sk.skins
                        for n in sk.nodes[b.joints]})
    src_doc, src_buf = document_of(src_bytes)
    out_doc, out_buf = document_of(out_bytes)
    meshes = skinned_meshes(src_doc, src_buf)
    out_meshes = skinned_meshes(out_doc, out_buf)
    assert [m.skin for m in meshes] == [m.skin for m in out_meshes]
    ibm_src = {m.skin: inverse_binds(src_doc, src_buf, m.skin) for m in meshes}
    ibm_out = {m.skin: inverse_binds(out_doc, out_buf, m.skin) for m in meshes}
    names = clip_names or {}
    by_name = {c.name: c for c in result.clips}
    err = Errors()
    pairs = [(None, None)] + [(c, by_name[names.get(c.name, c.name)])
                              for c in source.clips[:max_clips]
                              if names.get(c.name, c.name) in by_name]
    for a, b in pairs:
        t = np.zeros(1) if a is None else times_of(a)
        wa = scene_worlds(source, a, t)
        wb = scene_worlds(result, b, t)
        want = g @ wa[:, nodes] @ gi
        got = wb[:, nodes]
        err.position = max(err.position, float(
            np.linalg.norm(got[..., :3, 3] - want[..., :3, 3], axis=-1).max(initial=0)) / k)
        ra, rb = _rotations(want), _rotations(got)
        cos = (np.trace(np.swapaxes(ra, -1, -2) @ rb, axis1=-2, axis2=-1) - 1.0) / 2.0
        # a joint scaled to zero (a hidden bone) has no rotation to compare
        seen = np.abs(np.linalg.det(want[..., :3, :3])) > 1e-12 * k ** 3
        angles = np.where(seen, np.arccos(np.clip(cos, -1, 1)), 0.0)
        err.rotation = max(err.rotation, float(angles.max(initial=0)))
        for m, mo in zip(meshes, out_meshes, strict=True):
            jn = src_doc["skins"][m.skin]["joints"]
            va = linear_blend_skinning(m.positions, m.joints, m.weights,
                                       joint_matrices(wa[:, jn], ibm_src[m.skin]))
            vb = linear_blend_skinning(mo.positions, mo.joints, mo.weights,
                                       joint_matrices(wb[:, jn], ibm_out[m.skin]))
            va = va @ g[:3, :3].T + g[:3, 3]
            err.vertex = max(err.vertex, float(np.linalg.norm(vb - va, axis=-1).max()) / k)
    return err
