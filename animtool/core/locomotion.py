"""Locomotion: the character frame (ground position and facing), trajectory, phase, velocity.

The character frame of a pose is the hips' ground-plane position (world x, z; y = 0) and yaw
(:func:`animtool.core.quat.twist_series` of the hips' world rotation relative to their rest,
about +Y). Transition and blend blend motion in that frame; foot contacts and the gait cycle
(:class:`Phase`) are measured in it. Units: scene units, seconds, radians; arrays frames first
(``(F, ...)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat, transform
from animtool.core.asset import Asset
from animtool.core.clip import Clip
from animtool.core.humanoid import find_hips
from animtool.core.rig import Rig, animated_paths, common_skeleton, named_bone
from animtool.core.skeleton import Skeleton
from animtool.core.transform import invert_rigid, rotation_of
from animtool.errors import PassError

FloatArray = NDArray[np.float64]

TRAVEL_DISTANCE = 0.1  # of rig height: hips moving less over a clip do not travel (in place)
TRAVEL_TURN = math.radians(10.0)  # rad: hips turning less over a clip do not turn
TRAVEL_RATE = 30.0  # Hz: the grid a clip's travel is measured on
CONTACT_HEIGHT = 0.025  # of rig height above the foot's lowest height: "near the ground"
PHASE_MIN_AMPLITUDE = 0.01  # of rig height: feet separation swing below this is not a gait
PHASE_MIN_CORRELATION = 0.3  # autocorrelation a cycle period must reach


# ---------------------------------------------------------------------------- frames
def frame_matrices(c: FloatArray, yaw: FloatArray) -> FloatArray:
    """Character frames ``(F, 4, 4)``: rotation about +Y by ``yaw`` ``(F,)``, origin ``c``
    ``(F, 3)``."""
    m = np.zeros((len(yaw), 4, 4))
    m[:, :3, :3] = quat.to_matrix(quat.yaw_rotation(yaw))
    m[:, :3, 3] = c
    m[:, 3, 3] = 1.0
    return m


def to_frame(frames: FloatArray, points: FloatArray) -> FloatArray:
    """Points ``(F, J, 3)`` in the frames ``(F, 4, 4)`` (world -> character)."""
    inv = invert_rigid(frames)
    return np.einsum("fij,fkj->fki", inv[:, :3, :3], points) + inv[:, None, :3, 3]


def trajectory(rig: Rig, world: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The character frame of poses with world matrices ``(F, B, 4, 4)``: ground position
    ``(F, 3)`` (y = 0) and continuous yaw ``(F,)`` (rad); zeros without hips."""
    f = world.shape[0]
    if rig.hips is None:
        return np.zeros((f, 3)), np.zeros(f)
    h = world[:, rig.hips]
    c = h[:, :3, 3] * np.array([1.0, 0.0, 1.0])
    rel = quat.mul(rotation_of(h), quat.conj(rig.hips_rest))
    return c, quat.twist_series(rel)


def smooth_angle(yaw: FloatArray, frames: float) -> FloatArray:
    """``yaw`` ``(F,)`` (rad) unwrapped and averaged over a centred window of about ``frames``
    frames (edges use what there is): the facing without the hips' sway."""
    yaw = np.unwrap(yaw)
    n = round(frames) // 2
    if n < 1 or len(yaw) < 3:
        return yaw
    pad = np.pad(yaw, n, mode="edge")
    cum = np.concatenate([[0.0], np.cumsum(pad)])
    return (cum[2 * n + 1:] - cum[:-2 * n - 1]) / (2 * n + 1)


def integrate_ground(c0: FloatArray, yaw0: float, ground: FloatArray, yaw_d: FloatArray
                     ) -> tuple[FloatArray, FloatArray]:
    """Ground path ``(N+1, 3)`` and yaw ``(N+1,)`` from ``c0``, ``yaw0`` and per-interval
    displacements ``ground`` ``(N, 3)`` in the facing frame and yaw changes ``(N,)``."""
    yaw = yaw0 + np.concatenate([[0.0], np.cumsum(yaw_d)])
    steps = quat.rotate(quat.yaw_rotation(yaw[:-1]), ground)
    c = c0 + np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    return c, yaw


