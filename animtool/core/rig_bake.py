"""Bake node transforms into a rig without moving anything: wrappers into the skeleton, and a
similarity (axis turn, unit scale) into the whole rig.

Two exact operations on an :class:`~animtool.core.asset.Asset`:

- :func:`bake_wrappers`: for every node ``A`` above a skeleton's top joints (armature,
  ``Z_UP`` matrix node, scene wrapper) with local transform ``M``, every child ``C`` of ``A``
  gets ``M @ L_C`` (its rest and every key of its tracks) and ``A`` becomes the identity, top
  down, so every node's world transform is unchanged. Skinned vertices need nothing (joint
  worlds and inverse bind matrices are unchanged; a skinned mesh ignores its node), rigid
  meshes under ``A`` keep their world transform through their node's new local transform. A
  turn that a child cancels (KayKit: ``Rig_Medium`` +90 deg about X, ``root`` -90 deg)
  disappears from both. Wrappers are kept as identity nodes (nothing is renumbered).
- :func:`apply_similarity`: ``G = k Q`` (uniform scale ``k``, rotation ``Q``) applied to the
  world: every skeleton node's world becomes ``G W G^-1`` (its local rest and keys
  ``G L G^-1``: translations turned and scaled, scales unchanged), every other node's world
  ``G W`` (meshes, props), and every skin's inverse bind matrices ``G @ IBM``, so every
  skinned vertex moves to ``G v`` with the mesh data unchanged.

Key maps are applied per key and commute with glTF interpolation: translations by an affine
map (lerp and Hermite splines commute with it; tangents take its linear part), rotations by
constant quaternion products (an isometry of the unit sphere: slerp commutes), scales by a
constant factor or axis permutation. Lossless up to float rounding.

Shapes: translations ``(K, 3)`` scene units, rotations ``(K, 4)`` xyzw, scales ``(K, 3)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.asset import Asset
from animtool.core.clip import FLOAT_OUTPUT, Clip, Track
from animtool.errors import PassError

FloatArray = NDArray[np.float64]

UNIFORM_TOLERANCE = 1e-6  # relative: scale components this close count as one uniform scale
IDENTITY_ROTATION = 1e-12  # |q - I| (components) below this: a child "does not rotate"
CONSTANT_TOLERANCE = 1e-6  # relative to the rig height (translation) / components (r, s):
# an animated wrapper whose keys sit this close to its rest is baked as if unanimated
SCALE_NOISE = 1e-5  # a top joint's scale this close to 1 is float32 noise, left as it is
SNAP = 1e-9  # rest components this close to identity values are written as identity


@dataclass(frozen=True)
class NodeMap:
    """``L -> A @ L @ B`` on a node's local transform.

    ``A``: translation ``t`` (3,), rotation ``q`` (4,), scale ``s`` (3,) (any TRS);
    ``B``: uniform scale ``k`` and rotation ``p`` (no translation), a signed axis permutation
    unless the scales it meets are uniform.
    """

    t: FloatArray
    q: FloatArray
    s: FloatArray
    k: float = 1.0
    p: FloatArray = field(default_factory=lambda: quat.IDENTITY.copy())

    @property
    def uniform(self) -> bool:
        return bool(np.all(np.abs(self.s - self.s[0]) <= UNIFORM_TOLERANCE * abs(self.s[0])))

    @property
    def is_identity(self) -> bool:
        return (not np.any(self.t) and np.array_equal(self.s, np.ones(3)) and self.k == 1.0
                and _is_identity_q(self.q) and _is_identity_q(self.p))

    def translation(self, v: FloatArray, point: bool = True) -> FloatArray:
        out = quat.rotate(self.q, v * self.s)
        return out + self.t if point else out

    def rotation(self, r: FloatArray) -> FloatArray:
        if not self.uniform:  # the child does not rotate (checked): S_A R_A stays TRS
            return np.broadcast_to(self.q, r.shape).copy()
        return quat.mul(quat.mul(self.q, r), self.p)

    def scale(self, s: FloatArray) -> FloatArray:
        if not self.uniform:
            return s * self.s * self.k
        return self.s[0] * self.k * _permute(self.p, s)


def _is_identity_q(q: FloatArray) -> bool:
    return bool(np.abs(np.abs(np.asarray(q)[..., 3]) - 1.0).max() <= IDENTITY_ROTATION
                and np.abs(np.asarray(q)[..., :3]).max() <= IDENTITY_ROTATION)


def _permute(p: FloatArray, s: FloatArray) -> FloatArray:
    """Diagonal of ``P^T diag(s) P`` for each row of ``s`` (K, 3): ``s`` seen in ``P``'s axes."""
    m = quat.to_matrix(p)
    return s @ (m * m)


