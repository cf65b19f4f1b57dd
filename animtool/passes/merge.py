"""merge: bring every clip of other files (glTF, BVH, FBX) onto this asset's skeleton.

``animtool merge knight.glb anims/*.glb -o out.glb`` appends each clip of each CLIPS file to
the base file's animations, driving the base's own nodes.

Bones are matched by name after normalisation (case, separators, namespace prefixes such as
``mixamorig:`` or ``Armature|``; :mod:`animtool.core.bonemap`), after the ``map`` overrides,
and up the hierarchy by structure (the top nodes ``Rig`` / ``Rig_Medium``). A clip whose
animated bones are matched less than ``min_match`` (default 90%) is refused.

**Lossless** when the clip's rig has the same rest (local) transforms as the base for every
matched bone: its tracks are moved to the base's nodes as they are (keys, interpolation and
storage kept; tracks on unmatched nodes are dropped). Otherwise **lossy** by design, the clip
is **re-expressed** (:mod:`animtool.core.rest_pose`): every matched bone takes the same
world-space rotation change from its rest pose as in its own file, bone lengths stay the
base's, translation offsets from rest (the hips' travel) are scaled by the leg-length ratio
unless ``no_scale_travel``; baked LINEAR at the clip's key times.

Names: ``prefix = "file"`` names each clip ``<file stem>|<clip>``; a name already taken is
renamed (``Walk_2``), replaces the existing clip, or is an error (``on_conflict``). The writer
stores identical key-time and output accessors once and shares identical samplers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from animtool.core.asset import Asset
from animtool.core.bonemap import BoneMatch, match_bones
from animtool.core.clip import Clip
from animtool.core.humanoid import find_hips
from animtool.core.rest_pose import (
    leg_length,
    reexpress_clip,
    remap_clip,
    rest_frames,
    rests_differ,
)
from animtool.core.skeleton import Skeleton
from animtool.errors import UsageError
from animtool.options import option

NAME = "merge"
DEFAULT_MIN_MATCH = 0.9  # of a clip's animated bones
PREFIXES = ("none", "file")
ON_CONFLICT = ("rename", "replace", "error")
SAME_RATIO = 1e-6  # leg-length ratios closer to 1 than this are 1 (same rig)

COMMAND_HELP = (
    "Bring every clip of the CLIPS files (glTF, BVH, FBX) onto the base file's skeleton: bones "
    "matched by normalised name (or --map), clips whose rig has another rest pose re-expressed "
    "so each bone keeps its world rotation change, hips travel scaled by the leg-length ratio."
)

def parse_map(value: Any) -> tuple[tuple[str, str], ...]:
    """A bone map: a table ``{source = target}`` or ``"src=dst,src2=dst2"`` -> pairs."""
    if isinstance(value, tuple) and all(isinstance(p, tuple) and len(p) == 2 for p in value):
        return value
    if isinstance(value, Mapping):
        items = list(value.items())
    elif isinstance(value, str):
        items = []
        for part in (p.strip() for p in value.split(",") if p.strip()):
            if "=" not in part:
                raise ValueError(f"expected 'SOURCE=TARGET' pairs, got {part!r}")
            a, b = part.split("=", 1)
            items.append((a.strip(), b.strip()))
    else:
        raise ValueError(f"expected a table of bone names like {{ \"mixamorig:Hips\" = "
                         f"\"Hips\" }}, got {value!r}")
    if not all(isinstance(a, str) and a and isinstance(b, str) and b for a, b in items):
        raise ValueError("expected bone names (non-empty strings) in the map")
    return tuple((a, b) for a, b in items)


def parse_fraction(value: Any) -> float:
    """``0.9`` or ``"90%"`` -> 0.9, in ``[0, 1]``."""
    if isinstance(value, str) and value.strip().endswith("%"):
        try:
            value = float(value.strip()[:-1]) / 100.0
        except ValueError:
            raise ValueError(f"expected a percentage like '90%', got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value <= 1:
        raise ValueError(f"expected a fraction in [0, 1] or a percentage like '90%', got "
                         f"{value!r}")
    return float(value)


@dataclass(frozen=True)
class MergeOptions:
    """Settings of the merge pass."""

    clips: tuple[Asset, ...] = option((), kind="files", key="clips", metavar="CLIPS",
                                      help="The files whose clips are merged (glTF, BVH, FBX).",
                                      example=["walk.glb", "run.glb"], cli_argument=True)
    bone_map: tuple[tuple[str, str], ...] = option(
        (), key="map", kind="value", parse=parse_map, metavar="SRC=DST,...", toml_default={},
        type_note="table of source bone name = base bone name",
        help="Bone names to pair before matching by name: { \"mixamorig:Hips\" = \"Hips\" }.",
        example={"mixamorig:Hips": "Hips"})
    min_match: float = option(DEFAULT_MIN_MATCH, kind="value", parse=parse_fraction,
                              type_note="fraction or percentage", range_note="0 to 1 (0% to "
                              "100%)", toml_default="90%",
                              help="Refuse a clip whose animated bones are matched less than "
                                   "this.")
    prefix: str = option("none", choices=PREFIXES,
                         help="'file': name each merged clip '<file stem>|<clip>'.")
    on_conflict: str = option("rename", choices=ON_CONFLICT,
                              help="A merged clip whose name is taken: rename it (Walk_2), "
                                   "replace the existing clip, or stop with an error.")
    no_scale_travel: bool = option(False, help="Keep the hips' travel as authored instead of "
                                               "scaling it by the leg-length ratio.")
    names: tuple[str, ...] = field(default=(), repr=False)  # file names for clips without one

    def __post_init__(self) -> None:
        if isinstance(self.bone_map, Mapping | str):
            object.__setattr__(self, "bone_map", parse_map(self.bone_map))
        if isinstance(self.min_match, str):
            object.__setattr__(self, "min_match", parse_fraction(self.min_match))
        if isinstance(self.clips, list):
            object.__setattr__(self, "clips", tuple(self.clips))

    def problems(self) -> list[str]:
        out = []
        if not self.clips:
            out.append("no clip files given")
        if not all(isinstance(a, Asset) for a in self.clips):
            out.append("expected loaded assets as clips (the pipeline loads the files)")
        if isinstance(self.min_match, bool) or not (0 <= self.min_match <= 1):
            out.append(f"expected --min-match in [0, 1], got {self.min_match!r}")
        if self.prefix not in PREFIXES:
            out.append(f"expected --prefix in {', '.join(PREFIXES)}, got {self.prefix!r}")
        if self.on_conflict not in ON_CONFLICT:
            out.append(f"expected --on-conflict in {', '.join(ON_CONFLICT)}, got "
                       f"{self.on_conflict!r}")
        return out


@dataclass
class MergedClip:
    source: str
    name: str
    mode: str  # "remapped" (lossless) or "reexpressed"
    matched: int
    animated: int
    travel_scale: float
    conflict: str = ""

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class MergedFile:
    file: str
    match: BoneMatch
    rest_differs: list[str]
    clips: list[MergedClip]

    def as_dict(self) -> dict[str, Any]:
        return {"file": self.file, **self.match.as_dict(), "rest_differs": self.rest_differs,
                "clips": [c.as_dict() for c in self.clips]}


@dataclass
class MergeReport:
    files: list[MergedFile]
    clips_before: int
    clips_after: int

    def as_dict(self) -> dict[str, Any]:
        return {"files": [f.as_dict() for f in self.files], "clips_before": self.clips_before,
                "clips_after": self.clips_after}


def _animated_bones(asset: Asset, clip: Clip) -> set[int]:
    out = set()
    for tr in clip.tracks:
        if tr.path != "weights":
            b = asset.scene.bone_of_node(tr.node)
            if b is not None:
                out.add(b)
    return out


def _unique(name: str, taken: set[str]) -> str:
    k = 2
    while f"{name}_{k}" in taken:
        k += 1
    return f"{name}_{k}"


def run(asset: Asset, options: MergeOptions | None = None) -> tuple[Asset, MergeReport]:
    """Merge the clips of ``options.clips`` onto ``asset``; returns the new asset and report.

    Raises UsageError (exit 2) for bad options, a map naming unknown bones, a file matching no
    bone, a clip whose matched share is under ``min_match``, or a name conflict with
    ``on_conflict = "error"``. Checks every file and clip before merging any.
    """
    options = options or MergeOptions()
    problems = list(options.problems())
    if problems:
        raise UsageError(f"{NAME}: " + "; ".join(problems))
    base = asset.scene
    targets = {t for _, t in options.bone_map}
    unknown = sorted(t for t in targets if base.get(t) is None)
    if unknown:
        raise UsageError(f"{NAME}: map names base bones the asset does not have: "
                         f"{', '.join(unknown)}")
    base_leg = leg_length(base, find_hips(base))
    base_rest = rest_frames(base, asset.skeletons)
    plans: list[tuple[Any, ...]] = []
    errors: list[str] = []
    rest_by_file: dict[str, list[str]] = {}
    for k, src in enumerate(options.clips):
        stem = (options.names[k] if k < len(options.names) else "") or src.source_stem \
            or f"clips{k + 1}"
        rest_by_file[stem] = _plan_file(options, stem, src, base, base_leg, base_rest, plans,
                                        errors)
    if errors:  # bad input (exit 2): the files do not fit this base
        raise UsageError(f"{NAME}: " + "; ".join(errors))

    clips = list(asset.clips)
    taken = {c.name for c in clips}
    files: dict[str, MergedFile] = {}
    conflicts = []
    for stem, src, match, (src_rest, rest_differs), ratio, clip, animated, matched in plans:
        name = f"{stem}|{clip.name}" if options.prefix == "file" else clip.name
        conflict = ""
        if name in taken:
            if options.on_conflict == "error":
                conflicts.append(f"{stem}: clip {name!r} is already taken")
                continue
            if options.on_conflict == "rename":
                new = _unique(name, taken)
                conflict = f"renamed from {name!r}"
                name = new
            else:
                conflict = "replaced"
        moved, mode = _moved_clip(asset, src, base, base_rest, match, src_rest, rest_differs,
                                  ratio, clip, name)
        if conflict == "replaced":
            clips[[c.name for c in clips].index(name)] = moved
        else:
            clips.append(moved)
        taken.add(name)
        entry = files.setdefault(stem, MergedFile(stem, match, rest_by_file[stem], []))
        entry.clips.append(MergedClip(clip.name, name, mode, matched, len(animated), ratio,
                                      conflict))
    if conflicts:
        raise UsageError(f"{NAME}: " + "; ".join(conflicts) + " (on-conflict error; use "
                        "--prefix file or --on-conflict rename|replace)")
    out = asset.with_clips(clips).sharing_accessors()
    return out, MergeReport(list(files.values()), len(asset.clips), len(clips))


def _plan_file(options: MergeOptions, stem: str, src: Asset, base: Skeleton,
               base_leg: float | None, base_rest: Any, plans: list[tuple[Any, ...]],
               errors: list[str]) -> list[str]:
    """Match one clip file's bones onto the base and plan each of its clips (appended to
    ``plans``; every reason it cannot be merged to ``errors``); returns the names of its bones
    whose rest differs from the base's."""
    overrides = {a: b for a, b in options.bone_map if src.scene.get(a) is not None}
    match = match_bones(src.scene, base, overrides)
    if not match.pairs:
        errors.append(f"{stem}: no bone matches the base's ({len(src.scene.names)} bones "
                      f"such as {', '.join(src.scene.names[:3])}; the base has "
                      f"{', '.join(base.names[:3])}, ...): give a map")
        return []
    src_rest = rest_frames(src.scene, src.skeletons)
    differs: set[str] = set()
    ratio = 1.0
    if not options.no_scale_travel:
        src_leg = leg_length(src.scene, find_hips(src.scene))
        if base_leg and src_leg:
            ratio = base_leg / src_leg
            if abs(ratio - 1.0) <= SAME_RATIO:
                ratio = 1.0
    for clip in src.clips:
        animated = _animated_bones(src, clip)
        matched = len(animated & set(match.source_to_target))
        if animated and matched / len(animated) < options.min_match:
            errors.append(f"{stem}: clip {clip.name!r} drives {len(animated)} bones, "
                          f"{matched} matched ({matched / len(animated):.0%}) < min-match "
                          f"{options.min_match:.0%}")
        bones = rests_differ(src.scene, base, match, clip, src_rest, base_rest)
        differs.update(bones)
        plans.append((stem, src, match, (src_rest, bones), ratio, clip, animated, matched))
    return sorted(differs, key=src.scene.names.index)


