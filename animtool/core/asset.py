"""Asset: the skeletons and clips of one glTF file, plus an opaque handle to its source document.

An Asset is immutable. Methods that change clips return a new Asset; the source handle is shared
(only ``animtool.io`` opens it). Clips that no pass replaced are the very objects the loader
made, which is how the writer knows to keep their glTF data byte for byte.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import PurePath
from typing import Any

from animtool.core.clip import Clip
from animtool.core.skeleton import Skeleton
from animtool.errors import UsageError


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
        origin: the name of the file the asset came from (``""`` when unknown: see
            :attr:`source_stem`), set by whoever loads it for a pass that needs it (merge's
            ``prefix = "file"``).
        strip_meshes: write the asset without meshes, skins' meshes, materials, textures and
            images (an animation-only file: the nodes and animations; ``split``).
        share_accessors: write identical animation accessors once across the whole file and
            identical samplers once per animation (``merge``: clips from several files share
            key times and values).
    """

    skeletons: tuple[Skeleton, ...]
    clips: tuple[Clip, ...]
    scene: Skeleton
    node_names: tuple[str, ...]
    morph_target_counts: tuple[int, ...] = ()
    default_weights: tuple[tuple[float, ...] | None, ...] = ()
    source: Any = field(default=None, repr=False, compare=False)
    source_clips: tuple[Clip, ...] = field(default=(), repr=False, compare=False)
    origin: str = field(default="", compare=False)
    strip_meshes: bool = field(default=False, compare=False)
    share_accessors: bool = field(default=False, compare=False)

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