# ---------------------------------------------------------------------------- the rig
def travels(sk: Skeleton, hips: int, hips_rest: FloatArray, clip: Clip, height: float) -> bool:
    """Whether ``clip`` moves the hips over the ground (more than :data:`TRAVEL_DISTANCE` x
    ``height``) or turns them (more than :data:`TRAVEL_TURN`): root motion."""
    if clip.duration <= 0:
        return False
    times = np.linspace(clip.start, clip.end, max(2, int(clip.duration * TRAVEL_RATE) + 1))
    pose = clip.sample(sk, times)
    world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)[:, hips]
    c = world[:, :3, 3][:, [0, 2]]
    yaw = quat.twist_series(quat.mul(rotation_of(world), quat.conj(hips_rest)))
    return bool(np.linalg.norm(c[-1] - c[0]) > TRAVEL_DISTANCE * height
                or abs(yaw[-1] - yaw[0]) > TRAVEL_TURN)


def motion_rig(asset: Asset, clips: Sequence[Clip], hips_name: str | None, root: str,
               name: str) -> Rig:
    """The :class:`Rig` for moving ``clips`` over the ground (``name``: the pass, for errors).

    Hips: named (UsageError when no such bone) or found. With ``root="align"`` and a clip that
    travels or turns, the carrier is the topmost animated node of the hips' chain; PassError
    when it hangs below a non-uniformly scaled node (aligning would shear it).
    """
    sk = common_skeleton(asset, clips, name)
    hips = named_bone(sk, hips_name, "hips", name) if hips_name is not None else find_hips(sk)
    base = Rig.of(sk, hips, asset.scene)
    animated = animated_paths(sk, clips)
    carrier = None
    moving = False
    if hips is not None:
        moving = any(travels(sk, hips, base.hips_rest, c, base.height) for c in clips)
        if root == "align" and moving:
            carrier = next((int(b) for b in sk.chain(hips)[::-1]  # top first
                            if int(b) in animated and animated[int(b)] & {"translation",
                                                                          "rotation", "scale"}),
                           None)
    parent_world = np.eye(4)
    if carrier is not None:
        parent = int(sk.parents[carrier])
        parent_world = sk.rest_world_matrices()[parent] if parent >= 0 else np.eye(4)
        axes = np.linalg.norm(parent_world[:3, :3], axis=0)
        if transform.shear(parent_world[:3, :3]) > transform.SIMILARITY_TOLERANCE:
            raise PassError(f"{name}: the root node {sk.names[carrier]!r} hangs below a node "
                            f"with non-uniform scale {np.round(axes, 6).tolist()}; aligning "
                            "the root would shear it (use root 'none')")
    return Rig(sk, base.height, hips, base.hips_rest, base.joints, base.feet, carrier,
               parent_world, animated, hips is not None and root == "align", moving)


# ---------------------------------------------------------------------------- sampling
@dataclass
class CharacterState:
    """A clip evaluated at some times: local channels ``t`` ``(F, B, 3)``, ``r`` ``(F, B, 4)``,
    ``s`` ``(F, B, 3)`` (the carrier's in the character frame), world matrices
    ``(F, B, 4, 4)`` and the character frame (``c`` ``(F, 3)``, ``yaw`` ``(F,)`` rad)."""

    t: FloatArray
    r: FloatArray
    s: FloatArray
    world: FloatArray
    c: FloatArray
    yaw: FloatArray

    @property
    def frames(self) -> FloatArray:
        """``(F, 4, 4)`` the character frames."""
        return frame_matrices(self.c, self.yaw)


