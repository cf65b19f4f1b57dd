"""normalize: bake armature transforms, axes and units into the rig; clean clip names and tracks.

Steps, in order (each optional but the first):

1. **apply_transforms** (default on): every node above a skeleton's top joints (armature,
   ``Z_UP`` matrix node, scene wrapper) has its transform baked into its children's rest and
   keys and becomes the identity (:func:`animtool.core.rig_bake.bake_wrappers`); the nodes
   are kept, as identity, so nothing is renumbered. A turn that a child cancels (KayKit's
   ``Rig_Medium`` +90 deg and ``root`` -90 deg about X) disappears from both. A wrapper with
   tracks is baked when every key equals its rest (KayKit keys it constantly; its tracks then
   hold the identity); a moving wrapper is kept and reported. A uniform scale left on a top
   joint (a baked 0.01 or 100 armature scale) is then moved into the translations below it,
   so every joint has scale 1 (inverse bind matrices scaled to match,
   :func:`animtool.core.rig_bake.absorb_root_scales`). **Lossless**: every joint, node
   and skinned vertex stays where it was (float rounding, ~1e-7 of the rig height).
2. **up / units / height**: a similarity ``G`` (``up z``: the file stands on +Z, turned
   -90 deg about X onto glTF's +Y; a uniform scale from the stated units to metres, or to
   the stated height along the up axis) applied to the whole rig
   (:func:`animtool.core.rig_bake.apply_similarity`): joint worlds become ``G W G^-1``
   (translations turned and scaled, joint scales kept), inverse bind matrices ``G @ IBM``,
   other nodes ``G W``; every joint and skinned vertex moves exactly by ``G``.
3. **strip_prefix**: ``auto`` drops an object prefix ``Name|`` and Blender's ``|Layer0``
   suffix (``Rig_Medium|Walking_A`` -> ``Walking_A``, ``Armature|mixamo.com|Layer0`` ->
   ``mixamo.com``, the take name); any other text is removed where a name starts with it.
   Names that would collide are refused.
4. **dedupe_clips**: a clip whose joint world positions match an earlier clip's within
   1e-6 x rig height at both clips' keys (same start and end) is dropped. Lossless for what
   is left; the report names the dropped clips and the clip each duplicated.
5. **drop_constant**: a translation, rotation or scale track that never moves (by less than
   1e-4 x rig height on virtual vertices like ``animtool.metrics``' (a shell of 3 cm per
   1.8 m of rig height), bounded per track from its key spread and the joint's reach: the
   farthest descendant joint plus the shell) is dropped when it also equals the rest pose, else
   cut to two keys; ``keep_rest_tracks`` cuts rest-equal tracks to two keys instead of
   dropping them (so the clip still poses other rigs). **Lossy** within that bound.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from animtool.core import quat
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track
from animtool.core.rig_bake import (
    AbsorbedScale,
    BakedNode,
    KeptNode,
    absorb_root_scales,
    apply_similarity,
    bake_wrappers,
)
from animtool.core.skeleton import Skeleton
from animtool.errors import PassError, UsageError
from animtool.metrics import DEFAULT_SHELL
from animtool.options import option
from animtool.units import Length

NAME = "normalize"

UP_AXES = ("y", "z")
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}  # metres per unit
DEDUPE_TOLERANCE = 1e-6  # of rig height: joint world positions this close are "identical"
CONSTANT_BOUND = 1e-4  # of rig height: the compressor's bound on virtual vertices
SHELL = DEFAULT_SHELL / 1.8  # of rig height: the metrics' 3 cm shell on a 1.8 m rig
_LAYER = re.compile(r"^Layer\d*$")

COMMAND_HELP = (
    "Normalize an exported rig: bake the armature / Z_UP / wrapper node transforms into the "
    "skeleton (--no-apply-transforms to keep them), turn it onto +Y (--up) in metres "
    "(--units, or --height for files whose units are unknown), strip clip-name prefixes "
    "(--strip-prefix auto), drop duplicate clips (--dedupe-clips) and channels that never "
    "move (--drop-constant, --keep-rest-tracks). Joints and skinned vertices stay where they "
    "were (or move exactly by the stated turn and scale)."
)


@dataclass(frozen=True)
class NormalizeOptions:
    """Settings of the normalize pass (see the module docstring for what each step does)."""

    apply_transforms: bool = option(
        True, help="Bake the transforms of the nodes above the skeleton (armature, Z_UP, "
        "wrappers) into the skeleton, leaving them identity.")
    up: str | None = option(
        None, choices=UP_AXES, metavar="AXIS", example="z",
        default_text="keep the rig's axes",
        help="The file's up axis: z turns the rig a quarter turn about X so that +Z becomes "
        "glTF's +Y; y keeps it.")
    units: str | None = option(
        None, choices=tuple(UNITS), metavar="UNIT", example="cm",
        default_text="keep the scale",
        help="The file's units: the rig is scaled to metres.")
    height: Length | None = option(
        None, example="1.8", default_text="keep the scale",
        help="Scale the rig to this height (metres; for files whose units are unknown).")
    strip_prefix: str | None = option(
        None, metavar="auto|TEXT", example="auto", default_text="names kept",
        help="'auto': drop 'Object|' prefixes and '|Layer0' suffixes from clip names; any "
        "other text: removed where a clip name starts with it.")
    dedupe_clips: bool = option(False, help="Drop clips identical to an earlier clip.")
    drop_constant: bool = option(
        False, help="Drop tracks that never move and equal the rest pose; cut other constant "
        "tracks to two keys.")
    keep_rest_tracks: bool = option(
        False, help="With drop_constant: keep rest-equal constant tracks (two keys).")

    def problems(self) -> list[str]:
        """Every reason these options cannot be used (empty when they are fine)."""
        out = []
        for name in ("apply_transforms", "dedupe_clips", "drop_constant", "keep_rest_tracks"):
            if not isinstance(getattr(self, name), bool):
                out.append(f"{name}: expected true or false, got {getattr(self, name)!r}")
        if self.up is not None and self.up not in UP_AXES:
            out.append(f"up: expected one of {', '.join(UP_AXES)}, got {self.up!r}")
        if self.units is not None and self.units not in UNITS:
            out.append(f"units: expected one of {', '.join(UNITS)}, got {self.units!r}")
        if self.height is not None:
            if not isinstance(self.height, Length) or self.height.relative or not (
                    math.isfinite(self.height.value) and self.height.value > 0):
                out.append(f"height: expected a length in metres > 0 like '1.8' or '180cm', "
                           f"got {self.height!r}")
            if self.units is not None:
                out.append("height: expected either units or height, got both")
        if self.strip_prefix is not None and not (
                isinstance(self.strip_prefix, str) and self.strip_prefix):
            out.append(f"strip_prefix: expected 'auto' or a prefix, got {self.strip_prefix!r}")
        if self.keep_rest_tracks is True and self.drop_constant is not True:
            out.append("keep_rest_tracks: expected with drop_constant")
        return out


@dataclass(frozen=True)
class NormalizeReport:
    """What normalize did. Lengths in the input's scene units (``height_after``: output's)."""

    baked: tuple[BakedNode, ...] = ()
    kept: tuple[KeptNode, ...] = ()
    up_before: str = ""
    up_after: str = ""
    turn_degrees: float = 0.0
    scale: float = 1.0
    height_before: float = 0.0
    height_after: float = 0.0
    renamed: tuple[tuple[str, str], ...] = ()
    deduped: tuple[tuple[str, str], ...] = ()  # (dropped, same as)
    dropped_tracks: int = 0
    shortened_tracks: int = 0
    tracks_before: int = 0
    clips: tuple[str, ...] = field(default=())
    absorbed: tuple[AbsorbedScale, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {
            "baked": [{"node": b.name, "translation": list(b.translation),
                       "turn_degrees": b.turn, "axis": list(b.axis), "scale": list(b.scale),
                       "into": list(b.children), "animated": b.animated} for b in self.baked],
            "kept": [{"node": k.name, "reason": k.reason} for k in self.kept],
            "absorbed": [{"joint": a.name, "scale": a.scale} for a in self.absorbed],
            "up_before": self.up_before, "up_after": self.up_after,
            "turn_degrees": self.turn_degrees, "scale": self.scale,
            "height_before": self.height_before, "height_after": self.height_after,
            "renamed": dict(self.renamed),
            "deduped": [{"dropped": a, "same_as": b} for a, b in self.deduped],
            "dropped_tracks": self.dropped_tracks, "shortened_tracks": self.shortened_tracks,
            "tracks_before": self.tracks_before, "clips": list(self.clips),
        }


def report_lines(data: dict[str, Any]) -> list[str]:
    """The CLI's text report."""
    lines = []
    for b in data.get("baked", []):
        lines.append(f"baked {b['node']}: turn {b['turn_degrees']:.6g} deg, scale "
                     f"{', '.join(f'{v:.6g}' for v in b['scale'])} into "
                     f"{', '.join(b['into'])}")
    for k in data.get("kept", []):
        lines.append(f"kept {k['node']}: {k['reason']}")
    for a in data.get("absorbed", []):
        lines.append(f"moved the scale {a['scale']:.6g} of {a['joint']} into the translations "
                     "below it")
    if not data.get("baked") and not data.get("kept"):
        lines.append("nothing above the skeleton to bake")
    lines.append(f"up {data['up_before']} -> {data['up_after']} (turn {data['turn_degrees']:g} "
                 f"deg), scale {data['scale']:.6g}, height {data['height_before']:.6g} -> "
                 f"{data['height_after']:.6g}")
    for a, b in data.get("renamed", {}).items():
        lines.append(f"renamed {a!r} -> {b!r}")
    for d in data.get("deduped", []):
        lines.append(f"dropped clip {d['dropped']!r}: same as {d['same_as']!r}")
    if data.get("dropped_tracks") or data.get("shortened_tracks"):
        lines.append(f"tracks: {data['dropped_tracks']} dropped, {data['shortened_tracks']} cut "
                     f"to two keys, of {data['tracks_before']}")
    return lines


