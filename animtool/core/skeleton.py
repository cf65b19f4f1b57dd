"""The bone tree: names, a depth-first parent array, rest pose and skin bindings.

Bones are stored depth-first with ``parents[i] < i`` (``-1`` for roots), so forward kinematics is
one forward sweep and a subtree is a contiguous slice. A skeleton covers every skin joint and
every ancestor node up to the scene root, so world space is exact (armature scale and parent
transforms included). Each bone remembers its glTF node index.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from animtool.core import transform

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a)  # own copy
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class SkinBinding:
    """One glTF skin bound to a skeleton.

    Attributes:
        index: the glTF skin index.
        name: the skin's name (``""`` when unnamed).
        joints: ``(J,)`` bone indices into the skeleton, in the skin's ``joints`` order.
        inverse_bind: ``(J, 4, 4)`` inverse bind matrices (identity when the file has none).
        skeleton_node: the glTF node named by ``skin.skeleton``, or ``None``.
    """

    index: int
    name: str
    joints: IntArray
    inverse_bind: FloatArray
    skeleton_node: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", _frozen(np.asarray(self.joints, dtype=np.int64)))
        object.__setattr__(self, "inverse_bind", _frozen(np.asarray(self.inverse_bind, float)))


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A bone tree in depth-first order.

    Attributes:
        names: ``B`` unique bone names (unnamed nodes are ``node_<index>``).
        parents: ``(B,)`` parent bone index, ``-1`` for roots; ``parents[i] < i``.
        nodes: ``(B,)`` glTF node index of each bone (``-1`` for bones not from a file).
        rest_translation: ``(B, 3)`` local rest translation, scene units.
        rest_rotation: ``(B, 4)`` local rest rotation, xyzw.
        rest_scale: ``(B, 3)`` local rest scale.
        skins: the skins whose joints this skeleton holds.
    """

    names: tuple[str, ...]
    parents: IntArray
    nodes: IntArray
    rest_translation: FloatArray
    rest_rotation: FloatArray
    rest_scale: FloatArray
    skins: tuple[SkinBinding, ...] = ()
    _levels: list[IntArray] = field(init=False, repr=False, compare=False)
    _index: dict[str, int] = field(init=False, repr=False, compare=False)
    _node_to_bone: dict[int, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        parents = np.asarray(self.parents, dtype=np.int64)
        b = len(self.names)
        if parents.shape != (b,):
            raise ValueError(f"Expected parents of shape ({b},), got {parents.shape}")
        if b and np.any(parents >= np.arange(b)):
            bad = int(np.flatnonzero(parents >= np.arange(b))[0])
            raise ValueError(
                f"Expected depth-first order (parents[i] < i), got parents[{bad}] = {parents[bad]}"
            )
        if b:
            # depth-first: every subtree is the contiguous range [p, p + size[p])
            size = np.ones(b, dtype=np.int64)
            for i in range(b - 1, 0, -1):  # one pass over bones, children before parents
                if parents[i] >= 0:
                    size[parents[i]] += size[i]
            has_parent = parents >= 0
            p = np.where(has_parent, parents, 0)
            outside = has_parent & (np.arange(b) >= p + size[p])
            if outside.any():
                j = int(np.flatnonzero(outside)[0])
                raise ValueError(
                    f"Expected depth-first order (every subtree contiguous), got bone {j} "
                    f"outside the subtree of its parent {parents[j]}"
                )
        if len(set(self.names)) != b:
            raise ValueError("Expected unique bone names")
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "parents", _frozen(parents))
        nodes = np.asarray(self.nodes, dtype=np.int64)
        object.__setattr__(self, "nodes", _frozen(nodes))
        for name, shape in (("rest_translation", 3), ("rest_rotation", 4), ("rest_scale", 3)):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (b, shape):
                raise ValueError(f"Expected {name} of shape ({b}, {shape}), got {arr.shape}")
            object.__setattr__(self, name, _frozen(arr))
        object.__setattr__(self, "skins", tuple(self.skins))
        object.__setattr__(self, "_levels", transform.depth_levels(parents))
        object.__setattr__(self, "_index", {n: i for i, n in enumerate(self.names)})
        object.__setattr__(
            self, "_node_to_bone", {int(n): i for i, n in enumerate(nodes) if n >= 0}
        )

    # ------------------------------------------------------------------ queries
    @property
    def bone_count(self) -> int:
        return len(self.names)

    def __len__(self) -> int:
        return len(self.names)

    @property
    def levels(self) -> list[IntArray]:
        """Bone indices grouped by depth (``levels[0]`` are the roots)."""
        return self._levels

    @property
    def depth(self) -> int:
        """Number of levels in the tree (a lone root has depth 1)."""
        return len(self._levels)

    @property
    def roots(self) -> IntArray:
        return np.flatnonzero(self.parents < 0)

    def find(self, name: str) -> int:
        """Index of the bone called ``name``; KeyError listing close names when absent."""
        try:
            return self._index[name]
        except KeyError:
            close = [n for n in self.names if name.lower() in n.lower()][:5]
            hint = f"; similar: {', '.join(close)}" if close else ""
            raise KeyError(f"No bone named {name!r}{hint}") from None

    def get(self, name: str) -> int | None:
        """Index of the bone called ``name`` or ``None``."""
        return self._index.get(name)

    def bone_of_node(self, node: int) -> int | None:
        """Bone index of glTF node ``node``, or ``None`` when the node is not in this skeleton."""
        return self._node_to_bone.get(int(node))

    def children(self, i: int) -> IntArray:
        return np.flatnonzero(self.parents == i)

    def subtree(self, i: int) -> slice:
        """The contiguous slice of bone ``i`` and all its descendants."""
        end = i + 1
        while end < len(self.parents) and self.parents[end] >= i:
            end += 1
        return slice(i, end)

    def chain(self, tip: int, root: int | None = None) -> IntArray:
        """Bones from ``tip`` up to ``root`` (inclusive; the tree root when ``None``), tip first."""
        out = [tip]
        while out[-1] != root and self.parents[out[-1]] >= 0:
            out.append(int(self.parents[out[-1]]))
        if root is not None and out[-1] != root:
            raise ValueError(f"Bone {self.names[root]!r} is not an ancestor of {self.names[tip]!r}")
        return np.asarray(out, dtype=np.int64)

    # ------------------------------------------------------------------ rest pose
    def rest_local_matrices(self) -> FloatArray:
        """``(B, 4, 4)`` local rest matrices."""
        return transform.trs_to_matrix(self.rest_translation, self.rest_rotation, self.rest_scale)

    def rest_world_matrices(self) -> FloatArray:
        """``(B, 4, 4)`` world matrices of the rest pose (node TRS, not the bind pose)."""
        return transform.forward_kinematics(self.parents, self.rest_local_matrices(),
                                            levels=self._levels)

    def world_matrices(self, t: FloatArray, r: FloatArray, s: FloatArray,
                       compiled: bool | None = None) -> FloatArray:
        """``(F, B, 4, 4)`` world matrices of dense local poses ``(F, B, 3|4|3)``;
        ``compiled`` as in :func:`animtool.core.transform.forward_kinematics_trs`."""
        return transform.forward_kinematics_trs(self.parents, t, r, s, levels=self._levels,
                                                compiled=compiled)

    def rig_height(self) -> float:
        """A length scale of the rig, in scene units.

        The extent of the rest-pose joint positions along +Y (glTF up). For rigs lying down or
        flat (Y extent under a tenth of the largest extent) the largest extent is used. When
        every joint sits at one point at rest, the bind pose (inverse bind matrices) is used.
        """
        joints = self.joint_bones()
        pos = self.rest_world_matrices()[joints, :3, 3]
        height = _height_of(pos)
        if height == 0.0 and self.skins:  # joints stacked at rest: measure the bind pose instead
            bind = np.concatenate([np.linalg.inv(s.inverse_bind)[:, :3, 3] for s in self.skins])
            height = _height_of(bind)
        return height

    def joint_bones(self) -> IntArray:
        """Bones that are joints of some skin (all bones when the skeleton has no skin)."""
        if not self.skins:
            return np.arange(len(self.names))
        return np.unique(np.concatenate([s.joints for s in self.skins]))