def axis_permutation(p: FloatArray) -> bool:
    """True when rotation ``p`` maps each axis onto a signed axis."""
    m = np.abs(quat.to_matrix(p))
    return bool(np.all((np.abs(m) < 1e-9) | (np.abs(m - 1.0) < 1e-9)))


def map_track(track: Track, nmap: NodeMap) -> Track:
    """``track`` with every key (and CUBICSPLINE tangent) mapped by ``nmap``; FLOAT output."""
    if track.path == "weights":
        return track
    v = track.values
    cubic = track.interpolation == "CUBICSPLINE"
    if track.path == "translation":
        if cubic:
            out = np.stack([nmap.translation(v[:, 0], False), nmap.translation(v[:, 1]),
                            nmap.translation(v[:, 2], False)], axis=1)
        else:
            out = nmap.translation(v)
    elif track.path == "rotation":
        out = nmap.rotation(v.reshape(-1, 4)).reshape(v.shape)
    else:
        out = nmap.scale(v.reshape(-1, 3)).reshape(v.shape)
    return Track(track.node, track.path, track.times, out, track.interpolation, FLOAT_OUTPUT)


# ---------------------------------------------------------------------------- the node tree
@dataclass
class _Tree:
    """Local rest TRS by glTF node and the node tree, to edit and hand back to the Asset."""

    parent: list[int]
    children: list[list[int]]
    t: FloatArray
    r: FloatArray
    s: FloatArray

    @classmethod
    def of(cls, asset: Asset) -> _Tree:
        scene = asset.scene
        n = len(asset.node_names)
        parent = [-1] * n
        children: list[list[int]] = [[] for _ in range(n)]
        nodes = scene.nodes.tolist()
        for b, node in enumerate(nodes):
            p = int(scene.parents[b])
            if p >= 0:
                parent[node] = nodes[p]
                children[nodes[p]].append(node)
        t, r, s = np.zeros((n, 3)), np.tile(quat.IDENTITY, (n, 1)), np.ones((n, 3))
        t[nodes], r[nodes], s[nodes] = scene.rest_translation, scene.rest_rotation, \
            scene.rest_scale
        return cls(parent, children, t, r, s)

    def order(self) -> list[int]:
        """Every node, parents before children."""
        out: list[int] = []
        stack = [n for n in reversed(range(len(self.parent))) if self.parent[n] < 0]
        while stack:
            n = stack.pop()
            out.append(n)
            stack.extend(reversed(self.children[n]))
        return out


