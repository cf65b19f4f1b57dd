"""Seamless loops: correct a clip's seam in pose and velocity, and find loop ranges in a take.

**Seam correction** (:func:`make_loop`). Every animated channel ``c(t)`` on ``[0, T]`` (clip
time, shifted so the clip starts at 0) gets a smooth offset at each end, spread over ``blend``
seconds ``b``: with the pose gap ``dp = c(0) - c(T)`` and the velocity gap ``dv = c'(0) - c'(T)``
(one-sided differences over the first and last key interval),

- at the start, ``g(s) = -dp/2 h00(s) - b beta h10(s)``, ``s = t / b``;
- at the end, ``f(u) = dp/2 h01(u) + b beta h11(u)``, ``u = (t - T + b) / b``;

(``h..`` the cubic Hermite basis; ``beta`` about ``dv/2``, solved so the one-sided differences
over the first and last key interval, the velocities a player shows, become equal), so
``c + g + f`` has equal values and velocities at ``0`` and ``T`` and is unchanged between ``b``
and ``T - b``. Rotations are corrected on the
left by ``exp`` of a rotation-vector offset (``dp = log(q(0) q(T)^-1)``; the two halves share
its axis, so the seam meets exactly). The **travel** (the horizontal world displacement of the
travelling bone, normally the hips or the root, when it ends at least ``TRAVEL_FRACTION`` of
the rig height away: :func:`travel_bone`) is kept: its pose gap counts only the vertical part,
so a walk continues its path; its velocity is matched like any other channel's.

The result is baked LINEAR (STEP stays STEP) at the clip's key times; lossy in the blend zones
by design, lossless elsewhere. Tracks with no gap keep their keys.

**Detection** (:func:`detect_loop`): the range ``[a, b]`` of a take whose seam mismatch,
``max_j |P_j(b) - P_j(a) - D| + w max_j |V_j(b) - V_j(a)|`` (joint world positions ``P``,
velocities ``V``, the travel ``D`` removed, ``w = VELOCITY_WEIGHT`` seconds), is lowest over
every frame pair with a length between the bounds. Coarse search on a grid of at most
``COARSE_RATE`` Hz (squared distances by one matrix product), then the best candidates refined at
the source's frames with the exact measure.

Shapes: positions ``(F, J, 3)`` scene units, times ``(F,)`` seconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.clip import Clip, Track
from animtool.core.skeleton import Skeleton

FloatArray = NDArray[np.float64]

UP = np.array([0.0, 1.0, 0.0])  # glTF +Y
VELOCITY_WEIGHT = 0.1  # s: one unit of velocity gap (per second) weighs as 0.1 of a pose gap
COARSE_RATE = 30.0  # Hz: grid of the coarse detection search
REFINE_CANDIDATES = 200  # coarse candidates refined at full rate
MOVING_FRACTION = 1e-4  # of rig height: a translation track moving less is static
TRAVEL_FRACTION = 0.05  # of rig height: a net horizontal displacement from this on is travel


# ---------------------------------------------------------------------------- rotations
def log_quat(q: FloatArray) -> FloatArray:
    """Rotation vectors ``(..., 3)`` (axis x angle, radians) of unit quaternions ``(..., 4)``."""
    q = quat.ensure_positive_w(quat.normalize(q))
    v = q[..., :3]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 3])
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return v * scale[..., None]


def exp_vec(v: FloatArray) -> FloatArray:
    """Unit quaternions ``(..., 4)`` of rotation vectors ``(..., 3)``."""
    angle = np.linalg.norm(v, axis=-1)
    half = 0.5 * angle
    k = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([v * k[..., None], np.cos(half)[..., None]], axis=-1)


# ---------------------------------------------------------------------------- seam correction
def _basis(s: FloatArray | float, u: FloatArray | float) -> tuple[Any, Any, Any, Any]:
    """Hermite basis ``h00(s), h10(s)`` (start zone) and ``h01(u), h11(u)`` (end zone)."""
    return (2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * u**3 + 3 * u**2, u**3 - u**2)


def _hermite_offsets(t: FloatArray, duration: float, blend: float, dp: FloatArray,
                     beta: FloatArray) -> FloatArray:
    """``(F, C)`` offsets ``g + f`` at clip times ``t`` (from 0): pose gap ``dp`` ``(C,)`` split
    in halves, end velocity offset ``beta`` and start velocity offset ``-beta`` ``(C,)``."""
    s = np.clip(t / blend, 0.0, 1.0)[:, None]
    u = np.clip((t - (duration - blend)) / blend, 0.0, 1.0)[:, None]
    h00, h10, h01, h11 = _basis(s, u)
    return -0.5 * dp * h00 - blend * beta * h10 + 0.5 * dp * h01 + blend * beta * h11


def _velocity_offset(dp: FloatArray, v0: FloatArray, v1: FloatArray, h0: float, h1: float,
                     duration: float, blend: float) -> FloatArray:
    """``beta`` ``(C,)`` making the one-sided differences over the first (``h0`` s) and last
    (``h1`` s) key intervals equal after the offsets (the velocities a player shows at the
    seam), for gaps ``dp`` and rates ``v0`` (start) and ``v1`` (end)."""
    s1 = min(h0 / blend, 1.0)
    u1 = max(1.0 - h1 / blend, 0.0)
    h00, h10, h01, h11 = _basis(s1, u1)
    # v1 + (dp/2 (1 - h01) - b beta h11) / h1 = v0 + (-dp/2 (h00 - 1) - b beta h10) / h0
    coef = -blend * h11 / h1 + blend * h10 / h0
    rhs = v0 - v1 - 0.5 * dp * (h00 - 1.0) / h0 - 0.5 * dp * (1.0 - h01) / h1
    return rhs / coef


def _end_rates(values: FloatArray, t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Velocities ``(C,)`` at the first and last key from one-sided differences."""
    return ((values[1] - values[0]) / (t[1] - t[0]),
            (values[-1] - values[-2]) / (t[-1] - t[-2]))