def sample_state(rig: Rig, clip: Clip, times: FloatArray) -> CharacterState:
    """``clip`` at ``times`` ``(F,)`` s as a :class:`CharacterState`."""
    sk = rig.skeleton
    pose = clip.sample(sk, times)
    t, r, s = pose.translation, pose.rotation, pose.scale
    world = sk.world_matrices(t, r, s)
    c, yaw = trajectory(rig, world)
    k = rig.carrier
    if k is not None:
        local = transform.trs_to_matrix(t[:, k], r[:, k], s[:, k])
        frame = invert_rigid(frame_matrices(c, yaw))
        kt, kr, ks = transform.matrix_to_trs(frame @ rig.parent_world @ local)
        t[:, k], r[:, k], s[:, k] = kt, kr, ks
    return CharacterState(t, r, s, world, c, yaw)


def joint_positions(rig: Rig, world: FloatArray, frames: FloatArray | None) -> FloatArray:
    """Joint positions ``(F, J, 3)`` of world matrices ``(F, B, 4, 4)``, in the character
    ``frames`` ``(F, 4, 4)`` when given (else world)."""
    p = world[..., :3, 3][:, rig.joints]
    return p if frames is None else to_frame(frames, p)


def joint_world_points(rig: Rig, clip: Clip, times: FloatArray) -> FloatArray:
    """World joint positions ``(F, J, 3)`` of ``clip`` at ``times`` ``(F,)``."""
    sk = rig.skeleton
    pose = clip.sample(sk, times)
    world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    return world[..., :3, 3][:, rig.joints]


def ground_deltas(st: CharacterState) -> tuple[FloatArray, FloatArray]:
    """Per interval of ``st``: ground displacement in the facing frame ``(N, 3)``, yaw change
    ``(N,)`` rad."""
    d = np.diff(st.c, axis=0)
    return quat.rotate(quat.conj(quat.yaw_rotation(st.yaw[:-1])), d), np.diff(st.yaw)


# ---------------------------------------------------------------------------- velocity
@dataclass
class ChannelVelocity:
    """Channel velocities at one instant (per second): translation, angular (parent frame),
    scale ``(B, 3)``; ground velocity in the facing frame ``(3,)`` and yaw rate (rad/s).
    ``step``: ``(B, 4)`` the rotation over one frame ahead, ``r1 = step r0`` (parent frame);
    ``r``: ``(B, 4)`` the rotation at the instant."""

    t: FloatArray
    w: FloatArray
    s: FloatArray
    ground: FloatArray
    yaw: float
    r: FloatArray
    step: FloatArray


def channel_velocity(rig: Rig, clip: Clip, at: float, dt: float) -> ChannelVelocity:
    """Velocities of ``clip`` at ``at`` over the frame ahead, ``[at, at + dt]`` (over the frame
    before when the clip ends sooner: it goes on at that velocity).

    One-sided on purpose: the pose a frame after a seam is then what the clip itself does
    next, so a seam follows the source's own next frame even when its keys move a lot per
    frame (a central difference averages two frames and, through FK, pops at fast joints)."""
    ahead = at + dt <= clip.end + 1e-9
    other = at + dt if ahead else max(at - dt, clip.start)
    st = sample_state(rig, clip, np.array([at, other]))
    b = rig.skeleton.bone_count
    span = (other - at) if ahead else (at - other)
    if span <= 0:
        return ChannelVelocity(np.zeros((b, 3)), np.zeros((b, 3)), np.zeros((b, 3)),
                               np.zeros(3), 0.0, st.r[0], np.tile(quat.IDENTITY, (b, 1)))
    sign = 1.0 if ahead else -1.0
    vt = sign * (st.t[1] - st.t[0]) / span
    vs = sign * (st.s[1] - st.s[0]) / span
    delta = quat.mul(st.r[1], quat.conj(st.r[0]))  # r(other) = delta r(at)
    vw = sign * quat.rotation_log(delta) / span
    step = delta if ahead else quat.conj(delta)
    if abs(span - dt) > 1e-12:  # a clip shorter than a frame: scale to one frame
        step = quat.rotation_exp(vw * dt)
    ground = quat.rotate(quat.conj(quat.yaw_rotation(st.yaw[0])),
                         sign * (st.c[1] - st.c[0]) / span)
    return ChannelVelocity(vt, vw, vs, ground, float(sign * (st.yaw[1] - st.yaw[0]) / span),
                           st.r[0], step)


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


