"""Rigs and clips built in code: a humanoid glTF document, gait clips, and synthetic chains.

Used by ``sample_assets/make_samples.py``, by tests and by benchmarks. Everything here is
deterministic (no clocks, no global random state): the same arguments give the same bytes.

The humanoid (:func:`humanoid_document`) is a Mixamo-style rig without the ``mixamorig:``
prefix, about 1.75 m tall, standing on ``y = 0`` and facing +Z (its left is +X), in a T-pose
with identity rest rotations. Its clips (:func:`idle_clip`, :func:`walk_clip`, :func:`run_clip`,
:func:`turn_left_clip`) are built as dense poses ``(F, B, ...)`` sampled at ``fps`` and baked to
LINEAR tracks. Walk and run travel forward along +Z like raw motion capture (not in place); the
legs are placed by an analytic two-bone solve against planted feet (heel strike, flat foot,
heel-off roll about the ball of the foot), so the stance foot stays put in world space. The
head chain (``Neck``, ``Head``) gets only subtle motion, leaving room for look-at.

Conventions: quaternions xyzw; metres, seconds, radians; +Y up, +Z forward, right-handed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Pose, Track, bake_tracks, uniform_times
from animtool.core.skeleton import Skeleton
from animtool.io import load_bytes
from animtool.io.container import glb_bytes

FloatArray = NDArray[np.float64]

__all__ = [
    "HUMANOID_BONES",
    "chain_rig",
    "humanoid_asset",
    "humanoid_document",
    "humanoid_glb",
    "humanoid_skeleton",
    "idle_clip",
    "run_clip",
    "turn_left_clip",
    "walk_clip",
]

_X = np.array([1.0, 0.0, 0.0])
_Y = np.array([0.0, 1.0, 0.0])
_Z = np.array([0.0, 0.0, 1.0])

# glTF enums
_FLOAT, _UNSIGNED_BYTE, _UNSIGNED_SHORT = 5126, 5121, 5123
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963

# ---------------------------------------------------------------------------- the humanoid rig
# (name, parent name, rest world position in metres). Depth-first, parents before children;
# all rest rotations are identity, so each local translation is the difference of positions.
_BONE_TABLE: tuple[tuple[str, str | None, tuple[float, float, float]], ...] = (
    ("Hips", None, (0.0, 1.00, 0.0)),
    ("Spine", "Hips", (0.0, 1.10, 0.0)),
    ("Spine1", "Spine", (0.0, 1.22, 0.0)),
    ("Spine2", "Spine1", (0.0, 1.34, 0.0)),
    ("Neck", "Spine2", (0.0, 1.50, 0.0)),
    ("Head", "Neck", (0.0, 1.59, 0.02)),
    ("HeadTop_End", "Head", (0.0, 1.75, 0.02)),
    ("LeftShoulder", "Spine2", (0.05, 1.45, 0.0)),
    ("LeftArm", "LeftShoulder", (0.17, 1.45, 0.0)),
    ("LeftForeArm", "LeftArm", (0.45, 1.45, 0.0)),
    ("LeftHand", "LeftForeArm", (0.71, 1.45, 0.0)),
    ("RightShoulder", "Spine2", (-0.05, 1.45, 0.0)),
    ("RightArm", "RightShoulder", (-0.17, 1.45, 0.0)),
    ("RightForeArm", "RightArm", (-0.45, 1.45, 0.0)),
    ("RightHand", "RightForeArm", (-0.71, 1.45, 0.0)),
    ("LeftUpLeg", "Hips", (0.09, 0.94, 0.0)),
    ("LeftLeg", "LeftUpLeg", (0.09, 0.51, 0.0)),
    ("LeftFoot", "LeftLeg", (0.09, 0.08, 0.0)),
    ("LeftToeBase", "LeftFoot", (0.09, 0.025, 0.13)),
    ("RightUpLeg", "Hips", (-0.09, 0.94, 0.0)),
    ("RightLeg", "RightUpLeg", (-0.09, 0.51, 0.0)),
    ("RightFoot", "RightLeg", (-0.09, 0.08, 0.0)),
    ("RightToeBase", "RightFoot", (-0.09, 0.025, 0.13)),
)

HUMANOID_BONES: tuple[str, ...] = tuple(name for name, _, _ in _BONE_TABLE)
"""The humanoid's joint names, depth-first (the skin's ``joints`` order)."""

_ARMATURE = "Armature"
_MESH_NODE = "Body"

# Skinned boxes: (bone, start point, end point, (half width, half depth) at start, at end), m.
# The two half sizes run along the box's cross axes (see ``_box``).
_BOXES: tuple[tuple[str, tuple[float, ...], tuple[float, ...], tuple[float, float],
                    tuple[float, float]], ...] = (
    ("Hips", (0.0, 0.90, 0.0), (0.0, 1.10, 0.0), (0.15, 0.10), (0.14, 0.09)),
    ("Spine", (0.0, 1.10, 0.0), (0.0, 1.22, 0.0), (0.14, 0.09), (0.15, 0.10)),
    ("Spine1", (0.0, 1.22, 0.0), (0.0, 1.34, 0.0), (0.15, 0.10), (0.17, 0.10)),
    ("Spine2", (0.0, 1.34, 0.0), (0.0, 1.50, 0.0), (0.17, 0.10), (0.14, 0.08)),
    ("Neck", (0.0, 1.48, 0.0), (0.0, 1.59, 0.02), (0.05, 0.05), (0.05, 0.05)),
    ("Head", (0.0, 1.57, 0.02), (0.0, 1.75, 0.02), (0.08, 0.10), (0.08, 0.09)),
    ("LeftShoulder", (0.05, 1.45, 0.0), (0.17, 1.45, 0.0), (0.05, 0.05), (0.055, 0.055)),
    ("LeftArm", (0.17, 1.45, 0.0), (0.45, 1.45, 0.0), (0.055, 0.055), (0.045, 0.045)),
    ("LeftForeArm", (0.45, 1.45, 0.0), (0.71, 1.45, 0.0), (0.045, 0.045), (0.035, 0.035)),
    ("LeftHand", (0.71, 1.45, 0.0), (0.89, 1.45, 0.0), (0.015, 0.045), (0.012, 0.04)),
    ("RightShoulder", (-0.05, 1.45, 0.0), (-0.17, 1.45, 0.0), (0.05, 0.05), (0.055, 0.055)),
    ("RightArm", (-0.17, 1.45, 0.0), (-0.45, 1.45, 0.0), (0.055, 0.055), (0.045, 0.045)),
    ("RightForeArm", (-0.45, 1.45, 0.0), (-0.71, 1.45, 0.0), (0.045, 0.045), (0.035, 0.035)),
    ("RightHand", (-0.71, 1.45, 0.0), (-0.89, 1.45, 0.0), (0.015, 0.045), (0.012, 0.04)),
    ("LeftUpLeg", (0.09, 0.94, 0.0), (0.09, 0.51, 0.0), (0.08, 0.08), (0.06, 0.06)),
    ("LeftLeg", (0.09, 0.51, 0.0), (0.09, 0.08, 0.0), (0.06, 0.06), (0.045, 0.045)),
    ("LeftFoot", (0.09, 0.05, -0.06), (0.09, 0.025, 0.13), (0.045, 0.05), (0.045, 0.025)),
    ("LeftToeBase", (0.09, 0.025, 0.13), (0.09, 0.02, 0.21), (0.045, 0.025), (0.04, 0.02)),
    ("RightUpLeg", (-0.09, 0.94, 0.0), (-0.09, 0.51, 0.0), (0.08, 0.08), (0.06, 0.06)),
    ("RightLeg", (-0.09, 0.51, 0.0), (-0.09, 0.08, 0.0), (0.06, 0.06), (0.045, 0.045)),
    ("RightFoot", (-0.09, 0.05, -0.06), (-0.09, 0.025, 0.13), (0.045, 0.05), (0.045, 0.025)),
    ("RightToeBase", (-0.09, 0.025, 0.13), (-0.09, 0.02, 0.21), (0.045, 0.025), (0.04, 0.02)),
)

# quad corners of the 6 faces of a box whose 8 corners are indexed (end, +a, +b) bit patterns
_BOX_FACES = np.array(
    [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
)


def _rest_world_positions() -> dict[str, FloatArray]:
    return {name: np.asarray(pos, dtype=np.float64) for name, _, pos in _BONE_TABLE}


def _local_offsets() -> list[list[float]]:
    """Rest local translations of the joints (m), rounded to micrometres for clean JSON."""
    world = _rest_world_positions()
    out = []
    for name, parent, _ in _BONE_TABLE:
        base = world[parent] if parent is not None else np.zeros(3)
        out.append([round(float(v), 6) + 0.0 for v in world[name] - base])
    return out


def _box(start: FloatArray, end: FloatArray, size0: tuple[float, float],
         size1: tuple[float, float]) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """A tapered box from ``start`` to ``end`` (m): 24 vertices (flat normals), 12 triangles.

    The cross axes are ``a`` (perpendicular to the box and to world Z, or to world Y for boxes
    along Z) and ``b = d x a``; ``size0``/``size1`` are half extents along ``(a, b)``.
    Returns positions ``(24, 3)``, unit normals ``(24, 3)`` and triangle indices ``(36,)``,
    wound counter-clockwise seen from outside.
    """
    d = end - start
    d = d / np.linalg.norm(d)
    ref = _Y if abs(d[2]) > 0.9 else _Z
    a = np.cross(ref, d)
    a /= np.linalg.norm(a)
    b = np.cross(d, a)
    bits = np.array([[(k >> 2) & 1, (k >> 1) & 1, k & 1] for k in range(8)])  # (end, +a, +b)
    sizes = np.array([size0, size1], dtype=np.float64)[bits[:, 0]]  # (8, 2)
    centres = np.where(bits[:, :1] == 1, end, start)
    corners = (centres + (2 * bits[:, 1:2] - 1) * sizes[:, :1] * a
               + (2 * bits[:, 2:3] - 1) * sizes[:, 1:2] * b)
    box_centre = corners.mean(axis=0)
    faces = _BOX_FACES.copy()
    quads = corners[faces]  # (6, 4, 3)
    normals = np.cross(quads[:, 1] - quads[:, 0], quads[:, 2] - quads[:, 0])
    outward = np.sum(normals * (quads.mean(axis=1) - box_centre), axis=-1) > 0
    faces = np.where(outward[:, None], faces, faces[:, ::-1])
    quads = corners[faces]
    normals = np.cross(quads[:, 1] - quads[:, 0], quads[:, 2] - quads[:, 0])
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    positions = quads.reshape(24, 3)
    vertex_normals = np.repeat(normals, 4, axis=0)
    base = 4 * np.arange(6)[:, None]
    tris = (base + np.array([0, 1, 2, 0, 2, 3])).reshape(-1)
    return positions, vertex_normals, tris


class _BufferBuilder:
    """Packs accessor data into one binary buffer, each buffer view 4-byte aligned."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def add(self, array: NDArray[Any], component_type: int, type_: str, *,
            target: int | None = None, stride: int | None = None,
            bounds: bool = False) -> int:
        """Append ``array`` ``(count, components)`` as a new view and accessor; its index."""
        raw = np.ascontiguousarray(array)
        self.data += b"\0" * (-len(self.data) % 4)
        view: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.data),
                                "byteLength": raw.nbytes}
        if stride is not None:
            view["byteStride"] = stride
        if target is not None:
            view["target"] = target
        self.data += raw.tobytes()
        self.views.append(view)
        count = len(raw) if type_ != "MAT4" else raw.size // 16
        acc: dict[str, Any] = {"bufferView": len(self.views) - 1, "componentType": component_type,
                               "count": count, "type": type_}
        if bounds:
            flat = raw.reshape(count, -1)
            if component_type == _FLOAT:
                acc["min"] = [float(v) for v in flat.min(axis=0)]
                acc["max"] = [float(v) for v in flat.max(axis=0)]
            else:
                acc["min"] = [int(v) for v in flat.min(axis=0)]
                acc["max"] = [int(v) for v in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def binary(self) -> bytes:
        return bytes(self.data) + b"\0" * (-len(self.data) % 4)


def humanoid_document() -> tuple[dict[str, Any], bytes]:
    """A glTF 2.0 document (JSON dict) and its binary buffer for the humanoid rig.

    Nodes: ``Armature`` (node 0, the top node, not a joint) holding the joint tree
    :data:`HUMANOID_BONES` as nodes 1..23 in that order, and the skinned mesh node ``Body``
    (node 24) at the scene root. One skin over the 23 joints, inverse bind matrices the inverse
    of each joint's rest world matrix. The mesh is one tapered box per bone (24 vertices each,
    rigidly weighted to its bone): POSITION (with min/max), NORMAL, JOINTS_0 (UNSIGNED_BYTE
    VEC4), WEIGHTS_0 (FLOAT VEC4), UNSIGNED_SHORT indices, one material. No animations.

    The buffer has no ``uri``: write it as a GLB (see :func:`humanoid_glb`).
    """
    offsets = _local_offsets()
    index = {name: i for i, name in enumerate(HUMANOID_BONES)}
    first_joint = 1  # node index of Hips
    nodes: list[dict[str, Any]] = [{"name": _ARMATURE, "children": [first_joint]}]
    for (name, _, _), t in zip(_BONE_TABLE, offsets, strict=True):
        node: dict[str, Any] = {"name": name, "translation": t}
        kids = [first_joint + index[c] for c, p, _ in _BONE_TABLE if p == name]
        if kids:
            node["children"] = kids
        nodes.append(node)
    mesh_node = len(nodes)
    nodes.append({"name": _MESH_NODE, "mesh": 0, "skin": 0})

    # rest world matrices: identity rotations, so world = accumulated translation; the inverse
    # is the negated translation (exact, no LAPACK round-off)
    world_t = np.zeros((len(HUMANOID_BONES), 3))
    for i, (_, parent, _) in enumerate(_BONE_TABLE):
        base = world_t[index[parent]] if parent is not None else np.zeros(3)
        world_t[i] = base + np.asarray(offsets[i])
    ibm = np.tile(np.eye(4), (len(HUMANOID_BONES), 1, 1))
    ibm[:, :3, 3] = -world_t
    ibm_column_major = np.ascontiguousarray(np.transpose(ibm, (0, 2, 1))).astype(np.float32)

    positions, normals, joints, indices = [], [], [], []
    for bone, start, end, size0, size1 in _BOXES:
        p, n, tri = _box(np.asarray(start), np.asarray(end), size0, size1)
        indices.append(tri + 24 * len(positions))
        positions.append(p)
        normals.append(n)
        joints.append(np.full(24, index[bone]))
    pos = np.concatenate(positions).astype(np.float32)
    nrm = np.concatenate(normals).astype(np.float32)
    vcount = len(pos)
    jnt = np.zeros((vcount, 4), dtype=np.uint8)
    jnt[:, 0] = np.concatenate(joints)
    wgt = np.zeros((vcount, 4), dtype=np.float32)
    wgt[:, 0] = 1.0
    idx = np.concatenate(indices).astype(np.uint16)

    buf = _BufferBuilder()
    a_pos = buf.add(pos, _FLOAT, "VEC3", target=_ARRAY_BUFFER, stride=12, bounds=True)
    a_nrm = buf.add(nrm, _FLOAT, "VEC3", target=_ARRAY_BUFFER, stride=12)
    a_jnt = buf.add(jnt, _UNSIGNED_BYTE, "VEC4", target=_ARRAY_BUFFER, stride=4)
    a_wgt = buf.add(wgt, _FLOAT, "VEC4", target=_ARRAY_BUFFER, stride=16)
    a_idx = buf.add(idx, _UNSIGNED_SHORT, "SCALAR", target=_ELEMENT_ARRAY_BUFFER)
    a_ibm = buf.add(ibm_column_major, _FLOAT, "MAT4")
    binary = buf.binary()

    document: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "animtool.synth"},
        "scene": 0,
        "scenes": [{"name": "Scene", "nodes": [0, mesh_node]}],
        "nodes": nodes,
        "meshes": [{
            "name": "Body",
            "primitives": [{
                "attributes": {"POSITION": a_pos, "NORMAL": a_nrm, "JOINTS_0": a_jnt,
                               "WEIGHTS_0": a_wgt},
                "indices": a_idx,
                "material": 0,
                "mode": 4,
            }],
        }],
        "materials": [{
            "name": "Clay",
            "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.62, 0.5, 1.0],
                                     "metallicFactor": 0.0, "roughnessFactor": 0.8},
        }],
        "skins": [{
            "name": _ARMATURE,
            "inverseBindMatrices": a_ibm,
            "joints": list(range(first_joint, first_joint + len(HUMANOID_BONES))),
            "skeleton": first_joint,
        }],
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(binary)}],
    }
    return document, binary