def _height_of(points: FloatArray) -> float:
    """Y extent of ``(N, 3)`` points, or their largest extent when Y is under a tenth of it."""
    if len(points) == 0:
        return 0.0
    ext = points.max(axis=0) - points.min(axis=0)
    largest = float(ext.max())
    return float(ext[1]) if ext[1] >= 0.1 * largest else largest


def build_skeleton(
    members: Sequence[int],
    node_parent: Sequence[int],
    node_children: Sequence[Sequence[int]],
    node_names: Sequence[str],
    node_trs: tuple[FloatArray, FloatArray, FloatArray],
    skins: Sequence[tuple[int, str, Sequence[int], FloatArray, int | None]] = (),
) -> Skeleton:
    """Build a skeleton from a node hierarchy.

    Args:
        members: node indices to include; every ancestor of a member must be a member too.
        node_parent: ``(N,)`` parent node of each node, ``-1`` for roots.
        node_children: children lists, in file order (which fixes the depth-first order).
        node_names: the names to use (already unique).
        node_trs: ``(N, 3)``, ``(N, 4)``, ``(N, 3)`` local rest TRS of every node.
        skins: ``(skin index, name, joint nodes, inverse bind (J, 4, 4), skeleton node)``.
    """
    member_set = {int(m) for m in members}
    roots = [m for m in sorted(member_set) if node_parent[m] < 0]
    order: list[int] = []
    bone_parent: list[int] = []
    stack: list[tuple[int, int]] = [(r, -1) for r in reversed(roots)]
    while stack:
        node, parent_bone = stack.pop()
        bone = len(order)
        order.append(node)
        bone_parent.append(parent_bone)
        kids = [c for c in node_children[node] if c in member_set]
        stack.extend((c, bone) for c in reversed(kids))
    node_to_bone = {n: i for i, n in enumerate(order)}
    t, r, s = node_trs
    idx = np.asarray(order, dtype=np.int64)
    bindings = tuple(
        SkinBinding(
            index=si,
            name=name,
            joints=np.asarray([node_to_bone[j] for j in joints], dtype=np.int64),
            inverse_bind=ibm,
            skeleton_node=skel_node,
        )
        for si, name, joints, ibm, skel_node in skins
    )
    return Skeleton(
        names=tuple(node_names[n] for n in order),
        parents=np.asarray(bone_parent, dtype=np.int64),
        nodes=idx,
        rest_translation=t[idx],
        rest_rotation=r[idx],
        rest_scale=s[idx],
        skins=bindings,
    )
