"""Asset: the skeletons and clips of one glTF file, plus an opaque handle to its source document.

An Asset is immutable. Methods that change clips return a new Asset; the source handle is shared
(only ``animtool.io`` opens it). Clips that no pass replaced are the very objects the loader
made, which is how the writer knows to keep their glTF data byte for byte. Nodes a pass adds
(:meth:`Asset.insert_parent`) are kept in the Asset as :class:`NewNode` records, and the writer
adds them to the document.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import PurePath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.clip import Clip
from animtool.core.skeleton import Skeleton, build_skeleton
from animtool.errors import UsageError


@dataclass(frozen=True)
class NewNode:
    """A node added above ``child`` (identity transform, not a joint), appended at ``index``.

    The writer appends ``{"name": name, "children": [child]}`` as node ``index`` and puts it in
    ``child``'s place among its parent's children or the scenes' root nodes.
    """

    index: int
    name: str
    child: int


@dataclass(frozen=True, eq=False)
class Asset:
    """Skeletons and clips of one glTF document.

    Attributes:
        skeletons: one per group of skins that share a root (joints plus ancestors).
        clips: the animations, in file order (new clips appended).
        scene: a Skeleton over every node of the document (the whole node tree), used to
            evaluate animation on nodes that are not skin joints (morph targets, props).
        node_names: unique name of every glTF node (``node_<i>`` when unnamed).
        morph_target_counts: per node, the morph target count of its mesh (0 when none).
        default_weights: per node, the mesh's default morph weights (``None`` when none).
        source: the loader's handle to the parsed document (opaque outside ``animtool.io``).
        source_clips: the clips as loaded, by glTF animation index.
        new_nodes: nodes added since loading, in order (the writer adds them to the document).
        origin: the name of the file the asset came from (``""`` when unknown: see
            :attr:`source_stem`), set by whoever loads it for a pass that needs it (merge's
            ``prefix = "file"``).
        strip_meshes: write the asset without meshes, skins' meshes, materials, textures and
            images (an animation-only file: the nodes and animations; ``split``).
        share_accessors: write identical animation accessors once across the whole file and
            identical samplers once per animation (``merge``: clips from several files share
            key times and values).
        edited_nodes: glTF nodes whose rest transform a pass changed
            (:meth:`with_node_transforms`; the writer writes their TRS from ``scene``).
        edited_skins: glTF skins whose inverse bind matrices a pass changed
            (:meth:`with_inverse_bind_matrices`; the writer gives them a new accessor).
        skinned_mesh_nodes: glTF nodes holding a skinned mesh (glTF ignores their transform).
    """

    skeletons: tuple[Skeleton, ...]
    clips: tuple[Clip, ...]
    scene: Skeleton
    node_names: tuple[str, ...]
    morph_target_counts: tuple[int, ...] = ()
    default_weights: tuple[tuple[float, ...] | None, ...] = ()
    source: Any = field(default=None, repr=False, compare=False)
    source_clips: tuple[Clip, ...] = field(default=(), repr=False, compare=False)
    new_nodes: tuple[NewNode, ...] = ()
    origin: str = field(default="", compare=False)
    strip_meshes: bool = field(default=False, compare=False)
    share_accessors: bool = field(default=False, compare=False)
    edited_nodes: tuple[int, ...] = ()
    edited_skins: tuple[int, ...] = ()
    skinned_mesh_nodes: tuple[int, ...] = ()

    @property
    def source_stem(self) -> str:
        """The file name without its extension: from :attr:`origin`, else from the loader's
        handle (``source.path``), else ``""``."""
        name = self.origin or str(getattr(self.source, "path", None) or "")
        return PurePath(name).stem if name else ""

    def with_origin(self, origin: str) -> Asset:
        """A new Asset remembering the file it came from."""
        return replace(self, origin=str(origin))

    def without_meshes(self) -> Asset:
        """A new Asset written as an animation-only file (nodes and animations; no meshes,
        materials, textures or images)."""
        return replace(self, strip_meshes=True)

    def sharing_accessors(self) -> Asset:
        """A new Asset whose writer stores identical animation accessors and samplers once."""
        return replace(self, share_accessors=True)

    def only_clips(self, names: Iterable[str]) -> Asset:
        """A new Asset keeping only the clips called ``names`` (in the asset's order)."""
        wanted = set(names)
        for n in wanted:
            self.clip(n)  # UsageError for an unknown name
        return self.with_clips(c for c in self.clips if c.name in wanted)

    def clip(self, name: str) -> Clip:
        """The clip called ``name``; UsageError listing the clip names when absent."""
        for c in self.clips:
            if c.name == name:
                return c
        names = ", ".join(repr(c.name) for c in self.clips) or "none"
        raise UsageError(f"No clip named {name!r}; the asset has {names}")

    def clip_index(self, name: str) -> int:
        return self.clips.index(self.clip(name))

    def skeleton_of_node(self, node: int) -> Skeleton | None:
        """The skeleton holding glTF node ``node``, or ``None``."""
        for sk in self.skeletons:
            if sk.bone_of_node(node) is not None:
                return sk
        return None

    def rest_weights(self, node: int, width: int, count: int) -> NDArray[np.float64]:
        """``(count, width)`` morph weights of ``node`` where no track animates them: the
        mesh's default weights, else zeros."""
        default = self.default_weights[node] if node < len(self.default_weights) else None
        base = np.zeros(width) if default is None else np.asarray(default, float)
        return np.repeat(base[None], count, axis=0)

    def with_clips(self, clips: Iterable[Clip]) -> Asset:
        """A new Asset with ``clips`` in place of the current clips."""
        clips = tuple(clips)
        names = [c.name for c in clips]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise UsageError(f"Expected unique clip names, got duplicates {sorted(dup)}")
        return replace(self, clips=clips)

    def replace_clip(self, name: str, clip: Clip) -> Asset:
        """A new Asset where the clip called ``name`` is ``clip``."""
        i = self.clip_index(name)
        return self.with_clips((*self.clips[:i], clip, *self.clips[i + 1:]))

    def add_clip(self, clip: Clip) -> Asset:
        return self.with_clips((*self.clips, clip))

    def remove_clip(self, name: str) -> Asset:
        i = self.clip_index(name)
        return self.with_clips(self.clips[:i] + self.clips[i + 1:])

    def is_source_clip(self, clip: Clip) -> int | None:
        """The glTF animation index ``clip`` was loaded from, if it is unchanged; else None."""
        for i, c in enumerate(self.source_clips):
            if c is clip:
                return i
        return None

    def insert_parent(self, node: int, name: str) -> Asset:
        """A new Asset with a new node ``name`` as the parent of glTF node ``node``.

        The new node (identity transform, not a joint) is appended, so every node index stays
        what it was and tracks need no renumbering; it takes ``node``'s place among its parent's
        children or the scenes' roots. Skins are untouched (joints, inverse bind matrices and
        mesh nodes stay valid); every skeleton holding ``node`` gets the new node above it. The
        name gets ``_`` appended until it is unique. The new node's index is
        ``len(self.node_names)``; clips (as loaded or not) are carried over as they are.
        """
        count = len(self.node_names)
        if not 0 <= node < count:
            raise UsageError(f"Expected node index in 0..{count - 1}, got {node}")
        hierarchy = _Hierarchy.of(self.scene, count)
        while name in self.node_names:
            name += "_"
        new = hierarchy.add_parent(node, name)
        skeletons = tuple(
            hierarchy.skeleton([*sk.nodes.tolist(), new] if sk.bone_of_node(node) is not None
                               else sk.nodes.tolist(), sk) for sk in self.skeletons)
        morph = self.morph_target_counts + ((0,) if self.morph_target_counts else ())
        weights = self.default_weights + ((None,) if self.default_weights else ())
        return replace(self, skeletons=skeletons, scene=hierarchy.skeleton(range(new + 1)),
                       node_names=(*self.node_names, name), morph_target_counts=morph,
                       default_weights=weights,
                       new_nodes=(*self.new_nodes, NewNode(new, name, node)))

    # ------------------------------------------------------------ rest transforms and binds
    def with_node_transforms(self, rest: dict[int, tuple[Any, Any, Any]]) -> Asset:
        """A new Asset where glTF node ``n`` has the local rest TRS ``rest[n]``.

        ``rest`` maps node index -> ``(translation (3,), rotation (4,) xyzw, scale (3,))``.
        The scene and every skeleton holding those nodes are rebuilt (same bones, same order,
        same skins); clips are carried over as they are. The nodes are recorded in
        ``edited_nodes`` so the writer writes their new TRS (a ``matrix`` node becomes TRS).
        """
        count = len(self.node_names)
        bad = [n for n in rest if not 0 <= n < count]
        if bad:
            raise UsageError(f"Expected node indices in 0..{count - 1}, got {sorted(bad)}")
        if not rest:
            return self
        hierarchy = _Hierarchy.of(self.scene, count)
        t, r, s = (a.copy() for a in hierarchy.trs)
        for n, (tn, rn, sn) in rest.items():
            t[n], r[n], s[n] = tn, rn, sn
        hierarchy.trs = (t, r, s)
        skeletons = tuple(hierarchy.skeleton(sk.nodes.tolist(), sk) for sk in self.skeletons)
        edited = tuple(sorted({*self.edited_nodes, *(int(n) for n in rest)}))
        return replace(self, skeletons=skeletons, scene=hierarchy.skeleton(range(count)),
                       edited_nodes=edited)

    def with_inverse_bind_matrices(self, matrices: dict[int, Any]) -> Asset:
        """A new Asset where glTF skin ``i`` has the inverse bind matrices ``matrices[i]``
        ``(J, 4, 4)`` (row-major, column-vector convention, in the skin's joint order).

        The skins are recorded in ``edited_skins`` (the writer gives each a new accessor)."""
        found: set[int] = set()
        skeletons = []
        for sk in self.skeletons:
            skins = []
            for b in sk.skins:
                if b.index in matrices:
                    ibm = np.asarray(matrices[b.index], dtype=np.float64)
                    if ibm.shape != b.inverse_bind.shape:
                        raise UsageError(f"Expected inverse bind matrices of shape "
                                         f"{b.inverse_bind.shape} for skin {b.index}, got "
                                         f"{ibm.shape}")
                    b = replace(b, inverse_bind=ibm)
                    found.add(b.index)
                skins.append(b)
            skeletons.append(replace(sk, skins=tuple(skins)))
        missing = sorted(set(matrices) - found)
        if missing:
            raise UsageError(f"No skin with index {missing[0]} in the asset")
        if not matrices:
            return self
        edited = tuple(sorted({*self.edited_skins, *found}))
        return replace(self, skeletons=tuple(skeletons), edited_skins=edited)


@dataclass
class _Hierarchy:
    """The node tree of a scene Skeleton, by glTF node index, to rebuild skeletons from."""

    parent: list[int]
    children: list[list[int]]
    names: list[str]
    trs: tuple[Any, Any, Any]  # (N, 3), (N, 4), (N, 3) local rest TRS by node

    @classmethod
    def of(cls, scene: Skeleton, count: int) -> _Hierarchy:
        nodes = scene.nodes.tolist()
        if sorted(nodes) != list(range(count)):
            raise UsageError("Expected a scene skeleton over every node of the asset "
                             f"(nodes 0..{count - 1}), got nodes {nodes}")
        parent = [-1] * count
        children: list[list[int]] = [[] for _ in range(count)]
        for b, n in enumerate(nodes):  # depth-first order keeps each node's children in order
            p = int(scene.parents[b])
            if p >= 0:
                parent[n] = nodes[p]
                children[nodes[p]].append(n)
        names = [""] * count
        t, r, s = np.zeros((count, 3)), np.zeros((count, 4)), np.zeros((count, 3))
        for b, n in enumerate(nodes):
            names[n] = scene.names[b]
        t[nodes], r[nodes], s[nodes] = scene.rest_translation, scene.rest_rotation, scene.rest_scale
        return cls(parent, children, names, (t, r, s))

    def add_parent(self, node: int, name: str) -> int:
        """Append node ``name`` above ``node``, in its place; returns the new index."""
        new = len(self.parent)
        above = self.parent[node]
        if above >= 0:
            self.children[above] = [new if c == node else c for c in self.children[above]]
        self.parent[node] = new
        self.parent.append(above)
        self.children.append([node])
        self.names.append(name)
        t, r, s = self.trs
        self.trs = (np.vstack([t, np.zeros(3)]), np.vstack([r, quat.IDENTITY]),
                    np.vstack([s, np.ones(3)]))
        return new

    def skeleton(self, members: Iterable[int], like: Skeleton | None = None) -> Skeleton:
        """The skeleton over ``members`` (closed under parents), with ``like``'s skins."""
        skins = [] if like is None else [
            (b.index, b.name, like.nodes[b.joints].tolist(), b.inverse_bind, b.skeleton_node)
            for b in like.skins]
        return build_skeleton(list(members), self.parent, self.children, self.names, self.trs,
                              skins)