def humanoid_glb() -> bytes:
    """GLB bytes of :func:`humanoid_document` (rig and mesh, no animations)."""
    document, binary = humanoid_document()
    return glb_bytes(document, binary)


def humanoid_skeleton() -> Skeleton:
    """The humanoid's Skeleton (``Armature`` then the joints), loaded from :func:`humanoid_glb`."""
    return load_bytes(humanoid_glb(), source_name="<humanoid>").skeletons[0]


def humanoid_asset() -> Asset:
    """The humanoid rig with its four clips: ``Idle``, ``Walk``, ``Run``, ``TurnLeft``."""
    asset = load_bytes(humanoid_glb(), source_name="<humanoid>")
    skel = asset.skeletons[0]
    return asset.with_clips(
        [idle_clip(skel), walk_clip(skel), run_clip(skel), turn_left_clip(skel)]
    )


# ---------------------------------------------------------------------------- clip helpers
def _smoothstep(x: FloatArray) -> FloatArray:
    """``3x^2 - 2x^3`` on ``x`` clipped to [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _rot(axis: FloatArray, radians: FloatArray) -> FloatArray:
    """``(F, 4)`` rotations about a fixed ``axis`` by ``radians`` ``(F,)``."""
    radians = np.asarray(radians, dtype=np.float64)
    return quat.from_axis_angle(np.broadcast_to(axis, (*radians.shape, 3)), radians)


def _euler_yxz(yaw: FloatArray, pitch: FloatArray, roll: FloatArray) -> FloatArray:
    """``R_y(yaw) R_x(pitch) R_z(roll)`` for ``(F,)`` angles in radians: ``(F, 4)``."""
    return quat.mul(_rot(_Y, yaw), quat.mul(_rot(_X, pitch), _rot(_Z, roll)))


@dataclass(frozen=True)
class _Rig:
    """Bone indices and rest measurements the clip builders need (m)."""

    skeleton: Skeleton
    bones: dict[str, int]

    @classmethod
    def of(cls, skeleton: Skeleton) -> _Rig:
        missing = [n for n in HUMANOID_BONES if skeleton.get(n) is None]
        if missing:
            raise ValueError(
                f"Expected a humanoid skeleton with bones {', '.join(HUMANOID_BONES)}; "
                f"missing {', '.join(missing)}"
            )
        bones = {n: skeleton.find(n) for n in HUMANOID_BONES}
        idx = np.array(list(bones.values()))
        hips = bones["Hips"]
        parent = int(skeleton.parents[hips])
        above = skeleton.rest_world_matrices()[parent] if parent >= 0 else np.eye(4)
        if (np.max(quat.angle(skeleton.rest_rotation[idx])) > 1e-6
                or not np.allclose(above, np.eye(4), atol=1e-9)):
            raise ValueError(
                "Expected the synthetic humanoid (identity rest rotations, Hips' parent at the "
                "origin), as built by humanoid_document(); got a different rig"
            )
        return cls(skeleton, bones)

    def rest_t(self, name: str) -> FloatArray:
        return np.asarray(self.skeleton.rest_translation[self.bones[name]])

    def ankle_height(self, side: str) -> float:
        """Height of the ankle above the sole at rest (m), from the rest world positions."""
        world = self.skeleton.rest_world_matrices()
        return float(world[self.bones[f"{side}Foot"], 1, 3])


class _PoseBuilder:
    """Dense local pose ``(F, B, ...)`` starting at rest; rotations set as rest * delta."""

    def __init__(self, rig: _Rig, frames: int) -> None:
        sk = rig.skeleton
        self.rig = rig
        self.t = np.repeat(sk.rest_translation[None], frames, axis=0)
        self.r = np.repeat(sk.rest_rotation[None], frames, axis=0)
        self.s = np.repeat(sk.rest_scale[None], frames, axis=0)
        self.moved: set[int] = set()

    def rotate(self, name: str, delta: FloatArray) -> None:
        """Set bone ``name``'s local rotation to ``rest * delta`` (``delta`` ``(F, 4)``)."""
        b = self.rig.bones[name]
        self.r[:, b] = quat.normalize(quat.mul(self.rig.skeleton.rest_rotation[b], delta))
        self.moved.add(b)

    def set_rotation(self, name: str, local: FloatArray) -> None:
        b = self.rig.bones[name]
        self.r[:, b] = quat.normalize(local)
        self.moved.add(b)

    def clip(self, name: str, times: FloatArray) -> Clip:
        """Bake to LINEAR tracks: Hips translation + rotation, rotations of the bones that
        leave their rest rotation."""
        sk = self.rig.skeleton
        pose = Pose(self.t, self.r, self.s)
        hips = self.rig.bones["Hips"]
        rest = sk.rest_rotation
        others = [b for b in sorted(self.moved - {hips})  # skip bones left at rest
                  if np.max(quat.angle(self.r[:, b], rest[b])) > 1e-9]
        tracks: list[Track] = bake_tracks(sk, times, pose, [hips], ("translation", "rotation"))
        tracks += bake_tracks(sk, times, pose, others, ("rotation",))
        return Clip(name, tuple(tracks))


