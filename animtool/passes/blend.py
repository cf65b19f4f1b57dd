"""blend: a weighted mix of clips, optionally limited to a bone mask, as a new clip.

Result: ``animtool blend in.glb -o out.glb --clips Walk,Run --weights 0.7,0.3`` -> the asset
gains a clip ``Walk_Run_blend`` that moves 70% like Walk and 30% like Run, over Walk's length.

**Lossy by design** (a new motion); the source clips stay in the asset unchanged.

How (vectorised over frames; Python loops only over clips and bones):

1. **Weights** are normalised to sum to 1 (``0.7, 0.3``; ``7, 3`` is the same); they must be
   finite, non-negative and not all zero.
2. **Time warp** (as engines' sync groups do): the *leader* is the clip with the largest weight
   (the first on ties); the new clip has its length and start. Each clip is played at the same
   normalised time ``u`` in [0, 1], ``t_k = start_k + u * duration_k``, so clips of different
   lengths (a 1 s walk cycle and a 0.7 s run cycle) stay in step. With ``sync="phase"`` each
   clip is instead played so that its locomotion phase follows the leader's (the cycle period
   and phase of :func:`animtool.core.locomotion.clip_phase`), wrapping around its whole
   cycles.
3. **Mix**, per bone on local TRS: translation and scale are the weighted sums; rotations the
   running slerp along the shortest path (``q = slerp(q, q_k, w_k / (w_1 + ... + w_k))``,
   exact weighted slerp for two clips). Channels a clip does not animate take the rest value.
   The root (the topmost animated node of the hips' chain, when a clip travels or turns)
   mixes *velocity*, not position, over the ground: each clip's hips step over its step of
   local time, in that clip's facing frame, is weighted, turned by the blend's own facing and
   integrated from the mixed start (heights are mixed). A walk blended with a turn walks the
   curve it faces, and a clip whose cycles wrap under ``sync="phase"`` never snaps the
   character back.
4. **Mask** (bone names): only the subtrees of those bones are mixed; every other bone plays
   the first clip (the base) as it is, e.g. ``--clips Walk,Wave --weights 0,1 --mask Spine``.
5. **Bake**: LINEAR tracks at ``rate`` Hz (default: the clips' key rate, 30 Hz when they have
   none) for every node and path a mixed clip animates (inside the mask) or the base clip
   animates (outside it).

The report gives the weights, leader, time scales, mask, keys, and the quality: the largest
frame-to-frame world joint velocity change of the result against the sources' own, and the
foot-skate distance of the result and of each source over its length.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track, dense_tracks, key_rate, uniform_times
from animtool.core.locomotion import (
    TRAVEL_TURN,
    clip_phase,
    motion_rig,
    smooth_angle,
    trajectory,
)
from animtool.core.rig import Rig, animated_paths, common_skeleton, similar_names
from animtool.core.skeleton import Skeleton
from animtool.errors import UsageError
from animtool.metrics import velocity_jumps
from animtool.metrics.stance import detect_stances, ground_levels, stance_skate
from animtool.options import option

NAME = "blend"
FACING_WINDOW = 0.5  # s: the hips' yaw averaged over about a step is the facing
FALLBACK_RATE = 30.0  # Hz: the bake rate when the clips have no regular key rate
RATE_RANGE = (1.0, 1000.0)  # Hz, accepted bake rates

FloatArray = NDArray[np.float64]

SYNCS = ("none", "phase")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and \
        math.isfinite(float(value))


@dataclass(frozen=True)
class BlendOptions:
    """Settings of the blend pass.

    Attributes:
        clips: names of the clips to mix (two or more; the first is the base outside the mask).
        weights: one weight per clip, finite and >= 0, normalised to sum to 1.
        mask: bone names whose subtrees are mixed (empty: every bone).
        name: the new clip's name (default the clip names joined by ``_`` plus ``_blend``).
        rate: Hz of the bake grid (default: the clips' key rate, 30 Hz when they have none).
        sync: ``none`` (default: normalised time) or ``phase`` (locomotion phase of the leader).
        verify: measure the quality figures for the report.
    """

    clips: tuple[str, ...] = option(
        (), required=True, multiple=False, metavar="A,B,...", toml_default=None,
        example=["Walk", "Run"],
        help="Clips to mix (the first is the base outside mask).")
    weights: tuple[float, ...] = option(
        (), required=True, metavar="W1,W2,...", toml_default=None, example=[0.5, 0.5],
        help="One weight per clip (>= 0), normalised to sum to 1.")
    mask: tuple[str, ...] = option(
        (), multiple=False, metavar="BONES", toml_default=None, default_text="every bone",
        example=["Spine"], help="Mix only the subtrees of these bones; the rest plays the "
        "first clip.")
    sync: str = option(
        "none", choices=SYNCS, help="none: every clip at the same normalised time (the leader, "
        "the largest weight, sets the length); phase: follow the leader's locomotion phase.")
    rate: float | None = option(
        None, unit="Hz", minimum=RATE_RANGE[0], maximum=RATE_RANGE[1], example=30.0,
        default_text=f"the clips' key rate, {FALLBACK_RATE:g} Hz when they have none",
        help="Bake rate.")
    name: str | None = option(
        None, key="as", cli_flags=("--name",), metavar="NAME", example="Walk_Run",
        default_text="the clip names joined by _ plus _blend", help="Name of the new clip.")
    verify: bool = True

    def __post_init__(self) -> None:
        for key in ("clips", "weights", "mask"):
            if isinstance(getattr(self, key), list):
                object.__setattr__(self, key, tuple(getattr(self, key)))

    def problems(self) -> list[str]:
        """Every reason these options cannot be used (empty when they are fine)."""
        out = []
        clips = self.clips
        if not isinstance(clips, tuple) or not all(isinstance(c, str) and c for c in clips):
            out.append(f"clips: expected clip names, got {clips!r}")
        elif len(clips) < 2:
            out.append(f"clips: expected at least 2 clips to mix, got {len(clips)}")
        elif len(set(clips)) != len(clips):
            out.append(f"clips: expected distinct clips, got {', '.join(clips)}")
        weights = self.weights
        if not isinstance(weights, tuple) or not all(_is_number(w) for w in weights):
            out.append(f"weights: expected finite numbers, got {weights!r}")
        else:
            if isinstance(clips, tuple) and len(weights) != len(clips):
                out.append(f"weights: expected {len(clips)} weights (one per clip), got "
                           f"{len(weights)}")
            if any(w < 0 for w in weights):
                out.append(f"weights: expected weights >= 0, got "
                           f"{', '.join(f'{w:g}' for w in weights)}")
            elif weights and sum(weights) <= 0:
                out.append("weights: expected at least one weight above 0, got all 0")
        if not isinstance(self.mask, tuple) or not all(isinstance(m, str) and m
                                                       for m in self.mask):
            out.append(f"mask: expected bone names, got {self.mask!r}")
        if self.name is not None and not (isinstance(self.name, str) and self.name.strip()):
            out.append(f"name: expected a clip name, got {self.name!r}")
        if self.rate is not None and (not _is_number(self.rate)
                                      or not RATE_RANGE[0] <= self.rate <= RATE_RANGE[1]):
            out.append(f"rate: expected {RATE_RANGE[0]:g}-{RATE_RANGE[1]:g} Hz, got "
                       f"{self.rate!r}")
        if self.sync not in SYNCS:
            out.append(f"sync: expected one of {', '.join(SYNCS)}, got {self.sync!r}")
        return out

    @property
    def clip_name(self) -> str:
        return self.name if self.name else "_".join(self.clips) + "_blend"


@dataclass
class BlendReport:
    """What blend did. Times in seconds, velocities in scene units/s, lengths in scene units.

    ``time_scales[k]`` is clip k's duration over the leader's (how fast it plays relative to
    its own speed when the mix is played at normal speed: 1 / scale). ``max_jump`` is the
    largest frame-to-frame change of any joint's world velocity in the result, and
    ``source_max_jump`` the same over the sources (each at its own speed);
    ``foot_skate`` is the distance the feet slide while near the ground over the result,
    ``foot_skate_sources`` the same per source clip.
    """

    name: str
    clips: list[str]
    weights: list[float]
    leader: str
    sync: str
    start: float
    duration: float
    rate: float
    time_scales: list[float]
    mask: list[str]
    masked_bones: int
    keys: int
    tracks: int
    rig_height: float
    max_jump: float = 0.0
    source_max_jump: float = 0.0
    foot_skate: float | None = None
    foot_skate_sources: list[float] | None = None
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["units"] = {"time": "s", "velocity": "scene units/s", "length": "scene units"}
        return out


def blend(asset: Asset, options: BlendOptions) -> Asset:
    """The asset with the blended clip added (see :func:`run` for the report)."""
    return run(asset, options)[0]


def mix_rotations(rotations: list[FloatArray], weights: FloatArray) -> FloatArray:
    """Running weighted slerp of rotations ``[(..., 4)]`` with normalised ``weights``."""
    out = None
    total = 0.0
    for q, w in zip(rotations, weights, strict=True):
        if w <= 0:
            continue
        total += float(w)
        out = q.copy() if out is None else quat.slerp(out, q, float(w) / total)
    if out is None:
        raise ValueError("Expected at least one positive weight")
    return out


def run(asset: Asset, options: BlendOptions) -> tuple[Asset, BlendReport]:
    """Mix ``options.clips`` with ``options.weights`` into a new clip.

    Raises UsageError (unknown clip or bone, bad weights or options, a name already taken),
    listing every reason, or PassError (the clips animate different skeletons).

    Stages: check; time-warp every clip onto the leader's grid; mix local channels and the
    root's ground velocity (lossy); keep the base outside the mask; bake; measure.
    """
    started = time.perf_counter()
    sk, clips = _checked(asset, options)
    weights = np.asarray(options.weights, dtype=np.float64)
    weights = weights / weights.sum()
    leader = clips[int(np.argmax(weights))]
    rate = float(options.rate or key_rate(clips) or FALLBACK_RATE)
    times = uniform_times(leader.start, leader.end, rate)
    rig = motion_rig(asset, clips, None, "align", NAME)
    u = (times - leader.start) / leader.duration if leader.duration > 0 \
        else np.zeros_like(times)
    notes: list[str] = []
    local_times = [c.start + u * c.duration for c in clips]
    if options.sync == "phase":
        local_times, note = _phase_times(rig, clips, leader, times, rate)
        if note:
            notes.append(note)
    inside = np.zeros(sk.bone_count, dtype=bool)
    for m in options.mask:
        inside[sk.subtree(sk.find(m))] = True
    if not options.mask:
        inside[:] = True
    (t, r, s), root_notes = _mix(rig, clips, weights, local_times, inside, 1.0 / rate)
    notes += root_notes
    tracks = _tracks(asset, sk, clips, weights, inside, times, local_times, t, r, s)
    extras = {"animtool_blend": {"clips": list(options.clips),
                                 "weights": [float(w) for w in weights],
                                 "mask": list(options.mask)}}
    clip = Clip(options.clip_name, tuple(tracks), extras)
    out = asset.add_clip(clip)
    report = BlendReport(
        name=clip.name, clips=list(options.clips), weights=[float(w) for w in weights],
        leader=leader.name, sync=options.sync, start=float(times[0]),
        duration=float(times[-1] - times[0]), rate=rate,
        time_scales=[float(c.duration / leader.duration) if leader.duration > 0 else 1.0
                     for c in clips],
        mask=list(options.mask), masked_bones=int(inside.sum()),
        keys=sum(tr.key_count for tr in tracks), tracks=len(tracks),
        rig_height=float(rig.height), notes=notes)
    if options.verify:
        _measure(rig, clips, clip, times, rate, report)
    report.seconds = time.perf_counter() - started
    return out, report


def _checked(asset: Asset, options: BlendOptions) -> tuple[Skeleton, list[Clip]]:
    """The skeleton and the clips to mix; UsageError listing every reason they cannot be."""
    usage = list(options.problems())
    names = [c.name for c in asset.clips]
    have = ", ".join(repr(n) for n in names) or "none"
    if isinstance(options.clips, tuple):
        missing = [c for c in options.clips if isinstance(c, str) and c not in names]
        if missing:
            usage.append(f"clips: no clip named {', '.join(repr(m) for m in missing)}; the "
                         f"asset has {have}")
    if options.clip_name in names and isinstance(options.clips, tuple):
        usage.append(f"name: the asset already has a clip named {options.clip_name!r} "
                     "(choose another name)")
    known = [asset.clip(n) for n in options.clips if isinstance(n, str) and n in names] \
        if isinstance(options.clips, tuple) else []
    empty = [c.name for c in known if not c.tracks]
    if empty:
        usage.append(f"clips: {', '.join(repr(e) for e in empty)} have no tracks")
    sk = common_skeleton(asset, known, NAME) if known else asset.scene
    if isinstance(options.mask, tuple):
        unknown = [m for m in options.mask if isinstance(m, str) and sk.get(m) is None]
        if unknown:
            hints = []
            for m in unknown:
                close = similar_names(sk, m)
                hints.append(f"{m!r}" + (f" (similar: {', '.join(close)})" if close else ""))
            usage.append(f"mask: no bone named {', '.join(hints)}")
    if usage:
        raise UsageError(f"{NAME}: " + "; ".join(usage))
    return sk, known


def _mix(rig: Rig, clips: list[Clip], weights: FloatArray, local_times: list[FloatArray],
         inside: NDArray[np.bool_], dt: float
         ) -> tuple[tuple[FloatArray, FloatArray, FloatArray], list[str]]:
    """Local TRS ``(F, B, 3|4|3)``: the weighted mix inside the mask (the root by its ground
    velocity), the first clip outside it; and the notes of the root mix."""
    sk = rig.skeleton
    poses = [c.sample(sk, t) for c, t in zip(clips, local_times, strict=True)]
    mixed_t = sum(w * p.translation for w, p in zip(weights, poses, strict=True))
    mixed_s = sum(w * p.scale for w, p in zip(weights, poses, strict=True))
    mixed_r = mix_rotations([p.rotation for p in poses], weights)
    assert isinstance(mixed_t, np.ndarray) and isinstance(mixed_s, np.ndarray)
    notes = _mix_root_velocity(rig, clips, weights, local_times, mixed_t, mixed_r, mixed_s,
                               inside, dt)
    base = poses[0]
    keep = inside[None, :, None]
    return (np.where(keep, mixed_t, base.translation), np.where(keep, mixed_r, base.rotation),
            np.where(keep, mixed_s, base.scale)), notes


def _tracks(asset: Asset, sk: Skeleton, clips: list[Clip], weights: FloatArray,
            inside: NDArray[np.bool_], times: FloatArray, local_times: list[FloatArray],
            t: FloatArray, r: FloatArray, s: FloatArray) -> list[Track]:
    """LINEAR tracks for every node and path a mixed clip animates inside the mask or the
    base clip animates outside it, and the mixed morph weights."""
    animated: dict[int, set[str]] = {}
    for k, c in enumerate(clips):
        for b, paths in animated_paths(sk, (c,)).items():
            if inside[b] or k == 0:
                animated.setdefault(b, set()).update(paths)
    return dense_tracks(sk, animated, times, t, r, s) + _weight_tracks(
        asset, clips, weights, times, local_times)


def _mix_root_velocity(rig: Rig, clips: list[Clip], weights: FloatArray,
                       local_times: list[FloatArray], mixed_t: FloatArray, mixed_r: FloatArray,
                       mixed_s: FloatArray, inside: NDArray[np.bool_], dt: float) -> list[str]:
    """Mix the character's ground velocity, in its own facing frame, instead of the root's
    position; in place in ``mixed_t`` ``(F, B, 3)``.

    Over each output frame, each clip's hips step over the ground (over its step of local time;
    a step that wraps around a clip's cycles is taken as the clip's nominal step there, not as
    the jump back) is expressed in that clip's facing frame (the hips' yaw), weighted, summed,
    turned by the blended pose's own facing and integrated from the mixed start: the root
    carrier (the topmost animated node of the hips' chain, when a clip travels or turns) is
    moved to follow that path; heights stay the weighted mix. So a walk blended with a turn
    walks a curve where it faces, and phase-synced cycles that wrap never snap back.
    """
    sk = rig.skeleton
    k = rig.carrier
    if k is None or not inside[k] or len(mixed_t) < 2 or rig.hips is None:
        return []
    lin = rig.parent_world[:3, :3]
    inv = np.linalg.inv(lin)
    local_step = np.zeros((len(mixed_t) - 1, 3))
    wrapped = False
    # facing frames only when some clip turns: straight clips mix their steps as they are
    # (exactly the position mix when they play straight through)
    yaws = [np.unwrap(trajectory(rig, sk.world_matrices(*_pose(c, sk, lt)))[1])
            for c, lt in zip(clips, local_times, strict=True)]
    turning = any(w > 0 and abs(y[-1] - y[0]) > TRAVEL_TURN
                  for w, y in zip(weights, yaws, strict=True))
    for c, w, lt, yaw in zip(clips, weights, local_times, yaws, strict=True):
        if w <= 0:
            continue
        d = np.diff(lt)
        wrap = d < 0.0
        wrapped |= bool(wrap.any())
        nominal = float(np.median(d[~wrap])) if (~wrap).any() else 0.0
        step = np.where(wrap, nominal, d)
        t0, t1 = lt[:-1].copy(), lt[:-1] + step
        late = t1 > c.end + 1e-9  # the step runs past the clip's end: take it before the next
        t0[late], t1[late] = lt[1:][late] - step[late], lt[1:][late]
        t0 = np.clip(t0, c.start, c.end)
        c0, _ = trajectory(rig, sk.world_matrices(*_pose(c, sk, t0)))
        c1, _ = trajectory(rig, sk.world_matrices(*_pose(c, sk, t1)))
        if turning:
            facing_c = smooth_angle(yaw, FACING_WINDOW / max(float(np.median(np.abs(d))), 1e-9))
            local_step += w * quat.rotate(quat.yaw_rotation(-facing_c[:-1]), c1 - c0)
        else:
            local_step += w * (c1 - c0)
    # the blended pose's own ground position and facing (the carrier's translation aside)
    here, yaw = trajectory(rig, sk.world_matrices(mixed_t, mixed_r, mixed_s))
    if turning:
        facing = smooth_angle(yaw, FACING_WINDOW / dt)
        steps = quat.rotate(quat.yaw_rotation(facing[:-1]), local_step)
    else:
        steps = local_step
    path = here[0] + np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    mixed_t[:, k] += (path - here) @ inv.T  # the carrier moves everything below it rigidly
    notes = ["root: the clips' ground velocities are mixed in their facing frames and "
             "integrated along the blend's facing"] if turning else []
    if wrapped:
        notes.append("root: the clips' ground velocities are mixed and integrated (a clip's "
                     "cycles wrap; its position would snap back)")
    return notes


def _pose(clip: Clip, sk: Skeleton, times: FloatArray) -> tuple[FloatArray, FloatArray,
                                                                  FloatArray]:
    pose = clip.sample(sk, times)
    return pose.translation, pose.rotation, pose.scale


def _phase_times(rig: Rig, clips: list[Clip], leader: Clip, times: FloatArray,
                 rate: float) -> tuple[list[FloatArray], str]:
    """Per clip, the times whose locomotion phase follows the leader's at ``times``."""
    lead = clip_phase(rig, leader, rate)
    out = []
    methods = {lead.method}
    for c in clips:
        if c is leader:
            out.append(times.copy())
            continue
        ph = clip_phase(rig, c, rate)
        methods.add(ph.method)
        # the first time with the leader's phase, then on at the ratio of the periods
        first = c.start + np.mod(lead.at(times[0]) - ph.at(c.start), 1.0) * ph.period
        t = first + (times - times[0]) * (ph.period / lead.period)
        span = max(1, math.floor(c.duration / ph.period + 1e-6)) * ph.period
        t = c.start + np.mod(t - c.start, span)  # wrap around its whole cycles (keeps phase)
        out.append(np.clip(t, c.start, c.end))
    note = "" if methods <= {"contacts", "feet"} else \
        "sync phase: some clips have no detectable gait; they follow normalised time"
    return out, note


def _weight_tracks(asset: Asset, clips: list[Clip], weights: FloatArray, times: FloatArray,
                   local_times: list[FloatArray]) -> list[Track]:
    nodes = sorted({tr.node for c in clips for tr in c.tracks if tr.path == "weights"})
    out = []
    for node in nodes:
        parts = []
        width = next(tr.width for c in clips for tr in c.tracks
                     if tr.path == "weights" and tr.node == node)
        for c, w, t in zip(clips, weights, local_times, strict=True):
            tr = c.track(node, "weights")
            if tr is not None:
                parts.append(w * tr.sample(t))
                continue
            default = asset.default_weights[node] if node < len(asset.default_weights) \
                else None
            base = np.zeros(width) if default is None else np.asarray(default, float)
            parts.append(w * np.repeat(base[None], len(t), axis=0))
        out.append(Track(node=node, path="weights", times=times, values=sum(parts)))
    return out


def _measure(rig: Rig, clips: list[Clip], clip: Clip, times: FloatArray, rate: float,
             report: BlendReport) -> None:
    """The largest velocity jump of the result and the sources, and their foot skate."""
    sk = rig.skeleton
    joints = sk.joint_bones()

    def world(c: Clip, t: FloatArray) -> FloatArray:
        pose = c.sample(sk, t)
        return sk.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]

    out = world(clip, times)
    report.max_jump = float(velocity_jumps(out[:, joints], times).max(initial=0.0))
    feet = rig.feet

    def skate(points: FloatArray, t: FloatArray, ground: FloatArray) -> float:
        """Travel of the feet inside their stances (the detector foot_lock uses)."""
        p = points[:, feet]
        stances = detect_stances(t, p, rig.height, ground=ground)
        return float(stance_skate(t, p, stances).sum())

    sources = []
    for c in clips:
        t = uniform_times(c.start, c.end, rate)
        pts = world(c, t)
        sources.append((t, pts))
        report.source_max_jump = max(report.source_max_jump, float(
            velocity_jumps(pts[:, joints], t).max(initial=0.0)))
    if len(feet):
        ground = np.min([ground_levels(p[:, feet, 1]) for _, p in sources], axis=0)
        report.foot_skate = skate(out, times, ground)
        report.foot_skate_sources = [skate(p, t, ground) for t, p in sources]