def travel_bone(skeleton: Skeleton, clip: Clip) -> int | None:
    """The bone whose horizontal travel a loop keeps, or ``None`` (an in-place clip).

    The topmost bone with a translation track whose net horizontal displacement from the first
    to the last key (in world axes, through its parent's rest frame) is at least
    ``TRAVEL_FRACTION`` x rig height: a walk's hips or root. A smaller gap is a seam error to
    close, not a path to continue.
    """
    height = max(skeleton.rig_height(), 1e-12)
    rest = skeleton.rest_world_matrices()
    best = None
    for tr in clip.tracks:
        if tr.path != "translation":
            continue
        bone = skeleton.bone_of_node(tr.node)
        if bone is None or (best is not None and bone >= best):
            continue
        values = tr.key_values
        if np.ptp(values, axis=0).max() <= MOVING_FRACTION * height:
            continue
        parent = int(skeleton.parents[bone])
        gap = values[-1] - values[0]
        if parent >= 0:
            gap = rest[parent, :3, :3] @ gap
        if np.linalg.norm(horizontal(gap)) >= TRAVEL_FRACTION * height:
            best = bone
    return best


@dataclass(frozen=True)
class LoopResult:
    """A corrected clip and what changed: ``changed`` track count, the travel bone."""

    clip: Clip
    changed: int
    travel: int | None