def _solve_leg(pb: _PoseBuilder, side: str, hips_t: FloatArray, hips_r: FloatArray,
               ankle: FloatArray, foot_rot: FloatArray, foot_yaw: FloatArray,
               toe_bend: FloatArray) -> None:
    """Place one leg so its ankle reaches ``ankle`` and its foot has world rotation ``foot_rot``.

    Analytic two-bone solve, vectorised over frames. ``hips_t`` ``(F, 3)`` and ``hips_r``
    ``(F, 4)`` are the hips' world transform (the Armature is identity); ``ankle`` ``(F, 3)``
    the ankle's world target (m); ``foot_rot`` ``(F, 4)``; ``foot_yaw`` ``(F,)`` the foot's
    heading relative to the hips (radians, turns the knee toward the foot); ``toe_bend``
    ``(F,)`` the toe's pitch relative to the foot (radians, negative bends it up). Targets out
    of reach are approached along their direction with the leg straight.
    """
    rig = pb.rig
    up_off = rig.rest_t(f"{side}UpLeg")
    thigh = rig.rest_t(f"{side}Leg")
    shin = rig.rest_t(f"{side}Foot")
    l1, l2 = float(np.linalg.norm(thigh)), float(np.linalg.norm(shin))
    d = quat.rotate(quat.conj(hips_r), ankle - hips_t) - up_off  # hip joint -> ankle, hips frame
    dist = np.clip(np.linalg.norm(d, axis=-1), abs(l1 - l2) + 1e-6, (l1 + l2) * (1.0 - 1e-6))
    cos_k = (dist**2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    knee = _rot(_X, np.arccos(np.clip(cos_k, -1.0, 1.0)))  # +X bends the shin backward
    reach = thigh + quat.rotate(knee, shin)  # (F, 3) thigh-frame ankle before the hip turns
    twist = _rot(_Y, foot_yaw)
    hip = quat.mul(quat.from_two_vectors(quat.rotate(twist, reach), d), twist)
    leg_world = quat.mul(hips_r, quat.mul(hip, knee))
    pb.set_rotation(f"{side}UpLeg", hip)
    pb.set_rotation(f"{side}Leg", knee)
    pb.set_rotation(f"{side}Foot", quat.mul(quat.conj(leg_world), foot_rot))
    pb.rotate(f"{side}ToeBase", _rot(_X, toe_bend))


@dataclass(frozen=True)
class _Gait:
    """Gait shape (lengths m, angles rad, fractions of a cycle)."""

    duty: float  # fraction of the cycle a foot is on the ground
    lift: float  # swing foot lift at mid swing, m
    strike_pitch: float  # foot pitch at heel strike (negative: toe up), rad
    off_pitch: float  # foot pitch at toe off (positive: heel up), rad
    crouch: float  # mean hips drop below rest, m
    bob: float  # hips vertical half-amplitude, m
    bob_sign: float  # +1: highest at mid stance (walk); -1: lowest at mid stance (run)
    sway: float  # hips lateral half-amplitude, m
    yaw: float  # pelvis yaw half-amplitude, rad
    roll: float  # pelvis roll half-amplitude, rad
    lean: float  # forward lean of the pelvis, rad
    plant_shift: float  # plant point relative to the hips at mid stance, m (+ forward)
    arm_down: float  # arm lowered from the T-pose, rad
    arm_swing: float  # arm swing half-amplitude, rad
    elbow: float  # mean elbow flexion, rad
    elbow_swing: float  # extra elbow flexion at the front of the swing, rad
    spine_counter: float  # how much the chest counter-rotates the pelvis yaw (1: cancels)


_WALK = _Gait(duty=0.6, lift=0.09, strike_pitch=np.radians(-18.0), off_pitch=np.radians(50.0),
              crouch=0.035, bob=0.015, bob_sign=1.0, sway=0.02, yaw=np.radians(5.0),
              roll=np.radians(3.0), lean=np.radians(4.0), plant_shift=-0.06,
              arm_down=np.radians(78.0), arm_swing=np.radians(18.0), elbow=np.radians(15.0),
              elbow_swing=np.radians(15.0), spine_counter=1.6)
_RUN = _Gait(duty=0.36, lift=0.22, strike_pitch=np.radians(-8.0), off_pitch=np.radians(55.0),
             crouch=0.085, bob=0.035, bob_sign=-1.0, sway=0.01, yaw=np.radians(8.0),
             roll=np.radians(4.0), lean=np.radians(12.0), plant_shift=-0.10,
             arm_down=np.radians(72.0), arm_swing=np.radians(35.0), elbow=np.radians(80.0),
             elbow_swing=np.radians(15.0), spine_counter=1.5)

_HEEL_BACK = 0.05  # m, heel behind the ankle


def _contact_ankle(flat: FloatArray, heading: FloatArray, pitch: FloatArray, ankle_h: float,
                   toe: FloatArray) -> FloatArray:
    """Ankle positions ``(F, 3)`` of a foot rolled by ``pitch`` about its heel or its toe joint.

    ``flat`` ``(F, 3)`` is the ankle of the flat foot (m), ``ankle_h`` its height above the sole
    and ``toe`` ``(3,)`` the toe joint's offset from the ankle (foot frame, m); ``heading``
    ``(F,)`` is the foot's yaw about +Y and ``pitch`` ``(F,)`` its roll (radians; negative lifts
    the toe, pivoting on the heel; positive lifts the heel, pivoting on the toe joint, so the
    toe can stay flat and still).
    """
    rel = np.where((pitch < 0.0)[:, None], [0.0, ankle_h, _HEEL_BACK],
                   -np.asarray(toe))  # ankle relative to the pivot, foot frame
    rolled = quat.rotate(_rot(_X, pitch), rel)
    return flat + quat.rotate(_rot(_Y, heading), rolled - rel)


def _gait_pose(rig: _Rig, times: FloatArray, speed: float, cycle: float,
               g: _Gait) -> _PoseBuilder:
    """Dense pose of a forward gait along +Z (``times`` ``(F,)`` s, ``speed`` m/s)."""
    f = len(times)
    pb = _PoseBuilder(rig, f)
    phi = 2.0 * np.pi * times / cycle  # 0 at left heel strike
    mid = np.pi * g.duty  # phase of left mid stance
    rest_hips = rig.rest_t("Hips")

    hips_t = np.zeros((f, 3))
    hips_t[:, 0] = rest_hips[0] + g.sway * np.cos(phi - mid)
    hips_t[:, 1] = rest_hips[1] - g.crouch + g.bob_sign * g.bob * np.cos(2.0 * (phi - mid))
    hips_t[:, 2] = rest_hips[2] + speed * times
    yaw = -g.yaw * np.cos(phi)  # left hip forward at left heel strike
    roll = g.roll * np.cos(phi - mid)  # the swing side drops
    pitch = g.lean + 0.25 * g.lean * np.cos(2.0 * (phi - mid))
    hips_r = _euler_yxz(yaw, pitch, roll)
    pb.t[:, rig.bones["Hips"]] = hips_t
    pb.rotate("Hips", hips_r)
    hips_world_r = pb.r[:, rig.bones["Hips"]]

    for side, offset in (("Left", 0.0), ("Right", 0.5)):
        ankle_h = rig.ankle_height(side)
        toe_off = rig.rest_t(f"{side}ToeBase")
        foot_x = rest_hips[0] + rig.rest_t(f"{side}UpLeg")[0]
        c = times / cycle + offset
        n = np.floor(c)
        u = c - n
        stance = u < g.duty

        def plant(k: FloatArray, foot_x: float = foot_x, offset: float = offset,
                  ankle_h: float = ankle_h) -> FloatArray:
            """Flat-foot ankle of the stance that starts in cycle ``k`` (world, m)."""
            mid_time = (k - offset) * cycle + 0.5 * g.duty * cycle
            z = rest_hips[2] + speed * mid_time + g.plant_shift
            return np.stack([np.full_like(z, foot_x), np.full_like(z, ankle_h), z], axis=-1)

        s_st = u / g.duty
        p_strike = g.strike_pitch * (1.0 - _smoothstep(s_st / 0.15))
        p_off = g.off_pitch * _smoothstep((s_st - 0.55) / 0.45) ** 1.5
        stance_pitch = np.where(s_st < 0.5, p_strike, p_off)
        zero = np.zeros(f)
        ankle_stance = _contact_ankle(plant(n), zero, stance_pitch, ankle_h, toe_off)

        s_sw = np.clip((u - g.duty) / (1.0 - g.duty), 0.0, 1.0)
        w = _smoothstep(s_sw)
        start = _contact_ankle(plant(n), zero, np.full(f, g.off_pitch), ankle_h, toe_off)
        end = _contact_ankle(plant(n + 1.0), zero, np.full(f, g.strike_pitch), ankle_h,
                             toe_off)
        ankle_swing = (1.0 - w)[:, None] * start + w[:, None] * end
        ankle_swing[:, 1] += g.lift * np.sin(np.pi * s_sw)
        swing_pitch = g.off_pitch + (g.strike_pitch - g.off_pitch) * _smoothstep(s_sw / 0.7)

        ankle = np.where(stance[:, None], ankle_stance, ankle_swing)
        foot_pitch = np.where(stance, stance_pitch, swing_pitch)
        toe = np.where(stance, -np.maximum(stance_pitch, 0.0),
                       -g.off_pitch * (1.0 - _smoothstep(s_sw / 0.35)))
        _solve_leg(pb, side, hips_t, hips_world_r, ankle, _rot(_X, foot_pitch), -yaw, toe)

    # torso: the chest counter-rotates the pelvis; the head keeps looking ahead (subtle only)
    counter = -g.spine_counter * yaw
    pb.rotate("Spine", _euler_yxz(0.3 * counter, -0.3 * g.lean, -0.3 * roll))
    pb.rotate("Spine1", _euler_yxz(0.3 * counter, -0.2 * g.lean + 0.01 * np.sin(phi), -0.3 * roll))
    pb.rotate("Spine2", _euler_yxz(0.4 * counter, -0.1 * g.lean, -0.2 * roll))
    chest_yaw = yaw + counter
    pb.rotate("Neck", _euler_yxz(-0.5 * chest_yaw, -0.2 * g.lean + 0.01 * np.cos(2 * phi), zero))
    pb.rotate("Head", _euler_yxz(-0.4 * chest_yaw, -0.2 * g.lean, -0.2 * roll))

    # arms swing against the legs: the left arm is forward when the right leg is
    arm_fwd = -np.cos(phi)
    _arms(pb, g.arm_down, g.arm_swing * arm_fwd,
          g.elbow + g.elbow_swing * 0.5 * (1.0 + arm_fwd),
          g.elbow + g.elbow_swing * 0.5 * (1.0 - arm_fwd),
          0.03 * np.sin(2.0 * (phi - mid)))
    return pb


def _arms(pb: _PoseBuilder, down: float, swing: FloatArray, left_elbow: FloatArray,
          right_elbow: FloatArray, shrug: FloatArray) -> None:
    """Arms lowered by ``down`` from the T-pose (rad) and swung forward by ``swing`` ``(F,)``.

    ``swing`` is the left arm's forward swing (rad; the right arm gets the opposite),
    ``*_elbow`` ``(F,)`` the elbow flexions (rad), ``shrug`` ``(F,)`` the shoulders' lift (rad).
    """
    f = pb.t.shape[0]
    for side, sign, elbow in (("Left", 1.0, left_elbow), ("Right", -1.0, right_elbow)):
        pb.rotate(f"{side}Shoulder", _rot(_Z, sign * shrug))
        lowered = _rot(_Z, np.full(f, -sign * down))  # +X (left arm) or -X toward -Y
        pb.rotate(f"{side}Arm", quat.mul(_rot(_X, -sign * swing), lowered))  # -X: forward
        pb.rotate(f"{side}ForeArm", _rot(_Y, -sign * elbow))  # hand toward +Z
        pb.rotate(f"{side}Hand", _rot(_Z, np.full(f, sign * 0.15)))


def _check_positive(name: str, **values: float) -> None:
    bad = [f"{k}={v!r}" for k, v in values.items() if not (np.isfinite(v) and v > 0)]
    if bad:
        raise ValueError(f"{name}: expected positive finite values, got {', '.join(bad)}")


def _times(duration: float, fps: float) -> FloatArray:
    return uniform_times(0.0, duration, fps)


def walk_clip(skeleton: Skeleton | None = None, *, speed: float = 1.4, cycle: float = 1.0,
              cycles: int = 2, fps: float = 30.0, name: str = "Walk") -> Clip:
    """A walk forward along +Z: ``cycles`` gait cycles of ``cycle`` s at ``speed`` m/s.

    The hips travel (not in place), bob (highest at mid stance) and sway; the feet plant with a
    heel strike and roll off the ball; the arms counter-swing. Sampled at ``fps`` Hz and baked
    to LINEAR tracks. Duration ``cycles * cycle`` s.

    ``skeleton``: the synthetic humanoid (default :func:`humanoid_skeleton`); the clip
    factories need its bone names, identity rest rotations and an Armature at the origin, and
    raise ValueError for other rigs. Bad parameters (not positive and finite) raise ValueError.
    """
    _check_positive("walk_clip", speed=speed, cycle=cycle, cycles=cycles, fps=fps)
    rig = _Rig.of(skeleton if skeleton is not None else humanoid_skeleton())
    times = _times(cycles * cycle, fps)
    return _gait_pose(rig, times, speed, cycle, _WALK).clip(name, times)


def run_clip(skeleton: Skeleton | None = None, *, speed: float = 3.5, cycle: float = 0.7,
             cycles: int = 3, fps: float = 30.0, name: str = "Run") -> Clip:
    """A run forward along +Z: like :func:`walk_clip` with a flight phase (each foot on the
    ground ~36 % of the cycle), lower and bouncier hips (lowest at mid stance), more lean,
    bent elbows and larger swings. Duration ``cycles * cycle`` s at ``speed`` m/s. ``skeleton``
    as for :func:`walk_clip`."""
    _check_positive("run_clip", speed=speed, cycle=cycle, cycles=cycles, fps=fps)
    rig = _Rig.of(skeleton if skeleton is not None else humanoid_skeleton())
    times = _times(cycles * cycle, fps)
    return _gait_pose(rig, times, speed, cycle, _RUN).clip(name, times)


def _planted_feet(pb: _PoseBuilder, hips_t: FloatArray, hips_r: FloatArray,
                  hips_yaw: FloatArray, headings: dict[str, FloatArray],
                  lifts: dict[str, FloatArray]) -> None:
    """Legs for feet flat at their rest spots turned by ``headings[side]`` ``(F,)`` (rad) about
    the hips' rest position, lifted by ``lifts[side]`` ``(F,)`` (m)."""
    rig = pb.rig
    rest_hips = rig.rest_t("Hips")
    world = rig.skeleton.rest_world_matrices()
    for side in ("Left", "Right"):
        pivot = np.array([rest_hips[0], 0.0, rest_hips[2]])
        flat = world[rig.bones[f"{side}Foot"], :3, 3] - pivot
        h = headings[side]
        ankle = quat.rotate(_rot(_Y, h), flat) + pivot
        ankle[:, 1] += lifts[side]
        _solve_leg(pb, side, hips_t, hips_r, ankle, _rot(_Y, h), h - hips_yaw, np.zeros_like(h))


def idle_clip(skeleton: Skeleton | None = None, *, duration: float = 2.0, fps: float = 30.0,
              name: str = "Idle") -> Clip:
    """Standing idle of ``duration`` s (one breath, loops): the chest breathes, the weight
    sways a few millimetres side to side, the feet stay planted, the hips stay in place.
    ``skeleton`` as for :func:`walk_clip`."""
    _check_positive("idle_clip", duration=duration, fps=fps)
    rig = _Rig.of(skeleton if skeleton is not None else humanoid_skeleton())
    times = _times(duration, fps)
    f = len(times)
    pb = _PoseBuilder(rig, f)
    phi = 2.0 * np.pi * times / duration
    breath = 0.5 - 0.5 * np.cos(phi)  # 0 exhaled .. 1 inhaled
    rest_hips = rig.rest_t("Hips")
    hips_t = np.repeat(rest_hips[None], f, axis=0)
    hips_t[:, 0] += 0.006 * np.sin(phi)
    hips_t[:, 1] += -0.006 + 0.0015 * np.cos(phi)
    yaw = np.radians(1.5) * np.sin(phi)
    roll = np.radians(1.0) * np.sin(phi)
    hips_r = _euler_yxz(yaw, np.full(f, np.radians(1.0)), roll)
    pb.t[:, rig.bones["Hips"]] = hips_t
    pb.rotate("Hips", hips_r)
    zero = np.zeros(f)
    _planted_feet(pb, hips_t, pb.r[:, rig.bones["Hips"]], yaw, {"Left": zero, "Right": zero},
                  {"Left": zero, "Right": zero})
    pb.rotate("Spine", _euler_yxz(-0.3 * yaw, -0.01 * breath, -0.4 * roll))
    pb.rotate("Spine1", _euler_yxz(-0.3 * yaw, -0.015 * breath, -0.3 * roll))
    pb.rotate("Spine2", _euler_yxz(-0.2 * yaw, -0.02 * breath, -0.3 * roll))
    pb.rotate("Neck", _euler_yxz(-0.1 * yaw, 0.02 * breath, zero))
    pb.rotate("Head", _euler_yxz(np.radians(1.0) * np.sin(phi + 0.7), 0.01 * breath, zero))
    _arms(pb, np.radians(83.0), np.radians(2.0) * np.sin(phi), np.radians(12.0) + 0.03 * breath,
          np.radians(12.0) + 0.03 * breath, 0.03 * breath)
    return pb.clip(name, times)


def turn_left_clip(skeleton: Skeleton | None = None, *, duration: float = 1.5,
                   angle: float = np.pi / 2.0, fps: float = 30.0, name: str = "TurnLeft") -> Clip:
    """Turn on the spot to the left: the hips yaw by ``angle`` rad about +Y (positive turns a
    +Z-facing character to its left) over ``duration`` s, with three short steps (left, right,
    left) that re-plant the feet at the new heading. The chest and head lead the turn a little.
    The hips stay over the same spot. ``skeleton`` as for :func:`walk_clip`.
    """
    _check_positive("turn_left_clip", duration=duration, fps=fps)
    if not np.isfinite(angle):
        raise ValueError(f"turn_left_clip: expected a finite angle, got {angle!r}")
    rig = _Rig.of(skeleton if skeleton is not None else humanoid_skeleton())
    times = _times(duration, fps)
    f = len(times)
    pb = _PoseBuilder(rig, f)
    x = times / duration  # 0..1

    def window(a: float, b: float) -> FloatArray:
        return np.clip((x - a) / (b - a), 0.0, 1.0)

    yaw = angle * _smoothstep(window(0.05, 0.8))
    steps = {  # (start, end, heading before, heading after) in fractions of the clip / angle
        "Left": [(0.08, 0.38, 0.0, 0.6), (0.6, 0.85, 0.6, 1.0)],
        "Right": [(0.33, 0.68, 0.0, 1.0)],
    }
    headings: dict[str, FloatArray] = {}
    lifts: dict[str, FloatArray] = {}
    for side, plan in steps.items():
        h = np.zeros(f)
        lift = np.zeros(f)
        for a, b, h0, h1 in plan:
            s = window(a, b)
            h = np.where(x >= a, angle * (h0 + (h1 - h0) * _smoothstep(s)), h)
            lift += 0.06 * np.sin(np.pi * s)
        headings[side] = h
        lifts[side] = lift
    moving = np.sin(np.pi * window(0.05, 0.85))  # 0 at rest, 1 mid turn
    rest_hips = rig.rest_t("Hips")
    hips_t = np.repeat(rest_hips[None], f, axis=0)
    hips_t[:, 1] -= 0.02 * moving
    lean = np.radians(3.0) * moving
    hips_r = _euler_yxz(yaw, lean, np.zeros(f))
    pb.t[:, rig.bones["Hips"]] = hips_t
    pb.rotate("Hips", hips_r)
    _planted_feet(pb, hips_t, pb.r[:, rig.bones["Hips"]], yaw, headings, lifts)
    lead = 0.12 * angle * moving  # the chest leads the turn
    zero = np.zeros(f)
    pb.rotate("Spine", _euler_yxz(0.3 * lead, -0.3 * lean, zero))
    pb.rotate("Spine1", _euler_yxz(0.3 * lead, -0.3 * lean, zero))
    pb.rotate("Spine2", _euler_yxz(0.4 * lead, -0.2 * lean, zero))
    pb.rotate("Neck", _euler_yxz(0.02 * angle * moving, -0.1 * lean, zero))
    pb.rotate("Head", _euler_yxz(0.02 * angle * moving, -0.1 * lean, zero))
    swing = np.radians(8.0) * np.sin(2.0 * np.pi * window(0.08, 0.85))
    _arms(pb, np.radians(78.0), swing, np.radians(15.0) + 0.2 * moving,
          np.radians(15.0) + 0.2 * moving, 0.02 * moving)
    return pb.clip(name, times)


# ---------------------------------------------------------------------------- synthetic chains
def chain_rig(bones: int, frames: int, seed: int = 0, fps: float = 30.0) -> tuple[Skeleton, Clip]:
    """A random branching tree of ``bones`` bones and a smooth clip of ``frames`` frames.

    For benchmarks and property tests; no file behind it. The tree is depth-first
    (``parents[i] < i``, every subtree a contiguous slice), mostly chains with side branches;
    each bone sits 0.1 m from its parent (mostly upward). The clip (named ``"chain"``, sampled
    at ``fps`` Hz, LINEAR) has a rotation track on every bone (two sinusoids about random axes,
    up to ~0.5 rad each, 0.1-2 Hz) and a translation track on the root (a drift along +Z plus
    sway, m). Tracks target ``node`` = bone index; ``skeleton.nodes`` is ``arange(bones)``.
    Deterministic for a ``seed``.
    """
    if isinstance(bones, bool) or not isinstance(bones, int | np.integer) or bones < 1:
        raise ValueError(f"chain_rig: expected bones >= 1, got {bones!r}")
    if isinstance(frames, bool) or not isinstance(frames, int | np.integer) or frames < 1:
        raise ValueError(f"chain_rig: expected frames >= 1, got {frames!r}")
    _check_positive("chain_rig", fps=fps)
    rng = np.random.default_rng(seed)
    b = int(bones)
    # random tree with raw parents < i, then relabelled in depth-first preorder
    raw = np.full(b, -1, dtype=np.int64)
    idx = np.arange(1, b)
    far = np.floor(rng.random(b - 1) * idx).astype(np.int64)
    raw[1:] = np.where(rng.random(b - 1) < 0.8, idx - 1, far)
    children: list[list[int]] = [[] for _ in range(b)]
    for i in range(1, b):  # a loop over bones, not frames
        children[int(raw[i])].append(i)
    order: list[int] = []
    stack = [0]
    while stack:
        node = stack.pop()
        order.append(node)
        stack.extend(reversed(children[node]))
    new_index = np.zeros(b, dtype=np.int64)
    new_index[order] = np.arange(b)
    parents = np.array([-1 if raw[o] < 0 else new_index[raw[o]] for o in order], dtype=np.int64)

    directions = rng.normal(size=(b, 3)) * 0.4 + _Y
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    rest_t = 0.1 * directions  # m
    rest_t[0] = 0.0
    skeleton = Skeleton(
        names=tuple(f"bone_{i:0{len(str(b - 1))}d}" for i in range(b)),
        parents=parents,
        nodes=np.arange(b),
        rest_translation=rest_t,
        rest_rotation=np.tile(quat.IDENTITY, (b, 1)),
        rest_scale=np.ones((b, 3)),
    )

    times = np.arange(frames) / fps
    axes = rng.normal(size=(2, b, 3))
    amp = rng.uniform(0.05, 0.5, size=(2, b))  # rad
    freq = rng.uniform(0.1, 2.0, size=(2, b))  # Hz
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(2, b))
    ang = amp[:, None] * np.sin(2.0 * np.pi * freq[:, None] * times[None, :, None]
                                + phase[:, None])  # (2, F, B)
    rot = quat.mul(quat.from_axis_angle(axes[0][None], ang[0]),
                   quat.from_axis_angle(axes[1][None], ang[1]))  # (F, B, 4)
    trans = np.repeat(rest_t[None], frames, axis=0)
    trans[:, 0] = np.stack([0.2 * np.sin(2.0 * np.pi * 0.25 * times),
                            0.05 * np.sin(2.0 * np.pi * 0.7 * times),
                            0.5 * times], axis=-1)
    pose = Pose(trans, rot, np.ones((frames, b, 3)))
    tracks = bake_tracks(skeleton, times, pose, [0], ("translation",))
    tracks += bake_tracks(skeleton, times, pose, None, ("rotation",))
    return skeleton, Clip("chain", tuple(tracks))
