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
from animtool.core.clip import Clip, Track
from animtool.core.humanoid import find_hips, find_humanoid
from animtool.core.skeleton import Skeleton
from animtool.errors import PassError, UsageError
from animtool.metrics import (
    box_overshoot,
    foot_skate,
    offset_overshoot,
    peak_acceleration,
    seam_jump,
    velocity_changes,
    velocity_jumps,
)
from animtool.options import option, seconds_or_auto
from animtool.passes.root_motion import twist_angle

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
MIN_SOURCE_RATE = 10.0  # Hz: keys sparser than this are hand-set, not a sampling rate
HALF_LIFE_SHARE = 0.5  # of duration: default half-life (spring, or A's extrapolated velocity)
DEFAULT_VELOCITY_TIME = 0.1  # s: a velocity difference of 1 m/s costs like 0.1 m of pose
TRAVEL_DISTANCE = 0.1  # of rig height: hips moving less over a clip do not travel (in place)
TRAVEL_TURN = math.radians(10.0)  # rad: hips turning less over a clip do not turn
CONTACT_HEIGHT = 0.025  # of rig height above the foot's lowest height: "near the ground"
PHASE_MIN_AMPLITUDE = 0.01  # of rig height: feet separation swing below this is not a gait
PHASE_MIN_CORRELATION = 0.3  # autocorrelation a cycle period must reach
REFINE_STEPS = 10  # sub-steps per frame when refining an automatic choice
MIN_KEY_GAP = 1e-5  # s: source keys this close to a window key are dropped (float32 times)
_SEARCH_ROWS = 512  # A frames per block of the cost matrix (bounds memory to rows x B x 8 bytes)
_UP = np.array([0.0, 1.0, 0.0])
_UP.flags.writeable = False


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
class TransitionQuality:
    """Quality of a baked transition, measured on the new clip at the bake rate.

    Velocities in scene units/s (m/s on metre rigs), accelerations in scene units/s^2, lengths
    in scene units. ``None`` where a figure cannot be measured (a window at the clip's start).

    Attributes:
        start_jump, end_jump: the pop at the window's start / end: over joints, the largest
            distance of the new clip's change of world velocity at that frame (from the frame
            interval before it to the one after) from the changes the sources themselves have
            there (the segment between A's and aligned B's; a source that ends there counts
            as going on at constant velocity). Natural accelerations do not count; a cut does.
        start_jump_raw, end_jump_raw: the new clip's change of world velocity there, without
            taking the source's own change away.
        max_jump: the larger of ``start_jump`` and ``end_jump``.
        worst_joint: the joint of ``max_jump``.
        cut_jump: the same measure for a hard cut from A at ``at`` to B at ``target_start``
            (B aligned to A at the cut), the larger at the cut's two frames.
        reduction: ``1 - max_jump / cut_jump`` (0.9 = the pop is 90% smaller than a cut's);
            ``None`` when a cut there would not pop either (A and B match exactly).
        peak_acceleration: largest joint acceleration at the window's inner frames.
        source_max_jump: largest frame-to-frame velocity change of any joint anywhere in A or
            B (the sources' own roughness: a seam below it is no pop).
        source_peak_acceleration: ``source_max_jump`` per frame interval.
        overshoot: how far any joint leaves the box of its positions in A, in A carried on
            by its velocity and in B during the window (character frame; world-space FK of
            mixed local channels can bulge slightly past it).
        overshoot_ab: the same against the box of A's and B's positions only.
        offset_overshoot_rotation, offset_overshoot_translation: inertialize only: how far any
            bone's offset from B goes past zero, i.e. past B's pose
            (:func:`animtool.metrics.offset_overshoot`), degrees and scene units (translation
            and scale); 0 means no overshoot.
        crossing_channels: inertialize only: ``"<bone> rotation|translation"`` where A's
            motion, carried on, would have passed B's pose inside the window (the offset
            settles on B's pose instead).
        foot_skate: distance the feet slide horizontally while near the ground in the window.
        foot_skate_from, foot_skate_to: the same over A's and B's own windows (reference).
        max_deviation_before, max_deviation_after: largest world joint distance of the new
            clip from A before the window and from (aligned, shifted) B after it.
    """

    start_jump: float | None = None
    end_jump: float | None = None
    start_jump_raw: float | None = None
    end_jump_raw: float | None = None
    max_jump: float = 0.0
    worst_joint: str = ""
    cut_jump: float = 0.0
    reduction: float | None = None
    peak_acceleration: float = 0.0
    source_max_jump: float = 0.0
    source_peak_acceleration: float = 0.0
    overshoot: float = 0.0
    overshoot_ab: float = 0.0
    offset_overshoot_rotation: float | None = None
    offset_overshoot_translation: float | None = None
    crossing_channels: list[str] = field(default_factory=list)
    foot_skate: float | None = None
    foot_skate_from: float | None = None
    foot_skate_to: float | None = None
    max_deviation_before: float = 0.0
    max_deviation_after: float = 0.0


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


# ---------------------------------------------------------------------------- curves & decays
def curve_weight(curve: str, x: FloatArray | float) -> FloatArray:
    """Blend weight 0..1 of ``curve`` at ``x`` (clipped to [0, 1])."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    if curve == "linear":
        return x
    if curve == "smoothstep":
        return x * x * (3.0 - 2.0 * x)
    if curve == "ease-in-out":
        return 0.5 - 0.5 * np.cos(np.pi * x)
    if curve == "smootherstep":
        return x * x * x * (x * (6.0 * x - 15.0) + 10.0)
    raise ValueError(f"Expected a curve in {CURVES}, got {curve!r}")


def smootherstep(x: FloatArray | float) -> FloatArray:
    """``6x^5 - 15x^4 + 10x^3`` on ``x`` clipped to [0, 1] (zero slope and curvature at ends)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def _expand(s: FloatArray, ndim: int) -> FloatArray:
    return np.asarray(s, dtype=np.float64).reshape(-1, *([1] * ndim))


ONE_SIGNED_ORDER = 2.5
"""Approach rate (``n = -v0 T / x0``, the offset's speed toward zero in units of
``|x0| / T``) from which a component decays as ``x0 (1 - u)^n``: below it the quintic's
bracket stays one-signed."""


def quintic_offset(x0: FloatArray, v0: FloatArray, s: FloatArray,
                   duration: float) -> FloatArray:
    """Inertialization decay of offsets ``x0`` with rates ``v0`` ``(..., C)`` (units and
    units/s) at times ``s`` ``(F,)`` (s): ``(F, ..., C)``, component by component.

    Each component starts at ``x0`` with rate ``v0`` and reaches exactly zero, with zero rate
    and acceleration, at ``T = duration``, and never changes sign: the result never passes
    B's pose (Bollo's requirement, met without shortening the decay). With ``u = s / T``:

    - ``(1 - u)^3 (x0 (1 + 3u + 6u^2) + v0 T (u + 3u^2))``: the quintic with zero initial
      acceleration (``1 - smootherstep(u)`` when ``v0 = 0``). It is one-signed while the
      offset heads away from zero, or toward it with ``n = -v0 T / x0 < 2.5``;
    - ``x0 (1 - u)^n`` for faster approaches (``n >= 2.5``): the offset slows down to settle
      on B's pose instead of crossing it. Its initial deceleration, ``(n - 1) v0^2 / (n x0)``,
      is at most twice the least any curve that stops at zero can have (``v0^2 / 2 x0``).

    When A's motion heads through B's pose within a frame or two (``|x0|`` small against
    ``|v0| dt``), stopping at B costs a velocity change of about ``|v0|``; dead blending or
    crossfade keep that motion instead (they blend poses, not offsets).
    """
    x0 = np.asarray(x0, dtype=np.float64)
    v0 = np.asarray(v0, dtype=np.float64)
    u = np.clip(_expand(s, x0.ndim) / duration, 0.0, 1.0)
    vt = v0 * duration
    quintic = (1.0 - u) ** 3 * (x0 * (1.0 + 3.0 * u + 6.0 * u * u) + vt * (u + 3.0 * u * u))
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.where(x0 != 0.0, -vt / np.where(x0 != 0.0, x0, 1.0), 0.0)
    fast = n >= ONE_SIGNED_ORDER
    if not fast.any():
        return quintic
    power = x0 * (1.0 - u) ** np.where(fast, n, 3.0)
    return np.where(fast, power, quintic)