class _Edit:
    """Accumulated edits: rest TRS and mapped tracks (by clip, by (node, path))."""

    def __init__(self, asset: Asset) -> None:
        self.asset = asset
        self.tree = _Tree.of(asset)
        self.changed: set[int] = set()
        self.tracks: list[dict[tuple[int, str], Track]] = [
            {(tr.node, tr.path): tr for tr in c.tracks} for c in asset.clips]
        self.touched: list[set[tuple[int, str]]] = [set() for _ in asset.clips]
        self.by_node: dict[int, list[tuple[int, str]]] = {}
        for ci, c in enumerate(asset.clips):
            for tr in c.tracks:
                self.by_node.setdefault(tr.node, []).append((ci, tr.path))

    def node_tracks(self, node: int) -> list[tuple[int, Track]]:
        return [(ci, self.tracks[ci][(node, path)]) for ci, path in self.by_node.get(node, [])]

    def map_node(self, node: int, nmap: NodeMap) -> None:
        tr = self.tree
        tr.t[node] = nmap.translation(tr.t[node][None])[0]
        tr.r[node] = nmap.rotation(tr.r[node][None])[0]
        tr.s[node] = nmap.scale(tr.s[node][None])[0]
        self.changed.add(node)
        for ci, track in self.node_tracks(node):
            self.tracks[ci][(node, track.path)] = map_track(track, nmap)
            self.touched[ci].add((node, track.path))

    def set_track(self, ci: int, track: Track) -> None:
        self.tracks[ci][(track.node, track.path)] = track
        self.touched[ci].add((track.node, track.path))

    def finish(self) -> Asset:
        tree = self.tree
        rest = {}
        for n in sorted(self.changed):
            r = quat.normalize(tree.r[n])
            r = r if r[3] >= 0 else -r
            t, s = tree.t[n].copy(), tree.s[n].copy()
            t[np.abs(t) <= SNAP * max(1.0, float(np.abs(t).max()))] = 0.0
            s[np.abs(s - 1.0) <= SNAP] = 1.0
            if np.abs(r - quat.IDENTITY).max() <= SNAP:
                r = quat.IDENTITY.copy()
            rest[n] = (t, r, s)
        clips = []
        for ci, clip in enumerate(self.asset.clips):
            if not self.touched[ci]:
                clips.append(clip)
                continue
            clips.append(Clip(clip.name, tuple(self.tracks[ci][(tr.node, tr.path)]
                                               for tr in clip.tracks), clip.extras))
        return self.asset.with_node_transforms(rest).with_clips(clips)


# ---------------------------------------------------------------------------- wrappers
@dataclass(frozen=True)
class BakedNode:
    """A node above a skeleton whose transform was baked into its children.

    Its own transform as the file has it: ``turn``: rotation angle in degrees about ``axis``;
    ``scale`` (3,); ``translation`` (3,);
    ``children``: names of the children that took it; ``animated``: it had (constant) tracks.
    """

    name: str
    node: int
    translation: tuple[float, ...]
    turn: float
    axis: tuple[float, ...]
    scale: tuple[float, ...]
    children: tuple[str, ...]
    animated: bool = False


@dataclass(frozen=True)
class KeptNode:
    """A node above a skeleton that could not be baked exactly, and why."""

    name: str
    node: int
    reason: str


def wrapper_nodes(asset: Asset) -> list[int]:
    """glTF nodes above every skeleton's top joints (no joint above them), parents first."""
    out: list[int] = []
    for sk in asset.skeletons:
        joints = set(sk.joint_bones().tolist())
        above_joint = np.zeros(sk.bone_count, dtype=bool)
        for b in range(sk.bone_count):
            p = int(sk.parents[b])
            above_joint[b] = p >= 0 and (above_joint[p] or p in joints)
        for b in range(sk.bone_count):
            n = int(sk.nodes[b])
            if b not in joints and not above_joint[b] and n >= 0 and n not in out:
                out.append(n)
    return out


