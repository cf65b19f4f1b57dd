"""retarget: play the clips of one rig on another with other names, rest poses and proportions.

Result: ``animtool retarget walk.bvh character.glb -o out.glb`` -> the TARGET asset (its meshes,
skins and nodes) with SOURCE's clips (glTF, BVH or FBX) played on its rig; the asset flowing
through a pipeline or ``batch`` is the source, so a folder of BVH goes onto one character.

How (:mod:`animtool.core.retarget` for the math):

1. **Bone map** (``map``): ``auto`` finds the humanoid profile on both rigs
   (:func:`animtool.core.humanoid_map.map_humanoid`: hips, spine and neck chains, head,
   shoulders, arms, hands, legs, feet, toes; fingers are not mapped). A table (``role = {
   source = [...], target = [...] }``, the form :func:`map_toml` writes) overrides roles of the
   auto map, or is the whole map for a rig auto cannot map (a fox, a robot arm; any role name
   maps one bone onto one). A rig auto cannot map and no table covers is a
   :class:`NotHumanoidError` (exit 2) naming the bones it could not place.
2. **References** (``source_rest`` / ``target_rest``): ``tpose`` (default) the bind pose with
   every mapped limb and the spine swung onto a T-pose, so T-pose and A-pose rigs match;
   ``bind`` the bind pose as it is; ``rest`` the nodes' rest; a frame index: that frame of the
   clip (source) or of the target's first clip.
3. **Rotations**: each mapped target bone takes its source bone's world rotation change from
   the reference, with the rigs' facing and up aligned; chains of other lengths spread it;
   unmapped bones keep their reference local rotation.
4. **Travel**: the hips' path scaled by the ratio of leg lengths (``no_scale_travel``: not),
   the ground clearance of the feet kept.

**Lossy by construction** (a new animation for another skeleton); exact where the rigs agree:
onto its own rig a clip comes back to float precision. The target's own clips are replaced by
the retargeted ones. ``foot_lock``: run the ``foot_lock`` pass after this one (a pipeline
``retarget`` then ``foot_lock``; this pass does not import it); the report marks it.

The report gives per clip the frames, the travel ratio and lift, and the error measure of
:func:`animtool.metrics.retarget_direction_error` (per group limbs and spine: median, 99th
percentile, max angle in degrees between each mapped bone's direction in source and result,
each rig in its own rest-aligned axes), and the map with the bones left unplaced.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from animtool.core import retarget as rt
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track, bake_tracks
from animtool.core.humanoid_map import (
    PROFILE,
    HumanoidMap,
    MapError,
    map_humanoid,
    map_to_toml,
    parse_map,
)
from animtool.core.skeleton import Skeleton
from animtool.errors import PassError, UsageError
from animtool.metrics import retarget_direction_error
from animtool.options import option

NAME = "retarget"

DEFAULT_REST = "tpose"
REST_WORDS = ("tpose", "bind", "rest")
DEFAULT_MAP = "auto"


class NotHumanoidError(PassError):
    """A rig ``auto`` cannot map and no ``map`` table covers: exit 2 (give ``--map``)."""

    exit_code = 2


def _parse_rest(value: Any) -> str | int:
    if isinstance(value, bool):
        raise ValueError(f"expected tpose, bind, rest or a frame index, got {value!r}")
    if isinstance(value, int):
        if value < 0:
            raise ValueError(f"expected a frame index >= 0, got {value}")
        return value
    if isinstance(value, str):
        if value in REST_WORDS:
            return value
        if value.isdigit():
            return int(value)
    raise ValueError(f"expected tpose, bind, rest or a frame index, got {value!r}")


def _parse_map(value: Any) -> Any:
    """``"auto"`` or a bone-map table (``role = { source = [...], target = [...] }``)."""
    if value == "auto":
        return "auto"
    if isinstance(value, Mapping):
        return parse_map(value)
    raise ValueError(f"expected 'auto' or a table role = {{ source = [bones], target = "
                     f"[bones] }} (the file --print-map writes), got {value!r}")


@dataclass(frozen=True)
class RetargetOptions:
    """Settings of the retarget pass.

    Attributes:
        target: the rig the clips are played on (an Asset the pipeline loads from its path).
        clips: names of the source clips to retarget; empty: every clip.
        map: ``None`` or ``"auto"`` (auto), or a parsed map table (role -> (source names,
            target names)).
        source_rest, target_rest: ``tpose``, ``bind``, ``rest`` or a frame index.
        no_scale_travel: keep the hips' travel at the source's size.
        foot_lock: run foot_lock after (the pipeline chains it; see the module doc).
    """

    target: Asset | None = option(
        None, kind="file", metavar="TARGET",
        help="The rig to play the clips on (glTF, BVH or FBX); the output is this asset with "
             "the retargeted clips in place of its own.", cli_argument=True)
    clips: tuple[str, ...] = option((), key="clip", metavar="NAME", example=["Walk"],
                                    help="Source clips to retarget (repeatable); default: all.")
    map: Any = option(
        None, kind="value", parse=_parse_map, metavar="FILE", default_text=DEFAULT_MAP,
        cli_parse="animtool.cli.readers:toml_map_file",
        cli_help="Bone map: auto (the humanoid profile by name and shape on both rigs) or a "
                 "TOML map file (what --print-map writes) whose roles override auto's, or the "
                 "whole map for a rig auto cannot map.",
        type_note="'auto' or a table role = { source = [bones], target = [bones] }",
        example={"hips": {"source": ["Hips"], "target": ["pelvis"]}},
        help="Bone map: auto (the humanoid profile by name and shape on both rigs) or a table "
             "of roles (what --print-map writes) overriding auto's, or the whole map for a "
             "rig auto cannot map.")
    source_rest: Any = option(
        DEFAULT_REST, kind="value", parse=_parse_rest, metavar="FRAME|bind|tpose|rest",
        type_note="tpose, bind, rest or a frame index", example="bind",
        help="The source's reference pose: tpose (its bind pose with limbs and spine swung "
             "onto a T-pose), bind, rest (the nodes' rest) or a frame index of the clip.")
    target_rest: Any = option(
        DEFAULT_REST, kind="value", parse=_parse_rest, metavar="FRAME|bind|tpose|rest",
        type_note="tpose, bind, rest or a frame index", example="bind",
        help="The target's reference pose, as for --source-rest (a frame of its first clip).")
    no_scale_travel: bool = option(
        False, help="Keep the hips' travel at the source's size (default: scaled by the ratio "
                    "of leg lengths).")
    foot_lock: bool = option(
        False, help="Hold planted feet after retargeting: runs the foot-lock pass after this "
                    "one (in a pipeline: a foot_lock pass after retarget).")
    print_map: str | None = option(
        None, kind="output", from_report="map_toml", metavar="PATH",
        help="Write the bone map as TOML to PATH (to edit and give back with --map).")

    def __post_init__(self) -> None:
        if isinstance(self.clips, list):
            object.__setattr__(self, "clips", tuple(self.clips))

    def problems(self) -> list[str]:
        out = []
        # an unset target is not a problem here: a pipeline checks the options before it
        # loads the file options' paths; run() says so when it is still unset
        if self.target is not None and not isinstance(self.target, Asset):
            out.append(f"target: expected a loaded asset, got {type(self.target).__name__}")
        if not isinstance(self.clips, tuple) or not all(isinstance(c, str) and c
                                                        for c in self.clips):
            out.append(f"clip: expected clip names, got {self.clips!r}")
        if self.map not in (None, "auto"):
            try:
                _check_map(self.map)
            except ValueError as exc:
                out.append(f"map: {exc}")
        for name in ("source_rest", "target_rest"):
            v = getattr(self, name)
            if not ((isinstance(v, str) and v in REST_WORDS) or
                    (isinstance(v, int) and not isinstance(v, bool) and v >= 0)):
                out.append(f"{name}: expected tpose, bind, rest or a frame index, got {v!r}")
        for name in ("no_scale_travel", "foot_lock"):
            if not isinstance(getattr(self, name), bool):
                out.append(f"{name}: expected true or false, got {getattr(self, name)!r}")
        return out


def _check_map(value: Any) -> None:
    if not isinstance(value, Mapping):
        raise ValueError(f"expected 'auto' or a table, got {value!r}")
    for role, pair in value.items():
        ok = isinstance(pair, tuple) and len(pair) == 2 and all(
            isinstance(side, tuple) and all(isinstance(n, str) for n in side) for side in pair)
        if not ok:
            parse_map({role: pair})  # raises the table form's message


# ---------------------------------------------------------------------------- report
@dataclass
class ClipReport:
    """One retargeted clip. Angles in degrees, lengths in target scene units."""

    name: str
    frames: int
    duration: float  # s
    ratio: float
    lift: float
    error: dict[str, dict[str, float]]
    tracks: int

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class RetargetReport:
    """What retarget did: the map, the bones it left alone and the error per clip."""

    source_rig_height: float
    target_rig_height: float
    map: dict[str, dict[str, list[str]]]
    unmapped_roles: list[str]
    unplaced: dict[str, list[str]]
    clips: list[ClipReport] = field(default_factory=list)
    then: list[str] = field(default_factory=list)
    seconds: float = 0.0
    map_toml: str = ""
    then_reports: dict[str, Any] = field(default_factory=dict)  # filled by the pipeline

    def as_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k != "clips"}
        out["clips"] = [c.as_dict() for c in self.clips]
        return out


# ---------------------------------------------------------------------------- mapping
def rig_of(asset: Asset) -> Skeleton:
    """The skeleton retargeted: the one with the most bones, or the scene for node-animated
    rigs (no skin)."""
    if asset.skeletons:
        return max(asset.skeletons, key=lambda s: s.bone_count)
    return asset.scene


def _base_world(sk: Skeleton, rest: str | int, clip: Clip | None, which: str) -> np.ndarray:
    if rest in ("tpose", "bind"):
        return rt.bind_world(sk)
    if rest == "rest":
        return sk.rest_world_matrices()
    if clip is None:
        raise UsageError(f"{NAME}: {which}_rest: a frame index needs a clip, and the {which} "
                         f"has none; expected tpose, bind or rest")
    times = clip.key_times()
    if int(rest) >= len(times):
        raise UsageError(f"{NAME}: {which}_rest: expected a frame index below {len(times)} "
                         f"(clip {clip.name!r}), got {rest}")
    pose = clip.sample(sk, times[int(rest):int(rest) + 1])
    return sk.world_matrices(pose.translation, pose.rotation, pose.scale)[0]


def _roles(sk: Skeleton, base: np.ndarray, table: Mapping[str, Any] | None, side: int,
           which: str) -> tuple[dict[str, tuple[int, ...]], HumanoidMap | None]:
    """The role map of one rig: auto's, with the table's roles over it (``side`` 0: source
    names, 1: target names)."""
    auto: HumanoidMap | None = None
    error: MapError | None = None
    try:
        auto = map_humanoid(sk, base[:, :3, 3])
    except MapError as exc:
        error = exc
    roles: dict[str, tuple[int, ...]] = dict(auto.roles) if auto else {}
    if table:
        missing = []
        for role, pair in table.items():
            names = pair[side]
            idx = []
            for n in names:
                b = sk.get(n)
                if b is None:
                    missing.append(n)
                else:
                    idx.append(b)
            if idx:
                roles[role] = tuple(idx)
            else:
                roles.pop(role, None)
        if missing:
            raise UsageError(f"{NAME}: map: no {which} bone named "
                             f"{', '.join(map(repr, missing))}")
    if error is not None and not (table and roles.get("hips")):
        raise NotHumanoidError(f"{NAME}: the {which} rig is not a humanoid auto can map: "
                               f"{error}; give a map table for it (--map map.toml)")
    if not roles.get("hips"):
        raise NotHumanoidError(f"{NAME}: map: the {which} rig's table has no hips role")
    return roles, auto


def map_toml(source: Asset, options: RetargetOptions) -> str:
    """The bone map retarget would use, as TOML to edit and pass back with ``--map`` (what
    ``--print-map`` prints). Raises like :func:`run` when a rig cannot be mapped."""
    src_sk, dst_sk, src_roles, dst_roles, _, _ = _setup(source, options)
    return _toml(src_sk, dst_sk, src_roles, dst_roles)


def _toml(src_sk: Skeleton, dst_sk: Skeleton, src_roles: Mapping[str, tuple[int, ...]],
          dst_roles: Mapping[str, tuple[int, ...]]) -> str:
    roles = [*PROFILE, *sorted((set(src_roles) | set(dst_roles)) - set(PROFILE))]
    pairs = {r: (tuple(src_sk.names[b] for b in src_roles.get(r, ())),
                 tuple(dst_sk.names[b] for b in dst_roles.get(r, ()))) for r in roles}
    return map_to_toml(pairs)


def _setup(source: Asset, options: RetargetOptions) -> tuple[Any, ...]:
    problems = options.problems()
    if problems:
        raise UsageError(f"{NAME}: " + "; ".join(problems))
    target = options.target
    if not isinstance(target, Asset):
        raise UsageError(f"{NAME}: target: expected the target rig (TARGET), got none")
    src_sk, dst_sk = rig_of(source), rig_of(target)
    table = None if options.map in (None, "auto") else options.map
    first_src = source.clips[0] if source.clips else None
    first_dst = target.clips[0] if target.clips else None
    src_base = _base_world(src_sk, options.source_rest, first_src, "source")
    dst_base = _base_world(dst_sk, options.target_rest, first_dst, "target")
    src_roles, _ = _roles(src_sk, src_base, table, 0, "source")
    dst_roles, dst_auto = _roles(dst_sk, dst_base, table, 1, "target")
    return src_sk, dst_sk, src_roles, dst_roles, dst_base, dst_auto


# ---------------------------------------------------------------------------- run
def retarget(asset: Asset, options: RetargetOptions) -> Asset:
    """The target asset with ``asset``'s clips on its rig (see :func:`run` for the report)."""
    return run(asset, options)[0]


