"""look_at: bake a gaze toward a target into a clip, spread over the head, neck and upper spine.

Result: ``animtool look-at idle.glb -o out.glb --clip Idle --target 0.8,1.7,2`` -> the head's
forward axis points at the point on every frame (within 0.5 degrees when no limit binds), the
turn shared by Head, Neck, Spine2 and Spine1 by weights (1, 0.6, 0.3, 0.15: the head turns
most), each joint's share clamped to its limit; every bone outside the chain is untouched.

**Lossy** by design: the chain's rotation channels are replaced by new LINEAR keys (the clip's
keys plus a 30 Hz grid) that hold the original motion plus the gaze; every other channel, the
clip's timing and its duration are kept exactly as they were.

How, per frame (vectorised over frames; the Python loop runs over the few chain joints):

1. **Pose**: the clip is sampled on the bones from the scene root to the head (forward
   kinematics on that path only). The head's forward axis is head-local: found from the rig
   (the head-local direction of the character's facing, glTF +Z, in the rest pose; snapped to
   a signed axis within 1 degree) or given. The eye is the head's origin plus ``eye_offset``
   (head-local units, like the mesh).
2. **Goal**: the direction from the eye to the target (a fixed point, a node's world position
   per frame, or a track of times and points, linearly interpolated). The turn it needs is the
   angle ``theta`` between the forward axis and that direction. Unity's ``clampWeight``-like
   fade keeps it continuous behind the character: up to the chain's reach (the largest turn
   the limits allow, at most 150 degrees) the goal is the target itself; beyond it the goal's
   angle falls linearly to 0 at 180 degrees (straight behind), so no frame flips from turning
   left to turning right. The global weight times the blend-in/out ramp (smoothstep over the
   given seconds) scales that angle.
3. **Spread** (ozz-animation's look-at, root first so the tip takes what is left): for each
   chain joint, from the upper spine up to the head, the world rotation about the joint that
   makes the eye's forward line pass through the goal is found exactly, eye offset included
   (ozz ``IKAimJob``'s offsetted forward). An ancestor ``k`` turns by ``share_k * alpha``
   (``share_k = w_k / sum(w)``) about that rotation's axis, clamped to its limit by the seed's
   rule (:func:`animtool.core.quat.clamp_angle`: when the angle exceeds MAX, scale x, y, z by
   ``sin(MAX/2) / sin(angle/2)`` and set w to ``cos(MAX/2)``); the joints above it are carried
   along; the tip takes its whole remaining aim, so the goal is reached unless the tip's limit
   binds. ``alpha`` is solved per frame (a few secant steps, vectorised) so that the tip's turn
   is ``share_tip * alpha`` too: every joint's added rotation is exactly its weight share of
   the total, whatever the parallax of a near target; a binding ancestor's shortfall is taken
   up by the joints above it, in proportion to their weights.
4. **Local**: each world-space delta ``R`` becomes the joint's local rotation through its updated
   parent: ``q' = (P'^-1 R P') q``, ``P'`` the parent's world rotation after the deltas of the
   chain joints below it (exact for parents without non-uniform world scale).
5. **Bake**: LINEAR rotation tracks for the chain joints at the clip's key times plus a grid
   (30 Hz by default; grid points within a quarter step of a key are dropped) and the window and
   blend boundaries; the result is measured again by forward kinematics of the baked clip.

The report gives, per clip, the residual angle between the head's forward axis and the target
direction (max and mean over the frames at full weight, and at the midpoints between keys), how
often each joint's limit bound, each joint's largest added rotation and largest frame-to-frame
step, and the solver's frames per second.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from animtool.core import quat, transform
from animtool.core.aim import AXES, aim_rotation
from animtool.core.aim import EPS as _EPS
from animtool.core.aim import angle_between as _angle_between
from animtool.core.aim import facing_axis as detect_forward
from animtool.core.aim import parse_direction as parse_forward
from animtool.core.aim import snap_to_axis as _snap
from animtool.core.aim import unit as _unit
from animtool.core.asset import Asset
from animtool.core.chain import head_chain
from animtool.core.chain import head_chain_candidates as chain_candidates
from animtool.core.clip import Clip, Track, sample_bones, uniform_times
from animtool.core.curves import smoothstep
from animtool.core.curves import window_weights as blend_weights
from animtool.core.rig import Rig
from animtool.core.skeleton import Skeleton
from animtool.core.target import TargetTrack
from animtool.core.target import target_track_from_json as _track_from_json
from animtool.errors import PassError, UsageError
from animtool.options import INLINE, auto_to_empty, names_or_auto, option, show

NAME = "look_at"

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

DEFAULT_WEIGHTS = (1.0, 0.6, 0.3, 0.15)  # head, neck, spine2, spine1 (tip first); unitless
DEFAULT_MAX_ANGLE = 60.0  # deg, every chain joint's limit on its added rotation
DEFAULT_RATE = 30.0  # Hz, the bake grid besides the clip's keys
AUTO_CHAIN_LENGTH = 4  # head, neck and two spine joints (ozz: Head, Spine3, Spine2, Spine1)
FADE_FROM = (math.radians(120.0), math.radians(150.0))  # rad: behind the character the goal
# fades to straight ahead from the chain's reach (kept within these bounds) to 180 degrees,
# where the turn direction is undefined; 120 keeps a joint's step within the target's step
# for default weights, 150 leaves the last 30 degrees to fade over
LIMIT_MARGIN = 1e-6  # rad (0.00006 deg): limits are applied this much inside the given angle,
# so float32 storage and LINEAR interpolation between keys never cross them
SHARE_ITERATIONS = 8  # secant steps at most for the turn that makes the shares exact
SHARE_TOLERANCE = 1e-10  # rad: the tip's turn within this of its share ends the iteration
SHARE_MIN_TURN = math.radians(0.01)  # rad: frames turning less are left out of share_error
GRID_GAP = 0.25  # of a grid step: grid points closer than this to a clip key are dropped
MIN_GAP = 1e-4  # s: added bake times closer than this to a key or to each other are dropped


# ---------------------------------------------------------------------------- options
def target_track_from_json(data: Any) -> TargetTrack:
    """A :class:`TargetTrack` from ``{"times": [t, ...], "points": [[x, y, z], ...]}``.

    Raises UsageError (prefixed ``look_at:``) saying what was expected and what was found.
    """
    return _track_from_json(data, NAME)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


TRACK_TYPE = "table { times = [s, ...], points = [[x, y, z], ...] }"
TRACK_EXAMPLE = {"times": [0.0, 1.0], "points": [[0.0, 1.6, 2.0], [1.0, 1.6, 2.0]]}


@dataclass(frozen=True)
class LookAtOptions:
    """Settings of the look_at pass.

    Attributes:
        clip: name of the clip to process (required).
        target: a fixed world point ``(x, y, z)``, scene units; or
        target_node: the name of a node whose world position (animated by the clip) is looked
            at; or
        target_track: a :class:`TargetTrack`. Exactly one of the three.
        chain: chain bone names from the head down (tip first: head, neck, spine2, spine1);
            empty: found on the rig (head, neck and the two spine joints below it).
        weights: per chain joint, tip first (default 1, 0.6, 0.3, 0.15; longer chains halve);
            joint ``k`` gets the fraction ``w_k / sum(w)`` of the turn. Each > 0.
        weight: global weight, 0..1 (0: no change, 1: the full gaze).
        max_angle: every chain joint's limit on its added rotation, degrees, (0, 180].
        limits: per bone name, a limit in degrees overriding ``max_angle``.
        forward: the head-local forward axis: ``auto`` (found from the rest pose), ``+x``,
            ``-x``, ``+y``, ``-y``, ``+z``, ``-z``, or a vector.
        eye_offset: the eyes relative to the head, head-local (the head node's units).
        blend_in, blend_out: seconds of smoothstep ramp after ``start`` / before ``end``.
        start, end: the window the gaze is applied in, seconds (default the clip's range).
        new_name: write the result as a new clip of this name and keep the original.
        rate: Hz of the bake grid besides the clip's own keys (default 30).
    """

    clip: str = option("", required=True, metavar="NAME", toml_default=None, example="Idle",
                       help="The clip to process.")
    target: tuple[float, float, float] | None = option(
        None, unit="scene units", exclusive="target", exclusive_required=True,
        default_text="one of the three targets is required", example=[0.0, 1.6, 2.0],
        help="A fixed world point to look at, [x, y, z] in scene units (glTF: +Y up, +Z "
        "forward); one of target, target_node, target_track.")
    target_node: str | None = option(
        None, metavar="NODE", exclusive="target", default_text="see target", example="Target",
        help="Look at this node's world position on every frame (animated by the clip, so a "
        "moving node is followed). It must not move with the chain.")
    target_track: TargetTrack | None = option(
        None, parse=lambda v: parse_target_track(v), metavar="FILE", exclusive="target",
        cli_parse="animtool.cli.readers:json_file", type_note=TRACK_TYPE,
        default_text="see target", example=TRACK_EXAMPLE,
        help="Look at points over time, linearly interpolated and held before the first and "
        "after the last time. " + INLINE,
        cli_help='Look at points over time: a JSON file {"times": [s, ...], "points": [[x, y, '
        'z], ...]}, linearly interpolated and held before the first and after the last time.')
    chain: tuple[str, ...] = option(
        (), kind="value", parse=names_or_auto, to_field=auto_to_empty, toml_default="auto",
        metavar="auto|HEAD,NECK,...", type_note="'auto' or an array of bone names",
        help="Chain bones from the head down (tip first), e.g. [\"Head\", \"Neck\", "
        "\"Spine2\", \"Spine1\"]; auto finds head, neck and two spine joints (Mixamo, "
        "Blender, Fox b_Head_05/b_Neck_04 ...).")
    weights: tuple[float, ...] = option(
        (), toml_default=None, metavar="W,W,...", default_text="1, 0.6, 0.3, 0.15, then halving",
        example=[1.0, 0.6, 0.3],
        help="Per chain joint, tip first; a joint turns w / sum(w) of the gaze. Each > 0.")
    weight: float = option(1.0, minimum=0.0, maximum=1.0, help="Global weight of the gaze.")
    max_angle: float = option(
        DEFAULT_MAX_ANGLE, unit="degrees", minimum=0.0, min_open=True, maximum=180.0,
        help="Limit on each chain joint's added rotation (the angle is cut to this, the axis "
        "kept).")
    limits: Mapping[str, float] = option(
        kind="value", default_factory=dict, parse=lambda v: parse_limits(v), toml_default=None,
        metavar="FILE", cli_parse="animtool.cli.readers:json_file",
        type_note="table of bone name to degrees", range_note="(0, 180]",
        default_text="every joint: max_angle", example={"Head": 70.0, "Neck": 45.0},
        help="Per-joint limits in degrees, e.g. { Head = 70, Neck = 45 }; joints not listed "
        "use max_angle. " + INLINE,
        cli_help='Per-joint limits, a JSON file {"Head": 70, "Neck": 45} in degrees; joints '
        "not listed use --max-angle.")
    forward: str | tuple[float, float, float] = option(
        "auto", kind="value", parse=lambda v: parse_forward(v, "[x, y, z]"), metavar="AXIS",
        type_note="'auto', an axis or [x, y, z]",
        help="The head-local forward axis: auto (the head-local direction of the character's "
        "facing, +Z, in the rest pose), +x, -x, +y, -y, +z, -z or [x, y, z].")
    eye_offset: tuple[float, float, float] = option(
        (0.0, 0.0, 0.0), unit="head-local units",
        help="The eyes relative to the head, [x, y, z] in head-local units (the head node's "
        "own space, as the mesh is).")
    blend_in: float = option(
        0.0, unit="s", minimum=0.0,
        help="Seconds of smoothstep ramp from no gaze to the full gaze after start.")
    blend_out: float = option(
        0.0, unit="s", minimum=0.0,
        help="Seconds of smoothstep ramp back to no gaze before end.")
    start: float | None = option(None, unit="s", default_text="the clip's start", example=0.5,
                                 help="Where the gaze starts, within the clip.")
    end: float | None = option(None, unit="s", default_text="the clip's end", example=1.5,
                               help="Where the gaze ends, within the clip.")
    new_name: str | None = option(
        None, key="as", metavar="NEW_CLIP_NAME", default_text="the clip is changed in place",
        example="Idle_look",
        help="Write the result as a new clip of this name and keep the original.")
    rate: float = option(DEFAULT_RATE, unit="Hz", minimum=0.0, min_open=True,
                         help="Bake grid, besides the clip's own keys.")

    def __post_init__(self) -> None:
        for name in ("chain", "weights"):
            if isinstance(getattr(self, name), list):
                object.__setattr__(self, name, tuple(getattr(self, name)))
        for name in ("target", "eye_offset"):
            value = getattr(self, name)
            if isinstance(value, list | np.ndarray):
                object.__setattr__(self, name, tuple(float(v) for v in value))
        if isinstance(self.forward, list | np.ndarray):
            object.__setattr__(self, "forward", tuple(float(v) for v in self.forward))

    def problems(self) -> list[str]:
        """Every reason these options cannot be used (empty when they are fine)."""
        out = []
        if not isinstance(self.clip, str) or not self.clip:
            out.append(f"clip: expected a clip name, got {self.clip!r}")
        given = [n for n in ("target", "target_node", "target_track")
                 if getattr(self, n) is not None]
        if len(given) != 1:
            out.append("target: expected exactly one of target (a point), target_node, "
                       f"target_track, got {', '.join(given) if given else 'none'}")
        if self.target is not None and not _vector_ok(self.target):
            out.append(f"target: expected three finite numbers, got {self.target!r}")
        if self.target_node is not None and not (
                isinstance(self.target_node, str) and self.target_node):
            out.append(f"target_node: expected a node name, got {self.target_node!r}")
        if self.target_track is not None:
            if isinstance(self.target_track, TargetTrack):
                out += self.target_track.problems()
            else:
                out.append(f"target_track: expected a TargetTrack, got "
                           f"{type(self.target_track).__name__}")
        if not isinstance(self.chain, tuple) or not all(
                isinstance(c, str) and c for c in self.chain):
            out.append(f"chain: expected bone names, got {self.chain!r}")
        elif len(set(self.chain)) != len(self.chain):
            dup = sorted({c for c in self.chain if self.chain.count(c) > 1})
            out.append(f"chain: expected each bone once, got {', '.join(map(repr, dup))} twice")
        if not isinstance(self.weights, tuple) or not all(
                _finite(w) and w > 0 for w in self.weights):
            out.append(f"weights: expected positive numbers, got {self.weights!r}")
        elif self.chain and self.weights and len(self.weights) != len(self.chain):
            out.append(f"weights: expected one per chain joint ({len(self.chain)}), got "
                       f"{len(self.weights)}")
        if not (_finite(self.weight) and 0.0 <= self.weight <= 1.0):
            out.append(f"weight: expected a number in [0, 1], got {self.weight!r}")
        if not (_finite(self.max_angle) and 0.0 < self.max_angle <= 180.0):
            out.append(f"max_angle: expected degrees in (0, 180], got {self.max_angle!r}")
        if not isinstance(self.limits, Mapping):
            out.append(f"limits: expected a mapping of bone name to degrees, got "
                       f"{type(self.limits).__name__}")
        else:
            bad = [f"{k!r}: {v!r}" for k, v in self.limits.items()
                   if not (_finite(v) and 0.0 < v <= 180.0)]
            if bad:
                out.append(f"limits: expected degrees in (0, 180], got {', '.join(bad)}")
        if isinstance(self.forward, str):
            if self.forward != "auto" and self.forward.lower() not in AXES:
                out.append(f"forward: expected auto, {', '.join(AXES)} or a vector, got "
                           f"{self.forward!r}")
        elif not _vector_ok(self.forward) or not np.linalg.norm(self.forward) > 0:
            out.append(f"forward: expected a non-zero vector, got {self.forward!r}")
        if not _vector_ok(self.eye_offset):
            out.append(f"eye_offset: expected three finite numbers, got {self.eye_offset!r}")
        for name in ("blend_in", "blend_out"):
            v = getattr(self, name)
            if not (_finite(v) and v >= 0):
                out.append(f"{name}: expected seconds >= 0, got {v!r}")
        for name in ("start", "end"):
            v = getattr(self, name)
            if v is not None and not _finite(v):
                out.append(f"{name}: expected seconds, got {v!r}")
        if self.new_name is not None and not (isinstance(self.new_name, str) and self.new_name):
            out.append(f"new_name: expected a clip name, got {self.new_name!r}")
        if not (_finite(self.rate) and self.rate > 0):
            out.append(f"rate: expected a positive number of Hz, got {self.rate!r}")
        return out


def _finite(v: Any) -> bool:
    return _is_number(v) and math.isfinite(v)


def _vector_ok(v: Any) -> bool:
    return isinstance(v, tuple) and len(v) == 3 and all(_finite(x) for x in v)


# ---------------------------------------------------------------------------- report
@dataclass
class ClipReport:
    """What look_at did to one clip. Angles in degrees, times in seconds.

    ``residual_max`` / ``residual_mean``: angle between the head's forward axis (from the eye)
    and the direction to the target, over the solved frames at full weight (after blend-in,
    before blend-out), measured on the baked clip; ``residual_between_max`` the same at the
    midpoints between those keys. ``goal_residual_max``: the same against the faded and weighted
    goal over every frame (0 up to float error unless the tip's limit bound). ``limit_bound``:
    per joint, the frames where its limit bound; ``max_added``: per joint, the largest added
    rotation (angle between the new and the original local rotation); ``share_error``: over
    the frames where no limit bound and the chain turned, the largest difference between a
    joint's fraction of the total added rotation and its weight share; ``max_step``: per joint,
    the largest change of its local rotation between consecutive baked keys, and
    ``source_max_step`` the same in the input.
    """

    name: str
    output_name: str
    skeleton_root: str
    chain: list[str]
    weights: list[float]
    shares: list[float]
    limits: list[float]
    forward: list[float]
    forward_label: str
    eye_offset: list[float]
    target: str
    window: list[float]
    blend_in: float
    blend_out: float
    reach: float
    frames: int = 0
    full_weight_frames: int = 0
    share_error: float = 0.0
    keys_before: int = 0
    keys_after: int = 0
    residual_max: float = 0.0
    residual_mean: float = 0.0
    residual_between_max: float = 0.0
    worst_time: float | None = None
    goal_residual_max: float = 0.0
    faded_frames: int = 0
    unreachable_frames: int = 0
    limit_bound: dict[str, int] = field(default_factory=dict)
    limit_bound_fraction: dict[str, float] = field(default_factory=dict)
    frames_limited: int = 0
    max_added: dict[str, float] = field(default_factory=dict)
    mean_added: dict[str, float] = field(default_factory=dict)
    max_step: dict[str, float] = field(default_factory=dict)
    source_max_step: dict[str, float] = field(default_factory=dict)
    solve_seconds: float = 0.0
    solve_fps: float = 0.0
    seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class LookAtReport:
    rig_height: float
    options: dict[str, Any]
    clips: list[ClipReport]

    def as_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k != "clips"}
        out["clips"] = [c.as_dict() for c in self.clips]
        return out


# ---------------------------------------------------------------------------- entry points
def look_at(asset: Asset, options: LookAtOptions) -> Asset:
    """The asset with the gaze baked into ``options.clip`` (see :func:`run` for the report)."""
    return run(asset, options)[0]


def run(asset: Asset, options: LookAtOptions) -> tuple[Asset, LookAtReport]:
    """Bake a look-at into one clip of ``asset``; returns the new asset and the report.

    Raises UsageError (bad options, unknown clip, bone or node, a chain that is not one line of
    ancestors, a target node that the chain moves) listing every reason, or PassError when no
    head chain can be found on the rig (with candidates).
    """
    usage = list(options.problems())
    clip: Clip | None = None
    if isinstance(options.clip, str) and options.clip:
        clip = next((c for c in asset.clips if c.name == options.clip), None)
        if clip is None:
            have = ", ".join(repr(c.name) for c in asset.clips) or "none"
            usage.append(f"no clip named {options.clip!r}; the asset has {have}")
    if options.new_name is not None and any(c.name == options.new_name for c in asset.clips):
        usage.append(f"as: the asset already has a clip named {options.new_name!r}")
    if usage or clip is None:
        raise UsageError(f"{NAME}: " + "; ".join(usage))

    rig = _resolve_rig(asset, options)  # raises UsageError / PassError with every reason
    start = clip.start if options.start is None else float(options.start)
    end = clip.end if options.end is None else float(options.end)
    window_problems = []
    if not clip.start - 1e-9 <= start <= clip.end + 1e-9:
        window_problems.append(f"start: expected seconds within the clip's range "
                               f"[{clip.start:g}, {clip.end:g}], got {start:g}")
    if not clip.start - 1e-9 <= end <= clip.end + 1e-9:
        window_problems.append(f"end: expected seconds within the clip's range "
                               f"[{clip.start:g}, {clip.end:g}], got {end:g}")
    if end < start:
        window_problems.append(f"end: expected end >= start, got start {start:g}, end {end:g}")
    elif options.blend_in + options.blend_out > end - start + 1e-9:
        window_problems.append(
            f"blend_in + blend_out: expected at most the window's {end - start:g} s, got "
            f"{options.blend_in:g} + {options.blend_out:g}")
    if window_problems:
        raise UsageError(f"{NAME}: " + "; ".join(window_problems))

    began = time.perf_counter()
    new_clip, report = _Solve(asset, clip, rig, options, start, end).run()
    report.seconds = time.perf_counter() - began
    if options.new_name is not None:
        out = asset.add_clip(new_clip)
    else:
        out = asset.replace_clip(clip.name, new_clip)
    opts = {
        "clip": options.clip,
        "target": list(options.target) if options.target is not None else None,
        "target_node": options.target_node,
        "target_track": None if options.target_track is None else
        f"{len(options.target_track.times)} points",
        "chain": list(options.chain) or "auto",
        "weights": list(options.weights) or None,
        "weight": options.weight,
        "max_angle": options.max_angle,
        "limits": dict(options.limits),
        "forward": options.forward if isinstance(options.forward, str)
        else list(options.forward),
        "eye_offset": list(options.eye_offset),
        "blend_in": options.blend_in, "blend_out": options.blend_out,
        "start": options.start, "end": options.end, "as": options.new_name,
        "rate": options.rate,
    }
    return out, LookAtReport(rig.rig.height, opts, [report])


# ---------------------------------------------------------------------------- the rig
@dataclass(frozen=True)
class _Gaze:
    """The rig and the look-at chain on it, with the weights, limits and forward axis."""

    rig: Rig
    chain: IntArray  # tip first (head, neck, spine2, spine1)
    weights: FloatArray  # tip first
    limits: FloatArray  # rad, tip first
    limits_deg: tuple[float, ...]  # as given, tip first
    forward: FloatArray  # head-local unit vector
    forward_label: str
    target_bone: int | None  # bone of the target node in asset.scene

    @property
    def skeleton(self) -> Skeleton:
        return self.rig.skeleton


def find_chain(skeleton: Skeleton, length: int = AUTO_CHAIN_LENGTH) -> list[int] | None:
    """The head chain, tip first: head, neck, then spine joints down to ``length`` bones
    (:func:`animtool.core.chain.head_chain`); ``None`` when no head is found."""
    return head_chain(skeleton, length)


def default_weights(n: int) -> tuple[float, ...]:
    """The first ``n`` default weights, tip first (1, 0.6, 0.3, 0.15, then halving)."""
    out = list(DEFAULT_WEIGHTS[:n])
    while len(out) < n:
        out.append(out[-1] * 0.5)
    return tuple(out)


def _resolve_rig(asset: Asset, options: LookAtOptions) -> _Gaze:
    rigs = tuple(asset.skeletons) or (asset.scene,)
    usage: list[str] = []
    sk: Skeleton | None = None
    chain: list[int] | None = None
    if options.chain:
        sk = next((s for s in rigs if s.get(options.chain[0]) is not None), None)
        if sk is None:
            sk = next((s for s in rigs if any(s.get(n) is not None for n in options.chain)),
                      rigs[0])
        missing = [n for n in options.chain if sk.get(n) is None]
        if missing:
            cands = ", ".join(_close(sk, missing) + chain_candidates(sk)) or "none"
            usage.append(f"chain: no bone named {', '.join(map(repr, missing))}; candidates: "
                         f"{', '.join(dict.fromkeys(cands.split(', ')))}")
        else:
            chain = [sk.find(n) for n in options.chain]
            for child, parent in itertools.pairwise(chain):
                if parent not in sk.chain(child)[1:].tolist():
                    usage.append(
                        f"chain: {sk.names[parent]!r} is not an ancestor of "
                        f"{sk.names[child]!r}; list the chain from the head down (tip first), "
                        f"each bone an ancestor of the one before")
                    break
    else:
        for s in rigs:
            found = find_chain(s)
            if found is not None:
                sk, chain = s, found
                break
        if chain is None:
            cands = sorted({n for s in rigs for n in chain_candidates(s)})
            raise PassError(f"{NAME}: no head chain found (no head or neck bone); candidates: "
                            f"{', '.join(cands) or 'none'} (name one with --chain)")
    if sk is None:  # pragma: no cover - every branch above sets it
        raise PassError(f"{NAME}: no skeleton holds the chain")
    names = [sk.names[b] for b in chain] if chain is not None else list(options.chain)
    unknown = [k for k in options.limits if k not in names] \
        if isinstance(options.limits, Mapping) else []
    if unknown:
        usage.append(f"limits: {', '.join(map(repr, unknown))} not in the chain "
                     f"({', '.join(names)})")
    if options.weights and chain is not None and len(options.weights) != len(chain):
        usage.append(f"weights: expected one per chain joint ({len(chain)}: "
                     f"{', '.join(names)}), got {len(options.weights)}")
    target_bone = None
    if options.target_node is not None:
        scene = asset.scene
        target_bone = scene.get(options.target_node)
        if target_bone is None:
            close = [n for n in asset.node_names
                     if options.target_node.lower() in n.lower()
                     or n.lower() in options.target_node.lower()][:8]
            hint = f"; similar: {', '.join(close)}" if close else \
                f"; nodes: {', '.join(asset.node_names[:12])}" + (
                    " ..." if len(asset.node_names) > 12 else "")
            usage.append(f"target node: no node named {options.target_node!r}{hint}")
        elif chain is not None:
            node = int(scene.nodes[target_bone])
            bone = sk.bone_of_node(node)
            root = chain[-1]
            sub = sk.subtree(root)
            if bone is not None and sub.start <= bone < sub.stop:
                usage.append(f"target node: {options.target_node!r} moves with the chain (it "
                             f"is below {sk.names[root]!r}); look at a node outside it")
    if usage or chain is None:
        raise UsageError(f"{NAME}: " + "; ".join(usage))
    head = chain[0]
    if isinstance(options.forward, str) and options.forward == "auto":
        fwd, label = detect_forward(sk, head)
    elif isinstance(options.forward, str):
        fwd, label = np.asarray(AXES[options.forward.lower()]), options.forward.lower()
    else:
        fwd, label = _snap(np.asarray(options.forward, dtype=np.float64))
    weights = np.asarray(options.weights or default_weights(len(chain)), dtype=np.float64)
    degrees = tuple(float(options.limits.get(n, options.max_angle)) for n in names)
    return _Gaze(Rig.of(sk, None, asset.scene), np.asarray(chain, dtype=np.int64), weights,
                 np.radians(degrees), degrees, fwd, label, target_bone)


def _close(sk: Skeleton, missing: Sequence[str]) -> list[str]:
    out = []
    for m in missing:
        low = m.lower()
        out += [n for n in sk.names if low in n.lower() or n.lower() in low]
    return out


# ---------------------------------------------------------------------------- math helpers
def reach(weights: ArrayLike, limits: ArrayLike) -> float:
    """The largest turn (rad) the chain makes without the tip's limit binding.

    ``weights`` and ``limits`` (rad) tip first. Scalar model of the spread (one axis, no
    parallax): joint ``k`` from the root takes ``w_k / (w_k + ... + w_tip)`` of what is left,
    clamped to its limit; the tip takes the rest. ``pi`` when nothing binds before a half turn.
    """
    w = np.asarray(weights, dtype=np.float64)[::-1]
    lim = np.asarray(limits, dtype=np.float64)[::-1]
    suffix = np.cumsum(w[::-1])[::-1]

    def tip_needs(theta: float) -> float:
        r = theta
        for k in range(len(w) - 1):
            r -= min(r * w[k] / suffix[k], lim[k])
        return r

    if tip_needs(math.pi) <= lim[-1]:
        return math.pi
    lo, hi = 0.0, math.pi
    for _ in range(60):  # bisection to ~3e-18 rad
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if tip_needs(mid) <= lim[-1] else (lo, mid)
    return lo


def fade_angle(theta: ArrayLike, start: float) -> FloatArray:
    """The goal's turn for a needed turn ``theta`` (rad): ``theta`` up to ``start``, then falling
    linearly to 0 at ``pi`` (straight behind), so the goal is continuous all round."""
    theta = np.asarray(theta, dtype=np.float64)
    if start >= math.pi:
        return theta.copy()
    return np.where(theta <= start, theta, start * (math.pi - theta) / (math.pi - start))


def _path_world(t: FloatArray, r: FloatArray, s: FloatArray) -> FloatArray:
    """World matrices ``(F, P, 4, 4)`` of a path of bones, root first, each the parent of the
    next (numpy FK: a path is a few bones, no kernel compilation needed)."""
    parents = np.arange(t.shape[1], dtype=np.int64) - 1
    return transform.forward_kinematics_trs(parents, t, r, s, compiled=False)


def _distance_to(keys: FloatArray, times: FloatArray) -> FloatArray:
    """``(T,)`` distance (s) from each of ``times`` to the nearest of the sorted ``keys``."""
    if not len(keys):
        return np.full(len(times), np.inf)
    i = np.clip(np.searchsorted(keys, times), 1, max(len(keys) - 1, 1))
    lo = keys[np.minimum(i - 1, len(keys) - 1)]
    hi = keys[np.minimum(i, len(keys) - 1)]
    return np.minimum(np.abs(times - lo), np.abs(times - hi))


def _turn(rotation: FloatArray, radians: FloatArray) -> FloatArray:
    """Rotations ``(F, 4)`` by ``radians`` ``(F,)`` about the axes of ``rotation`` (identity
    where its axis is undefined)."""
    axis, length = _unit(rotation[:, :3] * np.where(rotation[:, 3:] < 0, -1.0, 1.0))
    half = 0.5 * np.where(length > _EPS, radians, 0.0)
    return np.concatenate([axis * np.sin(half)[:, None], np.cos(half)[:, None]], axis=-1)


def _steps(q: FloatArray) -> FloatArray:
    """``(n,)`` largest angle (rad) between consecutive rotations ``(F, n, 4)``."""
    if q.shape[0] < 2:
        return np.zeros(q.shape[1])
    return quat.angle(q[1:], q[:-1]).max(axis=0)


# ---------------------------------------------------------------------------- the solve
class _Solve:
    def __init__(self, asset: Asset, clip: Clip, rig: _Gaze, options: LookAtOptions,
                 start: float, end: float) -> None:
        self.asset = asset
        self.clip = clip
        self.rig = rig
        self.options = options
        self.start = start
        self.end = end
        sk = rig.skeleton
        self.path = sk.chain(int(rig.chain[0]))[::-1].copy()  # scene root .. head
        where = {int(b): i for i, b in enumerate(self.path)}
        self.slots_tip_first = np.asarray([where[int(b)] for b in rig.chain], dtype=np.int64)
        self.slots = self.slots_tip_first[::-1].copy()  # root first
        self.w_root_first = rig.weights[::-1].copy()
        self.shares_root_first = self.w_root_first / self.w_root_first.sum()
        self.lim_root_first = np.maximum(rig.limits[::-1] - LIMIT_MARGIN, 0.0)
        self.reach = reach(rig.weights, rig.limits)
        self.fade_start = min(max(self.reach, FADE_FROM[0]), FADE_FROM[1])

    # -------------------------------------------------------------- inputs per frame
    def times(self) -> FloatArray:
        """Solve and bake times: every clip key, the grid, the window and blend boundaries and
        the target track's times, within the clip's range. Added times are float32 values (as
        stored) at least :data:`MIN_GAP` from a key and from each other, so the written times
        stay strictly increasing."""
        clip, o = self.clip, self.options
        keys = clip.key_times()
        if not len(keys):
            keys = np.array([clip.start])
        grid = uniform_times(clip.start, clip.end, o.rate)
        grid = grid[_distance_to(keys, grid) > GRID_GAP / o.rate]
        extra = [grid, np.array([self.start, self.end, self.start + o.blend_in,
                                 self.end - o.blend_out])]
        if o.target_track is not None:
            extra.append(o.target_track.times)
        add = np.unique(np.concatenate(extra).astype(np.float32).astype(np.float64))
        add = add[(add > clip.start) & (add < clip.end) & (_distance_to(keys, add) > MIN_GAP)]
        if len(add) > 1:
            add = add[np.concatenate([[True], np.diff(add) > MIN_GAP])]
        return np.unique(np.concatenate([keys, add]))

    def target(self, times: FloatArray) -> FloatArray:
        o = self.options
        if o.target is not None:
            return np.broadcast_to(np.asarray(o.target, dtype=np.float64), (len(times), 3))
        if o.target_track is not None:
            return o.target_track.sample(times)
        scene = self.asset.scene
        bone = self.rig.target_bone if self.rig.target_bone is not None else 0
        path = scene.chain(bone)[::-1]
        t, r, s = sample_bones(scene, self.clip, path.tolist(), times)
        return _path_world(t, r, s)[:, -1, :3, 3]

    def head_frame(self, world: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Eye ``(F, 3)`` and unit forward ``(F, 3)`` from path world matrices."""
        head = world[:, -1]
        eye = head[:, :3, 3] + head[:, :3, :3] @ np.asarray(self.options.eye_offset, float)
        fwd, _ = _unit(head[:, :3, :3] @ self.rig.forward)
        return eye, fwd

    # -------------------------------------------------------------- solving
    def solve(self, times: FloatArray, weight: FloatArray, target: FloatArray,
              t: FloatArray, r: FloatArray, s: FloatArray) -> dict[str, Any]:
        """New local rotations of the chain joints, root first ``(F, n, 4)``, and statistics."""
        world = _path_world(t, r, s)
        eye, fwd = self.head_frame(world)
        to_target, dist = _unit(target - eye)
        theta = _angle_between(fwd, to_target)
        phi = weight * fade_angle(theta, self.fade_start)
        perp = to_target - np.sum(to_target * fwd, axis=-1, keepdims=True) * fwd
        perp_n, perp_l = _unit(perp)
        perp_n = np.where((perp_l > _EPS)[:, None], perp_n, 0.0)
        goal_dir = np.cos(phi)[:, None] * fwd + np.sin(phi)[:, None] * perp_n
        goal = eye + np.where(dist > _EPS, dist, 1.0)[:, None] * goal_dir

        n = len(self.slots)
        frames = len(times)
        pos = world[:, self.slots][:, :, :3, 3].copy()  # (F, n, 3)
        par = np.zeros((frames, n, 4))  # parents' world rotations
        par[..., 3] = 1.0
        for k, slot in enumerate(self.slots):
            if slot > 0:
                par[:, k] = transform.matrix_to_trs(world[:, slot - 1])[1]
        state = (pos, par, eye, fwd, goal)
        # the turn alpha, shared exactly: ancestors turn share_k * alpha, the tip what is left,
        # and alpha is where the tip's turn equals its share (secant, vectorised over frames)
        a0 = phi.copy()
        f0 = self._spread(a0, state)[0]
        a1 = np.clip(a0 + f0, 0.0, 2.0 * math.pi)
        f1 = self._spread(a1, state)[0]
        for _ in range(SHARE_ITERATIONS):
            if np.abs(f1).max(initial=0.0) <= SHARE_TOLERANCE:
                break
            den = f1 - f0
            safe = np.abs(den) > 1e-15
            a2 = np.where(safe, a1 - f1 * (a1 - a0) / np.where(safe, den, 1.0), a1 + f1)
            a0, f0 = a1, f1
            a1 = np.clip(a2, 0.0, 2.0 * math.pi)
            f1 = self._spread(a1, state)[0]
        out = self._spread(a1, state, r[:, self.slots])[1]
        out.update({"theta": theta, "faded": theta > self.fade_start + 1e-12, "goal": goal})
        return out

    def _spread(self, alpha: FloatArray, state: tuple[FloatArray, ...],
                local: FloatArray | None = None) -> tuple[FloatArray, dict[str, Any]]:
        """One pass over the chain, root first, for the turn ``alpha`` ``(F,)`` (rad).

        Ancestor ``k`` turns by ``share_k * alpha`` toward the goal (about the axis of its own
        exact aim), clamped to its limit by the seed's rule; the tip takes its exact aim,
        clamped. Returns the tip's unclamped turn minus ``share_tip * alpha`` (0 when the shares
        are exact) and, when ``local`` (the chain's sampled local rotations, root first) is
        given, the new local rotations and the statistics.
        """
        pos0, par0, eye, fwd, goal = state
        pos, par = pos0.copy(), par0.copy()
        n = len(self.slots)
        frames = len(alpha)
        record = local is not None
        new_local = np.zeros((frames, n, 4))
        added = np.zeros((frames, n))
        bound = np.zeros((frames, n), dtype=bool)
        reachable = np.ones(frames, dtype=bool)
        tip_gap = np.zeros(frames)
        for k in range(n):
            p = pos[:, k]
            full, ok = aim_rotation(p, eye, fwd, goal)
            if k < n - 1:
                want = np.minimum(self.shares_root_first[k] * alpha, math.pi)
                share = _turn(full, want)
            else:
                share = full
                want = quat.angle(full)
                tip_gap = want - self.shares_root_first[k] * alpha
                reachable = ok
                if not record:
                    break
            delta = quat.clamp_angle(share, self.lim_root_first[k])
            if record:
                bound[:, k] = want > self.lim_root_first[k]
                added[:, k] = quat.angle(delta)
                pk = par[:, k]
                d_local = quat.mul(quat.conj(pk), quat.mul(delta, pk))
                new_local[:, k] = quat.mul(d_local, local[:, k])
            for j in range(k + 1, n):  # carry the joints above along
                pos[:, j] = p + quat.rotate(delta, pos[:, j] - p)
                par[:, j] = quat.mul(delta, par[:, j])
            eye = p + quat.rotate(delta, eye - p)
            fwd, _ = _unit(quat.rotate(delta, fwd))
        stats: dict[str, Any] = {}
        if record:
            stats = {"local": new_local, "added": added, "bound": bound,
                     "reachable": reachable, "tip_gap": tip_gap}
        return tip_gap, stats

    def residual(self, t: FloatArray, r: FloatArray, s: FloatArray, target: FloatArray
                 ) -> FloatArray:
        """``(F,)`` angle (rad) between the head's forward axis and the eye-to-target line."""
        eye, fwd = self.head_frame(_path_world(t, r, s))
        return _angle_between(fwd, target - eye)

    # -------------------------------------------------------------- the whole clip
    def run(self) -> tuple[Clip, ClipReport]:
        """Solve every frame, bake the chain's rotations and measure the baked clip."""
        o, clip = self.options, self.clip
        sk = self.rig.skeleton
        times = self.times()
        weight = blend_weights(times, self.start, self.end, o.blend_in, o.blend_out, o.weight)
        target = self.target(times)
        t, r, s = sample_bones(sk, clip, self.path.tolist(), times)
        began = time.perf_counter()
        out = self.solve(times, weight, target, t, r, s)
        solve_seconds = time.perf_counter() - began
        new_clip = self._bake(times, out["local"])
        report = self._measure(new_clip, times, weight, target, out)
        nr = sample_bones(sk, new_clip, self.path.tolist(), times)[1]
        self._joint_figures(report, out, weight > 0, nr[:, self.slots], r[:, self.slots])
        report.solve_seconds = solve_seconds
        report.solve_fps = len(times) / max(solve_seconds, 1e-9)
        return new_clip, report

    def _bake(self, times: FloatArray, local: FloatArray) -> Clip:
        """The clip with LINEAR rotation tracks of the chain joints (``local`` ``(F, n, 4)``,
        root first) at the solve times, named ``new_name`` when given."""
        sk, clip, o = self.rig.skeleton, self.clip, self.options
        new_tracks: dict[int, Track] = {}
        for k, slot in enumerate(self.slots):
            node = int(sk.nodes[self.path[slot]])
            values = quat.make_continuous(local[:, k])
            new_tracks[node] = Track(node, "rotation", times, values, "LINEAR")
        tracks = [new_tracks.pop(tr.node) if tr.path == "rotation" and tr.node in new_tracks
                  else tr for tr in clip.tracks]
        tracks += list(new_tracks.values())
        name = o.new_name if o.new_name is not None else clip.name
        return clip.with_tracks(tracks, name=name)

    def _measure(self, new_clip: Clip, times: FloatArray, weight: FloatArray,
                 target: FloatArray, out: dict[str, Any]) -> ClipReport:
        """The report, with the residuals measured on the baked clip: at its keys, and at
        midpoints between keys at full weight."""
        rig, o, clip = self.rig, self.options, self.clip
        sk = rig.skeleton
        path = self.path.tolist()
        nt, nr, ns = sample_bones(sk, new_clip, path, times)
        res = self.residual(nt, nr, ns, target)
        goal_res = self.residual(nt, nr, ns, out["goal"])
        full = weight >= o.weight - 1e-12
        full &= (times >= self.start - 1e-12) & (times <= self.end + 1e-12)
        if o.weight <= 0:
            full[:] = False
        mids = 0.5 * (times[1:] + times[:-1])
        mid_full = full[1:] & full[:-1]
        between = np.zeros(0)
        if mid_full.any():
            mt = mids[mid_full]
            at, ar, as_ = sample_bones(sk, new_clip, path, mt)
            between = self.residual(at, ar, as_, self.target(mt))
        names = [sk.names[self.path[slot]] for slot in self.slots]  # root first
        shares = rig.weights / rig.weights.sum()
        report = ClipReport(
            name=clip.name, output_name=new_clip.name, skeleton_root=sk.names[0],
            chain=names[::-1], weights=[float(w) for w in rig.weights],
            shares=[float(v) for v in shares],
            limits=list(rig.limits_deg),
            forward=[float(v) for v in rig.forward], forward_label=rig.forward_label,
            eye_offset=[float(v) for v in o.eye_offset], target=self._target_label(),
            window=[self.start, self.end], blend_in=o.blend_in, blend_out=o.blend_out,
            reach=math.degrees(self.reach),
            frames=len(times), full_weight_frames=int(full.sum()),
            keys_before=sum(tr.key_count for tr in clip.tracks),
            keys_after=sum(tr.key_count for tr in new_clip.tracks),
        )
        if full.any():
            rf = np.degrees(res[full])
            report.residual_max = float(rf.max())
            report.residual_mean = float(rf.mean())
            report.worst_time = float(times[full][int(np.argmax(rf))])
        if len(between):
            report.residual_between_max = float(np.degrees(between).max())
        active = weight > 0
        if active.any():
            report.goal_residual_max = float(np.degrees(goal_res[active]).max())
        return report

    def _joint_figures(self, report: ClipReport, out: dict[str, Any],
                       active: NDArray[np.bool_], new_q: FloatArray, src_q: FloatArray) -> None:
        """Per chain joint (tip first): limits bound, added rotation, share error, and the
        largest step between keys of the baked (``new_q``) and source (``src_q``) rotations
        ``(F, n, 4)``, root first."""
        sk = self.rig.skeleton
        names = [sk.names[self.path[slot]] for slot in self.slots]  # root first
        added = np.degrees(out["added"])
        bound = out["bound"]
        total = out["added"].sum(axis=1)
        free = active & ~bound.any(axis=1) & (total > SHARE_MIN_TURN)
        if free.any():
            frac = out["added"][free] / total[free, None]
            report.share_error = float(np.abs(frac - self.shares_root_first).max())
        report.faded_frames = int((out["faded"] & active).sum())
        report.unreachable_frames = int((~out["reachable"] & active).sum())
        report.limit_bound = {n: int(bound[active, i].sum()) for i, n in enumerate(names)}
        count = max(int(active.sum()), 1)
        report.limit_bound = dict(reversed(list(report.limit_bound.items())))
        report.limit_bound_fraction = {n: v / count for n, v in report.limit_bound.items()}
        report.frames_limited = int(bound[active].any(axis=1).sum())
        tip_first = list(reversed(list(enumerate(names))))
        report.max_added = {n: float(added[:, i].max(initial=0.0)) for i, n in tip_first}
        report.mean_added = {n: float(added[active, i].mean()) if active.any() else 0.0
                             for i, n in tip_first}
        step_new = np.degrees(_steps(new_q))
        step_src = np.degrees(_steps(src_q))
        report.max_step = {n: float(step_new[i]) for i, n in tip_first}
        report.source_max_step = {n: float(step_src[i]) for i, n in tip_first}

    def _target_label(self) -> str:
        o = self.options
        if o.target is not None:
            return "point (" + ", ".join(f"{v:g}" for v in o.target) + ")"
        if o.target_node is not None:
            return f"node {o.target_node!r}"
        count = 0 if o.target_track is None else len(o.target_track.times)
        return f"track of {count} points"


__all__ = [
    "AXES",
    "DEFAULT_MAX_ANGLE",
    "DEFAULT_RATE",
    "DEFAULT_WEIGHTS",
    "NAME",
    "ClipReport",
    "LookAtOptions",
    "LookAtReport",
    "TargetTrack",
    "aim_rotation",
    "blend_weights",
    "chain_candidates",
    "default_weights",
    "detect_forward",
    "fade_angle",
    "find_chain",
    "look_at",
    "parse_forward",
    "reach",
    "run",
    "smoothstep",
    "target_track_from_json",
]


# ---------------------------------------------------------------------------- option forms
def parse_target_track(value: Any) -> TargetTrack:
    """A table ``{ times = [s, ...], points = [[x, y, z], ...] }`` (or the same JSON object)
    as a :class:`TargetTrack`; ValueError says what was expected."""
    try:
        track = target_track_from_json(value)
    except UsageError as exc:
        raise ValueError(str(exc).removeprefix(f"{NAME}: ").removeprefix("target track: ")
                         ) from None
    return track


def parse_limits(value: Any) -> dict[str, float]:
    """A table of bone name -> degrees in (0, 180] (the content of the command's --limits)."""
    if not isinstance(value, Mapping):
        raise ValueError(f"expected a table of bone name to degrees like {{ Head = 70, Neck = "
                         f"45 }} (a JSON object in a --limits file), got {show(value)}")
    bad = [f"{k}: {show(v)}" for k, v in value.items()
           if not (_is_number(v) and math.isfinite(v) and 0 < v <= 180)]
    if bad:
        raise ValueError("expected degrees in (0, 180], got " + ", ".join(bad))
    return {str(k): float(v) for k, v in value.items()}


# ---------------------------------------------------------------------------- command hooks
COMMAND_HELP = """Bake a look-at into a clip: the head turns toward a target, the turn shared by the
head, neck and upper spine by weights, each joint's share clamped to its limit.

Unity's SetLookAtWeight and ozz-animation's look-at, offline, on glTF: the chain's rotation
channels are rebaked (LINEAR, the clip's keys plus a --rate grid); every other channel and
the clip's duration stay exactly as they were. Behind the character the gaze fades back to
straight ahead so it never flips sides. Exit 2 for bad options, an unknown clip, bone or
node, or an unreadable target track; exit 1 when no head chain is found. Nothing is
written on error.
"""
PLOT = "animtool.before_after:look_at_png"


def report_lines(data: dict[str, Any]) -> list[str]:
    """The command's text report of :meth:`LookAtReport.as_dict` (plus input/output)."""
    lines = [f"{data['input']} -> {data['output']}"]
    for c in data["clips"]:
        into = "replaced" if c["output_name"] == c["name"] else f"new clip {c['output_name']!r}"
        shares = "/".join(f"{100 * s:.0f}" for s in c["shares"])
        weights = ",".join(f"{w:g}" for w in c["weights"])
        lines.append(f"clip {c['name']!r} ({into}): look at {c['target']}, forward "
                     f"{c['forward_label']}, window {c['window'][0]:g}-{c['window'][1]:g} s, "
                     f"blend {c['blend_in']:g}/{c['blend_out']:g} s")
        lines.append(f"  chain {' > '.join(c['chain'])}, weights {weights} (shares {shares}%), "
                     f"reach {c['reach']:.1f} deg")
        lines.append(f"  residual to target: max {c['residual_max']:.3g} deg, mean "
                     f"{c['residual_mean']:.3g} deg over {c['full_weight_frames']} full-weight "
                     f"frames (between keys max {c['residual_between_max']:.3g} deg); faded "
                     f"behind {c['faded_frames']}, limited {c['frames_limited']} of "
                     f"{c['frames']} frames")
        width = max([5, *(len(n) for n in c["chain"])])
        lines.append(f"  {'joint':<{width}}  {'limit':>6}  {'bound':>13}  {'max added':>9}  "
                     f"{'mean added':>10}  {'max step':>8}")
        for i, n in enumerate(c["chain"]):
            bound = f"{c['limit_bound'][n]} ({100 * c['limit_bound_fraction'][n]:.0f}%)"
            lines.append(f"  {n:<{width}}  {c['limits'][i]:6.1f}  {bound:>13}  "
                         f"{c['max_added'][n]:9.2f}  {c['mean_added'][n]:10.2f}  "
                         f"{c['max_step'][n]:8.2f}")
        lines.append(f"  keys {c['keys_before']} -> {c['keys_after']}; solved {c['frames']} "
                     f"frames in {c['solve_seconds'] * 1e3:.1f} ms "
                     f"({c['solve_fps']:.0f} frames/s)")
    return lines