def make_loop(skeleton: Skeleton, clip: Clip, blend: float,
              travel: int | str | None = "auto") -> LoopResult:
    """``clip`` with its seam corrected in pose and velocity over ``blend`` seconds at each end.

    ``travel``: the bone whose horizontal travel is kept (``"auto"``: :func:`travel_bone`;
    ``None``: none). Needs ``blend <= clip.duration`` and at least two key times.
    """
    times = clip.key_times()
    duration = clip.end - clip.start
    if len(times) < 2 or duration <= 0:
        raise ValueError("Expected a clip with at least two key times")
    if not (0 < blend <= duration + 1e-12):
        raise ValueError(f"Expected 0 < blend <= the clip's {duration:.6g} s, got {blend:.6g}")
    if travel == "auto":
        travel = travel_bone(skeleton, clip)
    local_t = times - clip.start
    # the travel bone's parent frame, at rest, maps its local gap to world space
    parent_rot = np.array([0.0, 0.0, 0.0, 1.0])
    if travel is not None and skeleton.parents[travel] >= 0:
        rest = skeleton.rest_world_matrices()[skeleton.parents[travel]]
        parent_rot = quat.from_matrix(rest[:3, :3] / np.cbrt(abs(np.linalg.det(rest[:3, :3]))))
    h0, h1 = float(times[1] - times[0]), float(times[-1] - times[-2])
    tracks = []
    changed = 0
    for tr in clip.tracks:
        values = tr.sample(times)
        if tr.path == "rotation":
            q = quat.make_continuous(quat.normalize(values))
            dp = log_quat(quat.mul(q[0], quat.conj(q[-1])))
            w0 = log_quat(quat.mul(q[1], quat.conj(q[0]))) / (times[1] - times[0])
            w1 = log_quat(quat.mul(q[-1], quat.conj(q[-2]))) / (times[-1] - times[-2])
            dv = w0 - w1
            beta = _velocity_offset(dp, w0, w1, h0, h1, duration, blend)
            offset = _hermite_offsets(local_t, duration, blend, dp, beta)
            # on the stored values (not renormalised): the middle stays exactly as it was
            new = quat.make_continuous(quat.mul(exp_vec(offset), values))
        else:
            flat = values.reshape(len(times), -1)
            dp = flat[0] - flat[-1]
            v0, v1 = _end_rates(flat, times)
            dv = v0 - v1
            bone = skeleton.bone_of_node(tr.node)
            if tr.path == "translation" and bone is not None and bone == travel:
                gap_world = quat.rotate(parent_rot, -dp)  # travel T - 0, world axes
                vertical = UP * float(gap_world @ UP)
                dp = -quat.rotate(quat.conj(parent_rot), vertical)  # keep only vertical gap
            beta = _velocity_offset(dp, v0, v1, h0, h1, duration, blend)
            new = flat + _hermite_offsets(local_t, duration, blend, dp, beta)
        if not (np.any(dp != 0) or np.any(dv != 0)):
            tracks.append(tr)
            continue
        changed += 1
        interp = "STEP" if tr.interpolation == "STEP" else "LINEAR"
        tracks.append(Track(tr.node, tr.path, times, new, interp, tr.output_format))
    return LoopResult(clip.with_tracks(tracks), changed, travel)


# ---------------------------------------------------------------------------- measures
def horizontal(v: FloatArray) -> FloatArray:
    """The part of vectors ``(..., 3)`` perpendicular to +Y."""
    return v - (v @ UP)[..., None] * UP


@dataclass(frozen=True)
class Seam:
    """Seam mismatch of a range: ``pose`` (largest joint gap, scene units, travel removed),
    ``velocity`` (largest joint velocity gap, units/s), ``score = pose + w velocity``."""

    pose: float
    velocity: float

    @property
    def score(self) -> float:
        return self.pose + VELOCITY_WEIGHT * self.velocity


def travel_mask(skeleton: Skeleton, travel: int | None) -> NDArray[np.bool_] | None:
    """``(B,)`` True for the travel bone and its descendants (the bones that travel with it)."""
    if travel is None:
        return None
    mask = np.zeros(skeleton.bone_count, dtype=bool)
    mask[skeleton.subtree(travel)] = True
    return mask


def without_travel(p: FloatArray, travel: int | None,
                    mask: NDArray[np.bool_] | None) -> FloatArray:
    """``p`` ``(N, B, 3)`` less the travel bone's horizontal part on the bones that travel."""
    if travel is None:
        return p
    shift = horizontal(p[:, travel])[:, None]
    return p - (shift if mask is None else shift * mask[None, :, None])


def seam(positions: FloatArray, times: FloatArray, travel: int | None,
         mask: NDArray[np.bool_] | None = None) -> Seam:
    """The seam mismatch of ``positions`` ``(F, J, 3)`` played as a loop (first to last frame).

    ``mask``: the bones that travel with ``travel`` (:func:`travel_mask`; all when ``None``).
    """
    return _seams(positions, times, travel, np.array([0]), np.array([len(times) - 1]), mask)[0]


def _seams(positions: FloatArray, times: FloatArray, travel: int | None,
           a: NDArray[np.int64], b: NDArray[np.int64],
           mask: NDArray[np.bool_] | None = None) -> list[Seam]:
    """Seams of the ranges ``[a[k], b[k]]`` (frame indices, ``a < b``, ``0 < b``)."""
    pa, pb = positions[a], positions[b]
    gap = without_travel(pb - pa, travel, mask)
    n = len(times)
    a1 = np.minimum(a + 1, n - 1)
    b0 = np.maximum(b - 1, 0)
    va = (positions[a1] - pa) / (times[a1] - times[a])[:, None, None]
    vb = (pb - positions[b0]) / (times[b] - times[b0])[:, None, None]
    pose = np.linalg.norm(gap, axis=-1).max(axis=-1)
    vel = np.linalg.norm(vb - va, axis=-1).max(axis=-1)
    return [Seam(float(p), float(v)) for p, v in zip(pose, vel, strict=True)]