def run(asset: Asset, options: RetargetOptions) -> tuple[Asset, RetargetReport]:
    """Retarget the clips of ``asset`` (the source) onto ``options.target``."""
    start = time.perf_counter()
    src_sk, dst_sk, src_roles, dst_roles, dst_base, dst_auto = _setup(asset, options)
    target: Asset = options.target  # type: ignore[assignment]  # _setup checked it
    names = options.clips or tuple(c.name for c in asset.clips)
    if not names:
        raise PassError(f"{NAME}: the source has no clips to retarget")
    clips = [asset.clip(n) for n in names]  # UsageError naming the clips when absent
    dst_ref = rt.reference(dst_sk, dst_roles, dst_base, options.target_rest == "tpose")
    pairing = rt.pair_roles(src_roles, dst_roles)
    if not pairing.single and not pairing.chains:
        raise NotHumanoidError(f"{NAME}: no role is mapped on both rigs; give a map table")
    fixed_src = None
    if not isinstance(options.source_rest, int):
        fixed_src = rt.reference(src_sk, src_roles,
                                 _base_world(src_sk, options.source_rest, None, "source"),
                                 options.source_rest == "tpose")
    out_clips = []
    reports = []
    for clip in clips:
        src_ref = fixed_src or rt.reference(
            src_sk, src_roles, _base_world(src_sk, options.source_rest, clip, "source"), False)
        times = clip.key_times()
        if len(times) == 0:
            raise PassError(f"{NAME}: clip {clip.name!r} has no keys")
        pose = clip.sample(src_sk, times)
        src_world = src_sk.world_matrices(pose.translation, pose.rotation, pose.scale)
        res = rt.retarget_pose(src_sk, src_world, src_ref, dst_sk, dst_ref, pairing, src_roles,
                               dst_roles, scale_travel=not options.no_scale_travel)
        tracks: list[Track] = bake_tracks(dst_sk, times, res.pose, bones=res.bones,
                                          paths=("rotation",))
        if res.hips is not None:
            tracks += bake_tracks(dst_sk, times, res.pose, bones=[res.hips],
                                  paths=("translation",))
        out_clips.append(Clip(clip.name, tuple(tracks), clip.extras))
        pairs = rt.direction_pairs(src_roles, src_ref, dst_roles, dst_ref)
        used = sorted({b for *_, s_pair, t_pair in pairs for b in t_pair})
        dst_world = np.zeros((len(times), dst_sk.bone_count, 4, 4))  # only what is measured
        if used:
            part = np.zeros((len(times), len(used), 4, 4))
            part[..., :3, 3] = rt.positions(dst_sk, res.pose, used)
            dst_world[:, used] = part
        error = retarget_direction_error(src_world, src_ref.axes, dst_world, dst_ref.axes, pairs)
        reports.append(ClipReport(name=clip.name, frames=len(times), duration=clip.duration,
                                  ratio=res.ratio, lift=res.lift, error=error,
                                  tracks=len(tracks)))
    unplaced: dict[str, list[str]] = {}
    if dst_auto is not None:
        unplaced = {k: [dst_sk.names[b] for b in v] for k, v in dst_auto.unplaced.items() if v}
    mapped = {r: {"source": [src_sk.names[b] for b in src_roles[r]],
                  "target": [dst_sk.names[b] for b in dst_roles[r]]}
              for r in dst_roles if r in src_roles}
    report = RetargetReport(
        source_rig_height=src_sk.rig_height(), target_rig_height=dst_sk.rig_height(),
        map=mapped, unmapped_roles=[r for r in PROFILE if r not in mapped], unplaced=unplaced,
        clips=reports, then=["foot_lock"] if options.foot_lock else [],
        seconds=time.perf_counter() - start,
        map_toml=_toml(src_sk, dst_sk, src_roles, dst_roles))
    return target.with_clips(out_clips), report


