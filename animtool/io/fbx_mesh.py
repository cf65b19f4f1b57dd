"""The skinned meshes of an FBX file, for :func:`animtool.io.fbx.load_fbx`.

Two halves:

- **Reading** (:func:`collect_skins`, :func:`read_mesh`) runs inside the ufbx scene and copies
  what is needed into numpy: per mesh its control points, faces, per-corner normals and UVs,
  and its first skin deformer's clusters (bone, ``geometry_to_bone``, ``bind_to_world``) and
  per-vertex weights.
- **Building** (:func:`skinned_primitives`, :func:`mesh_document`) is pure numpy: triangles,
  glTF vertices, the 4 largest influences, inverse bind matrices, and a glTF document holding
  the skeleton, its "Armature" node and one skinned mesh (own skin) per FBX mesh.

The conversion. Let ``C`` be the 4x4 map from file space to glTF space (``metres per unit``
times the axis rotation), ``W_b`` a bone's FBX world matrix at rest (ufbx ``node_to_world``)
and ``W'_b`` the same bone's world matrix in the written glTF (after the unit, axis and
uniform-scale baking that :mod:`animtool.io.fbx` applies). ufbx skins a vertex as
``sum_c w_c W_b(t) G_c v`` with ``G_c`` the cluster's ``geometry_to_bone``. The glTF stores
bind-space positions ``v' = C B v`` (``B``: the mesh's geometry-to-world at bind time, from the
first cluster: ``bind_to_world @ geometry_to_bone``) and per joint the inverse bind matrix
``IBM_b = W'_b^-1 C W_b G_c B^-1 C^-1``, so that glTF skinning
``sum_c w_c W'_b(t) IBM_b v'`` is ``C`` times ufbx's, for every frame (``W'_b(t)`` is
``C W_b(t)`` times a constant per bone: the baked uniform scales).

Limits (each mesh is otherwise carried whole):

- Only meshes with a skin deformer whose clusters bind nodes are carried; meshes without a skin
  (rigid props) are skipped. A mesh instanced on several nodes is written once (skinning does
  not depend on the instance). Only the mesh's first skin deformer is used.
- At most 4 influences per vertex by default (the largest, renormalised to sum 1, as
  JOINTS_0 / WEIGHTS_0); weights beyond the 4th are dropped, which moves such vertices by up
  to the dropped weight times their bones' relative motion (``max_influences=8`` keeps up to
  8, adding JOINTS_1 / WEIGHTS_1 when some vertex has more than 4). Weights are normalised as
  ufbx does. Triangles touching a vertex without any weight are left out (ufbx would leave
  such a vertex on the mesh node).
- Faces are triangulated as fans from their first corner (exact for convex polygons; ufbx's
  Python binding 0.0.5 has no triangulation helper). Faces with fewer than 3 corners are
  dropped. Winding is flipped when ufbx reports it reversed or the bind matrix mirrors.
- One default material for every mesh (FBX materials and textures are not carried); UVs are
  written as TEXCOORD_0 with V flipped (glTF's origin is top-left).
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core.asset import Asset
from animtool.core.skeleton import Skeleton
from animtool.io import container
from animtool.io.accessors import FLOAT, UNSIGNED_BYTE, UNSIGNED_INT, UNSIGNED_SHORT

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

MAX_INFLUENCES = 4  # default: JOINTS_0 / WEIGHTS_0 only, what every glTF viewer reads
INFLUENCE_LIMITS = (4, 8)  # 8: JOINTS_1 / WEIGHTS_1 too, for vertices with 5 to 8 influences
WEIGHT_MIN = 1e-9  # a vertex whose weights sum under this has no influence
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


@dataclasses.dataclass
class MeshData:
    """One FBX mesh and its skin, copied out of ufbx (file units, file axes).

    Attributes:
        name: the mesh's name (or its node's).
        positions: ``(V, 3)`` control points in geometry space, file units.
        corner_vertex: ``(C,)`` control point of each face corner.
        faces: ``(F, 2)`` first corner and corner count of each face.
        normals: ``(C, 3)`` per-corner normals in geometry space, or ``None``.
        uvs: ``(C, 2)`` per-corner UVs (FBX: V up), or ``None``.
        reversed_winding: ufbx's flag (faces wound clockwise).
        cluster_bones: ``(K,)`` skeleton bone of each cluster, ``-1`` when it binds no bone.
        geometry_to_bone: ``(K, 4, 4)`` each cluster's geometry-to-bone matrix (bind time).
        bind_to_world: ``(K, 4, 4)`` each cluster's bone-to-world matrix at bind time.
        bone_to_world: ``(K, 4, 4)`` each cluster's bone ``node_to_world`` at rest.
        weight_begin: ``(V,)`` first row of each control point in ``weight_cluster``.
        weight_count: ``(V,)`` rows of each control point.
        weight_cluster: ``(W,)`` cluster index of each weight row.
        weight_value: ``(W,)`` weight of each row.
    """

    name: str
    positions: FloatArray
    corner_vertex: IntArray
    faces: IntArray
    normals: FloatArray | None
    uvs: FloatArray | None
    reversed_winding: bool
    cluster_bones: IntArray
    geometry_to_bone: FloatArray
    bind_to_world: FloatArray
    bone_to_world: FloatArray
    weight_begin: IntArray
    weight_count: IntArray
    weight_cluster: IntArray
    weight_value: FloatArray


@dataclasses.dataclass
class Primitive:
    """One skinned triangle mesh ready for glTF (metres, glTF axes, bind space).

    Attributes:
        name: the mesh name.
        positions: ``(V, 3)`` bind-space positions, m.
        normals: ``(V, 3)`` unit normals, or ``None``.
        uvs: ``(V, 2)`` TEXCOORD_0 (glTF: V down), or ``None``.
        joints: ``(V, L)`` indices into ``skin_joints``, ``L`` 4 or 8 (JOINTS_0, JOINTS_1).
        weights: ``(V, L)`` float32 weights summing to 1, largest first.
        indices: ``(3T,)`` triangle vertex indices, counter-clockwise.
        skin_joints: ``(J,)`` skeleton bones (= glTF nodes) of the skin: every bone.
        inverse_bind: ``(J, 4, 4)`` inverse bind matrices (m); a bone no cluster binds gets
            the inverse of its rest world matrix.
        source_vertex: ``(V,)`` the FBX control point each vertex came from.
    """

    name: str
    positions: FloatArray
    normals: FloatArray | None
    uvs: FloatArray | None
    joints: IntArray
    weights: NDArray[np.float32]
    indices: IntArray
    skin_joints: IntArray
    inverse_bind: FloatArray
    source_vertex: IntArray


# ---------------------------------------------------------------------------- reading (ufbx)
# ufbx 0.0.5's list __getitem__ returns a borrowed reference for an element that already has a
# live Python object (it gives up one reference each time), so no element is fetched from a
# list twice; ``Node`` objects are reached through properties (``node.mesh``,
# ``cluster.bone_node``) that count correctly. The caller has already materialised every node
# (``list(scene.nodes)``).

def matrix(m: Any) -> FloatArray:
    """A ufbx ``Matrix`` (four column ``Vec3``) as a ``(4, 4)`` affine array."""
    out = np.eye(4)
    out[:3, :] = np.array(m, dtype=np.float64).reshape(4, 3).T
    return out


def collect_skins(scene: Any, nodes: list[Any], index: dict[int, int]) -> tuple[
        list[tuple[int, Any, Any, list[Any], list[int]]], str]:
    """The skinned meshes of an open scene: ``(node index, mesh, skin, clusters, bone node
    index per cluster (-1: none))`` per distinct mesh, first instance in node order, and a
    note when some were left out (``""`` otherwise).

    The result holds ufbx objects: keep it in the frame that reads the scene and let it go
    only when that frame returns, inside the scene (ufbx 0.0.5 objects are fragile: its lists
    give up a reference each time they hand out an element that is still alive, so every list
    here is walked once; and a scene with many Mesh objects alive at once, about ten, can
    crash when freed, so a file without any skin deformer touches no mesh).
    """
    if len(scene.skin_deformers) == 0:
        return [], ""
    meshes: list[tuple[int, Any]] = []
    seen: set[int] = set()
    for i, node in enumerate(nodes):
        mesh = node.mesh
        if mesh is None or mesh.element_id in seen:
            continue
        seen.add(mesh.element_id)
        meshes.append((i, mesh))
    links = sum(len(mesh.skin_deformers) for _, mesh in meshes)
    if links > len(scene.skin_deformers):
        return [], "a skin deformer is shared by several meshes (meshes not carried)"
    out = []
    skipped = 0
    for i, mesh in meshes:
        skins = list(mesh.skin_deformers)
        if not skins:
            skipped += 1
            continue
        clusters = list(skins[0].clusters)
        bones = []
        for cluster in clusters:
            bone = cluster.bone_node
            bones.append(-1 if bone is None else index.get(bone.element_id, -1))
        if not any(b >= 0 for b in bones):
            skipped += 1
            continue
        out.append((i, mesh, skins[0], clusters, bones))
    note = f"{skipped} mesh(es) without a skin skipped" if skipped else ""
    return out, note


def read_mesh(node: Any, mesh: Any, skin: Any, clusters: list[Any],
              bones: list[int]) -> MeshData | None:
    """Copy one skinned mesh out of ufbx (``bones``: skeleton bone per cluster, -1: none).

    ``None`` for a mesh without faces or with non-finite positions.
    """
    positions = np.array(mesh.vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.array(mesh.faces, dtype=np.int64).reshape(-1, 2)
    if not len(positions) or not len(faces) or not np.all(np.isfinite(positions)):
        return None
    indices = mesh.vertex_indices
    corner_vertex = np.fromiter(indices, dtype=np.int64, count=len(indices))

    def per_corner(attr: Any, width: int) -> FloatArray | None:
        if not attr.exists:
            return None
        values = np.array(attr.values, dtype=np.float64).reshape(-1, width)
        idx = np.fromiter(attr.indices, dtype=np.int64, count=len(attr.indices))
        if len(idx) != len(corner_vertex) or not len(values):
            return None
        return values[np.clip(idx, 0, len(values) - 1)]

    normals = per_corner(mesh.vertex_normal, 3)
    uvs = per_corner(mesh.vertex_uv, 2)
    sv = np.array(skin.vertices, dtype=np.float64).reshape(-1, 3)
    sw = np.array(skin.weights, dtype=np.float64).reshape(-1, 2)
    if len(sv) != len(positions):
        return None
    k = len(clusters)
    g2b = np.stack([matrix(c.geometry_to_bone) for c in clusters]) if k else np.zeros((0, 4, 4))
    bind = np.stack([matrix(c.bind_to_world) for c in clusters]) if k else np.zeros((0, 4, 4))
    rest = np.stack([matrix(c.bone_node.node_to_world) if b >= 0 else np.eye(4)
                     for c, b in zip(clusters, bones, strict=True)]) if k else np.zeros((0, 4, 4))
    return MeshData(
        name=mesh.name or node.name,
        positions=positions, corner_vertex=corner_vertex, faces=faces,
        normals=normals, uvs=uvs, reversed_winding=bool(mesh.reversed_winding),
        cluster_bones=np.array(bones, dtype=np.int64), geometry_to_bone=g2b,
        bind_to_world=bind, bone_to_world=rest,
        weight_begin=sv[:, 0].astype(np.int64), weight_count=sv[:, 1].astype(np.int64),
        weight_cluster=sw[:, 0].astype(np.int64), weight_value=sw[:, 1],
    )


# ---------------------------------------------------------------------------- building (numpy)
def fan_triangles(faces: IntArray) -> IntArray:
    """``(T, 3)`` corner indices of every face ``(F, 2)`` (first corner, count) as a fan."""
    begin, count = faces[:, 0], faces[:, 1]
    keep = count >= 3
    begin, n = begin[keep], count[keep] - 2
    total = int(n.sum())
    if total == 0:
        return np.zeros((0, 3), dtype=np.int64)
    first = np.repeat(begin, n)
    k = np.arange(total) - np.repeat(np.cumsum(n) - n, n) + 1
    return np.stack([first, first + k, first + k + 1], axis=1)


def top_influences(data: MeshData, cluster_joint: IntArray,
                   limit: int = MAX_INFLUENCES) -> tuple[IntArray, FloatArray]:
    """Per control point the ``limit`` largest influences: joints ``(V, limit)`` (indices
    into the skin's joints) and weights ``(V, limit)`` summing to 1 (rows of a vertex without
    weight are all zero). Clusters binding no bone (``cluster_joint < 0``) are dropped and
    clusters sharing a joint are summed."""
    v = len(data.weight_begin)
    count = np.maximum(data.weight_count, 0)
    width = max(int(count.max(initial=0)), 1)
    col = np.arange(width)
    valid = col < count[:, None]
    rows = np.clip(data.weight_begin[:, None] + col, 0, max(len(data.weight_value) - 1, 0))
    if len(data.weight_value):
        cluster = np.where(valid, data.weight_cluster[rows], -1)
        weight = np.where(valid, data.weight_value[rows], 0.0)
    else:
        cluster = np.full((v, width), -1)
        weight = np.zeros((v, width))
    ok = (cluster >= 0) & (cluster < len(cluster_joint))
    joint = np.where(ok, cluster_joint[np.clip(cluster, 0, max(len(cluster_joint) - 1, 0))], -1)
    weight = np.where((joint >= 0) & np.isfinite(weight) & (weight > 0), weight, 0.0)
    joint = np.where(weight > 0, joint, -1)
    # merge repeated joints: sort each row by joint, fold equal neighbours forward
    order = np.argsort(joint, axis=1, kind="stable")
    joint = np.take_along_axis(joint, order, axis=1)
    weight = np.take_along_axis(weight, order, axis=1)
    for c in range(1, width):  # a loop over influences, vectorised over vertices
        same = (joint[:, c] == joint[:, c - 1]) & (joint[:, c] >= 0)
        weight[:, c] += np.where(same, weight[:, c - 1], 0.0)
        weight[:, c - 1] = np.where(same, 0.0, weight[:, c - 1])
    order = np.argsort(-weight, axis=1, kind="stable")[:, :limit]
    joint = np.take_along_axis(joint, order, axis=1)
    weight = np.take_along_axis(weight, order, axis=1)
    if weight.shape[1] < limit:
        pad = limit - weight.shape[1]
        joint = np.pad(joint, ((0, 0), (0, pad)), constant_values=-1)
        weight = np.pad(weight, ((0, 0), (0, pad)))
    total = weight.sum(axis=1)
    live = total > WEIGHT_MIN
    weight = np.where(live[:, None], weight / np.where(live, total, 1.0)[:, None], 0.0)
    joint = np.where(weight > 0, joint, 0)
    return joint.astype(np.int64), weight


def _float32_weights(weights: FloatArray) -> NDArray[np.float32]:
    """``(V, L)`` float32 weights whose float32 sum is 1 (the first, largest, absorbs the
    rounding)."""
    w = weights.astype(np.float32)
    rest = w[:, 1:].sum(axis=1, dtype=np.float32)
    w[:, 0] = np.where(w[:, 0] > 0, np.float32(1.0) - rest, w[:, 0])
    return w


def skinned_primitive(data: MeshData, world: FloatArray, conversion: FloatArray,
                      max_influences: int = MAX_INFLUENCES) -> Primitive | None:
    """The glTF form of one mesh (module docstring: positions ``C B v``, IBMs).

    Args:
        data: the mesh as read.
        world: ``(B, 4, 4)`` rest world matrices of the written glTF skeleton, m.
        conversion: ``(4, 4)`` file space to glTF space (metres per unit times axes).
        max_influences: 4 or 8 joints kept per vertex (8 only widens to 8 columns when some
            vertex has more than 4).

    ``None`` when no triangle has weighted corners.
    """
    live = np.flatnonzero(data.cluster_bones >= 0)
    if not len(live):
        return None
    # every bone is a joint (joint j is bone j, as for the stick mesh); a bone bound by several
    # clusters keeps its first cluster's matrix, a bone bound by none its rest pose
    bound, first = np.unique(data.cluster_bones[live], return_index=True)
    chosen = live[first]
    c0 = live[0]
    bind_mesh = data.bind_to_world[c0] @ data.geometry_to_bone[c0]  # B: geometry -> world
    if abs(np.linalg.det(bind_mesh[:3, :3])) < 1e-30:
        return None
    inv_c = np.linalg.inv(conversion)
    skin_joints = np.arange(len(world), dtype=np.int64)
    ibm = np.linalg.inv(world)
    ibm[bound] = (ibm[bound] @ conversion @ data.bone_to_world[chosen]
                  @ data.geometry_to_bone[chosen] @ np.linalg.inv(bind_mesh) @ inv_c)
    joints, weights = top_influences(data, data.cluster_bones, max_influences)
    if weights.shape[1] > 4 and not np.any(weights[:, 4:] > 0):
        joints, weights = joints[:, :4], weights[:, :4]
    weighted = weights.sum(axis=1) > 0

    tris = fan_triangles(data.faces)
    if len(tris):
        bad = (tris < 0) | (tris >= len(data.corner_vertex))
        tris = tris[~bad.any(axis=1)]
    cps = data.corner_vertex[tris] if len(tris) else np.zeros((0, 3), dtype=np.int64)
    ok = np.all((cps >= 0) & (cps < len(data.positions)), axis=1)
    tris, cps = tris[ok], cps[ok]
    ok = weighted[cps].all(axis=1)
    tris, cps = tris[ok], cps[ok]
    if not len(tris):
        return None
    to_gltf = conversion @ bind_mesh
    lin = to_gltf[:3, :3]
    if data.reversed_winding != (np.linalg.det(lin) < 0):
        tris, cps = tris[:, ::-1], cps[:, ::-1]
    pos_all = data.positions @ to_gltf[:3, :3].T + to_gltf[:3, 3]  # (V, 3) m
    corners = tris.reshape(-1)
    columns = [data.corner_vertex[corners][:, None].astype(np.float64)]
    normals = None
    if data.normals is not None:
        normal_map = np.linalg.inv(lin).T  # the direction part of C B, for covectors
        n = data.normals[corners] @ normal_map.T
        length = np.linalg.norm(n, axis=1)
        p = pos_all[cps]
        face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        face = np.repeat(face, 3, axis=0)
        good = np.isfinite(length) & (length > 1e-12)
        n = np.where(good[:, None], n / np.where(good, length, 1.0)[:, None], face)
        length = np.linalg.norm(n, axis=1)
        good = length > 1e-30
        n = np.where(good[:, None], n / np.where(good, length, 1.0)[:, None], [0.0, 1.0, 0.0])
        normals = n
        columns.append(n)
    uvs = None
    if data.uvs is not None:
        uv = data.uvs[corners]
        uv = np.where(np.isfinite(uv), uv, 0.0)
        uvs = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1)
        columns.append(uvs)
    key = np.concatenate(columns, axis=1)
    unique, inverse = np.unique(key, axis=0, return_inverse=True)
    source = unique[:, 0].astype(np.int64)
    return Primitive(
        name=data.name,
        positions=pos_all[source],
        normals=unique[:, 1:4] if normals is not None else None,
        uvs=unique[:, -2:] if uvs is not None else None,
        joints=joints[source], weights=_float32_weights(weights[source]),
        indices=np.asarray(inverse, dtype=np.int64).reshape(-1),
        skin_joints=skin_joints, inverse_bind=ibm,
        source_vertex=source,
    )


def conversion_matrix(factor: float, axes: FloatArray) -> FloatArray:
    """``(4, 4)``: file space to glTF space, ``factor`` metres per unit and the ``(3, 3)``
    axis rotation."""
    out = np.eye(4)
    out[:3, :3] = factor * np.asarray(axes, dtype=np.float64)
    return out


def mesh_document(skeleton: Skeleton, primitives: list[Primitive], generator: str,
                  source_name: str = "<fbx import>") -> Asset:
    """An Asset of the skeleton (nodes ``0..B-1``), an "Armature" node above its roots and
    one skinned mesh node (with its own skin) per primitive at the scene root."""
    from animtool.io.build import DataWriter, new_asset
    from animtool.io.bvh import _unique_name
    from animtool.io.gltf import load_bytes

    base = new_asset(skeleton, (), generator=generator, skin=False)
    doc = copy.deepcopy(base.source.document)
    doc["nodes"].append({"name": _unique_name("Armature", skeleton.names),
                         "children": [int(r) for r in skeleton.roots]})
    doc["scenes"][0]["nodes"] = [len(doc["nodes"]) - 1]
    binary = bytearray()
    accessors: list[dict[str, Any]] = []
    views: list[dict[str, Any]] = []

    add = DataWriter(binary, views, accessors).add

    skins, meshes = [], []
    for prim in primitives:
        joint_type, joint_dtype = ((UNSIGNED_BYTE, "<u1") if len(prim.skin_joints) <= 256
                                   else (UNSIGNED_SHORT, "<u2"))
        index_type, index_dtype = ((UNSIGNED_SHORT, "<u2") if len(prim.positions) < 65535
                                   else (UNSIGNED_INT, "<u4"))
        attributes = {"POSITION": add(prim.positions.astype("<f4"), FLOAT, "VEC3",
                                      ARRAY_BUFFER, bounds=True)}
        if prim.normals is not None:
            attributes["NORMAL"] = add(prim.normals.astype("<f4"), FLOAT, "VEC3", ARRAY_BUFFER)
        if prim.uvs is not None:
            attributes["TEXCOORD_0"] = add(prim.uvs.astype("<f4"), FLOAT, "VEC2", ARRAY_BUFFER)
        for k in range(prim.joints.shape[1] // 4):
            cols = slice(4 * k, 4 * k + 4)
            attributes[f"JOINTS_{k}"] = add(prim.joints[:, cols].astype(joint_dtype),
                                            joint_type, "VEC4", ARRAY_BUFFER)
            attributes[f"WEIGHTS_{k}"] = add(prim.weights[:, cols].astype("<f4"), FLOAT,
                                             "VEC4", ARRAY_BUFFER)
        indices = add(prim.indices.astype(index_dtype), index_type, "SCALAR",
                      ELEMENT_ARRAY_BUFFER)
        ibm = add(prim.inverse_bind.transpose(0, 2, 1).astype("<f4"), FLOAT, "MAT4", None)
        skins.append({"name": prim.name, "joints": [int(j) for j in prim.skin_joints],
                      "inverseBindMatrices": ibm})
        meshes.append({"name": prim.name, "primitives": [
            {"attributes": attributes, "indices": indices, "material": 0, "mode": 4}]})
        doc["nodes"].append({"name": _unique_name(prim.name or "mesh", skeleton.names),
                             "mesh": len(meshes) - 1, "skin": len(skins) - 1})
        doc["scenes"][0]["nodes"].append(len(doc["nodes"]) - 1)
    binary.extend(b"\0" * (-len(binary) % 4))
    doc["accessors"], doc["bufferViews"] = accessors, views
    doc["buffers"] = [{"byteLength": len(binary)}]
    doc["skins"], doc["meshes"] = skins, meshes
    doc["materials"] = [{"name": "Default", "pbrMetallicRoughness": {
        "baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0,
        "roughnessFactor": 0.7}}]
    return load_bytes(container.glb_bytes(doc, bytes(binary)), source_name=source_name)