def damped_offset(x0: FloatArray, v0: FloatArray, s: FloatArray, half_life: float,
                  duration: float) -> FloatArray:
    """Critically damped inertialization of offsets ``x0`` with rates ``v0`` ``(..., C)`` at
    times ``s`` ``(F,)``: ``(F, ..., C)``.

    ``(1 + y s) exp(-y s)`` (the critically damped spring's response to a step: value 1, zero
    slope at the start, ``y = 2 ln 2 / half_life``) times :func:`quintic_offset`: the same
    start value and rate, exactly zero at ``duration``, and one-signed per component.
    """
    y = 2.0 * math.log(2.0) / half_life
    ss = _expand(s, np.asarray(x0).ndim)
    return (1.0 + y * ss) * np.exp(-y * ss) * quintic_offset(x0, v0, s, duration)


def _kernel(decay: str, s: FloatArray, half_life: float, duration: float) -> FloatArray:
    """The decay of a unit offset with zero initial velocity, ``(F,)``."""
    one = np.ones(1)
    if decay == "quintic":
        return quintic_offset(one, np.zeros(1), s, duration)[:, 0]
    return damped_offset(one, np.zeros(1), s, half_life, duration)[:, 0]


# ---------------------------------------------------------------------------- rotation helpers
def rotation_log(q: FloatArray) -> FloatArray:
    """Rotation vectors ``(..., 3)`` (axis x angle, radians, angle <= pi) of quaternions."""
    q = quat.ensure_positive_w(quat.normalize(q))
    v = q[..., :3]
    n = np.linalg.norm(v, axis=-1)
    ang = 2.0 * np.arctan2(n, q[..., 3])
    scale = np.where(n > 1e-12, ang / np.where(n > 1e-12, n, 1.0), 2.0)
    return v * scale[..., None]


def rotation_exp(r: FloatArray) -> FloatArray:
    """Unit quaternions ``(..., 4)`` of rotation vectors ``(..., 3)``."""
    r = np.asarray(r, dtype=np.float64)
    ang = np.linalg.norm(r, axis=-1)
    k = np.where(ang > 1e-12, np.sin(0.5 * ang) / np.where(ang > 1e-12, ang, 1.0), 0.5)
    return np.concatenate([r * k[..., None], np.cos(0.5 * ang)[..., None]], axis=-1)


def _yaw_quat(yaw: FloatArray) -> FloatArray:
    yaw = np.asarray(yaw, dtype=np.float64)
    return quat.from_axis_angle(np.broadcast_to(_UP, (*yaw.shape, 3)), yaw)


def _frame_matrices(c: FloatArray, yaw: FloatArray) -> FloatArray:
    """Character frames ``(F, 4, 4)``: rotation about +Y by ``yaw``, origin ``c``."""
    m = np.zeros((len(yaw), 4, 4))
    m[:, :3, :3] = quat.to_matrix(_yaw_quat(yaw))
    m[:, :3, 3] = c
    m[:, 3, 3] = 1.0
    return m


