"""Stance phases of feet: when each foot is planted, found on imperfect motion.

One detector shared by foot_lock (what it holds), the transition metric's foot-skate figure and
anyone who needs "is this foot on the ground". Per foot, vectorised over frames (Python loops
run over feet and stances only):

1. **Ground level**: each foot's own, a low percentile (:data:`GROUND_PERCENTILE`) of its
   height over the clip, so one noisy frame does not set it (or the levels given, for a motion
   too short to show them: a transition window); the toe (the ball of the foot, the foot's
   lowest child, when there is one) has its own.
2. **Down**: the foot is down while the foot joint or the toe is near its ground level, with
   hysteresis: a run starts when one of them comes within ``enter`` of its ground and ends when
   both are above ``leave`` (so jitter about one threshold does not split a stance). A foot is
   planted from heel-strike to toe-off, whichever of heel and toe touches first and leaves last.
   Down runs separated by less than ``min_duration`` are one (a foot that lifts for a frame).
3. **Slow**: relative to the ground. Travelling clips: the ground is still. In-place clips
   (the character walks on a treadmill, the planted foot glides backward): the ground velocity
   is estimated *per stance*, the median horizontal velocity of the planted point over the run
   (then refined over its frames slower than ``slow`` relative to it), never one figure for the
   whole clip; a walk that slows down keeps its stances. The planted point is the foot joint
   while it is down, else the toe. A down run is trimmed at both ends to where that point
   moves slower than ``resume`` relative to the ground (in place: or than the ground's own
   speed, a swinging foot moving at about twice it) -- the landing and the push-off; a speed
   spike inside it (noisy capture) does not split it.
4. **Minimum duration**: runs shorter than ``min_duration`` seconds are dropped.
5. **Phases** (:class:`Stance` ``heel`` and ``toe``): per frame of a stance, whether the heel
   (within :data:`HEEL_DOWN` of ``enter``, so a toe-first landing pivots on the toe until the
   heel is really down) and the toe are down: heel-strike, flat, toe-off.

:func:`stance_skate` is the skate inside the stances (the heel's path while it is down, the
toe's while it is down, relative to each stance's ground), over the whole stance or its core.

Heights are along +Y (glTF up). Lengths in scene units, speeds in scene units per second.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

GROUND_PERCENTILE = 5.0  # % of frames below a foot's ground level (robust to stray frames)
ENTER = 0.015  # of rig height: a foot joint (or toe) this close to its ground comes down
LEAVE = 0.0225  # of rig height: it is up again above this
SLOW = 0.6  # rig heights per second relative to the ground: a faster planted point slides off
RESUME = 0.45  # rig heights per second: a sliding point is planted again below this
MIN_DURATION = 0.05  # s, shorter runs are not stances
HEEL_DOWN = 2.0 / 3.0  # of ``enter``: the heel is the planted point (beside the toe) below it
UP = np.array([0.0, 1.0, 0.0])
UP.flags.writeable = False


@dataclass(frozen=True)
class Stance:
    """One planted phase of one foot.

    Attributes:
        start, end: first and last frame (inclusive) of the phase.
        t0, t1: their times, seconds.
        velocity: ``(3,)`` the ground's horizontal velocity during the phase (zero on
            travelling clips), scene units per second.
        heel: ``(end - start + 1,)`` True where the foot joint itself (the heel) is down.
        toe: ``(end - start + 1,)`` True where the toe is down (never for a foot without a
            toe). Every frame has one of them down.
    """

    start: int
    end: int
    t0: float
    t1: float
    velocity: FloatArray
    heel: BoolArray
    toe: BoolArray

    @property
    def duration(self) -> float:
        return self.t1 - self.t0


def ground_levels(heights: FloatArray, percentile: float = GROUND_PERCENTILE) -> FloatArray:
    """``(K,)`` each column's ground level: a low percentile of its heights ``(F, K)``."""
    h = np.asarray(heights, dtype=np.float64)
    return np.percentile(h, percentile, axis=0) if len(h) else np.zeros(h.shape[1:])


def hysteresis(value: FloatArray, enter: float, leave: float) -> BoolArray:
    """``(F,)`` True from where ``value`` drops below ``enter`` until it rises above ``leave``
    (``enter <= leave``), vectorised: each frame takes the state of the last crossing."""
    v = np.asarray(value, dtype=np.float64)
    event = np.where(v < enter, 1, np.where(v > leave, -1, 0))
    idx = np.where(event != 0, np.arange(len(v)), -1)
    last = np.maximum.accumulate(idx) if len(v) else idx
    return np.where(last >= 0, event[np.maximum(last, 0)] == 1, False)


