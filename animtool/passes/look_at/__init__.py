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
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import target_options as targets
from animtool.core.aim import AXES, aim_rotation
from animtool.core.aim import facing_axis as detect_forward
from animtool.core.aim import parse_direction as parse_forward
from animtool.core.aim import snap_to_axis as _snap
from animtool.core.asset import Asset
from animtool.core.chain import head_chain
from animtool.core.chain import head_chain_candidates as chain_candidates
from animtool.core.clip import Clip
from animtool.core.curves import smoothstep
from animtool.core.curves import window_weights as blend_weights
from animtool.core.rig import Rig
from animtool.core.skeleton import Skeleton
from animtool.core.target import TargetTrack
from animtool.core.target import target_track_from_json as _track_from_json
from animtool.errors import PassError, UsageError
from animtool.options import INLINE, auto_to_empty, names_or_auto, option, show
from animtool.passes.look_at.report import ClipReport, LookAtReport
from animtool.passes.look_at.solve import _Solve, fade_angle, reach

NAME = "look_at"

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

DEFAULT_WEIGHTS = (1.0, 0.6, 0.3, 0.15)  # head, neck, spine2, spine1 (tip first); unitless
DEFAULT_MAX_ANGLE = 60.0  # deg, every chain joint's limit on its added rotation
DEFAULT_RATE = 30.0  # Hz, the bake grid besides the clip's keys
AUTO_CHAIN_LENGTH = 4  # head, neck and two spine joints (ozz: Head, Spine3, Spine2, Spine1)


# ---------------------------------------------------------------------------- options
def target_track_from_json(data: Any) -> TargetTrack:
    """A :class:`TargetTrack` from ``{"times": [t, ...], "points": [[x, y, z], ...]}``.

    Raises UsageError (prefixed ``look_at:``) saying what was expected and what was found.
    """
    return _track_from_json(data, NAME)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)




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
    target: tuple[float, float, float] | None = targets.point("look at", [0.0, 1.6, 2.0])
    target_node: str | None = targets.node("look at")
    target_track: TargetTrack | None = targets.track("look at")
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
