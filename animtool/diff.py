"""Compare the clips of two assets with the error metric of the compress pass.

Clips are matched by name. The first asset is the reference: its node tree carries both clips
(tracks of the second asset are moved onto the reference's nodes by node name), its rig height
resolves relative lengths and sets the default shell, ``max(0.03, 1.67% of rig height)``, as in
:mod:`animtool.passes.compress`. So ``diff(original, compressed)`` measures what compress
measured. Rest poses are the reference's: a changed rest pose of an unanimated channel is not
seen.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from animtool.core.asset import Asset
from animtool.core.clip import Clip
from animtool.metrics import ClipError, clip_error
from animtool.passes.compress import DEFAULT_SHELL_FRACTION, DEFAULT_SHELL_MIN, rig_height
from animtool.units import Length

PERCENTILE = 99.0


@dataclass
class BoneDiff:
    """Error of one bone over a clip, scene units; ``time`` where it peaks, seconds."""

    name: str
    max: float
    p99: float
    time: float

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "max": self.max, "p99": self.p99, "time": self.time}


@dataclass
class ClipDiff:
    """Error of a clip of the second asset against the same-named clip of the first."""

    name: str
    max: float
    p99: float
    time: float  # where the worst bone peaks
    bone: str | None  # the worst bone (None when nothing differs)
    max_weights: float
    bones: list[BoneDiff]  # every bone, worst first
    unmatched_nodes: list[str]  # nodes animated in the candidate that the reference lacks
    error: ClipError = field(repr=False)
    names: tuple[str, ...] = field(default=(), repr=False)  # bone names, in error column order
    over: bool = False

    def as_dict(self, all_bones: bool = False) -> dict[str, Any]:
        bones = self.bones if all_bones else [b for b in self.bones if b.max > 0]
        return {"name": self.name, "max": self.max, "p99": self.p99, "time": self.time,
                "bone": self.bone, "max_weights": self.max_weights, "over": self.over,
                "unmatched_nodes": self.unmatched_nodes, "bones": [b.as_dict() for b in bones]}


@dataclass
class DiffReport:
    rig_height: float
    shell: float
    max_error: float | None
    clips: list[ClipDiff]
    only_in_a: list[str]
    only_in_b: list[str]
    bone_names: tuple[str, ...] = ()

    @property
    def max(self) -> float:
        return max((c.max for c in self.clips), default=0.0)

    @property
    def failed(self) -> list[ClipDiff]:
        return [c for c in self.clips if c.over]

    def as_dict(self) -> dict[str, Any]:
        return {"rig_height": self.rig_height, "shell": self.shell,
                "max_error": self.max_error, "max": self.max,
                "failed": [c.name for c in self.failed],
                "only_in_a": self.only_in_a, "only_in_b": self.only_in_b,
                "clips": [c.as_dict() for c in self.clips]}


def default_shell(asset: Asset) -> float:
    """The compress pass's default shell distance for ``asset``."""
    return max(DEFAULT_SHELL_MIN, DEFAULT_SHELL_FRACTION * rig_height(asset))


def remap_clip(clip: Clip, names: tuple[str, ...],
               target: tuple[str, ...]) -> tuple[Clip, list[str]]:
    """``clip`` (on nodes called ``names``) moved onto the nodes called ``target``.

    Returns the clip and the names of animated nodes ``target`` lacks (their tracks dropped).
    """
    if names == target:
        return clip, []
    index = {n: i for i, n in enumerate(target)}
    tracks, missing = [], []
    for tr in clip.tracks:
        name = names[tr.node] if tr.node < len(names) else f"node_{tr.node}"
        if name not in index:
            if name not in missing:
                missing.append(name)
            continue
        tracks.append(dataclasses.replace(tr, node=index[name]))
    return clip.with_tracks(tracks), missing