def clip_phase(rig: Rig, clip: Clip, rate: float) -> Phase:
    """The gait cycle of ``clip`` sampled at ``rate`` Hz: the period by autocorrelation of the
    feet's fore-aft separation in the character frame (:func:`cycle_period`, snapped to a
    whole number of cycles per clip), phase 0 at the left foot's touchdown."""
    fallback = Phase(max(clip.duration, 1.0 / rate), clip.start, "normalised")
    if len(rig.feet) < 2 or rig.hips is None or clip.duration <= 0:
        return fallback
    n = math.floor(clip.duration * rate + 1e-9) + 1
    times = clip.start + np.arange(n) / rate
    pose = clip.sample(rig.skeleton, times)
    world = rig.skeleton.world_matrices(pose.translation, pose.rotation, pose.scale)
    c, yaw = trajectory(rig, world)
    feet = world[..., :3, 3][:, rig.feet[:2]]
    local = to_frame(frame_matrices(c, yaw), feet)
    signal = local[:, 0, 2] - local[:, 1, 2]  # left foot ahead of the right (+Z forward)
    signal = signal - signal.mean()
    if signal.std() < PHASE_MIN_AMPLITUDE * rig.height or n < 4:
        return fallback
    period = cycle_period(signal, rate)
    if period is None:
        period = clip.duration  # one cycle (a loop) or less
    else:
        cycles = clip.duration / period
        if round(cycles) >= 1 and abs(cycles - round(cycles)) < 0.1:
            period = clip.duration / round(cycles)  # clips hold whole cycles
    touch = _touchdown_phase(times, feet[..., 1], rig.height, rate, period)
    if touch is not None:
        return touch
    k = np.exp(-2j * np.pi * (times - clip.start) / period)
    theta = float(np.angle(np.sum(signal * k)))
    offset = clip.start + theta / (2.0 * np.pi) * period  # signal ~ cos(2 pi (t - offset) / P)
    return Phase(period, offset, "feet")


def _touchdown_phase(times: FloatArray, heights: FloatArray, height: float, rate: float,
                     period: float) -> Phase | None:
    """Phase 0 at the left foot's touchdown (its height ``(F, 2)`` falling below the contact
    height; the right foot's, half a cycle later, when the left never touches down)."""
    thr = heights.min(axis=0) + CONTACT_HEIGHT * height
    for side, shift in ((0, 0.0), (1, 0.5)):
        h = heights[:, side]
        down = np.flatnonzero((h[:-1] >= thr[side]) & (h[1:] < thr[side]))
        if len(down):
            frac = (h[down] - thr[side]) / (h[down] - h[down + 1])
            touch = times[down] + frac / rate - shift * period
            angle = np.angle(np.mean(np.exp(2j * np.pi * touch / period)))
            return Phase(period, float(angle / (2.0 * np.pi) * period), "contacts")
    return None


def cycle_period(signal: FloatArray, rate: float) -> float | None:
    """Cycle period (s) of ``signal`` ``(F,)`` sampled at ``rate`` Hz by normalised
    autocorrelation (the first peak within 80% of the strongest, refined by a parabola), or
    ``None`` when no peak reaches :data:`PHASE_MIN_CORRELATION`."""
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


__all__ = [
    "CONTACT_HEIGHT",
    "TRAVEL_TURN",
    "ChannelVelocity",
    "CharacterState",
    "Phase",
    "channel_velocity",
    "clip_phase",
    "cycle_period",
    "frame_matrices",
    "ground_deltas",
    "integrate_ground",
    "joint_positions",
    "joint_world_points",
    "motion_rig",
    "sample_state",
    "smooth_angle",
    "to_frame",
    "trajectory",
    "travels",
]
