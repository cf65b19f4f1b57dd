"""transition: bake a smooth A-to-B transition between two clips into a new clip.

Result: ``animtool transition walk.glb -o out.glb --from Walk --to Run --at auto`` -> the asset
gains a clip ``Walk_to_Run``: Walk up to the window, the transition, then Run to its end, with
the character continuing from where (and facing where) it was, and no pose pop.

**Lossy by design** inside the window (it is a new motion); **lossless** outside it: before the
window the new clip samples as A, after it as B shifted in time (and, with ``root="align"``,
moved rigidly so that it continues from A's position and facing), within 1e-6 x rig height in
world space (the report measures it). A and B stay in the asset unchanged.

Timing (seconds, the clips' own time): the window starts at ``at`` in A and lasts ``duration``;
B's time ``target_start`` lines up with the window's start, so after the window the new clip at
time ``t`` plays B at ``t - at + target_start``. The new clip starts at A's start.

- ``at="auto"`` / ``target_start="auto"``: motion matching. Every frame pair (on the bake grid) is
  scored by the mean over joints of ``(|dp|^2 + tau^2 |dv|^2) / h^2`` (``dp``, ``dv``: world joint
  position and velocity differences in the character's frame, i.e. with the hips' ground
  position and facing removed; ``tau = velocity_time``; ``h`` the rig height), the best pair is
  refined to a tenth of a frame, and reported. With ``at="auto"`` and no ``target_start`` both
  are searched.
- ``sync="phase"``: B's time is chosen so that B's locomotion phase equals A's at ``at``. The cycle
  period is found by autocorrelation of the feet's fore-aft separation (snapped to a whole number
  of cycles per clip); phase 0 is the left foot's touchdown. Clips without a detectable cycle
  count as one cycle over their length (normalised time).

Methods, per bone, on local TRS (slerp/log-exp for rotations, shortest path; lerp for
translation and scale); channels a clip does not animate take the node's rest value:

- ``crossfade``: ``mix(A(at + s), B(ts + s), w(s / duration))`` with ``w`` the curve
  (``linear``, ``smoothstep`` 3x^2 - 2x^3, ``ease-in-out`` (1 - cos pi x) / 2, ``smootherstep``
  6x^5 - 15x^4 + 10x^3, the default: at 24-30 Hz its first step from each seam is 2-3x smaller
  than smoothstep's, which is what keeps the seam's velocity jump under a tenth of a cut's).
- ``inertialize`` (Bollo, GDC 2018): ``B(ts + s) + offset(s)``, the offset starting at
  ``A(at) - B(ts)`` (rotation vector of ``A B^-1`` for rotations) with its rate over the first
  frame (A and B each one frame ahead, by their own motion; the frame before at A's end) and
  decaying to exactly zero, with zero velocity and acceleration, at the window's end, always
  over the full duration. ``decay="quintic"`` (default, :func:`quintic_offset`): per
  component, a quintic from the offset and its rate with zero initial acceleration, or, when
  the offset approaches zero fast, ``x0 (1 - s / T)^n`` matching the rate; ``decay="damped"``:
  that times a critically damped envelope ``(1 + y s) exp(-y s)``, ``y = 2 ln 2 / half_life``
  (default duration / 2). No overshoot (:func:`animtool.metrics.offset_overshoot`): no
  component of any offset changes sign, so the result never passes B's pose; channels where
  A's motion was heading through B's pose are stopped on it, and listed in the report
  (``crossing_channels``). When that crossing is only a frame or two away, stopping costs a
  velocity change of about the crossing speed, and the report's velocity jump shows it.
- ``dead-blend`` (Holden): A extrapolated from its pose and velocity at ``at`` with decaying
  velocity, ``x0 + v0 / c (1 - exp(-c s))``, ``c = ln 2 / half_life`` (default duration / 2),
  crossfaded to B with the curve.

Root (``root="align"``, the default, when hips are found and a clip travels or turns, i.e.
carries root motion on the hips or a root node): the character's frame is the hips'
ground-plane position and yaw (twist about +Y). The topmost animated node of the hips' chain
(the hips, or a root node carrying root motion) is blended in that frame, and the frame itself
is driven by the blended *velocity* (per-frame ground displacement in the facing frame and yaw
rate, blended by the method) integrated from A's frame at ``at``. B after the window is moved by
the rigid transform that puts its frame at the window's end onto the integrated one, so the
character never snaps back or teleports. Clips that both play in place are left in place;
``root="none"`` blends local transforms only.

The bake: LINEAR tracks, on A's key times before the window, a uniform grid at ``rate`` Hz in
the window (default: the sources' key rate, 30 Hz when they have none or only sparse hand-set
keys) plus the sources' own keys inside it, and B's key times (shifted) after it, for every
node and path either clip animates (plus translation and rotation of the root carrier). With
30 Hz sources and times on their frames this is a uniform 30 Hz clip. STEP and CUBICSPLINE
sources are resampled at ``rate`` outside the window too (close to, not exactly, the source;
the report says so). Morph weight tracks are crossfaded with the curve.

The report: the chosen times and frames, the pose cost, the phases, the alignment, and quality
measured on the baked clip at the bake rate (:class:`TransitionQuality`): the velocity jump at
the window's start and end (scene units/s: how far each joint's change of world velocity there
is from what A and B themselves do at those frames, so natural accelerations do not count)
against a hard cut at the same frames (:func:`animtool.metrics.seam_jump`), the peak
acceleration inside the window (:func:`animtool.metrics.peak_acceleration`), the sources'
own largest frame-to-frame velocity change, overshoot (how far joints leave the box of A's,
A carried on and B's positions during the window, in the character frame; for inertialize also
the offsets' overshoot, :func:`animtool.metrics.offset_overshoot`), foot-skate distance (feet
near the ground moving horizontally) and the measured deviation from A before and from B after the
window.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat, transform
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track, dense_tracks
from animtool.core.clip import key_rate as source_rate
from animtool.core.curves import curve_weight, smootherstep
from animtool.core.inertialize import (
    damped_offset,
    quintic_offset,
)
from animtool.core.locomotion import (
    Phase,
    channel_velocity,
    clip_phase,
    frame_matrices,
    integrate_ground,
    motion_rig,
    sample_state,
)
from animtool.core.matching import WindowSearch, pair_cost, pose_features
from animtool.core.quat import rotation_exp, rotation_log
from animtool.core.rig import Rig, common_skeleton
from animtool.core.state_blend import BlendedWindow, blend_states
from animtool.core.transform import invert_rigid, rotation_of
from animtool.errors import UsageError
from animtool.metrics import velocity_changes, velocity_jumps
from animtool.metrics.transition import TransitionQuality, measure_transition
from animtool.options import option, seconds_or_auto

NAME = "transition"

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

METHODS = ("crossfade", "inertialize", "dead-blend")
CURVES = ("linear", "smoothstep", "ease-in-out", "smootherstep")
SYNCS = ("none", "phase")
DECAYS = ("quintic", "damped")
ROOT_MODES = ("align", "none")
AUTO = "auto"

DEFAULT_DURATION = 0.3  # s, a typical game transition (three.js/Unity crossfades 0.2-0.5 s)
DEFAULT_RATE = 30.0  # Hz, bake rate when the sources have no regular key rate
RATE_RANGE = (1.0, 1000.0)  # Hz, accepted bake rates
HALF_LIFE_SHARE = 0.5  # of duration: default half-life (spring, or A's extrapolated velocity)
DEFAULT_VELOCITY_TIME = 0.1  # s: a velocity difference of 1 m/s costs like 0.1 m of pose
MIN_KEY_GAP = 1e-5  # s: source keys this close to a window key are dropped (float32 times)
MAX_STEP_SHARE = 0.1  # of the hard cut's pose jump: the most a joint's offset from B changes
# between two keys of the window
STEP_ROUNDS = 5  # halvings at most of a window step that moves further


# ---------------------------------------------------------------------------- options
def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and \
        math.isfinite(float(value))


@dataclass(frozen=True)
class TransitionOptions:
    """Settings of the transition pass (times in seconds of the clips' own time).

    Attributes:
        from_clip: the clip transitioned from (A).
        to_clip: the clip transitioned to (B).
        at: time in A where the window starts; ``"auto"`` to choose it by motion matching;
            ``None``: the latest start the method allows (A's end minus ``duration`` for
            crossfade, A's end otherwise).
        duration: window length, s (default 0.3).
        method: ``crossfade`` (default), ``inertialize`` or ``dead-blend``.
        curve: blend weight curve of crossfade and dead-blend: ``linear``, ``smoothstep``,
            ``ease-in-out`` or ``smootherstep`` (default: zero slope and curvature at both
            ends, so the seams have no acceleration step either).
        sync: ``none`` (default) or ``phase`` (B's time from A's locomotion phase).
        target_start: B's time at the window's start; ``"auto"`` to choose it by motion
            matching; ``None``: automatic when ``at`` is, else B's start.
        name: the new clip's name (default ``<from>_to_<to>``).
        half_life: s, the half-life of inertialize's damped spring or of dead-blend's
            extrapolated velocity (default duration / 2). Not used by crossfade or the quintic.
        decay: inertialize's offset decay: ``quintic`` (default, Bollo's polynomial) or
            ``damped`` (critically damped spring with ``half_life``).
        rate: Hz of the bake grid in the window and of the measurements (default: the sources'
            key rate, 30 Hz when they have none).
        root: ``align`` (default): B continues from A's position and facing, the root's
            velocity is blended; ``none``: local transforms only.
        hips: the hips bone (default: found by name and shape).
        velocity_time: s, weight of velocities in the motion-matching cost (default 0.1).
        verify: measure the quality figures and deviations for the report.
    """

    from_clip: str = option("", key="from", required=True, metavar="CLIP", toml_default=None,
                            example="Walk", help="The clip to transition from (A).")
    to_clip: str = option("", key="to", required=True, metavar="CLIP", toml_default=None,
                          example="Run", help="The clip to transition to (B).")
    at: float | str | None = option(
        None, kind="value", parse=seconds_or_auto, unit="s", metavar="SECONDS|auto",
        type_note="seconds or 'auto'", range_note=">= 0", example="auto",
        default_text="the latest start: A's end minus the duration for crossfade, A's end "
        "otherwise", help="Time in A where the window starts, or 'auto' to choose A's and B's "
        "frames by motion matching.")
    duration: float = option(DEFAULT_DURATION, unit="s", minimum=0.0, min_open=True,
                             help="Window length (at most the clips' lengths).")
    method: str = option(
        "crossfade", choices=METHODS, help="crossfade: slerp/lerp A to B; inertialize: B plus "
        "A's offset and velocity decaying to zero (Bollo); dead-blend: A extrapolated with "
        "decaying velocity, faded to B (Holden).")
    curve: str = option("smootherstep", choices=CURVES,
                        help="Blend weight curve of crossfade and dead-blend.")
    decay: str = option(
        "quintic", choices=DECAYS, help="Inertialization offset decay: Bollo's quintic, or a "
        "critically damped spring with half_life.")
    half_life: float | None = option(
        None, unit="s", minimum=0.0, min_open=True, default_text="duration / 2", example=0.15,
        help="Half-life of inertialize's damped spring or dead-blend's extrapolated velocity.")
    sync: str = option(
        "none", choices=SYNCS, help="phase: choose B's time so its locomotion phase (left foot "
        "touchdown = 0) matches A's at the window's start.")
    target_start: float | str | None = option(
        None, kind="value", parse=seconds_or_auto, unit="s", metavar="SECONDS|auto",
        type_note="seconds or 'auto'", range_note=">= 0", example=0.0,
        default_text="auto with at = 'auto', else B's start",
        help="B's time at the window's start, or 'auto'.")
    root: str = option(
        "align", choices=ROOT_MODES, help="align: B continues from A's position and facing, "
        "the root's velocity is blended (when the clips travel or turn); none: local "
        "transforms only.")
    hips: str | None = option(None, metavar="BONE", default_text="found by name and shape",
                              example="Hips", help="The hips bone.")
    velocity_time: float = option(
        DEFAULT_VELOCITY_TIME, unit="s", minimum=0.0, help="Weight of velocities in the "
        "motion-matching cost of 'auto' times: a velocity difference of 1 scene unit/s costs "
        "like this many scene units of pose.")
    rate: float | None = option(
        None, unit="Hz", minimum=RATE_RANGE[0], maximum=RATE_RANGE[1], example=30.0,
        default_text=f"the clips' key rate, {DEFAULT_RATE:g} Hz when they have none",
        help="Bake rate.")
    name: str | None = option(
        None, key="as", cli_flags=("--name",), metavar="NAME", example="Walk_to_Run",
        default_text="<from>_to_<to>", help="Name of the new clip.")
    verify: bool = True

    def problems(self) -> list[str]:
        """Every reason these options cannot be used (empty when they are fine)."""
        out = []
        for label, value in (("from", self.from_clip), ("to", self.to_clip)):
            if not (isinstance(value, str) and value):
                out.append(f"{label}: expected a clip name, got {value!r}")
        for label, choice, allowed in (("method", self.method, METHODS),
                                       ("curve", self.curve, CURVES),
                                       ("sync", self.sync, SYNCS),
                                       ("decay", self.decay, DECAYS),
                                       ("root", self.root, ROOT_MODES)):
            if choice not in allowed:
                out.append(f"{label}: expected one of {', '.join(allowed)}, got {choice!r}")
        for label, value in (("at", self.at), ("target_start", self.target_start)):
            if value is None or value == AUTO:
                continue
            if not _is_number(value) or value < 0:
                out.append(f"{label}: expected a time >= 0 s or 'auto', got {value!r}")
        if not _is_number(self.duration) or self.duration <= 0:
            out.append(f"duration: expected a positive number of seconds, got {self.duration!r}")
        if self.sync == "phase" and self.target_start is not None:
            out.append("target_start: sync 'phase' chooses B's start; give one or the other, "
                       f"got target_start={self.target_start!r}")
        if self.half_life is not None and (not _is_number(self.half_life)
                                           or self.half_life <= 0):
            out.append(f"half_life: expected a positive number of seconds, got "
                       f"{self.half_life!r}")
        if self.rate is not None and (not _is_number(self.rate)
                                      or not RATE_RANGE[0] <= self.rate <= RATE_RANGE[1]):
            out.append(f"rate: expected {RATE_RANGE[0]:g}-{RATE_RANGE[1]:g} Hz, got "
                       f"{self.rate!r}")
        if not _is_number(self.velocity_time) or self.velocity_time < 0:
            out.append(f"velocity_time: expected a number of seconds >= 0, got "
                       f"{self.velocity_time!r}")
        if self.name is not None and not (isinstance(self.name, str) and self.name.strip()):
            out.append(f"name: expected a clip name, got {self.name!r}")
        if self.hips is not None and not (isinstance(self.hips, str) and self.hips):
            out.append(f"hips: expected a bone name, got {self.hips!r}")
        return out

    @property
    def clip_name(self) -> str:
        return self.name if self.name else f"{self.from_clip}_to_{self.to_clip}"


# ---------------------------------------------------------------------------- report
@dataclass
class TransitionReport:
    """What the transition pass did. Times in seconds, angles in degrees, lengths in scene
    units.

    ``at_frame`` / ``target_frame`` are the chosen times as frame numbers of A and B at
    ``rate`` (fractional after refinement). ``cost`` is the motion-matching cost of the chosen
    pair (dimensionless, see the module doc); ``phase_from`` / ``phase_to`` the locomotion
    phases (0-1) of A at ``at`` and of B at ``target_start``, ``period_from`` / ``period_to``
    the cycle periods (s) they were measured with. ``alignment`` is the rigid move applied to
    B after the window (``translation`` and ``yaw``).
    """

    name: str
    from_clip: str
    to_clip: str
    method: str
    curve: str
    decay: str
    sync: str
    root: str
    at: float
    target_start: float
    duration: float
    half_life: float | None
    rate: float
    at_auto: bool
    target_start_auto: bool
    at_frame: float
    target_frame: float
    cost: float
    phase_from: float | None
    phase_to: float | None
    period_from: float | None
    period_to: float | None
    hips: str | None
    carrier: str | None
    alignment: dict[str, Any]
    start: float
    end: float
    window_frames: int
    keys: int
    tracks: int
    exact_outside: bool
    rig_height: float
    quality: TransitionQuality
    seconds_search: float = 0.0
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k != "quality"}
        out["quality"] = dict(self.quality.__dict__)
        out["units"] = {"time": "s", "velocity": "scene units/s",
                        "acceleration": "scene units/s^2", "length": "scene units",
                        "angle": "degrees"}
        return out


# ---------------------------------------------------------------------------- helpers
def _yaw_of(m: FloatArray) -> float:
    return float(math.degrees(math.atan2(m[0, 2], m[0, 0])))


# ---------------------------------------------------------------------------- motion matching
def pose_cost(asset: Asset, options: TransitionOptions, at: float | Sequence[float],
              target_start: float | Sequence[float]) -> FloatArray:
    """The motion-matching cost of starting the window at ``at`` in A and ``target_start`` in
    B (scalars or equal-length sequences): what ``at="auto"`` minimises (see the module doc)."""
    a = asset.clip(options.from_clip)
    b = asset.clip(options.to_clip)
    rig = motion_rig(asset, (a, b), options.hips, options.root, NAME)
    rate = options.rate or source_rate((a, b)) or DEFAULT_RATE
    dt = 1.0 / rate
    ta = np.atleast_1d(np.asarray(at, dtype=np.float64))
    tb = np.atleast_1d(np.asarray(target_start, dtype=np.float64))
    fa = pose_features(rig, a, ta, dt, options.velocity_time)
    fb = pose_features(rig, b, tb, dt, options.velocity_time)
    return pair_cost(fa, fb, len(rig.joints))


# ---------------------------------------------------------------------------- phase
def locomotion_phase(asset: Asset, clip_name: str, rate: float | None = None,
                     hips: str | None = None) -> Phase:
    """The locomotion phase of a clip (see :class:`Phase` and the module doc)."""
    clip = asset.clip(clip_name)
    rig = motion_rig(asset, (clip,), hips, "align", NAME)
    return clip_phase(rig, clip, rate or source_rate((clip,)) or DEFAULT_RATE)


# ---------------------------------------------------------------------------- timing
@dataclass
class _Timing:
    at: float
    ts: float
    at_auto: bool
    ts_auto: bool
    cost: float = 0.0
    phase_a: Phase | None = None
    phase_b: Phase | None = None
    seconds: float = 0.0


def _ranges(options: TransitionOptions, a: Clip, b: Clip) -> tuple[tuple[float, float],
                                                                     tuple[float, float]]:
    span = options.duration if options.method == "crossfade" else 0.0
    return (a.start, a.end - span), (b.start, b.end - options.duration)


_EPS = 1e-9  # s: slack on the time ranges


def _check_window(options: TransitionOptions, a: Clip, b: Clip) -> None:
    """UsageError when the window is longer than the clips it plays through."""
    dur = options.duration
    problems = []
    if dur > b.duration + 1e-9:
        problems.append(f"duration: the window ({dur:g} s) is longer than clip {b.name!r} "
                        f"({b.duration:g} s)")
    if options.method == "crossfade" and dur > a.duration + 1e-9:
        problems.append(f"duration: the window ({dur:g} s) is longer than clip {a.name!r} "
                        f"({a.duration:g} s); crossfade plays A through the window")
    if problems:  # the window does not fit: the time checks would only echo it
        raise UsageError(f"{NAME}: " + "; ".join(problems))


def _given_times(options: TransitionOptions, a: Clip, b: Clip
                 ) -> tuple[float | None, float | None, bool, bool]:
    """``(at, ts, at_auto, ts_auto)`` as the options give them (``None``: to be searched);
    UsageError when a given time is outside its clip's range."""
    (a_lo, a_hi), (b_lo, b_hi) = _ranges(options, a, b)
    at_auto = options.at == AUTO
    ts_auto = options.target_start == AUTO or (options.target_start is None and at_auto
                                                and options.sync != "phase")
    at = a_hi if options.at is None else (None if at_auto else float(options.at))
    ts = None if ts_auto or options.sync == "phase" else (
        b.start if options.target_start is None else float(options.target_start))
    problems = []
    if at is not None and not a_lo - _EPS <= at <= a_hi + _EPS:
        what = "A's end minus the duration" if options.method == "crossfade" else "A's end"
        problems.append(f"at: expected {a_lo:g}-{max(a_hi, a_lo):g} s (A's start to {what}) "
                        f"for clip {a.name!r}, got {at:g}")
    if ts is not None and not b_lo - _EPS <= ts <= b_hi + _EPS:
        problems.append(f"target_start: expected {b_lo:g}-{max(b_hi, b_lo):g} s (B's start to "
                        f"its end minus the duration) for clip {b.name!r}, got {ts:g}")
    if problems:
        raise UsageError(f"{NAME}: " + "; ".join(problems))
    return at, ts, at_auto, ts_auto


def _resolve_timing(rig: Rig, options: TransitionOptions, a: Clip, b: Clip,
                    rate: float) -> _Timing:
    """The window's times in A and B: checked, searched where automatic, refined, snapped."""
    started = time.perf_counter()
    _check_window(options, a, b)
    given_at, given_ts, at_auto, ts_auto = _given_times(options, a, b)
    m = WindowSearch(rig, a, b, rate, options.velocity_time, *_ranges(options, a, b),
                     options.sync == "phase", options.duration, NAME)
    at, ts = m.search(given_at, given_ts, at_auto, ts_auto)
    if at_auto or ts_auto:
        at, ts = m.refine(at, ts, at_auto, ts_auto)
    at = _snap(float(np.clip(at, m.a_lo, max(m.a_hi, m.a_lo))), a)
    ts = _snap(float(np.clip(ts, m.b_lo, max(m.b_hi, m.b_lo))), b)
    cost_now = float(m.cost(np.array([at]), np.array([ts]))[0])
    return _Timing(at, ts, at_auto, ts_auto, cost_now, m.phase_a, m.phase_b,
                   time.perf_counter() - started)


def _snap(t: float, clip: Clip) -> float:
    """``t`` moved onto the clip's nearest key when closer than :data:`MIN_KEY_GAP` (below
    float32 time resolution: a window start there would only duplicate the key)."""
    keys = clip.key_times()
    if not len(keys):
        return t
    k = keys[int(np.argmin(np.abs(keys - t)))]
    # the bake drops source keys this close to the window's edge: snap within the same gap
    gap = max(MIN_KEY_GAP, 8.0 * float(np.finfo(np.float32).eps) * max(abs(clip.end), 1.0))
    return float(k) if abs(k - t) <= gap else t


# ---------------------------------------------------------------------------- blending
# ---------------------------------------------------------------------------- the pass
def transition(asset: Asset, options: TransitionOptions) -> Asset:
    """The asset with the transition clip added (see :func:`run` for the report)."""
    return run(asset, options)[0]


def run(asset: Asset, options: TransitionOptions) -> tuple[Asset, TransitionReport]:
    """Bake the transition ``options.from_clip`` -> ``options.to_clip`` as a new clip.

    Raises UsageError (unknown clip, bad option, a window that does not fit the clips, a name
    already taken), listing every reason, or PassError (the clips animate different skeletons,
    the root cannot be aligned).

    Stages: check the options and clips; build the rig; resolve the timing (motion matching,
    phase); blend the window (lossy); splice A before and aligned B after it (lossless); bake;
    measure.
    """
    started = time.perf_counter()
    a, b = _checked_clips(asset, options)
    rig = motion_rig(asset, (a, b), options.hips, options.root, NAME)
    rate = float(options.rate or source_rate((a, b)) or DEFAULT_RATE)
    timing = _resolve_timing(rig, options, a, b, rate)
    win = _blend(rig, options, a, b, timing.at, timing.ts, rate)
    times, tracks = _timeline(asset, rig, options, a, b, win, rate)
    extras = {"animtool_transition": {
        "from": a.name, "to": b.name, "method": options.method, "at": win.at,
        "targetStart": win.ts, "duration": options.duration}}
    clip = Clip(options.clip_name, tuple(tracks), extras)
    out = asset.add_clip(clip)
    exact = all(tr.interpolation == "LINEAR" or tr.key_count == 1
                for c in (a, b) for tr in c.tracks if tr.path != "weights")
    quality = TransitionQuality()
    if options.verify:
        quality = measure_transition(rig, options.method, a, b, clip, win, rate,
                                     options.duration)
    report = _report(rig, options, a, b, clip, timing, win, times, exact, quality, rate)
    report.seconds = time.perf_counter() - started
    return out, report


def _checked_clips(asset: Asset, options: TransitionOptions) -> tuple[Clip, Clip]:
    """A and B; UsageError listing every reason the options or clips cannot be used."""
    usage = list(options.problems())
    names = [c.name for c in asset.clips]
    have = ", ".join(repr(n) for n in names) or "none"
    for label, n in (("from", options.from_clip), ("to", options.to_clip)):
        if isinstance(n, str) and n and n not in names:
            usage.append(f"{label}: no clip named {n!r}; the asset has {have}")
    if not usage and options.clip_name in names:
        usage.append(f"name: the asset already has a clip named {options.clip_name!r} "
                     "(choose another name)")
    if usage:
        raise UsageError(f"{NAME}: " + "; ".join(usage))
    a = asset.clip(options.from_clip)
    b = asset.clip(options.to_clip)
    for c in (a, b):
        if not c.tracks or c.duration <= 0:
            usage.append(f"clip {c.name!r} has no duration to transition over")
    if usage:
        raise UsageError(f"{NAME}: " + "; ".join(usage))
    return a, b


def _blend(rig: Rig, options: TransitionOptions, a: Clip, b: Clip, at: float, ts: float,
           rate: float) -> BlendedWindow:
    """Sample A and B over the window, blend them by the method, and drive the root carrier
    by the blended ground velocity integrated from A's frame at ``at`` (lossy)."""
    dur = options.duration
    half_life = options.half_life
    if half_life is None and options.method != "crossfade":
        half_life = HALF_LIFE_SHARE * dur
    # the window: a uniform grid at the rate, plus A's and B's own keys inside it
    n = max(1, round(dur * rate))
    dt = dur / n
    s = _window_times(np.linspace(0.0, dur, n + 1), a.key_times() - at, b.key_times() - ts)
    va = vb = None
    if options.method != "crossfade":
        va, vb = channel_velocity(rig, a, at, dt), channel_velocity(rig, b, ts, dt)
    for round_ in range(STEP_ROUNDS + 1):  # finer keys where one step would move too far
        sa = sample_state(rig, a, at + s)
        sb = sample_state(rig, b, ts + s)
        wt, wr, ws, ground, yaw_d = blend_states(options.method, options.curve, options.decay,
                                                 sa, sb, va, vb, s, dur, half_life or dur, dt)
        refine = options.method != "crossfade" and round_ < STEP_ROUNDS  # crossfade: smooth
        finer = _finer_steps(rig, s, sb, wt, wr, ws) if refine else s
        if len(finer) == len(s):
            break
        s = finer
    k = rig.carrier
    align = np.eye(4)
    frames_out = None
    if k is not None:
        c_out, yaw_out = integrate_ground(sa.c[0], float(sa.yaw[0]), ground, yaw_d)
        frames_out = frame_matrices(c_out, yaw_out)
        kmat = transform.trs_to_matrix(wt[:, k], wr[:, k], ws[:, k])
        local = np.linalg.inv(rig.parent_world) @ frames_out @ kmat
        wt[:, k], wr[:, k], ws[:, k] = transform.matrix_to_trs(local)
        align = frames_out[-1] @ invert_rigid(sb.frames[-1:])[0]
    return BlendedWindow(at, ts, n, dt, s, sa, sb, wt, wr, ws, frames_out, align, half_life)


def _finer_steps(rig: Rig, s: FloatArray, sb: Any, wt: FloatArray, wr: FloatArray,
                 ws: FloatArray) -> FloatArray:
    """The window's times ``s`` with a midpoint added in every step over which a joint's
    offset from B (the blended pose less B's, in the character's frame) changes by more than
    :data:`MAX_STEP_SHARE` of the hard cut's pose jump (that offset at the window's start),
    so the first, fastest steps of an inertialization are baked finely enough that a player
    interpolating between keys follows the decay."""
    sk, joints = rig.skeleton, rig.joints
    p = sk.world_matrices(wt, wr, ws)[:, joints][..., :3, 3]  # (F, J, 3)
    pb = sk.world_matrices(sb.t, sb.r, sb.s)[:, joints][..., :3, 3]
    offset = p - pb
    jump = float(np.linalg.norm(offset[0], axis=-1).max())
    if jump <= 0.0 or len(s) < 2:
        return s
    step = np.linalg.norm(np.diff(offset, axis=0), axis=-1).max(axis=1)  # (F - 1,)
    wide = (step > MAX_STEP_SHARE * jump) & (np.diff(s) > 2.0 * MIN_KEY_GAP)
    if not wide.any():
        return s
    return np.unique(np.concatenate([s, 0.5 * (s[:-1][wide] + s[1:][wide])]))


def _timeline(asset: Asset, rig: Rig, options: TransitionOptions, a: Clip, b: Clip,
              win: BlendedWindow, rate: float) -> tuple[FloatArray, list[Track]]:
    """The new clip's times and tracks: A's keys before the window, the window, B's keys
    after it (shifted, the carrier moved by ``win.align``; lossless on LINEAR sources)."""
    sk = rig.skeleton
    k = rig.carrier
    at, ts, dur = win.at, win.ts, options.duration
    shift = at - ts
    t_pre = _keys(a, a.start, at, rate, upper_open=True)
    t_post = _keys(b, ts + dur, b.end, rate, upper_open=False, lower_open=True) + shift
    gap = max(MIN_KEY_GAP, 8.0 * float(np.finfo(np.float32).eps) * max(abs(b.end + shift), 1))
    t_win = at + win.s
    t_pre = t_pre[t_pre < t_win[0] - gap]
    t_post = t_post[t_post > t_win[-1] + gap]
    pre = a.sample(sk, t_pre)
    post = b.sample(sk, t_post - shift)
    pt, pr, ps = post.translation, post.rotation, post.scale
    if k is not None and len(t_post):
        g = np.linalg.inv(rig.parent_world) @ win.align @ rig.parent_world
        gq = rotation_of(g)
        pt[:, k] = pt[:, k] @ g[:3, :3].T + g[:3, 3]
        pr[:, k] = quat.mul(gq, pr[:, k])
    times = np.concatenate([t_pre, t_win, t_post])
    paths: dict[int, set[str]] = {bone: set(p) for bone, p in rig.animated.items()}
    if k is not None:
        paths.setdefault(k, set()).update({"translation", "rotation"})
    tracks = dense_tracks(sk, paths, times, np.concatenate([pre.translation, win.t, pt]),
                          np.concatenate([pre.rotation, win.r, pr]),
                          np.concatenate([pre.scale, win.sc, ps]))
    tracks += _weight_tracks(asset, options, a, b, t_pre, t_win, t_post, shift, win.s)
    return times, tracks


def _report(rig: Rig, options: TransitionOptions, a: Clip, b: Clip, clip: Clip,
            timing: _Timing, win: BlendedWindow, times: FloatArray, exact: bool,
            quality: TransitionQuality, rate: float) -> TransitionReport:
    """The report: the choices made, the new clip's extent and keys, quality and notes."""
    sk = rig.skeleton
    k = rig.carrier
    at, ts = win.at, win.ts
    notes = []
    if not exact:
        notes.append("a source has STEP or CUBICSPLINE tracks: outside the window they are "
                     f"resampled at {rate:g} Hz (close to, not exactly, the source)")
    if k is None and options.root == "align":
        notes.append("no root alignment: " + (
            "no hips found" if rig.hips is None else
            "the clips play in place (no travel or turn of the hips)" if not rig.travels else
            "the hips' chain is not animated"))
    if quality.crossing_channels:
        notes.append(
            f"inertialize: {len(quality.crossing_channels)} channel(s) where A was heading "
            "through B's pose settle on it instead of passing it (no overshoot); when that "
            "costs a velocity jump, dead-blend keeps the motion: "
            + ", ".join(quality.crossing_channels[:4])
            + (" ..." if len(quality.crossing_channels) > 4 else ""))
    phase_a = timing.phase_a or clip_phase(rig, a, rate)
    phase_b = timing.phase_b or clip_phase(rig, b, rate)
    return TransitionReport(
        name=clip.name, from_clip=a.name, to_clip=b.name, method=options.method,
        curve=options.curve, decay=options.decay, sync=options.sync,
        root=options.root if k is not None else "none", at=at, target_start=ts,
        duration=options.duration, half_life=win.half_life, rate=rate,
        at_auto=timing.at_auto, target_start_auto=timing.ts_auto,
        at_frame=(at - a.start) * rate, target_frame=(ts - b.start) * rate, cost=timing.cost,
        phase_from=float(phase_a.at(at)), phase_to=float(phase_b.at(ts)),
        period_from=phase_a.period, period_to=phase_b.period,
        hips=sk.names[rig.hips] if rig.hips is not None else None,
        carrier=sk.names[k] if k is not None else None,
        alignment={"translation": [float(v) for v in win.align[:3, 3]],
                   "yaw": _yaw_of(win.align)},
        start=float(times[0]), end=float(times[-1]), window_frames=len(win.s),
        keys=sum(tr.key_count for tr in clip.tracks), tracks=len(clip.tracks),
        exact_outside=exact, rig_height=rig.height, quality=quality,
        seconds_search=timing.seconds, notes=notes,
    )


def _window_times(grid: FloatArray, *keys: FloatArray) -> FloatArray:
    """The window's times: ``grid`` (0..duration) plus the source keys strictly inside it (so a
    crossfade of a clip with itself, or any LINEAR source segment, is reproduced between the
    keys, not only at them). An inner grid time within :data:`MIN_KEY_GAP` of a key moves onto
    the key (a grid time just beside a key would cut the key's corner); keys closer than that
    to each other or to the window's ends are not added."""
    extra = np.unique(np.concatenate(keys)) if keys else np.zeros(0)
    extra = extra[(extra > grid[0] + MIN_KEY_GAP) & (extra < grid[-1] - MIN_KEY_GAP)]
    if len(extra) > 1:
        extra = extra[np.concatenate([[True], np.diff(extra) >= MIN_KEY_GAP])]
    grid = grid.copy()
    if len(extra) and len(grid) > 2:
        inner = grid[1:-1]
        gap = np.abs(extra[:, None] - inner[None, :])  # (K, G)
        nearest = gap.argmin(axis=0)  # per inner grid time, the closest key
        snap = gap[nearest, np.arange(len(inner))] < MIN_KEY_GAP
        inner[snap] = extra[nearest[snap]]
    return np.unique(np.concatenate([grid, extra]))


def _keys(clip: Clip, lo: float, hi: float, rate: float, upper_open: bool,
          lower_open: bool = False) -> FloatArray:
    """Key times of ``clip`` in ``[lo, hi]`` (ends open as asked), plus a ``rate`` grid when a
    track is not LINEAR (a LINEAR re-bake on the source keys is exact; others are not)."""
    keys = clip.key_times()
    linear = all(tr.interpolation == "LINEAR" or tr.key_count == 1 for tr in clip.tracks
                 if tr.path != "weights")
    if not linear:
        n = math.floor((hi - lo) * rate + 1e-9)
        keys = np.unique(np.concatenate([keys, lo + np.arange(n + 1) / rate]))
    keep = (keys <= hi) if not upper_open else (keys < hi)
    keep &= (keys > lo) if lower_open else (keys >= lo)
    return keys[keep]


def _weight_tracks(asset: Asset, options: TransitionOptions, a: Clip, b: Clip,
                   t_pre: FloatArray, t_win: FloatArray, t_post: FloatArray, shift: float,
                   s: FloatArray) -> list[Track]:
    """Morph weight tracks: A before, crossfaded with the curve in the window, B after."""
    nodes = sorted({tr.node for c in (a, b) for tr in c.tracks if tr.path == "weights"})
    out = []
    w = curve_weight(options.curve, s / options.duration)[:, None]
    times = np.concatenate([t_pre, t_win, t_post])
    for node in nodes:
        ta, tb = a.track(node, "weights"), b.track(node, "weights")
        width = (ta or tb).width  # type: ignore[union-attr]

        def values(tr: Track | None, at: FloatArray, width: int = width,
                   node: int = node) -> FloatArray:
            if tr is not None:
                return tr.sample(at)
            default = asset.default_weights[node] if node < len(asset.default_weights) \
                else None
            base = np.zeros(width) if default is None else np.asarray(default, float)
            return np.repeat(base[None], len(at), axis=0)

        win = (1.0 - w) * values(ta, t_win) + w * values(tb, t_win - shift)
        dense = np.concatenate([values(ta, t_pre), win, values(tb, t_post - shift)])
        out.append(Track(node=node, path="weights", times=times, values=dense))
    return out


__all__ = [
    "AUTO",
    "CURVES",
    "DECAYS",
    "METHODS",
    "NAME",
    "ROOT_MODES",
    "SYNCS",
    "Phase",
    "TransitionOptions",
    "TransitionQuality",
    "TransitionReport",
    "common_skeleton",
    "curve_weight",
    "damped_offset",
    "locomotion_phase",
    "pose_cost",
    "quintic_offset",
    "rotation_exp",
    "rotation_log",
    "run",
    "smootherstep",
    "source_rate",
    "transition",
    "velocity_changes",
    "velocity_jumps",
]


# ---------------------------------------------------------------------------- command hooks
COMMAND_HELP = """Bake a smooth transition from clip A to clip B as a new clip.

The new clip plays A up to --at, blends into B over --duration seconds, then plays B
(from --target-start) to its end, continuing from A's position and facing. The report
gives the chosen frames and the quality: the world-space joint velocity jump at the
window's edges against a hard cut's, peak acceleration, overshoot and foot skate. Exit 2
for an unknown clip, a window that does not fit, or a bad option; exit 1 when the clips
animate different skeletons. Nothing is written on error.
"""
PLOT = "animtool.before_after:transition_png"


def _num(value: float | None, fmt: str = ".3g") -> str:
    return "-" if value is None else format(value, fmt)


def report_lines(data: dict[str, Any]) -> list[str]:
    """The command's text report of :meth:`TransitionReport.as_dict` (plus input/output)."""
    q = data["quality"]
    auto = []
    if data["at_auto"]:
        auto.append("at")
    if data["target_start_auto"]:
        auto.append("target start")
    chosen = f" (chosen: {', '.join(auto)}; cost {data['cost']:.4g})" if auto else \
        f" (cost {data['cost']:.4g})"
    method = data["method"] + (f" {data['decay']}" if data["method"] == "inertialize" else
                               f" {data['curve']}")
    align = data["alignment"]
    lines = [
        f"{data['input']} -> {data['output']}",
        f"{data['name']}: {data['from_clip']} -> {data['to_clip']}, {method}, "
        f"{data['duration']:g} s at {data['rate']:g} Hz",
        f"  window: {data['from_clip']} {data['at']:.4g} s (frame {data['at_frame']:.1f}) -> "
        f"{data['to_clip']} {data['target_start']:.4g} s (frame {data['target_frame']:.1f})"
        f"{chosen}",
        f"  phase: {_num(data['phase_from'], '.2f')} -> {_num(data['phase_to'], '.2f')} "
        f"(sync {data['sync']})",
        f"  root: {data['root']}" + (
            f" ({data['carrier']}; B moved by {[round(v, 4) for v in align['translation']]}, "
            f"yaw {align['yaw']:.2f} deg)" if data["carrier"] else ""),
        f"  clip: {data['start']:.4g}-{data['end']:.4g} s, {data['tracks']} tracks, "
        f"{data['keys']} keys",
        f"  velocity jump (scene units/s): start {_num(q['start_jump'])}, end "
        f"{_num(q['end_jump'])}; hard cut {_num(q['cut_jump'])} "
        f"({_num(None if q['reduction'] is None else 100 * q['reduction'], '.1f')}% less)",
        f"  peak acceleration {_num(q['peak_acceleration'])} (sources "
        f"{_num(q['source_peak_acceleration'])}); overshoot {_num(q['overshoot'])}"
        + ("" if q.get("offset_overshoot_rotation") is None else
           f" (offsets past B's pose: {q['offset_overshoot_rotation']:.3g}"
           f" deg, {q['offset_overshoot_translation']:.3g}; "
           f"{len(q['crossing_channels'])} channels where A was heading through B's pose "
           "settle on it)")
        + "; "
        f"foot skate {_num(q['foot_skate'])} (A {_num(q['foot_skate_from'])}, B "
        f"{_num(q['foot_skate_to'])})",
        f"  outside the window: {_num(q['max_deviation_before'])} from A, "
        f"{_num(q['max_deviation_after'])} from B (rig height {data['rig_height']:.4g})",
    ]
    lines += [f"  note: {n}" for n in data["notes"]]
    return lines