def runs(mask: BoolArray) -> list[tuple[int, int]]:
    """``(first, last)`` frame of every run of True in ``mask`` (inclusive)."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]]).astype(np.int8)
    d = np.diff(m)
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def horizontal_velocity(times: FloatArray, points: FloatArray) -> FloatArray:
    """Velocity ``(F, ..., 3)`` of points ``(F, ..., 3)`` with the vertical part removed."""
    if len(times) < 2:
        return np.zeros_like(points)
    v = np.gradient(points, times, axis=0)
    return v - (v @ UP)[..., None] * UP


def detect_stances(
    times: FloatArray,
    feet: FloatArray,
    height: float,
    *,
    toes: FloatArray | None = None,
    travel: bool = True,
    enter: float = ENTER,
    leave: float = LEAVE,
    slow: float = SLOW,
    resume: float = RESUME,
    min_duration: float = MIN_DURATION,
    ground: FloatArray | None = None,
) -> list[list[Stance]]:
    """Per foot, its stances in time order.

    Args:
        times: ``(F,)`` seconds, increasing.
        feet: ``(F, K, 3)`` world positions of the foot joints.
        height: the rig height; ``enter``, ``leave`` are fractions of it, ``slow``, ``resume``
            fractions of it per second.
        toes: ``(F, K, 3)`` world positions of each foot's toe (end joint), or ``None``; a
            column of NaN for a foot without one.
        travel: ``True`` when the character moves over a still ground; ``False`` for in-place
            clips (the ground velocity is estimated per stance).
        ground: ``(K,)`` the feet's ground levels (heights), when the motion given is too short
            to show them (a transition window: the sources' levels); default: each foot's own
            (:func:`ground_levels`; the toes always their own).
    """
    t, heel, toe, v_point, h = _contact_points(times, feet, height, toes, enter, leave, ground)
    phase = _heel_phase(h, toe, height, enter, leave)
    out: list[list[Stance]] = []
    for k in range(h.shape[1]):
        down = _close_gaps(t, heel[:, k] | toe[:, k], min_duration)
        stances: list[Stance] = []
        for a, b in runs(down):
            seg = slice(a, b + 1)
            g = _ground(v_point[seg, k], travel, slow * height, heel[seg, k])
            rel = np.linalg.norm(v_point[seg, k] - g, axis=-1) / height
            # trimmed to where it is slow at the ends; in place, a planted foot moves at about
            # the ground's velocity, a swinging one at about twice it: within the ground's
            # own speed of it is planted
            limit = max(resume, float(np.linalg.norm(g)) / height)
            slow_at = np.flatnonzero(rel < limit)
            if not len(slow_at):
                continue
            s, e = a + int(slow_at[0]), a + int(slow_at[-1])
            if t[e] - t[s] < min_duration - 1e-9:
                continue
            stances.append(_stance(t, s, e, g, phase[:, k], toe[:, k]))
        out.append(stances)
    return out


def _stance(t: FloatArray, s: int, e: int, g: FloatArray, heel: BoolArray,
            toe: BoolArray) -> Stance:
    seg = slice(s, e + 1)
    h, q = heel[seg].copy(), toe[seg].copy()
    h |= ~(h | q)  # a frame of the stance with neither down (a gap closed): the heel holds
    return Stance(s, e, float(t[s]), float(t[e]), g.copy(), h, q)


def stances_from_intervals(
    times: FloatArray,
    feet: FloatArray,
    height: float,
    intervals: list[list[tuple[float, float]]],
    *,
    toes: FloatArray | None = None,
    travel: bool = True,
    enter: float = ENTER,
    leave: float = LEAVE,
    slow: float = SLOW,
) -> list[list[Stance]]:
    """Stances given as ``(t0, t1)`` seconds per foot (a user's contacts file): each from the
    first frame at or after ``t0`` to the last at or before ``t1``; ground velocity, heel and
    toe as :func:`detect_stances` finds them (no trimming, no minimum duration)."""
    t, heel, toe, v_point, h = _contact_points(times, feet, height, toes, enter, leave)
    phase = _heel_phase(h, toe, height, enter, leave)
    out: list[list[Stance]] = []
    for k, foot in enumerate(intervals):
        stances = []
        for t0, t1 in sorted(foot):
            a = int(np.searchsorted(t, t0 - 1e-9))
            b = int(np.searchsorted(t, t1 + 1e-9)) - 1
            if b < a:
                continue
            g = _ground(v_point[a:b + 1, k], travel, slow * height, heel[a:b + 1, k])
            stances.append(_stance(t, a, b, g, phase[:, k], toe[:, k]))
        out.append(stances)
    return out


def _contact_points(times: FloatArray, feet: FloatArray, height: float,
                    toes: FloatArray | None, enter: float, leave: float,
                    ground: FloatArray | None = None
                    ) -> tuple[FloatArray, BoolArray, BoolArray, FloatArray, FloatArray]:
    """Times; where the foot joint (heel) and the toe are down ``(F, K)`` each (hysteresis
    on their heights above their own grounds; never for a foot without a toe); the planted
    point's horizontal velocity ``(F, K, 3)`` (the heel's while it is down, else the toe's);
    the foot joints' heights above their grounds ``(F, K)``."""
    t = np.asarray(times, dtype=np.float64)
    p = np.asarray(feet, dtype=np.float64)
    n_feet = p.shape[1]
    h = p @ UP
    h = h - (ground_levels(h) if ground is None else np.asarray(ground, dtype=np.float64))
    vel = horizontal_velocity(t, p)
    heel = np.stack([hysteresis(h[:, k] / height, enter, leave) for k in range(n_feet)],
                    axis=1) if n_feet else np.zeros(h.shape, dtype=bool)
    toe = np.zeros(h.shape, dtype=bool)
    v_point = vel
    if toes is not None:
        q = np.asarray(toes, dtype=np.float64)
        has_toe = np.isfinite(q).all(axis=(0, 2))
        q = np.where(has_toe[None, :, None], q, p)
        ht = q @ UP
        ht = ht - ground_levels(ht)
        for k in np.flatnonzero(has_toe):
            toe[:, k] = hysteresis(ht[:, k] / height, enter, leave)
        v_point = np.where(heel[..., None], vel, horizontal_velocity(t, q))
    return t, heel, toe, v_point, h


def _heel_phase(h: FloatArray, toe: BoolArray, height: float, enter: float,
                leave: float) -> BoolArray:
    """``(F, K)`` where the heel is the planted point of a stance: it is down (heights ``h``
    ``(F, K)`` above its ground) within :data:`HEEL_DOWN` of ``enter`` while the foot's toe is
    down too (a toe-first landing pivots on the toe until the heel is really down); a foot
    without a toe down is planted on its joint."""
    n = h.shape[1]
    tight = np.stack([hysteresis(h[:, k] / height, HEEL_DOWN * enter, leave)
                      for k in range(n)], axis=1) if n else np.zeros(h.shape, dtype=bool)
    return np.where(toe.any(axis=0)[None], tight, True)


def _close_gaps(times: FloatArray, mask: BoolArray, gap: float) -> BoolArray:
    """``mask`` with runs of False shorter than ``gap`` seconds between two runs of True
    filled (a foot that leaves the ground for a frame or two is still planted)."""
    out = np.asarray(mask, dtype=bool).copy()
    for a, b in runs(~out):
        if a > 0 and b < len(out) - 1 and times[b + 1] - times[a - 1] <= gap + 1e-9:
            out[a:b + 1] = True
    return out


def _ground(v: FloatArray, travel: bool, slow: float, heel: BoolArray) -> FloatArray:
    """The ground's velocity ``(3,)`` under a stance whose planted point moves at ``v``
    ``(n, 3)``: zero on travelling clips, else the median (over the frames where the foot joint
    itself is down ``heel`` ``(n,)``, when there are a few), refined over the slow frames."""
    if travel or not len(v):
        return np.zeros(3)
    if heel.sum() >= 3:
        v = v[heel]
    g = np.median(v, axis=0)
    ok = np.linalg.norm(v - g, axis=-1) < slow
    return np.median(v[ok], axis=0) if ok.any() else g


def stance_mask(stances: list[list[Stance]], frames: int) -> BoolArray:
    """``(F, K)`` True inside each foot's stances."""
    mask = np.zeros((frames, len(stances)), dtype=bool)
    for k, foot in enumerate(stances):
        for s in foot:
            mask[s.start:s.end + 1, k] = True
    return mask


def stance_skate(times: FloatArray, feet: FloatArray, stances: list[list[Stance]],
                 toes: FloatArray | None = None, core: float = 1.0) -> FloatArray:
    """``(K,)`` horizontal distance each foot's contact points travel inside its stances
    relative to the ground (each stance's own ground velocity): the foot joint's path over
    the frames its heel is down plus the toe's (``(F, K, 3)``, when given) over the frames
    it is down, scene units. ``core``: the middle fraction of each stance counted (1: all of
    it; 0.6: issue 20's stance core, leaving out the landing and the push-off)."""
    t = np.asarray(times, dtype=np.float64)
    p = np.asarray(feet, dtype=np.float64)
    out = np.zeros(p.shape[1])
    for k, foot in enumerate(stances):
        for s in foot:
            seg = slice(s.start, s.end + 1)
            pad = 0.5 * (1.0 - core) * (s.t1 - s.t0)
            inner = (t[seg] >= s.t0 + pad - 1e-9) & (t[seg] <= s.t1 - pad + 1e-9)
            points = [(p[seg, k], s.heel & inner)]
            if toes is not None and np.isfinite(toes[seg, k]).all():
                points.append((toes[seg, k], s.toe & inner))
            for point, down in points:
                moving = point - np.outer(t[seg], s.velocity)
                flat = moving - np.outer(moving @ UP, UP)
                step = np.linalg.norm(np.diff(flat, axis=0), axis=-1)
                out[k] += float(step[down[1:] & down[:-1]].sum())
    return out


__all__ = [
    "ENTER",
    "GROUND_PERCENTILE",
    "HEEL_DOWN",
    "LEAVE",
    "MIN_DURATION",
    "RESUME",
    "SLOW",
    "Stance",
    "detect_stances",
    "ground_levels",
    "horizontal_velocity",
    "hysteresis",
    "runs",
    "stance_mask",
    "stance_skate",
    "stances_from_intervals",
]