def bake_wrappers(asset: Asset) -> tuple[Asset, list[BakedNode], list[KeptNode]]:
    """Bake every wrapper's transform into its children (see the module docstring).

    A wrapper animated by tracks whose keys all equal its rest (within
    :data:`CONSTANT_TOLERANCE`) is baked and its tracks set to the identity; any other
    animated wrapper is kept as it is (:class:`KeptNode`). Raises :class:`PassError` when a
    wrapper's non-uniform scale meets a child that rotates (the product would shear).
    """
    edit = _Edit(asset)
    tree = edit.tree
    names = asset.node_names
    height = max((sk.rig_height() for sk in asset.skeletons), default=1.0) or 1.0
    wrappers = set(wrapper_nodes(asset))
    skinned = set(asset.skinned_mesh_nodes)
    baked: list[BakedNode] = []
    kept: list[KeptNode] = []
    for node in tree.order():
        if node not in wrappers:
            continue
        t, r, s = tree.t[node].copy(), tree.r[node].copy(), tree.s[node].copy()
        nmap = NodeMap(t, r, s)
        if nmap.is_identity:
            continue
        tracks = edit.node_tracks(node)
        if tracks:
            moving = _moving(tracks, t, r, s, height)
            if moving:
                kept.append(KeptNode(names[node], node, f"animated ({moving})"))
                continue
        kids = tree.children[node]
        if not nmap.uniform:
            for c in kids:
                if not _still(edit, c):
                    raise PassError(
                        f"node {names[node]!r} has a non-uniform scale "
                        f"({', '.join(f'{v:.6g}' for v in s)}) that cannot be baked into its "
                        f"child {names[c]!r}, which rotates (the result would shear)",
                        f"/nodes/{node}")
        kids = [c for c in kids if c not in skinned or tree.children[c]]
        for c in kids:  # a skinned mesh ignores its transform: left as it is (glTF 3.7.3.3)
            edit.map_node(c, nmap)
        tree.t[node], tree.r[node], tree.s[node] = np.zeros(3), quat.IDENTITY.copy(), np.ones(3)
        edit.changed.add(node)
        for ci, track in tracks:
            ident = {"translation": np.zeros(3), "rotation": quat.IDENTITY,
                     "scale": np.ones(3)}[track.path]
            shape = (len(track.times), 3, len(ident)) if track.interpolation == "CUBICSPLINE" \
                else (len(track.times), len(ident))
            values = np.zeros(shape)
            if track.interpolation == "CUBICSPLINE":
                values[:, 1] = ident
            else:
                values[:] = ident
            edit.set_track(ci, Track(node, track.path, track.times, values,
                                     track.interpolation, FLOAT_OUTPUT))
        b = asset.scene.bone_of_node(node)  # reported: the node's own transform in the file
        t, r, s = (asset.scene.rest_translation[b], asset.scene.rest_rotation[b],
                   asset.scene.rest_scale[b])
        angle = float(quat.angle(r))
        axis = r[:3] / np.linalg.norm(r[:3]) if np.linalg.norm(r[:3]) > 0 else np.zeros(3)
        baked.append(BakedNode(names[node], node, tuple(map(float, t)), float(np.degrees(angle)),
                               tuple(map(float, axis)), tuple(map(float, s)),
                               tuple(names[c] for c in kids), bool(tracks)))
    return edit.finish(), baked, kept


def _moving(tracks: list[tuple[int, Track]], t: FloatArray, r: FloatArray, s: FloatArray,
            height: float) -> str:
    """Why ``tracks`` (of one node) are not all at the rest ``t, r, s``; ``""`` when they are."""
    for _, tr in tracks:
        if tr.path == "weights":
            continue
        v = tr.key_values
        if tr.interpolation == "CUBICSPLINE" and np.abs(tr.values[:, [0, 2]]).max() > 0:
            return f"{tr.path} has spline tangents"
        if tr.path == "translation":
            off = float(np.abs(v - t).max()) / height
        elif tr.path == "rotation":
            off = float(np.minimum(np.abs(v - r).max(axis=1), np.abs(v + r).max(axis=1)).max())
        else:
            off = float(np.abs(v - s).max())
        if off > CONSTANT_TOLERANCE:
            return f"{tr.path} moves or differs from the rest by {off:.3g}"
    return ""


def _still(edit: _Edit, node: int) -> bool:
    """True when ``node`` has the identity rotation at rest and in every rotation key."""
    if not _is_identity_q(edit.tree.r[node]):
        return False
    return all(_is_identity_q(tr.key_values) for _, tr in edit.node_tracks(node)
               if tr.path == "rotation")


# ---------------------------------------------------------------------------- similarity
def apply_similarity(asset: Asset, k: float, q: FloatArray) -> Asset:
    """The asset with ``G = k Q`` applied to the world (see the module docstring).

    ``q`` must be a signed axis permutation unless every skeleton scale is uniform."""
    q = quat.normalize(np.asarray(q, dtype=np.float64))
    if k == 1.0 and _is_identity_q(q):
        return asset
    edit = _Edit(asset)
    tree = edit.tree
    in_skeleton = {int(n) for sk in asset.skeletons for n in sk.nodes if n >= 0}
    skinned = set(asset.skinned_mesh_nodes)
    inv = quat.conj(q)
    zero = np.zeros(3)
    for node in tree.order():
        p = tree.parent[node]
        left = p < 0 or p in in_skeleton
        right = node in in_skeleton
        nmap = NodeMap(zero, q if left else quat.IDENTITY.copy(),
                       np.full(3, k if left else 1.0),
                       1.0 / k if right else 1.0, inv if right else quat.IDENTITY.copy())
        if right and not axis_permutation(nmap.p):
            scales = [tree.s[node]] + [tr.key_values for _, tr in edit.node_tracks(node)
                                       if tr.path == "scale"]
            if any(np.abs(v - v[..., :1]).max() > UNIFORM_TOLERANCE for v in scales):
                raise PassError(f"node {asset.node_names[node]!r} has a non-uniform scale that "
                                "a turn which is not a quarter turn would shear",
                                f"/nodes/{node}")
        if not nmap.is_identity and (node not in skinned or tree.children[node]):
            edit.map_node(node, nmap)
    g = np.eye(4)
    g[:3, :3] = k * quat.to_matrix(q)
    out = edit.finish()
    ibms = {b.index: g @ b.inverse_bind for sk in out.skeletons for b in sk.skins}
    return out.with_inverse_bind_matrices(ibms)