def run(asset: Asset, options: NormalizeOptions) -> tuple[Asset, NormalizeReport]:
    """Normalize ``asset`` (see the module docstring); never mutates it."""
    problems = options.problems()
    if problems:
        raise UsageError(f"{NAME}: " + "; ".join(problems))
    names = _renames(asset, options.strip_prefix) if options.strip_prefix else {}
    out = asset
    baked: list[BakedNode] = []
    kept: list[KeptNode] = []
    absorbed: list[AbsorbedScale] = []
    if options.apply_transforms:
        try:
            out, baked, kept = bake_wrappers(asset)
        except PassError as exc:
            raise PassError(f"{NAME}: {exc.message}", exc.pointer) from None
        out, absorbed = absorb_root_scales(out)
    up_before = "+" + (options.up or "y")
    height_before = rig_height(out, up_before)
    turn, scale = _similarity(options, height_before)
    up_after = "+y"
    if scale != 1.0 or float(quat.angle(turn)) > 0:
        try:
            out = apply_similarity(out, scale, turn)
        except PassError as exc:
            raise PassError(f"{NAME}: {exc.message}", exc.pointer) from None
    if names:
        out = out.with_clips(c.with_tracks(c.tracks, name=names[c.name]) if c.name in names
                             else c for c in out.clips)
    height = rig_height(out)
    deduped: list[tuple[str, str]] = []
    if options.dedupe_clips:
        out, deduped = _dedupe(out, height)
    tracks_before = sum(len(c.tracks) for c in out.clips)
    dropped = shortened = 0
    if options.drop_constant:
        out, dropped, shortened = _drop_constant(out, height, options.keep_rest_tracks)
    report = NormalizeReport(
        tuple(baked), tuple(kept), up_before, up_after,
        float(np.degrees(quat.angle(turn))), scale, height_before,
        rig_height(out, up_after), tuple(names.items()), tuple(deduped), dropped, shortened,
        tracks_before, tuple(c.name for c in out.clips), tuple(absorbed))
    return out, report