__all__ = ["NAME", "SYNCS", "BlendOptions", "BlendReport", "blend", "mix_rotations", "run"]


# ---------------------------------------------------------------------------- command hooks
COMMAND_HELP = """Mix clips with weights (slerp/lerp per bone) into a new clip, optionally on a
mask.

Clips are time-warped to the leader's length (the clip with the largest weight). Exit 2 for
an unknown clip or bone or bad weights; exit 1 when the clips animate different skeletons.
Nothing is written on error.
"""


def _num(value: float | None, fmt: str = ".3g") -> str:
    return "-" if value is None else format(value, fmt)


def report_lines(data: dict[str, Any]) -> list[str]:
    """The command's text report of :meth:`BlendReport.as_dict` (plus input/output)."""
    mix = ", ".join(f"{c} {w:.3g}" for c, w in zip(data["clips"], data["weights"], strict=True))
    mask = ", ".join(data["mask"]) if data["mask"] else "every bone"
    lines = [
        f"{data['input']} -> {data['output']}",
        f"{data['name']}: {mix} (leader {data['leader']}, sync {data['sync']}), "
        f"{data['duration']:.4g} s at {data['rate']:g} Hz",
        f"  mask: {mask} ({data['masked_bones']} bones); {data['tracks']} tracks, "
        f"{data['keys']} keys",
        f"  largest velocity change {_num(data['max_jump'])} (sources "
        f"{_num(data['source_max_jump'])}); foot skate {_num(data['foot_skate'])} (sources "
        f"{', '.join(_num(v) for v in data['foot_skate_sources'] or [])})",
    ]
    lines += [f"  note: {n}" for n in data["notes"]]
    return lines