def diff_clip(a: Asset, reference: Clip, candidate: Clip, shell: float,
              candidate_names: tuple[str, ...] | None = None) -> ClipDiff:
    """Error of ``candidate`` against ``reference``, both clips of ``a``'s node tree unless
    ``candidate_names`` names the candidate's nodes (then it is remapped by name)."""
    missing: list[str] = []
    if candidate_names is not None:
        candidate, missing = remap_clip(candidate, candidate_names, a.node_names)
    err = clip_error(a.scene, reference, candidate, shell, default_weights=a.default_weights)
    names = a.scene.names
    bones = []
    if err.vertex.size:
        peak = np.argmax(err.vertex, axis=0)
        p99 = np.percentile(err.vertex, PERCENTILE, axis=0)
        for b in range(err.vertex.shape[1]):
            bones.append(BoneDiff(names[b], float(err.vertex[peak[b], b]), float(p99[b]),
                                  float(err.times[peak[b]])))
    bones.sort(key=lambda d: -d.max)
    time, worst = err.worst()
    bone = names[worst] if worst >= 0 and err.max > 0 else None
    return ClipDiff(reference.name, err.max, err.percentile(PERCENTILE),
                    time if bone is not None else 0.0, bone, err.max_weights, bones, missing,
                    err, tuple(names))


def diff(a: Asset, b: Asset, max_error: Length | float | None = None,
         shell: Length | float | None = None) -> DiffReport:
    """Compare every clip of ``b`` with the clip of the same name in ``a``.

    Args:
        max_error: a clip whose max error exceeds it is marked ``over``; a :class:`Length`
            relative to ``a``'s rig height, or scene units.
        shell: virtual vertex distance; default as in compress.
    """
    height = rig_height(a)
    shell_units = (default_shell(a) if shell is None
                   else shell.resolve(height) if isinstance(shell, Length) else float(shell))
    bound = (None if max_error is None else max_error.resolve(height)
             if isinstance(max_error, Length) else float(max_error))
    names_a = [c.name for c in a.clips]
    by_name_b = {c.name: c for c in b.clips}
    clips = []
    for clip in a.clips:
        other = by_name_b.get(clip.name)
        if other is None:
            continue
        result = diff_clip(a, clip, other, shell_units, b.node_names)
        result.over = bound is not None and result.max > bound
        clips.append(result)
    only_a = [n for n in names_a if n not in by_name_b]
    only_b = [c.name for c in b.clips if c.name not in set(names_a)]
    return DiffReport(height, shell_units, bound, clips, only_a, only_b, a.scene.names)


# ---------------------------------------------------------------------------- bone groups
_SIDES = (("left", re.compile(r"(^|[^a-z])(left|l)([^a-z]|$)|left", re.I)),
          ("right", re.compile(r"(^|[^a-z])(right|r)([^a-z]|$)|right", re.I)))
_LIMBS = (("arm", re.compile(r"shoulder|clavicle|arm(?!ature)|elbow|hand|wrist|finger|thumb|index|"
                             r"middle|ring|pinky", re.I)),
          ("leg", re.compile(r"thigh|leg|knee|calf|shin|foot|ankle|toe|ball", re.I)))


def bone_group(name: str) -> str:
    """A coarse body part for plotting: ``left arm``, ``right leg``, ``spine/head``, ..."""
    limb = next((label for label, rx in _LIMBS if rx.search(name)), None)
    if limb is None:
        return "spine/head"
    side = next((label for label, rx in _SIDES if rx.search(name)), None)
    return f"{side} {limb}" if side else limb


def group_curves(clip: ClipDiff) -> dict[str, np.ndarray]:
    """Per bone group, the max error over its bones at each of ``clip.error.times``."""
    names = clip.names
    out: dict[str, np.ndarray] = {}
    vertex = clip.error.vertex
    for b, name in enumerate(names):
        group = bone_group(name)
        out[group] = np.maximum(out[group], vertex[:, b]) if group in out else vertex[:, b].copy()
    return dict(sorted(out.items()))