def _inverse_rigid(m: FloatArray) -> FloatArray:
    out = np.zeros_like(m)
    rt = np.swapaxes(m[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _to_frame(frames: FloatArray, points: FloatArray) -> FloatArray:
    """Points ``(F, J, 3)`` in the frames ``(F, 4, 4)`` (world -> character)."""
    inv = _inverse_rigid(frames)
    return np.einsum("fij,fkj->fki", inv[:, :3, :3], points) + inv[:, None, :3, 3]


def _yaw_of(m: FloatArray) -> float:
    return float(math.degrees(math.atan2(m[0, 2], m[0, 0])))


# ---------------------------------------------------------------------------- quality measures
# ---------------------------------------------------------------------------- the rig
@dataclass(frozen=True)
class _Rig:
    skeleton: Skeleton
    height: float
    hips: int | None
    hips_rest: FloatArray  # (4,) hips' rest world rotation
    carrier: int | None  # the bone blended in the character frame (None: no root handling)
    parent_world: FloatArray  # (4, 4) world of the carrier's parent (static)
    joints: IntArray
    feet: IntArray
    animated: dict[int, set[str]]  # bone -> paths animated by A or B
    frame_features: bool  # motion-matching features in the character frame (else world)
    travels: bool  # some clip moves the hips over the ground or turns them


def clip_skeleton(asset: Asset, clip: Clip) -> Skeleton | None:
    """The skeleton holding most of ``clip``'s animated nodes (``None`` when none)."""
    nodes = {tr.node for tr in clip.tracks if tr.path != "weights"}
    best, count = None, 0
    for sk in asset.skeletons:
        n = sum(sk.bone_of_node(node) is not None for node in nodes)
        if n > count:
            best, count = sk, n
    return best


def common_skeleton(asset: Asset, clips: Sequence[Clip], name: str) -> Skeleton:
    """The one skeleton all ``clips`` animate; PassError (prefixed ``name``) when they differ."""
    found = [(c, clip_skeleton(asset, c)) for c in clips]
    distinct = []
    for _, sk in found:
        if sk is not None and all(sk is not d for d in distinct):
            distinct.append(sk)
    if len(distinct) > 1:
        parts = ", ".join(f"{c.name!r} animates the skeleton of {sk.names[0]!r}"
                          for c, sk in found if sk is not None)
        raise PassError(f"{name}: the clips animate different skeletons ({parts})")
    return distinct[0] if distinct else asset.scene


def source_rate(clips: Sequence[Clip]) -> float | None:
    """The key rate (Hz) of the clips: the finest median key interval over their tracks, or
    ``None`` when their keys are sparser than :data:`MIN_SOURCE_RATE` (hand-set keys)."""
    rates = []
    for c in clips:
        steps = [np.diff(tr.times) for tr in c.tracks if tr.key_count > 1]
        steps = [s[s > 0] for s in steps]
        flat = np.concatenate(steps) if steps else np.zeros(0)
        if len(flat):
            rates.append(1.0 / float(np.median(flat)))
    if not rates:
        return None
    rate = max(rates)
    if abs(rate - round(rate)) < 1e-3 * rate:
        rate = float(round(rate))
    # sparse hand-set keys are no sampling rate: use the default then
    return rate if MIN_SOURCE_RATE <= rate <= RATE_RANGE[1] else None


def _animated(sk: Skeleton, clips: Sequence[Clip]) -> dict[int, set[str]]:
    out: dict[int, set[str]] = {}
    for c in clips:
        for tr in c.tracks:
            if tr.path == "weights":
                continue
            b = sk.bone_of_node(tr.node)
            if b is not None:
                out.setdefault(b, set()).add(tr.path)
    return out


def _build_rig(asset: Asset, clips: Sequence[Clip], hips_name: str | None, root: str,
               name: str) -> _Rig:
    sk = common_skeleton(asset, clips, name)
    height = sk.rig_height()
    if not height > 0:
        height = asset.scene.rig_height()
    height = height if height > 0 else 1.0
    if hips_name is not None:
        hips = sk.get(hips_name)
        if hips is None:
            close = [n for n in sk.names if hips_name.lower() in n.lower()][:5]
            raise UsageError(f"{name}: hips: no bone named {hips_name!r}"
                             + (f"; similar: {', '.join(close)}" if close else ""))
    else:
        hips = find_hips(sk)
    rest_world = sk.rest_world_matrices()
    animated = _animated(sk, clips)
    carrier = None
    parent_world = np.eye(4)
    hips_rest = quat.IDENTITY.copy()
    travels = False
    if hips is not None:
        hips_rest = _rotation_of(rest_world[hips])
        travels = any(_travels(sk, hips, hips_rest, c, height) for c in clips)
        if root == "align" and travels:
            for b in sk.chain(hips)[::-1]:  # top first
                if int(b) in animated and animated[int(b)] & {"translation", "rotation",
                                                              "scale"}:
                    carrier = int(b)
                    break
    if carrier is not None:
        parent = int(sk.parents[carrier])
        parent_world = rest_world[parent] if parent >= 0 else np.eye(4)
        axes = np.linalg.norm(parent_world[:3, :3], axis=0)
        if transform.shear(parent_world[:3, :3]) > transform.SIMILARITY_TOLERANCE:
            raise PassError(f"{name}: the root node {sk.names[carrier]!r} hangs below a node "
                            f"with non-uniform scale {np.round(axes, 6).tolist()}; aligning "
                            "the root would shear it (use root 'none')")
    feet: list[int] = []
    try:
        hum = find_humanoid(sk, {"hips": sk.names[hips]} if hips is not None else None)
        feet = [f for f in (hum.left_foot, hum.right_foot) if f is not None]
    except (LookupError, KeyError):
        feet = []
    return _Rig(sk, float(height), hips, hips_rest, carrier, parent_world,
                sk.joint_bones(), np.asarray(feet, dtype=np.int64), animated,
                hips is not None and root == "align", travels)


def _travels(sk: Skeleton, hips: int, hips_rest: FloatArray, clip: Clip, height: float) -> bool:
    """Whether ``clip`` moves the hips over the ground or turns them (root motion)."""
    if clip.duration <= 0:
        return False
    times = np.linspace(clip.start, clip.end, max(2, int(clip.duration * DEFAULT_RATE) + 1))
    pose = clip.sample(sk, times)
    world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)[:, hips]
    c = world[:, :3, 3][:, [0, 2]]
    yaw = twist_angle(quat.mul(_rotation_of(world), quat.conj(hips_rest)))
    return bool(np.linalg.norm(c[-1] - c[0]) > TRAVEL_DISTANCE * height
                or abs(yaw[-1] - yaw[0]) > TRAVEL_TURN)


def _rotation_of(m: FloatArray) -> FloatArray:
    lin = m[..., :3, :3]
    n = np.linalg.norm(lin, axis=-2, keepdims=True)
    return quat.from_matrix(lin / np.where(n > 0, n, 1.0))


# ---------------------------------------------------------------------------- sampling
@dataclass
class _State:
    """A clip evaluated at some times: local channels (carrier in the character frame),
    world matrices and the character frame."""

    t: FloatArray
    r: FloatArray
    s: FloatArray
    world: FloatArray
    c: FloatArray
    yaw: FloatArray

    @property
    def frames(self) -> FloatArray:
        return _frame_matrices(self.c, self.yaw)


def _trajectory(rig: _Rig, world: FloatArray) -> tuple[FloatArray, FloatArray]:
    f = world.shape[0]
    if rig.hips is None:
        return np.zeros((f, 3)), np.zeros(f)
    h = world[:, rig.hips]
    c = h[:, :3, 3] * np.array([1.0, 0.0, 1.0])
    rel = quat.mul(_rotation_of(h), quat.conj(rig.hips_rest))
    return c, twist_angle(rel)


def _sample(rig: _Rig, clip: Clip, times: FloatArray) -> _State:
    sk = rig.skeleton
    pose = clip.sample(sk, times)
    t, r, s = pose.translation, pose.rotation, pose.scale
    world = sk.world_matrices(t, r, s)
    c, yaw = _trajectory(rig, world)
    k = rig.carrier
    if k is not None:
        local = transform.trs_to_matrix(t[:, k], r[:, k], s[:, k])
        frame = _inverse_rigid(_frame_matrices(c, yaw))
        kt, kr, ks = transform.matrix_to_trs(frame @ rig.parent_world @ local)
        t[:, k], r[:, k], s[:, k] = kt, kr, ks
    return _State(t, r, s, world, c, yaw)


def _joint_positions(rig: _Rig, world: FloatArray, frames: FloatArray | None) -> FloatArray:
    p = world[..., :3, 3][:, rig.joints]
    return p if frames is None else _to_frame(frames, p)


# ---------------------------------------------------------------------------- motion matching
def _features(rig: _Rig, clip: Clip, times: FloatArray, dt: float, tau: float) -> FloatArray:
    """Motion-matching features ``(F, J * 6)`` at ``times``: joint positions and velocities
    (central differences over ``dt``) in the character frame, divided by the rig height, the
    velocities times ``tau``."""
    f = len(times)
    tp = np.maximum(times - dt, clip.start)  # one-sided at the clip's ends, not clamped
    tn = np.minimum(times + dt, clip.end)
    span = np.where(tn > tp, tn - tp, 1.0)[:, None, None]
    ext = np.concatenate([tp, times, tn])
    pose = clip.sample(rig.skeleton, ext)
    world = rig.skeleton.world_matrices(pose.translation, pose.rotation, pose.scale)
    p = world[..., :3, 3][:, rig.joints]
    c, yaw = _trajectory(rig, world[f:2 * f])
    if rig.frame_features:
        inv = _inverse_rigid(_frame_matrices(c, yaw))
    else:
        inv = np.tile(np.eye(4), (f, 1, 1))
    rot = inv[:, :3, :3]
    pos = np.einsum("fij,fkj->fki", rot, p[f:2 * f]) + inv[:, None, :3, 3]
    vel = np.einsum("fij,fkj->fki", rot, (p[2 * f:] - p[:f]) / span)
    feats = np.concatenate([pos, tau * vel], axis=-1) / rig.height
    return feats.reshape(f, -1)


def _pair_cost(fa: FloatArray, fb: FloatArray, joints: int) -> FloatArray:
    return np.sum((fa - fb) ** 2, axis=-1) / joints


def _best_pair(fa: FloatArray, fb: FloatArray, joints: int) -> tuple[int, int, float]:
    """Argmin of the cost matrix between features ``fa`` ``(N, D)`` and ``fb`` ``(M, D)``, in
    blocks of rows."""
    nb = np.sum(fb * fb, axis=1)
    best = (0, 0, math.inf)
    for start in range(0, len(fa), _SEARCH_ROWS):
        block = fa[start:start + _SEARCH_ROWS]
        d = np.sum(block * block, axis=1)[:, None] + nb[None, :] - 2.0 * (block @ fb.T)
        k = int(np.argmin(d))
        i, j = divmod(k, d.shape[1])
        if d[i, j] < best[2]:
            best = (start + i, j, float(d[i, j]))
    return best[0], best[1], max(best[2], 0.0) / joints


def pose_cost(asset: Asset, options: TransitionOptions, at: float | Sequence[float],
              target_start: float | Sequence[float]) -> FloatArray:
    """The motion-matching cost of starting the window at ``at`` in A and ``target_start`` in
    B (scalars or equal-length sequences): what ``at="auto"`` minimises (see the module doc)."""
    a = asset.clip(options.from_clip)
    b = asset.clip(options.to_clip)
    rig = _build_rig(asset, (a, b), options.hips, options.root, NAME)
    rate = options.rate or source_rate((a, b)) or DEFAULT_RATE
    dt = 1.0 / rate
    ta = np.atleast_1d(np.asarray(at, dtype=np.float64))
    tb = np.atleast_1d(np.asarray(target_start, dtype=np.float64))
    fa = _features(rig, a, ta, dt, options.velocity_time)
    fb = _features(rig, b, tb, dt, options.velocity_time)
    return _pair_cost(fa, fb, len(rig.joints))


# ---------------------------------------------------------------------------- phase
@dataclass(frozen=True)
class Phase:
    """A clip's locomotion cycle: ``period`` (s) and ``offset`` (s, a time of phase 0).

    ``method``: ``"contacts"`` (phase 0 is the left foot's touchdown), ``"feet"`` (no
    touchdown seen: phase 0 is the left foot furthest ahead) or ``"normalised"`` (no gait:
    the clip's length is one cycle starting at its start)."""

    period: float
    offset: float
    method: str

    def at(self, t: float | FloatArray) -> FloatArray:
        """Phase 0..1 at time(s) ``t``."""
        return np.mod((np.asarray(t, dtype=np.float64) - self.offset) / self.period, 1.0)


def locomotion_phase(asset: Asset, clip_name: str, rate: float | None = None,
                     hips: str | None = None) -> Phase:
    """The locomotion phase of a clip (see :class:`Phase` and the module doc)."""
    clip = asset.clip(clip_name)
    rig = _build_rig(asset, (clip,), hips, "align", NAME)
    return _phase(rig, clip, rate or source_rate((clip,)) or DEFAULT_RATE)


def _phase(rig: _Rig, clip: Clip, rate: float) -> Phase:
    fallback = Phase(max(clip.duration, 1.0 / rate), clip.start, "normalised")
    if len(rig.feet) < 2 or rig.hips is None or clip.duration <= 0:
        return fallback
    n = math.floor(clip.duration * rate + 1e-9) + 1
    times = clip.start + np.arange(n) / rate
    pose = clip.sample(rig.skeleton, times)
    world = rig.skeleton.world_matrices(pose.translation, pose.rotation, pose.scale)
    c, yaw = _trajectory(rig, world)
    feet = world[..., :3, 3][:, rig.feet[:2]]
    local = _to_frame(_frame_matrices(c, yaw), feet)
    signal = local[:, 0, 2] - local[:, 1, 2]  # left foot ahead of the right (+Z forward)
    signal = signal - signal.mean()
    if signal.std() < PHASE_MIN_AMPLITUDE * rig.height or n < 4:
        return fallback
    period = _period(signal, rate)
    if period is None:
        period = clip.duration  # one cycle (a loop) or less
    else:
        cycles = clip.duration / period
        if round(cycles) >= 1 and abs(cycles - round(cycles)) < 0.1:
            period = clip.duration / round(cycles)  # clips hold whole cycles
    # phase 0: the left foot's touchdown (its height falling below the contact height)
    heights = feet[..., 1]
    thr = heights.min(axis=0) + CONTACT_HEIGHT * rig.height
    for side, shift in ((0, 0.0), (1, 0.5)):
        h = heights[:, side]
        down = np.flatnonzero((h[:-1] >= thr[side]) & (h[1:] < thr[side]))
        if len(down):
            frac = (h[down] - thr[side]) / (h[down] - h[down + 1])
            touch = times[down] + frac / rate - shift * period
            angle = np.angle(np.mean(np.exp(2j * np.pi * touch / period)))
            return Phase(period, float(angle / (2.0 * np.pi) * period), "contacts")
    k = np.exp(-2j * np.pi * (times - clip.start) / period)
    theta = float(np.angle(np.sum(signal * k)))
    offset = clip.start + theta / (2.0 * np.pi) * period  # signal ~ cos(2 pi (t - offset) / P)
    return Phase(period, offset, "feet")


def _period(signal: FloatArray, rate: float) -> float | None:
    """Cycle period (s) of ``signal`` by normalised autocorrelation, or None."""
    n = len(signal)
    full = np.correlate(signal, signal, mode="full")[n - 1:]
    norm = full / np.maximum(np.arange(n, 0, -1), 1) / max(float(np.mean(signal ** 2)), 1e-300)
    below = np.flatnonzero(norm < 0.0)
    if not len(below):
        return None
    lo = int(below[0])
    hi = n - max(2, n // 8)  # lags need enough overlap to mean something
    if hi <= lo + 1:
        return None
    seg = norm[lo:hi]
    peaks = np.flatnonzero((seg[1:-1] >= seg[:-2]) & (seg[1:-1] >= seg[2:])) + 1
    if not len(peaks):
        return None
    top = float(seg[peaks].max())
    if top < PHASE_MIN_CORRELATION:
        return None
    k = lo + int(peaks[np.flatnonzero(seg[peaks] >= 0.8 * top)[0]])  # the first strong peak
    a, b, c = norm[k - 1], norm[k], norm[k + 1]
    den = a - 2.0 * b + c
    shift = 0.5 * (a - c) / den if den < 0 else 0.0
    return (k + float(np.clip(shift, -0.5, 0.5))) / rate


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


def _resolve_timing(rig: _Rig, options: TransitionOptions, a: Clip, b: Clip,
                    rate: float) -> _Timing:
    started = time.perf_counter()
    (a_lo, a_hi), (b_lo, b_hi) = _ranges(options, a, b)
    problems = []
    dur = options.duration
    if dur > b.duration + 1e-9:
        problems.append(f"duration: the window ({dur:g} s) is longer than clip {b.name!r} "
                        f"({b.duration:g} s)")
    if options.method == "crossfade" and dur > a.duration + 1e-9:
        problems.append(f"duration: the window ({dur:g} s) is longer than clip {a.name!r} "
                        f"({a.duration:g} s); crossfade plays A through the window")
    if problems:  # the window does not fit: the time checks below would only echo it
        raise UsageError(f"{NAME}: " + "; ".join(problems))
    at_auto = options.at == AUTO
    ts_auto = options.target_start == AUTO or (options.target_start is None and at_auto
                                                and options.sync != "phase")
    at = a_hi if options.at is None else (None if at_auto else float(options.at))
    ts = None if ts_auto or options.sync == "phase" else (
        b.start if options.target_start is None else float(options.target_start))
    eps = 1e-9
    if at is not None and not a_lo - eps <= at <= a_hi + eps:
        what = "A's end minus the duration" if options.method == "crossfade" else "A's end"
        problems.append(f"at: expected {a_lo:g}-{max(a_hi, a_lo):g} s (A's start to {what}) "
                        f"for clip {a.name!r}, got {at:g}")
    if ts is not None and not b_lo - eps <= ts <= b_hi + eps:
        problems.append(f"target_start: expected {b_lo:g}-{max(b_hi, b_lo):g} s (B's start to "
                        f"its end minus the duration) for clip {b.name!r}, got {ts:g}")
    if problems:
        raise UsageError(f"{NAME}: " + "; ".join(problems))
    dt = 1.0 / rate
    tau = options.velocity_time
    joints = len(rig.joints)
    phase_a = phase_b = None
    if options.sync == "phase":
        phase_a, phase_b = _phase(rig, a, rate), _phase(rig, b, rate)

    def phase_ts(times: FloatArray) -> FloatArray:
        assert phase_a is not None and phase_b is not None
        want = phase_a.at(times)
        return b_lo + np.mod(want - phase_b.at(b_lo), 1.0) * phase_b.period

    def grid(lo: float, hi: float) -> FloatArray:
        n = math.floor((hi - lo) * rate + 1e-9)
        return lo + np.arange(n + 1) / rate

    if at_auto:
        cand_a = grid(a_lo, a_hi)
        fa = _features(rig, a, cand_a, dt, tau)
        if options.sync == "phase":
            tsc = phase_ts(cand_a)
            ok = tsc <= b_hi + eps
            if not ok.any():
                raise UsageError(f"{NAME}: sync phase: no time in clip {b.name!r} with A's "
                                 f"phase leaves room for a {dur:g} s window")
            cost = np.where(ok, _pair_cost(fa, _features(rig, b, tsc, dt, tau), joints),
                            np.inf)
            i = int(np.argmin(cost))
            at, ts = float(cand_a[i]), float(tsc[i])
        elif ts_auto:
            cand_b = grid(b_lo, b_hi)
            i, j, _ = _best_pair(fa, _features(rig, b, cand_b, dt, tau), joints)
            at, ts = float(cand_a[i]), float(cand_b[j])
        else:
            assert ts is not None
            cost = _pair_cost(fa, _features(rig, b, np.array([ts]), dt, tau), joints)
            at = float(cand_a[int(np.argmin(cost))])
    elif ts_auto:
        cand_b = grid(b_lo, b_hi)
        assert at is not None
        cost = _pair_cost(_features(rig, a, np.array([at]), dt, tau),
                          _features(rig, b, cand_b, dt, tau), joints)
        ts = float(cand_b[int(np.argmin(cost))])
    elif options.sync == "phase":
        assert at is not None
        ts = float(phase_ts(np.array([at]))[0])
        if ts > b_hi + eps:
            raise UsageError(f"{NAME}: sync phase: B's time with A's phase at {at:g} s is "
                             f"{ts:g} s, which leaves no room for a {dur:g} s window in clip "
                             f"{b.name!r} (ends {b.end:g} s)")
    assert at is not None and ts is not None
    if at_auto or ts_auto:  # refine to a tenth of a frame around the grid's best pair
        steps = np.linspace(-dt, dt, 2 * REFINE_STEPS + 1)
        ca = np.clip(at + steps, a_lo, a_hi) if at_auto else np.array([at])
        if options.sync == "phase":
            cb = phase_ts(ca)
            cost = np.where(cb <= b_hi + eps, _pair_cost(
                _features(rig, a, ca, dt, tau), _features(rig, b, cb, dt, tau), joints),
                np.inf)
            k = int(np.argmin(cost))
            at, ts = float(ca[k]), float(cb[k])
        else:
            cb = np.clip(ts + steps, b_lo, b_hi) if ts_auto else np.array([ts])
            fa = _features(rig, a, ca, dt, tau)
            fb = _features(rig, b, cb, dt, tau)
            i, j, _ = _best_pair(fa, fb, joints)
            at, ts = float(ca[i]), float(cb[j])
    at = _snap(float(np.clip(at, a_lo, max(a_hi, a_lo))), a)
    ts = _snap(float(np.clip(ts, b_lo, max(b_hi, b_lo))), b)
    cost_now = float(_pair_cost(_features(rig, a, np.array([at]), dt, tau),
                                _features(rig, b, np.array([ts]), dt, tau), joints)[0])
    return _Timing(at, ts, at_auto, ts_auto, cost_now, phase_a, phase_b,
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
@dataclass
class _Velocity:
    """Channel velocities at one instant (per second): translation, angular (parent frame),
    scale ``(B, 3)``; ground velocity in the facing frame ``(3,)`` and yaw rate. ``step``:
    ``(B, 4)`` the rotation over one frame ahead, ``r1 = step r0`` (parent frame); ``r``:
    ``(B, 4)`` the rotation at the instant."""

    t: FloatArray
    w: FloatArray
    s: FloatArray
    ground: FloatArray
    yaw: float
    r: FloatArray
    step: FloatArray


def _velocity(rig: _Rig, clip: Clip, at: float, dt: float) -> _Velocity:
    """Velocities of ``clip`` at ``at`` over the frame ahead, ``[at, at + dt]`` (over the frame
    before when the clip ends sooner: it goes on at that velocity).

    One-sided on purpose: the pose a frame after the seam is then what the clip itself does
    next, so a seam follows the source's own next frame even when its keys move a lot per
    frame (a central difference averages two frames and, through FK, pops at fast joints)."""
    ahead = at + dt <= clip.end + 1e-9
    other = at + dt if ahead else max(at - dt, clip.start)
    st = _sample(rig, clip, np.array([at, other]))
    b = rig.skeleton.bone_count
    span = (other - at) if ahead else (at - other)
    if span <= 0:
        return _Velocity(np.zeros((b, 3)), np.zeros((b, 3)), np.zeros((b, 3)), np.zeros(3),
                         0.0, st.r[0], np.tile(quat.IDENTITY, (b, 1)))
    sign = 1.0 if ahead else -1.0
    vt = sign * (st.t[1] - st.t[0]) / span
    vs = sign * (st.s[1] - st.s[0]) / span
    delta = quat.mul(st.r[1], quat.conj(st.r[0]))  # r(other) = delta r(at)
    vw = sign * rotation_log(delta) / span
    step = delta if ahead else quat.conj(delta)
    if abs(span - dt) > 1e-12:  # a clip shorter than a frame: scale to one frame
        step = rotation_exp(vw * dt)
    ground = quat.rotate(quat.conj(_yaw_quat(st.yaw[0])), sign * (st.c[1] - st.c[0]) / span)
    return _Velocity(vt, vw, vs, ground, float(sign * (st.yaw[1] - st.yaw[0]) / span), st.r[0],
                     step)


def _log_near(q: FloatArray, ref: FloatArray) -> FloatArray:
    """Rotation vectors ``(..., 3)`` of ``q`` on the branch nearest ``ref`` (``|x - ref|``
    smallest among ``x`` and ``x - 2 pi x / |x|``), so offsets stay continuous past pi."""
    x = rotation_log(q)
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    alt = x - 2.0 * math.pi * x / np.where(n > 0, n, 1.0)
    far = np.linalg.norm(x - ref, axis=-1) > np.linalg.norm(alt - ref, axis=-1)
    return np.where(far[..., None], alt, x)


def inertial_offsets(va: _Velocity, vb: _Velocity, a0t: FloatArray, b0t: FloatArray,
                     a0s: FloatArray, b0s: FloatArray, dt: float
                     ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
                                FloatArray]:
    """The offsets of A from B at the window's start and their rates, per bone ``(B, 3)``:
    ``x0t, v0t, x0r, v0r, x0s, v0s`` (translation, rotation vector of ``A B^-1``, scale; rates
    per second over the first frame, each clip moved one frame ahead by its own step)."""
    x0t, x0s = a0t - b0t, a0s - b0s
    v0t, v0s = va.t - vb.t, va.s - vb.s
    off0 = quat.mul(va.r, quat.conj(vb.r))
    x0r = rotation_log(off0)
    off1 = quat.mul(quat.mul(va.step, va.r), quat.conj(quat.mul(vb.step, vb.r)))
    v0r = (_log_near(off1, x0r) - x0r) / dt
    return x0t, v0t, x0r, v0r, x0s, v0s


def _ground_deltas(st: _State) -> tuple[FloatArray, FloatArray]:
    """Per window interval: ground displacement in the facing frame ``(N, 3)``, yaw change."""
    d = np.diff(st.c, axis=0)
    return quat.rotate(quat.conj(_yaw_quat(st.yaw[:-1])), d), np.diff(st.yaw)


def _blend_window(rig: _Rig, options: TransitionOptions, sa: _State, sb: _State,
                  va: _Velocity | None, vb: _Velocity | None, s: FloatArray,
                  half_life: float, dt: float
                  ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Blended channels ``(N+1, B, 3|4|3)`` and ground/yaw deltas ``(N, 3)``, ``(N,)``."""
    dur = options.duration
    w = curve_weight(options.curve, s / dur)[:, None, None]
    mid = 0.5 * (s[1:] + s[:-1])
    wm = curve_weight(options.curve, mid / dur)[:, None]
    da, ya = _ground_deltas(sa)
    db, yb = _ground_deltas(sb)
    step = np.diff(s)
    if options.method == "crossfade":
        t = (1.0 - w) * sa.t + w * sb.t
        sc = (1.0 - w) * sa.s + w * sb.s
        r = quat.slerp(sa.r, sb.r, w[..., 0])
        ground = (1.0 - wm) * da + wm * db
        yaw = (1.0 - wm[:, 0]) * ya + wm[:, 0] * yb
        return t, r, sc, ground, yaw
    assert va is not None and vb is not None
    a0t, a0r, a0s = sa.t[0], sa.r[0], sa.s[0]
    if options.method == "inertialize":
        x0t, v0t, x0r, v0r, x0s, v0s = inertial_offsets(va, vb, a0t, sb.t[0], a0s,
                                                        sb.s[0], dt)
        if options.decay == "quintic":
            ot = quintic_offset(x0t, v0t, s, dur)
            os_ = quintic_offset(x0s, v0s, s, dur)
            orr = quintic_offset(x0r, v0r, s, dur)
        else:
            ot = damped_offset(x0t, v0t, s, half_life, dur)
            os_ = damped_offset(x0s, v0s, s, half_life, dur)
            orr = damped_offset(x0r, v0r, s, half_life, dur)
        k = _kernel(options.decay, mid, half_life, dur)[:, None]
        ground = db + k * (va.ground - vb.ground)[None] * step[:, None]
        yaw = yb + k[:, 0] * (va.yaw - vb.yaw) * step
        return sb.t + ot, quat.mul(rotation_exp(orr), sb.r), sb.s + os_, ground, yaw
    # dead blending: A extrapolated with decaying velocity, crossfaded to B
    c = math.log(2.0) / half_life
    e = ((1.0 - np.exp(-c * s)) / c)[:, None, None]
    et = a0t + va.t * e
    es = a0s + va.s * e
    er = quat.mul(rotation_exp(va.w * e), a0r)
    t = (1.0 - w) * et + w * sb.t
    sc = (1.0 - w) * es + w * sb.s
    r = quat.slerp(er, sb.r, w[..., 0])
    ground = (1.0 - wm) * (va.ground[None] * step[:, None]) + wm * db
    yaw = (1.0 - wm[:, 0]) * (va.yaw * step) + wm[:, 0] * yb
    return t, r, sc, ground, yaw


def _integrate(c0: FloatArray, yaw0: float, ground: FloatArray, yaw_d: FloatArray
               ) -> tuple[FloatArray, FloatArray]:
    yaw = yaw0 + np.concatenate([[0.0], np.cumsum(yaw_d)])
    steps = quat.rotate(_yaw_quat(yaw[:-1]), ground)
    c = c0 + np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    return c, yaw


# ---------------------------------------------------------------------------- the pass
def transition(asset: Asset, options: TransitionOptions) -> Asset:
    """The asset with the transition clip added (see :func:`run` for the report)."""
    return run(asset, options)[0]


def run(asset: Asset, options: TransitionOptions) -> tuple[Asset, TransitionReport]:
    """Bake the transition ``options.from_clip`` -> ``options.to_clip`` as a new clip.

    Raises UsageError (unknown clip, bad option, a window that does not fit the clips, a name
    already taken), listing every reason, or PassError (the clips animate different skeletons,
    the root cannot be aligned).
    """
    started = time.perf_counter()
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
    rig = _build_rig(asset, (a, b), options.hips, options.root, NAME)
    rate = float(options.rate or source_rate((a, b)) or DEFAULT_RATE)
    timing = _resolve_timing(rig, options, a, b, rate)
    at, ts, dur = timing.at, timing.ts, options.duration
    half_life = options.half_life
    if half_life is None and options.method != "crossfade":
        half_life = HALF_LIFE_SHARE * dur

    # the window: a uniform grid at the rate, plus A's and B's own keys inside it
    n = max(1, round(dur * rate))
    dt = dur / n
    s = _window_times(np.linspace(0.0, dur, n + 1), a.key_times() - at, b.key_times() - ts)
    sa = _sample(rig, a, at + s)
    sb = _sample(rig, b, ts + s)
    va = vb = None
    if options.method != "crossfade":
        va, vb = _velocity(rig, a, at, dt), _velocity(rig, b, ts, dt)
    wt, wr, ws, ground, yaw_d = _blend_window(rig, options, sa, sb, va, vb, s,
                                              half_life or dur, dt)
    sk = rig.skeleton
    k = rig.carrier
    align = np.eye(4)
    if k is not None:
        c_out, yaw_out = _integrate(sa.c[0], float(sa.yaw[0]), ground, yaw_d)
        frames_out = _frame_matrices(c_out, yaw_out)
        kmat = transform.trs_to_matrix(wt[:, k], wr[:, k], ws[:, k])
        local = np.linalg.inv(rig.parent_world) @ frames_out @ kmat
        wt[:, k], wr[:, k], ws[:, k] = transform.matrix_to_trs(local)
        align = frames_out[-1] @ _inverse_rigid(sb.frames[-1:])[0]
    else:
        frames_out = None

    # the timeline: A's keys before the window, the window grid, B's keys after it
    shift = at - ts
    t_pre = _keys(a, a.start, at, rate, upper_open=True)
    t_post = _keys(b, ts + dur, b.end, rate, upper_open=False, lower_open=True) + shift
    gap = max(MIN_KEY_GAP, 8.0 * float(np.finfo(np.float32).eps) * max(abs(b.end + shift), 1))
    t_win = at + s
    t_pre = t_pre[t_pre < t_win[0] - gap]
    t_post = t_post[t_post > t_win[-1] + gap]
    pre = a.sample(sk, t_pre)
    post = b.sample(sk, t_post - shift)
    pt, pr, ps = post.translation, post.rotation, post.scale
    if k is not None and len(t_post):
        g = np.linalg.inv(rig.parent_world) @ align @ rig.parent_world
        gq = _rotation_of(g)
        pt[:, k] = pt[:, k] @ g[:3, :3].T + g[:3, 3]
        pr[:, k] = quat.mul(gq, pr[:, k])
    times = np.concatenate([t_pre, t_win, t_post])
    dense_t = np.concatenate([pre.translation, wt, pt])
    dense_r = np.concatenate([pre.rotation, wr, pr])
    dense_s = np.concatenate([pre.scale, ws, ps])

    tracks = _bake(rig, k, times, dense_t, dense_r, dense_s)
    tracks += _weight_tracks(asset, options, a, b, t_pre, t_win, t_post, shift, s)
    extras = {"animtool_transition": {
        "from": a.name, "to": b.name, "method": options.method, "at": at,
        "targetStart": ts, "duration": dur}}
    clip = Clip(options.clip_name, tuple(tracks), extras)
    out = asset.add_clip(clip)

    exact = all(tr.interpolation == "LINEAR" or tr.key_count == 1
                for c in (a, b) for tr in c.tracks if tr.path != "weights")
    quality = TransitionQuality()
    notes = []
    if not exact:
        notes.append("a source has STEP or CUBICSPLINE tracks: outside the window they are "
                     f"resampled at {rate:g} Hz (close to, not exactly, the source)")
    if k is None and options.root == "align":
        notes.append("no root alignment: " + (
            "no hips found" if rig.hips is None else
            "the clips play in place (no travel or turn of the hips)" if not rig.travels else
            "the hips' chain is not animated"))
    if options.verify:
        quality = _measure(rig, options, a, b, clip, at, ts, n, s, sa, sb, frames_out, align,
                           rate)
        if quality.crossing_channels:
            notes.append(
                f"inertialize: {len(quality.crossing_channels)} channel(s) where A was heading "
                "through B's pose settle on it instead of passing it (no overshoot); when that "
                "costs a velocity jump, dead-blend keeps the motion: "
                + ", ".join(quality.crossing_channels[:4])
                + (" ..." if len(quality.crossing_channels) > 4 else ""))
    report = TransitionReport(
        name=clip.name, from_clip=a.name, to_clip=b.name, method=options.method,
        curve=options.curve, decay=options.decay, sync=options.sync,
        root=options.root if k is not None else "none", at=at, target_start=ts, duration=dur,
        half_life=half_life, rate=rate, at_auto=timing.at_auto,
        target_start_auto=timing.ts_auto, at_frame=(at - a.start) * rate,
        target_frame=(ts - b.start) * rate, cost=timing.cost,
        phase_from=None, phase_to=None, period_from=None, period_to=None,
        hips=sk.names[rig.hips] if rig.hips is not None else None,
        carrier=sk.names[k] if k is not None else None,
        alignment={"translation": [float(v) for v in align[:3, 3]],
                   "yaw": _yaw_of(align)},
        start=float(times[0]), end=float(times[-1]), window_frames=len(s),
        keys=sum(tr.key_count for tr in tracks), tracks=len(tracks), exact_outside=exact,
        rig_height=rig.height, quality=quality, seconds_search=timing.seconds, notes=notes,
    )
    phase_a = timing.phase_a or _phase(rig, a, rate)
    phase_b = timing.phase_b or _phase(rig, b, rate)
    report.phase_from, report.period_from = float(phase_a.at(at)), phase_a.period
    report.phase_to, report.period_to = float(phase_b.at(ts)), phase_b.period
    report.seconds = time.perf_counter() - started
    return out, report


def _window_times(grid: FloatArray, *keys: FloatArray) -> FloatArray:
    """The window's times: ``grid`` (0..duration) plus the source keys strictly inside it that
    are not within :data:`MIN_KEY_GAP` of another time (so a crossfade of a clip with itself,
    or any LINEAR source segment, is reproduced between the keys, not only at them)."""
    extra = np.unique(np.concatenate(keys)) if keys else np.zeros(0)
    extra = extra[(extra > grid[0] + MIN_KEY_GAP) & (extra < grid[-1] - MIN_KEY_GAP)]
    if len(extra):
        near = np.abs(extra[:, None] - grid[None, :]).min(axis=1) < MIN_KEY_GAP
        extra = extra[~near]
        if len(extra) > 1:
            extra = extra[np.concatenate([[True], np.diff(extra) >= MIN_KEY_GAP])]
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


def _bake(rig: _Rig, carrier: int | None, times: FloatArray, t: FloatArray, r: FloatArray,
          s: FloatArray) -> list[Track]:
    sk = rig.skeleton
    paths: dict[int, set[str]] = {b: set(p) for b, p in rig.animated.items()}
    if carrier is not None:
        paths.setdefault(carrier, set()).update({"translation", "rotation"})
    arrays = {"translation": t, "rotation": r, "scale": s}
    out = []
    for b in sorted(paths):
        node = int(sk.nodes[b])
        if node < 0:
            continue
        for path in ("translation", "rotation", "scale"):
            if path not in paths[b]:
                continue
            values = arrays[path][:, b]
            if path == "rotation":
                values = quat.make_continuous(values)
            out.append(Track(node=node, path=path, times=times, values=values))
    return out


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


# ---------------------------------------------------------------------------- measuring
def _measure(rig: _Rig, options: TransitionOptions, a: Clip, b: Clip, clip: Clip, at: float,
             ts: float, n: int, s: FloatArray, sa: _State, sb: _State,
             frames_out: FloatArray | None, align: FloatArray, rate: float
             ) -> TransitionQuality:
    sk = rig.skeleton
    q = TransitionQuality()
    dt = options.duration / n  # the uniform measuring grid (s may hold source keys too)
    dur = options.duration
    shift = at - ts

    def world_points(c: Clip, times: FloatArray) -> FloatArray:
        pose = c.sample(sk, times)
        world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
        return world[..., :3, 3][:, rig.joints]

    # velocity jumps on the new clip at the seams, beyond what the source does there itself
    ks = np.arange(-1, n + 2)
    mt = at + ks * dt
    out_p = world_points(clip, mt)
    out_dv = velocity_changes(out_p, mt)
    names = [sk.names[j] for j in rig.joints]
    first, last = mt[0] >= clip.start - 1e-9, mt[-1] <= clip.end + 1e-9

    def source_dv(c: Clip, t: float, rot: FloatArray) -> FloatArray:
        """A source's own velocity change at ``t`` (zero when it ends there: it would go on
        at constant velocity), rotated like the output."""
        if t + dt > c.end + 1e-9 or t - dt < c.start - 1e-9:
            return np.zeros((len(rig.joints), 3))
        tt = t + np.array([-dt, 0.0, dt])
        return velocity_changes(world_points(c, tt), tt)[1] @ rot.T

    beyond = seam_jump

    rot_b = align[:3, :3]
    j0 = j1 = 0
    if first and at - dt >= a.start - 1e-9:
        excess = beyond(out_dv[1], source_dv(a, at, np.eye(3)), source_dv(b, ts, rot_b))
        q.start_jump, j0 = float(excess.max(initial=0.0)), int(np.argmax(excess))
        q.start_jump_raw = float(np.linalg.norm(out_dv[1], axis=-1).max(initial=0.0))
    if last:
        excess = beyond(out_dv[n + 1], source_dv(a, at + dur, np.eye(3)),
                        source_dv(b, ts + dur, rot_b))
        q.end_jump, j1 = float(excess.max(initial=0.0)), int(np.argmax(excess))
        q.end_jump_raw = float(np.linalg.norm(out_dv[n + 1], axis=-1).max(initial=0.0))
    q.max_jump = max(q.start_jump or 0.0, q.end_jump or 0.0)
    q.worst_joint = names[j0 if (q.start_jump or 0.0) >= (q.end_jump or 0.0) else j1] \
        if names else ""
    if n > 1:
        q.peak_acceleration = peak_acceleration(out_p, mt, 2, n)

    # a hard cut at the same frames: A up to at, B (aligned at the cut) from ts + dt
    cut_align = sa.frames[0] @ _inverse_rigid(sb.frames[:1])[0] if rig.carrier is not None \
        else np.eye(4)
    pa = world_points(a, at + np.array([-dt, 0.0]))
    pb = world_points(b, ts + np.array([dt, 2.0 * dt]))
    pb = pb @ cut_align[:3, :3].T + cut_align[:3, 3]
    cut = velocity_changes(np.concatenate([pa, pb]), np.arange(4) * dt)
    rot_c = cut_align[:3, :3]
    cut_0 = beyond(cut[1], source_dv(a, at, np.eye(3)), source_dv(b, ts, rot_c))
    cut_1 = beyond(cut[2], source_dv(a, at + dt, np.eye(3)), source_dv(b, ts + dt, rot_c))
    q.cut_jump = float(max(cut_0.max(initial=0.0), cut_1.max(initial=0.0)))
    if q.cut_jump > 1e-6 * rig.height * rate:  # a "cut" between matching poses is no cut
        q.reduction = 1.0 - q.max_jump / q.cut_jump

    # the sources' own roughness
    src = []
    for c in (a, b):
        m = math.floor(c.duration * rate + 1e-9) + 1
        tt = c.start + np.arange(m) * (1.0 / rate)
        pts = world_points(c, tt)
        src.append((tt, pts))
        q.source_max_jump = max(q.source_max_jump,
                                float(np.linalg.norm(velocity_changes(pts, tt), axis=-1).max(
                                    initial=0.0)))
    q.source_peak_acceleration = q.source_max_jump * rate

    # overshoot, in the character frame: joints against the box of A's, A carried on by its
    # velocity and B's positions over the window
    pose = clip.sample(sk, at + s)
    w_out = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    va = _velocity(rig, a, at, dt)
    p_ext = _extrapolated_points(rig, sa, va, s)
    if frames_out is None:
        p_out = _joint_positions(rig, w_out, None)
        p_a = _joint_positions(rig, sa.world, None)
        p_b = _joint_positions(rig, sb.world, None)
    else:
        p_out = _joint_positions(rig, w_out, frames_out)
        p_a = _joint_positions(rig, sa.world, sa.frames)
        p_b = _joint_positions(rig, sb.world, sb.frames)
    q.overshoot = float(box_overshoot(p_out, np.concatenate([p_a, p_ext, p_b])).max(
        initial=0.0))
    q.overshoot_ab = float(box_overshoot(p_out, np.concatenate([p_a, p_b])).max(initial=0.0))
    if options.method == "inertialize":
        _offset_figures(rig, q, clip, b, at, ts, s, sa, sb, va, dt, frames_out)

    # foot skate in the window (and in A's and B's own windows)
    if len(rig.feet):
        feet = [int(np.flatnonzero(rig.joints == f)[0]) for f in rig.feet
                if f in set(rig.joints.tolist())]
        if feet:
            ground = np.minimum(src[0][1][:, feet, 1].min(axis=0),
                                src[1][1][:, feet, 1].min(axis=0))
            thr = ground + CONTACT_HEIGHT * rig.height

            def skate(world: FloatArray) -> float:
                p = world[..., :3, 3][:, rig.joints[feet]]
                return foot_skate(p[..., 1], p[..., [0, 2]], thr)

            q.foot_skate = skate(w_out)
            q.foot_skate_from = skate(sa.world)
            q.foot_skate_to = skate(sb.world)

    # outside the window: A before, aligned B after
    pre = np.concatenate([a.key_times(), src[0][0]])
    pre = np.unique(pre[(pre >= a.start) & (pre <= at)])
    if len(pre):
        q.max_deviation_before = float(np.linalg.norm(
            world_points(clip, pre) - world_points(a, pre), axis=-1).max(initial=0.0))
    post = np.concatenate([b.key_times(), src[1][0]])
    post = np.unique(post[(post >= ts + dur) & (post <= b.end)])
    if len(post):
        ref = world_points(b, post)
        if rig.carrier is not None:  # the carrier and below move with the alignment
            sub = sk.subtree(rig.carrier)
            moved = (rig.joints >= sub.start) & (rig.joints < sub.stop)
            ref[:, moved] = ref[:, moved] @ align[:3, :3].T + align[:3, 3]
        q.max_deviation_after = float(np.linalg.norm(
            world_points(clip, post + shift) - ref, axis=-1).max(initial=0.0))
    return q


def _extrapolated_points(rig: _Rig, sa: _State, va: _Velocity, s: FloatArray) -> FloatArray:
    """Joint positions ``(F, J, 3)`` of A carried on from the window's start by its velocity
    (every local channel at its velocity over the frame ahead; the root carrier in the
    character frame, so the result is in that frame when there is one)."""
    sk = rig.skeleton
    ss = s[:, None, None]
    t = sa.t[0] + va.t * ss
    sc = sa.s[0] + va.s * ss
    r = quat.mul(rotation_exp(va.w * ss), sa.r[0])
    k = rig.carrier
    if k is not None:
        m = transform.trs_to_matrix(t[:, k], r[:, k], sc[:, k])
        t[:, k], r[:, k], sc[:, k] = transform.matrix_to_trs(np.linalg.inv(rig.parent_world) @ m)
    world = sk.world_matrices(t, r, sc)
    p = world[..., :3, 3][:, rig.joints]
    if k is not None:  # joints above the carrier do not move with the character frame
        sub = sk.subtree(k)
        outside = ~((rig.joints >= sub.start) & (rig.joints < sub.stop))
        p[:, outside] = _joint_positions(rig, sa.world, sa.frames)[:1, outside]
    return p


def _offset_figures(rig: _Rig, q: TransitionQuality, clip: Clip, b: Clip, at: float,
                    ts: float, s: FloatArray, sa: _State, sb: _State, va: _Velocity,
                    dt: float, frames_out: FloatArray | None) -> None:
    """Inertialization's offset overshoot (:func:`animtool.metrics.offset_overshoot`) on the
    baked clip, per animated local channel (the root carrier in the character frame), and the
    channels whose extrapolated offset passes B's pose inside the window."""
    so = _sample(rig, clip, at + s)
    k = rig.carrier
    if k is not None and frames_out is not None:  # the carrier in the integrated frame
        pose = clip.sample(rig.skeleton, at + s)
        local = transform.trs_to_matrix(pose.translation[:, k], pose.rotation[:, k],
                                        pose.scale[:, k])
        so.t[:, k], so.r[:, k], so.s[:, k] = transform.matrix_to_trs(
            _inverse_rigid(frames_out) @ rig.parent_world @ local)
    vb = _velocity(rig, b, ts, dt)
    x0t, v0t, x0r, v0r, x0s, v0s = inertial_offsets(va, vb, sa.t[0], sb.t[0], sa.s[0],
                                                    sb.s[0], dt)
    ss = s[:, None, None]
    bones = np.array(sorted(b_ for b_ in rig.animated if rig.skeleton.nodes[b_] >= 0),
                     dtype=np.int64)
    if rig.carrier is not None and rig.carrier not in set(bones.tolist()):
        bones = np.append(bones, rig.carrier)
    if not len(bones):
        return
    o_t = so.t - sb.t
    o_s = so.s - sb.s
    o_r = _log_near(quat.mul(so.r, quat.conj(sb.r)), x0r[None])
    q.offset_overshoot_translation = float(max(
        offset_overshoot(o_t[:, bones], x0t[bones], v0t[bones]).max(initial=0.0),
        offset_overshoot(o_s[:, bones], x0s[bones], v0s[bones]).max(initial=0.0)))
    q.offset_overshoot_rotation = float(np.degrees(
        offset_overshoot(o_r[:, bones], x0r[bones], v0r[bones]).max(initial=0.0)))
    names = []  # channels where A's motion, carried on, would have passed B inside the window
    for label, x0, v0 in (("rotation", x0r, v0r), ("translation", x0t, v0t)):
        g = x0[None, bones] + v0[None, bones] * ss
        cross = np.any(g * x0[None, bones] < 0.0, axis=(0, 2))
        names += [f"{rig.skeleton.names[bones[i]]} {label}" for i in np.flatnonzero(cross)]
    q.crossing_channels = names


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
    "foot_skate",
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
