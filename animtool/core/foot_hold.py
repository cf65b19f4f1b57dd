"""Foot holds: where a planted foot is held through a stance, kept within its leg's reach.

The geometry foot_lock solves its legs to (vectorised over frames; Python loops over a
stance's phases and a few projected steps only):

- :func:`stance_hold`: the foot as a rigid body from its joint (the heel) to its toe, held on
  the ground through a stance moving at the stance's ground velocity: while only the heel is
  down the heel is held and the foot turns as animated (heel-strike); while heel and toe are
  down both are held (:func:`keep_heading`: the toe stays where it came down, never turned
  lower under the heel than the clip has it); while only the toe is down the toe is held and
  the foot rolls about it as animated (toe-off). Each phase starts where the last left the
  foot, so the corrections are continuous. Horizontal position corrections and world rotation
  corrections (rotation vectors) are returned.
- :func:`reach_limit`, :func:`reachable_shift`, :func:`within_reach`: how far from its top a
  leg may be asked to reach (:data:`REACH` of its length, or the knee at most
  :data:`KNEE_SLACK` straighter than animated), a stance's hold shifted as one point to stay
  within it, and the goals of the frames still beyond pulled onto it.
- :func:`running`: a running maximum or mean (the hips' drop of ``adjust_hips``).

Lengths in scene units, times in seconds, rotations xyzw, +Y up.
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from animtool.core import ik, quat

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

REACH = 0.93  # of a leg's length: a hold may always stretch the leg this far
KNEE_SLACK = math.radians(2.0)  # beyond, the knee at most this much straighter than animated
REACH_STEPS = 12  # projected steps moving a stance's hold within the leg's reach
UP = np.array([0.0, 1.0, 0.0])  # glTF +Y up
UP.flags.writeable = False


class StanceLike(Protocol):
    """A stance as :class:`animtool.metrics.stance.Stance` describes it."""

    start: int
    end: int
    velocity: FloatArray
    heel: BoolArray
    toe: BoolArray


def reach_limit(top: FloatArray, knee: FloatArray, end: FloatArray) -> FloatArray:
    """``(F,)`` the furthest a leg's effector may be held from its top (positions ``(F, 3)``
    of the top, the knee and the effector as animated): :data:`REACH` of the leg's length, or
    as far as the knee :data:`KNEE_SLACK` straighter than animated reaches (a leg the clip
    holds straight stays as straight; a hold never snaps a knee straight and back)."""
    l1 = np.linalg.norm(knee - top, axis=-1)
    l2 = np.linalg.norm(end - knee, axis=-1)
    d = np.linalg.norm(end - top, axis=-1)
    cos = np.clip((l1 * l1 + l2 * l2 - d * d) / np.maximum(2 * l1 * l2, 1e-300), -1.0, 1.0)
    angle = np.minimum(np.arccos(cos) + KNEE_SLACK, np.pi)
    slack = np.sqrt(np.maximum(l1 * l1 + l2 * l2 - 2 * l1 * l2 * np.cos(angle), 0.0))
    return np.maximum(REACH * (l1 + l2), np.maximum(slack, d))


def within_reach(frames: Any, goal: FloatArray) -> FloatArray:
    """The goals ``(F, 3)`` (world) pulled toward the leg's top onto the sphere of
    :func:`reach_limit` where they lie beyond it: the hold gives way where the leg cannot
    follow; continuous in time."""
    pos = ik.forward(frames.rotations, frames.offsets, frames.root)[0]  # chain space
    limit = reach_limit(pos[:, 0], pos[:, 1], pos[:, 2])
    tgt = frames.to_local(goal)
    v = tgt - frames.root
    d = np.linalg.norm(v, axis=-1)
    over = d > limit
    if not over.any():
        return goal
    pulled = frames.root + v * (np.minimum(limit / np.where(d > 0, d, 1.0), 1.0))[:, None]
    pulled_w = np.einsum("fij,fj->fi", frames.parent_world[:, :3, :3], pulled) \
        + frames.parent_world[:, :3, 3]
    return np.where(over[:, None], pulled_w, goal)


def reachable_shift(goal: FloatArray, top: FloatArray, offset: FloatArray,
                     limit: FloatArray) -> FloatArray:
    """``(3,)`` the horizontal shift of a whole stance's hold that brings its goals ``(n, 3)``
    (plus ``offset`` to the effector) within ``limit`` ``(n,)`` of the leg's top ``(n, 3)``
    where some are beyond it: projected steps, each by the mean excess of the frames beyond
    (zero when all are within reach).
    The hold stays one point; where no shift serves every frame, the frames left beyond are
    pulled in one by one when solving (:func:`within_reach`)."""
    shift = np.zeros(3)
    for _ in range(REACH_STEPS):
        v = goal + offset + shift - top
        d = np.linalg.norm(v, axis=-1)
        over = d > limit
        if not over.any():
            break
        step = (v[over] / d[over, None] * (d[over] - limit[over])[:, None]).mean(axis=0)
        step -= (step @ UP) * UP
        if not np.linalg.norm(step) > 0:
            break
        shift -= step
    return shift
    return shift


def running(x: FloatArray, span: int, reduce: Any) -> FloatArray:
    """``reduce`` (``np.max``, ``np.mean``) of ``x`` ``(F,)`` over ``span`` samples each side
    (edges padded with the end values)."""
    padded = np.concatenate([np.full(span, x[0]), x, np.full(span, x[-1])])
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * span + 1)
    return np.asarray(reduce(windows, axis=-1), dtype=np.float64)


def keep_heading(d: FloatArray, held: FloatArray | None,
                  floor: FloatArray | None = None) -> FloatArray:
    """``(n, 4)`` the turns taking the heel-to-toe offsets ``d`` ``(n, 3)`` to the direction
    of ``held`` ``(3,)`` (the toe stays where it came down; ``None``: their own), except that
    the toe is never put lower under the heel than ``floor`` ``(n,)`` (default: the height
    ``d`` gives it, as the clip does: never pushed into the floor)."""
    length = np.linalg.norm(d, axis=-1)
    if held is None:
        want = d.copy()
        heading = d - np.outer(d @ UP, UP)
    else:
        want = held / max(float(np.linalg.norm(held)), 1e-300) * length[:, None]
        heading = np.broadcast_to(held - (held @ UP) * UP, d.shape)
    rise = d @ UP if floor is None else floor
    low = (want @ UP) < rise - 1e-12 * length
    if low.any():
        unit = heading / np.maximum(np.linalg.norm(heading, axis=-1, keepdims=True), 1e-300)
        along = np.sqrt(np.maximum(length * length - rise * rise, 0.0))
        want = np.where(low[:, None], along[:, None] * unit + rise[:, None] * UP, want)
    return quat.from_two_vectors(d, want)


def stance_hold(times: FloatArray, foot: FloatArray, toe: FloatArray, st: StanceLike
                 ) -> tuple[FloatArray, FloatArray]:
    """One stance's horizontal correction of the foot joint ``(n, 3)`` and rotation vector
    correction of the foot ``(n, 3)`` over its frames (see the module doc); a Python loop
    over the stance's phases, vectorised within each."""
    a, b = st.start, st.end
    t = times[a:b + 1]
    heel_pos, toe_pos = foot[a:b + 1], toe[a:b + 1]
    d = toe_pos - heel_pos  # the foot's heel-to-toe offset as animated
    g = st.velocity
    phase = st.heel.astype(np.int8) + 2 * st.toe.astype(np.int8)  # 1 heel, 2 toe, 3 both
    cuts = np.flatnonzero(np.diff(phase)) + 1
    edges = [0, *cuts.tolist(), len(t)]
    out = np.zeros((len(t), 3))  # the held heel
    rot = np.tile(np.array([0.0, 0.0, 0.0, 1.0]), (len(t), 1))
    for i, (lo, hi) in enumerate(itertools.pairwise(edges)):
        kind = int(phase[lo])
        tt = t[lo:hi]
        if i == 0:
            drift = np.outer(tt - tt.mean(), g)
            if kind == 2:  # toe first
                start_toe = (toe_pos[lo:hi] - drift).mean(axis=0) + drift
                out[lo:hi] = start_toe - d[lo:hi]
            else:
                out[lo:hi] = (heel_pos[lo:hi] - drift).mean(axis=0) + drift
                if kind == 3:
                    rot[lo:hi] = keep_heading(d[lo:hi], d[lo])
            continue
        prev_rot = rot[lo - 1]
        prev_heel = out[lo - 1]
        drift = np.outer(tt - t[lo - 1], g)
        if kind == 2:  # toe-off: the toe held where the foot put it, the foot turns about it
            held_toe = prev_heel + quat.rotate(prev_rot, d[lo - 1]) + drift
            rot[lo:hi] = prev_rot
            out[lo:hi] = held_toe - quat.rotate(np.broadcast_to(prev_rot, (hi - lo, 4)),
                                                d[lo:hi])
        else:
            out[lo:hi] = prev_heel + drift
            if kind == 3:  # flat: the toe stays where it came down
                rot[lo:hi] = keep_heading(d[lo:hi], quat.rotate(prev_rot, d[lo - 1]))
            else:
                rot[lo:hi] = prev_rot
    corr = out - heel_pos
    corr -= np.outer(corr @ UP, UP)
    return corr, quat.rotation_log(rot)



__all__ = [
    "KNEE_SLACK",
    "REACH",
    "REACH_STEPS",
    "StanceLike",
    "keep_heading",
    "reach_limit",
    "reachable_shift",
    "running",
    "stance_hold",
    "within_reach",
]