# ---------------------------------------------------------------------------- axes and scale
_AXIS = {"+x": 0, "-x": 0, "+y": 1, "-y": 1, "+z": 2, "-z": 2}


def _joint_positions(asset: Asset) -> np.ndarray:
    pts = [sk.rest_world_matrices()[sk.joint_bones(), :3, 3] for sk in asset.skeletons]
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def rig_height(asset: Asset, up: str = "+y") -> float:
    """Extent of the rest joints' world positions along the axis ``up`` (``+y``, ``+z``)."""
    p = _joint_positions(asset)
    if len(p) < 2:
        return 0.0
    a = _AXIS[up or "+y"]
    return float(p[:, a].max() - p[:, a].min())


def _similarity(options: NormalizeOptions, height: float) -> tuple[np.ndarray, float]:
    """The turn (xyzw) and scale of step 2."""
    turn = quat.IDENTITY.copy()
    if options.up == "z":
        turn = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), -math.pi / 2)
    scale = 1.0
    if options.units is not None:
        scale = UNITS[options.units]
    elif options.height is not None:
        if not height > 0:
            raise PassError(f"{NAME}: height: the rig has no height to scale (its joints sit "
                            "at one point)")
        scale = options.height.value / height
    return turn, scale


# ---------------------------------------------------------------------------- names
def strip_name(name: str, prefix: str) -> str:
    """``name`` without its prefix (``auto``: object prefix and Blender layer suffix)."""
    if prefix != "auto":
        out = name[len(prefix):] if name.startswith(prefix) else name
        return out or name
    parts = name.split("|")
    if len(parts) > 1 and _LAYER.match(parts[-1]):
        parts = parts[:-1]
    if len(parts) > 1:
        parts = parts[1:]
    return "|".join(parts) or name