def _moved_clip(asset: Asset, src: Asset, base: Skeleton, base_rest: Any, match: Any,
                src_rest: Any, rest_differs: list[str], ratio: float, clip: Clip,
                name: str) -> tuple[Clip, str]:
    """``clip`` of ``src`` on the base's nodes as ``name``: its tracks moved as they are when
    the rests match (lossless), else re-expressed; morph weights go to matched nodes whose
    mesh has as many targets. Returns the clip and how it was moved."""
    remapped = remap_clip(clip, src.scene, base, match, name=name)
    weights = [tr for tr in remapped.tracks if tr.path == "weights"
               and tr.node < len(asset.morph_target_counts)
               and asset.morph_target_counts[tr.node] == tr.width]
    if rest_differs or ratio != 1.0:
        moved = reexpress_clip(clip, src.scene, base, match, ratio, name=name,
                               source_rest=src_rest, target_rest=base_rest).clip
        return moved.with_tracks([*moved.tracks, *weights]), "reexpressed"
    return remapped.with_tracks(
        [*(tr for tr in remapped.tracks if tr.path != "weights"), *weights]), "remapped"


def report_lines(data: dict[str, Any]) -> list[str]:
    """The CLI's text report: per file the bone match, per clip where it went."""
    lines = []
    for f in data["files"]:
        un_s, un_t = f["unmatched_source"], f["unmatched_target"]
        lines.append(f"merge {f['file']}: {len(f['matched'])} bones matched; unmatched in the "
                     f"file: {', '.join(un_s[:8]) or 'none'}{' ...' if len(un_s) > 8 else ''}; "
                     f"in the base: {', '.join(un_t[:8]) or 'none'}"
                     f"{' ...' if len(un_t) > 8 else ''}")
        if f["rest_differs"]:
            lines.append(f"  rest pose differs for {', '.join(f['rest_differs'][:8])}"
                         f"{' ...' if len(f['rest_differs']) > 8 else ''}: clips re-expressed")
        for c in f["clips"]:
            extra = f", {c['conflict']}" if c["conflict"] else ""
            scale = f", travel x{c['travel_scale']:.4g}" if c["travel_scale"] != 1.0 else ""
            lines.append(f"  {c['source']!r} -> {c['name']!r}: {c['mode']}, {c['matched']}/"
                         f"{c['animated']} bones{scale}{extra}")
    lines.append(f"merge: {data['clips_before']} -> {data['clips_after']} clips")
    return lines