# ---------------------------------------------------------------------------- hooks
COMMAND_HELP = """Retarget: play SOURCE's clips (glTF, BVH, FBX) on TARGET's rig.

The bones are mapped by the humanoid profile (hips, spine, neck, head, arms, hands, legs,
feet, toes; Mixamo, Blender/Rigify, Unreal, VRM, CMU, Kenney/KayKit names, or by shape), each
rig's rest is brought to a T-pose, and every mapped bone takes its source bone's world rotation
change; the hips' travel scales with the legs. The output is TARGET with the retargeted clips.
--print-map writes the map as TOML to edit and give back with --map. Exit 2 for a rig that is
not a humanoid auto can map (the message names the bones it could not place) or a bad option.
"""

PLOT = "animtool.before_after:retarget_png"


def report_lines(data: dict[str, Any]) -> list[str]:
    """The command's text report of :meth:`RetargetReport.as_dict` (plus input/output)."""
    lines = []
    if "input" in data:
        lines.append(f"{data['input']} -> {data.get('output', '')}")
    lines.append(f"mapped {len(data['map'])} roles (rig heights {data['source_rig_height']:.4g}"
                 f" -> {data['target_rig_height']:.4g} scene units)")
    if data["unmapped_roles"]:
        lines.append(f"  roles not on both rigs: {', '.join(data['unmapped_roles'])}")
    for kind, names in data.get("unplaced", {}).items():
        if kind in ("finger", "end", "above"):
            continue
        lines.append(f"  target {kind} bones kept at rest: {', '.join(names[:10])}"
                     + (" ..." if len(names) > 10 else ""))
    width = max([4, *(len(c["name"]) for c in data["clips"])])
    lines.append(f"  {'clip':<{width}}  {'frames':>6}  {'travel x':>8}  {'limbs med/p99 deg':>17}"
                 f"  {'spine med/p99 deg':>17}")
    for c in data["clips"]:
        def fig(group: str, c: dict[str, Any] = c) -> str:
            e = c["error"].get(group)
            return "-" if e is None else f"{e['median']:.2f}/{e['p99']:.2f}"

        lines.append(f"  {c['name']:<{width}}  {c['frames']:>6}  {c['ratio']:>8.3f}  "
                     f"{fig('limbs'):>17}  {fig('spine'):>17}")
    if data.get("then"):
        lines.append(f"then: {', '.join(data['then'])}")
    return lines


def summarize(data: dict[str, Any]) -> dict[str, Any]:
    """Batch summary: clips, and the worst median / 99th percentile over them (degrees)."""
    worst = {"median": 0.0, "p99": 0.0}
    for c in data["clips"]:
        for e in c["error"].values():
            worst["median"] = max(worst["median"], e["median"])
            worst["p99"] = max(worst["p99"], e["p99"])
    return {"clips": len(data["clips"]), **worst}


def describe(summary: dict[str, Any]) -> str:
    return (f"{summary['clips']} clips retargeted, direction error median <= "
            f"{summary['median']:.2f} deg, p99 <= {summary['p99']:.2f} deg")


def write_mode(options: RetargetOptions) -> str | None:
    return None


__all__ = ["NAME", "NotHumanoidError", "RetargetOptions", "RetargetReport", "describe",
           "map_toml", "report_lines", "retarget", "run", "summarize"]