def _renames(asset: Asset, prefix: str) -> dict[str, str]:
    new = {c.name: strip_name(c.name, prefix) for c in asset.clips}
    seen: dict[str, str] = {}
    for old, name in new.items():
        if name in seen:
            raise PassError(f"{NAME}: strip_prefix: clips {seen[name]!r} and {old!r} would both "
                            f"be named {name!r}")
        seen[name] = old
    return {a: b for a, b in new.items() if a != b}


# ---------------------------------------------------------------------------- duplicates
def _world_points(skeleton: Skeleton, clip: Clip, times: np.ndarray,
                  offset: np.ndarray | None) -> np.ndarray:
    """``(F, B, 3)`` every bone's origin (``offset`` None) or the bone-local point ``offset``
    (a unit axis) in world space."""
    pose = clip.sample(skeleton, times)
    world = skeleton.world_matrices(pose.translation, pose.rotation, pose.scale)
    if offset is None:
        return world[..., :3, 3]
    return world[..., :3, 3] + world[..., :3, :3] @ offset


def _weights_of(clip: Clip) -> dict[int, Track]:
    return {tr.node: tr for tr in clip.tracks if tr.path == "weights"}


def _dedupe(asset: Asset, height: float) -> tuple[Asset, list[tuple[str, str]]]:
    tol = DEDUPE_TOLERANCE * (height if height > 0 else 1.0)
    kept: list[Clip] = []
    dropped: list[tuple[str, str]] = []
    for clip in asset.clips:
        twin = next((k for k in kept if _same(asset, k, clip, tol)), None)
        if twin is None:
            kept.append(clip)
        else:
            dropped.append((clip.name, twin.name))
    return (asset.with_clips(kept) if dropped else asset), dropped