# ---------------------------------------------------------------------------- joint scale
@dataclass(frozen=True)
class AbsorbedScale:
    """A top joint's uniform rest scale moved into the translations below it."""

    name: str
    node: int
    scale: float


def top_joints(asset: Asset) -> list[int]:
    """glTF nodes of the joints with no joint above them (the skeleton roots)."""
    out: list[int] = []
    for sk in asset.skeletons:
        joints = set(sk.joint_bones().tolist())
        above = np.zeros(sk.bone_count, dtype=bool)
        for b in range(sk.bone_count):
            p = int(sk.parents[b])
            above[b] = p >= 0 and (above[p] or p in joints)
            if b in joints and not above[b] and int(sk.nodes[b]) not in out:
                out.append(int(sk.nodes[b]))
    return out


def absorb_root_scales(asset: Asset) -> tuple[Asset, list[AbsorbedScale]]:
    """Move each top joint's uniform rest scale ``c`` (a baked armature's 0.01 or 100) into
    the translations below it, so the joint has scale 1.

    The top joint's scale (rest and keys) is divided by ``c``; every skeleton node below it
    has its translations (rest and keys) multiplied by ``c``; a node below it that is not in
    the skeleton (a rigid mesh, a socket) is scaled by ``c`` as a whole, and what hangs below
    that is left alone. World positions and rotations of every node stay what they were,
    the joints' world scale is divided by ``c`` and their inverse bind matrices become
    ``diag(c, c, c, 1) @ IBM``, so skinned vertices stay put. Non-uniform scales are left.
    """
    edit = _Edit(asset)
    tree = edit.tree
    in_skeleton = {int(n) for sk in asset.skeletons for n in sk.nodes if n >= 0}
    skinned = set(asset.skinned_mesh_nodes)
    done: list[AbsorbedScale] = []
    rescaled: dict[int, float] = {}  # joint node -> c
    zero, ident = np.zeros(3), quat.IDENTITY.copy()
    for top in top_joints(asset):
        s = tree.s[top]
        c = float(s[0])
        if abs(c - 1.0) <= SCALE_NOISE or c <= 0 or \
                np.abs(s - c).max() > UNIFORM_TOLERANCE * abs(c):
            continue
        edit.map_node(top, NodeMap(zero, ident, np.ones(3), 1.0 / c, ident))
        rescaled[top] = c
        stack = list(tree.children[top])
        while stack:
            n = stack.pop()
            if n in in_skeleton:
                edit.map_node(n, NodeMap(zero, ident, np.full(3, c), 1.0 / c, ident))
                rescaled[n] = c
                stack.extend(tree.children[n])
            elif n not in skinned or tree.children[n]:
                edit.map_node(n, NodeMap(zero, ident, np.full(3, c)))
        done.append(AbsorbedScale(asset.node_names[top], top, c))
    if not done:
        return asset, []
    out = edit.finish()
    ibms = {}
    for sk in out.skeletons:
        for b in sk.skins:
            factors = np.array([rescaled.get(int(sk.nodes[j]), 1.0) for j in b.joints])
            if np.any(factors != 1.0):
                d = np.tile(np.eye(4), (len(factors), 1, 1))
                d[:, :3, :3] *= factors[:, None, None]
                ibms[b.index] = d @ b.inverse_bind
    return out.with_inverse_bind_matrices(ibms), done