@dataclass(frozen=True)
class Detected:
    """A loop range found in a take: ``start``/``end`` s, frame indices, its :class:`Seam`."""

    start: float
    end: float
    first: int
    last: int
    seam: Seam

    @property
    def length(self) -> float:
        return self.end - self.start


def detect_loop(positions: FloatArray, times: FloatArray, travel: int | None,
                min_length: float, max_length: float | None = None,
                mask: NDArray[np.bool_] | None = None) -> Detected:
    """The frame range with the lowest seam score with ``min_length <= length <= max_length``.

    ``positions`` ``(F, J, 3)`` at ``times`` ``(F,)``; ``mask`` as for :func:`seam`.
    ValueError when no range fits.
    """
    n = len(times)
    span = times[-1] - times[0]
    max_length = span if max_length is None else min(max_length, span)
    if n < 3 or min_length > max_length:
        raise ValueError(f"Expected a take longer than {min_length:.6g} s, got {span:.6g} s")
    feat = without_travel(positions, travel, mask)
    vel_fwd = np.empty_like(positions)
    vel_bwd = np.empty_like(positions)
    dt = np.diff(times)[:, None, None]
    vel_fwd[:-1] = np.diff(positions, axis=0) / dt
    vel_fwd[-1] = vel_fwd[-2]
    vel_bwd[1:] = np.diff(positions, axis=0) / dt
    vel_bwd[0] = vel_bwd[1]
    rate = (n - 1) / max(span, 1e-12)
    step = max(1, round(rate / COARSE_RATE))
    idx = np.arange(0, n, step)
    # coarse: squared pose + weighted velocity distance, every pair at once
    fa = np.concatenate([feat[idx].reshape(len(idx), -1),
                         VELOCITY_WEIGHT * vel_fwd[idx].reshape(len(idx), -1)], axis=1)
    fb = np.concatenate([feat[idx].reshape(len(idx), -1),
                         VELOCITY_WEIGHT * vel_bwd[idx].reshape(len(idx), -1)], axis=1)
    d2 = (fa * fa).sum(1)[:, None] + (fb * fb).sum(1)[None] - 2.0 * fa @ fb.T
    length = times[idx][None] - times[idx][:, None]
    slack = step / rate
    ok = (length >= min_length - slack) & (length <= max_length + slack)
    d2 = np.where(ok, d2, np.inf)
    flat = np.argsort(d2, axis=None)[:REFINE_CANDIDATES]
    flat = flat[np.isfinite(d2.reshape(-1)[flat])]
    if len(flat) == 0:
        raise ValueError(f"No range of {min_length:.6g} to {max_length:.6g} s fits the take")
    ca, cb = np.unravel_index(flat, d2.shape)
    # refine: every full-rate pair within one coarse step of each candidate, exact measure
    off = np.arange(-step, step + 1)
    ra = (idx[ca][:, None, None] + off[None, :, None]).reshape(len(ca), -1)
    rb = (idx[cb][:, None, None] + off[None, None, :]).reshape(len(cb), -1)
    ra, rb = np.broadcast_arrays(ra, rb)
    ra, rb = ra.reshape(-1), rb.reshape(-1)
    keep = (ra >= 0) & (rb < n) & (ra < rb)
    ra, rb = ra[keep], rb[keep]
    seg = times[rb] - times[ra]
    keep = (seg >= min_length - 1e-9) & (seg <= max_length + 1e-9)
    ra, rb = ra[keep], rb[keep]
    if len(ra) == 0:
        raise ValueError(f"No range of {min_length:.6g} to {max_length:.6g} s fits the take")
    seams = _seams(positions, times, travel, ra, rb, mask)
    best = int(np.argmin([s.score for s in seams]))
    a, b = int(ra[best]), int(rb[best])
    return Detected(float(times[a]), float(times[b]), a, b, seams[best])