def _same(asset: Asset, a: Clip, b: Clip, tol: float) -> bool:
    if abs(a.start - b.start) > 1e-6 or abs(a.end - b.end) > 1e-6:
        return False
    times = np.union1d(a.key_times(), b.key_times())
    mids = (times[:-1] + times[1:]) / 2.0
    times = np.concatenate([times, mids])
    # every node (joints, and the props of files without skins), and its world frame's axes
    sk = asset.scene
    for offset in (None, *np.eye(3)):
        diff = _world_points(sk, a, times, offset) - _world_points(sk, b, times, offset)
        if np.linalg.norm(diff, axis=-1).max(initial=0.0) > tol:
            return False
    wa, wb = _weights_of(a), _weights_of(b)
    if set(wa) != set(wb):
        return False
    return all(np.abs(wa[n].sample(times) - wb[n].sample(times)).max() <= 1e-6 for n in wa)


# ---------------------------------------------------------------------------- constant tracks
def _reach(skeleton: Skeleton, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Per bone: the largest rest distance to itself or a descendant plus the shell
    (:data:`SHELL` of the rig height), and the largest world scale of its parent (what a
    unit of its local translation is in world)."""
    world = skeleton.rest_world_matrices()
    pos = world[:, :3, 3]
    reach = np.full(skeleton.bone_count, SHELL * height)
    for b in range(skeleton.bone_count):
        sub = skeleton.subtree(b)
        reach[b] += float(np.linalg.norm(pos[sub] - pos[b], axis=-1).max())
    scale = np.linalg.norm(world[:, :3, :3], axis=-2).max(axis=-1)
    parent_scale = np.where(skeleton.parents >= 0, scale[np.maximum(skeleton.parents, 0)], 1.0)
    return reach * parent_scale, parent_scale


def _spread(track: Track, value: np.ndarray) -> float:
    """Largest distance of ``track``'s keys from ``value``: in units for translation and scale,
    radians for rotation; infinite when spline tangents move it."""
    if track.interpolation == "CUBICSPLINE" and np.abs(track.values[:, [0, 2]]).max() > 0:
        return math.inf
    v = track.key_values
    if track.path == "rotation":
        return float(quat.angle(v, np.broadcast_to(value, v.shape)).max())
    return float(np.linalg.norm(v - value, axis=-1).max())


def _drop_constant(asset: Asset, height: float, keep_rest: bool) -> tuple[Asset, int, int]:
    bound = CONSTANT_BOUND * (height if height > 0 else 1.0)
    measures: dict[int, tuple[Skeleton, int, float, float]] = {}
    for sk in asset.skeletons:
        reach, parent_scale = _reach(sk, height if height > 0 else 1.0)
        for b, n in enumerate(sk.nodes.tolist()):
            measures.setdefault(n, (sk, b, float(reach[b]), float(parent_scale[b])))
    dropped = shortened = 0
    clips = []
    for clip in asset.clips:
        tracks: list[Track] = []
        changed = False
        removed: list[Track] = []
        for tr in clip.tracks:
            m = measures.get(tr.node)
            if tr.path == "weights" or m is None or tr.key_count <= 2:
                tracks.append(tr)
                continue
            sk, b, reach, parent_scale = m
            first = tr.key_values[0]
            lever = parent_scale if tr.path == "translation" else reach
            if _spread(tr, first) * lever > bound:
                tracks.append(tr)
                continue
            rest = {"translation": sk.rest_translation, "rotation": sk.rest_rotation,
                    "scale": sk.rest_scale}[tr.path][b]
            changed = True
            if _spread(tr, rest) * lever <= bound and not keep_rest:
                removed.append(tr)
                dropped += 1
                continue
            tracks.append(_two_keys(tr, clip))
            shortened += 1
        if removed and (not tracks or min(t.start for t in tracks) > clip.start
                        or max(t.end for t in tracks) < clip.end):
            tracks.append(_two_keys(removed[0], clip))  # keeps the clip's start and end
            dropped -= 1
            shortened += 1
        clips.append(clip.with_tracks(tracks) if changed else clip)
    return asset.with_clips(clips), dropped, shortened


def _two_keys(track: Track, clip: Clip) -> Track:
    value = track.key_values[0]
    times = np.array([clip.start, clip.end]) if clip.end > clip.start else np.array([clip.start])
    return Track(track.node, track.path, times, np.repeat(value[None], len(times), axis=0),
                 "LINEAR", track.output_format)
