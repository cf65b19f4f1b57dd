"""Quality of a baked transition: seam velocity jumps against the sources' own and a hard
cut's, overshoot, offset overshoot, foot skate and deviations outside the window.

Measured on world joint positions sampled from the clips (:meth:`Clip.sample` and forward
kinematics), not on the blend's own arrays. Velocities in scene units/s, accelerations in
scene units/s^2, lengths in scene units, angles in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat, transform
from animtool.core.clip import Clip
from animtool.core.inertialize import inertial_offsets
from animtool.core.locomotion import (
    ChannelVelocity,
    CharacterState,
    channel_velocity,
    joint_positions,
    joint_world_points,
    sample_state,
)
from animtool.core.rig import Rig
from animtool.core.state_blend import BlendedWindow
from animtool.core.transform import invert_rigid
from animtool.metrics import (
    box_overshoot,
    offset_overshoot,
    peak_acceleration,
    seam_jump,
    velocity_changes,
)
from animtool.metrics.stance import detect_stances, ground_levels, stance_skate

FloatArray = NDArray[np.float64]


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


def measure_transition(rig: Rig, method: str, a: Clip, b: Clip, clip: Clip,
                       win: BlendedWindow, rate: float, duration: float) -> TransitionQuality:
    """The quality figures of a transition ``clip`` baked from ``a`` to ``b`` over the window
    ``win`` (``duration`` s, blended by ``method``), measured at ``rate`` Hz on world joint
    positions sampled from the clips, not on the blend's own arrays (see
    :class:`TransitionQuality`)."""
    q = TransitionQuality()
    dt = duration / win.n  # the uniform measuring grid (s may hold source keys too)
    _seam_jumps(rig, q, a, b, clip, win, dt, duration)
    _cut_jump(rig, q, a, b, win, dt, rate)
    src = [_source_points(rig, c, rate) for c in (a, b)]
    for tt, pts in src:  # the sources' own roughness
        q.source_max_jump = max(q.source_max_jump, float(np.linalg.norm(
            velocity_changes(pts, tt), axis=-1).max(initial=0.0)))
    q.source_peak_acceleration = q.source_max_jump * rate
    w_out = _overshoot(rig, q, method, a, b, clip, win, dt)
    _foot_skate(rig, q, src, w_out, win)
    _deviations(rig, q, duration, a, b, clip, win, src)
    return q


def _source_points(rig: Rig, c: Clip, rate: float) -> tuple[FloatArray, FloatArray]:
    """A source's times ``(M,)`` at ``rate`` Hz over its length and joint positions there."""
    m = math.floor(c.duration * rate + 1e-9) + 1
    tt = c.start + np.arange(m) * (1.0 / rate)
    return tt, joint_world_points(rig, c, tt)


def _source_dv(rig: Rig, c: Clip, t: float, rot: FloatArray, dt: float) -> FloatArray:
    """A source's own velocity change ``(J, 3)`` at ``t`` (zero when it ends there: it would go
    on at constant velocity), rotated like the output by ``rot`` ``(3, 3)``."""
    if t + dt > c.end + 1e-9 or t - dt < c.start - 1e-9:
        return np.zeros((len(rig.joints), 3))
    tt = t + np.array([-dt, 0.0, dt])
    return velocity_changes(joint_world_points(rig, c, tt), tt)[1] @ rot.T


def _seam_jumps(rig: Rig, q: TransitionQuality, a: Clip, b: Clip, clip: Clip, win: BlendedWindow,
                dt: float, dur: float) -> None:
    """Velocity jumps of the new clip at the seams, beyond what the sources do there."""
    at, ts, n = win.at, win.ts, win.n
    mt = at + np.arange(-1, n + 2) * dt
    out_p = joint_world_points(rig, clip, mt)
    out_dv = velocity_changes(out_p, mt)
    names = [rig.skeleton.names[j] for j in rig.joints]
    first, last = mt[0] >= clip.start - 1e-9, mt[-1] <= clip.end + 1e-9
    rot_b = win.align[:3, :3]
    j0 = j1 = 0
    if first and at - dt >= a.start - 1e-9:
        excess = seam_jump(out_dv[1], _source_dv(rig, a, at, np.eye(3), dt),
                           _source_dv(rig, b, ts, rot_b, dt))
        q.start_jump, j0 = float(excess.max(initial=0.0)), int(np.argmax(excess))
        q.start_jump_raw = float(np.linalg.norm(out_dv[1], axis=-1).max(initial=0.0))
    if last:
        excess = seam_jump(out_dv[n + 1], _source_dv(rig, a, at + dur, np.eye(3), dt),
                           _source_dv(rig, b, ts + dur, rot_b, dt))
        q.end_jump, j1 = float(excess.max(initial=0.0)), int(np.argmax(excess))
        q.end_jump_raw = float(np.linalg.norm(out_dv[n + 1], axis=-1).max(initial=0.0))
    q.max_jump = max(q.start_jump or 0.0, q.end_jump or 0.0)
    q.worst_joint = names[j0 if (q.start_jump or 0.0) >= (q.end_jump or 0.0) else j1] \
        if names else ""
    if n > 1:
        q.peak_acceleration = peak_acceleration(out_p, mt, 2, n)


def _cut_jump(rig: Rig, q: TransitionQuality, a: Clip, b: Clip, win: BlendedWindow, dt: float,
              rate: float) -> None:
    """The same jump for a hard cut at the same frames: A up to ``at``, B (aligned at the
    cut) from ``ts + dt``; and the pop's reduction against it."""
    at, ts = win.at, win.ts
    cut_align = win.sa.frames[0] @ invert_rigid(win.sb.frames[:1])[0] \
        if rig.carrier is not None else np.eye(4)
    pa = joint_world_points(rig, a, at + np.array([-dt, 0.0]))
    pb = joint_world_points(rig, b, ts + np.array([dt, 2.0 * dt]))
    pb = pb @ cut_align[:3, :3].T + cut_align[:3, 3]
    cut = velocity_changes(np.concatenate([pa, pb]), np.arange(4) * dt)
    rot_c = cut_align[:3, :3]
    cut_0 = seam_jump(cut[1], _source_dv(rig, a, at, np.eye(3), dt),
                      _source_dv(rig, b, ts, rot_c, dt))
    cut_1 = seam_jump(cut[2], _source_dv(rig, a, at + dt, np.eye(3), dt),
                      _source_dv(rig, b, ts + dt, rot_c, dt))
    q.cut_jump = float(max(cut_0.max(initial=0.0), cut_1.max(initial=0.0)))
    if q.cut_jump > 1e-6 * rig.height * rate:  # a "cut" between matching poses is no cut
        q.reduction = 1.0 - q.max_jump / q.cut_jump


def _overshoot(rig: Rig, q: TransitionQuality, method: str, a: Clip, b: Clip, clip: Clip,
               win: BlendedWindow, dt: float) -> FloatArray:
    """Overshoot in the character frame: joints against the box of A's, A carried on by its
    velocity and B's positions over the window (and inertialize's offset figures). Returns
    the new clip's world matrices over the window ``(N+1, B, 4, 4)``."""
    sk = rig.skeleton
    sa, sb, s = win.sa, win.sb, win.s
    pose = clip.sample(sk, win.at + s)
    w_out = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    va = channel_velocity(rig, a, win.at, dt)
    p_ext = _extrapolated_points(rig, sa, va, s)
    frames = win.frames_out is not None
    p_out = joint_positions(rig, w_out, win.frames_out)
    p_a = joint_positions(rig, sa.world, sa.frames if frames else None)
    p_b = joint_positions(rig, sb.world, sb.frames if frames else None)
    q.overshoot = float(box_overshoot(p_out, np.concatenate([p_a, p_ext, p_b])).max(
        initial=0.0))
    q.overshoot_ab = float(box_overshoot(p_out, np.concatenate([p_a, p_b])).max(initial=0.0))
    if method == "inertialize":
        _offset_figures(rig, q, clip, b, win, va, dt)
    return w_out


def _foot_skate(rig: Rig, q: TransitionQuality, src: list[tuple[FloatArray, FloatArray]],
                w_out: FloatArray, win: BlendedWindow) -> None:
    """Foot skate in the window, and in A's and B's own windows: the world-space travel of
    each foot inside its stances (:func:`animtool.metrics.stance.detect_stances`, the one
    detector foot_lock uses, on the ground levels of the two sources)."""
    joints = set(rig.joints.tolist())
    feet = [int(np.flatnonzero(rig.joints == f)[0]) for f in rig.feet if f in joints]
    if not feet:
        return
    ground = np.minimum(ground_levels(src[0][1][:, feet, 1]),
                        ground_levels(src[1][1][:, feet, 1]))
    times = np.asarray(win.s, dtype=np.float64)

    def skate(world: FloatArray) -> float:
        p = world[..., :3, 3][:, rig.joints[feet]]
        stances = detect_stances(times, p, rig.height, ground=ground)
        return float(stance_skate(times, p, stances).sum())

    q.foot_skate = skate(w_out)
    q.foot_skate_from = skate(win.sa.world)
    q.foot_skate_to = skate(win.sb.world)


def _deviations(rig: Rig, q: TransitionQuality, duration: float, a: Clip, b: Clip,
                clip: Clip, win: BlendedWindow, src: list[tuple[FloatArray, FloatArray]]) -> None:
    """Outside the window: the new clip against A before and aligned, shifted B after."""
    at, ts = win.at, win.ts
    pre = np.concatenate([a.key_times(), src[0][0]])
    pre = np.unique(pre[(pre >= a.start) & (pre <= at)])
    if len(pre):
        q.max_deviation_before = float(np.linalg.norm(
            joint_world_points(rig, clip, pre) - joint_world_points(rig, a, pre),
            axis=-1).max(initial=0.0))
    post = np.concatenate([b.key_times(), src[1][0]])
    post = np.unique(post[(post >= ts + duration) & (post <= b.end)])
    if len(post):
        ref = joint_world_points(rig, b, post)
        if rig.carrier is not None:  # the carrier and below move with the alignment
            sub = rig.skeleton.subtree(rig.carrier)
            moved = (rig.joints >= sub.start) & (rig.joints < sub.stop)
            ref[:, moved] = ref[:, moved] @ win.align[:3, :3].T + win.align[:3, 3]
        q.max_deviation_after = float(np.linalg.norm(
            joint_world_points(rig, clip, post + (at - ts)) - ref, axis=-1).max(initial=0.0))


def _extrapolated_points(rig: Rig, sa: CharacterState, va: ChannelVelocity,
                         s: FloatArray) -> FloatArray:
    """Joint positions ``(F, J, 3)`` of A carried on from the window's start by its velocity
    (every local channel at its velocity over the frame ahead; the root carrier in the
    character frame, so the result is in that frame when there is one)."""
    sk = rig.skeleton
    ss = s[:, None, None]
    t = sa.t[0] + va.t * ss
    sc = sa.s[0] + va.s * ss
    r = quat.mul(quat.rotation_exp(va.w * ss), sa.r[0])
    k = rig.carrier
    if k is not None:
        m = transform.trs_to_matrix(t[:, k], r[:, k], sc[:, k])
        t[:, k], r[:, k], sc[:, k] = transform.matrix_to_trs(np.linalg.inv(rig.parent_world) @ m)
    world = sk.world_matrices(t, r, sc)
    p = world[..., :3, 3][:, rig.joints]
    if k is not None:  # joints above the carrier do not move with the character frame
        sub = sk.subtree(k)
        outside = ~((rig.joints >= sub.start) & (rig.joints < sub.stop))
        p[:, outside] = joint_positions(rig, sa.world, sa.frames)[:1, outside]
    return p


def _offset_figures(rig: Rig, q: TransitionQuality, clip: Clip, b: Clip, win: BlendedWindow,
                    va: ChannelVelocity, dt: float) -> None:
    """Inertialization's offset overshoot (:func:`animtool.metrics.offset_overshoot`) on the
    baked clip, per animated local channel (the root carrier in the character frame), and the
    channels whose extrapolated offset passes B's pose inside the window."""
    at, s, sa, sb, frames_out = win.at, win.s, win.sa, win.sb, win.frames_out
    so = sample_state(rig, clip, at + s)
    k = rig.carrier
    if k is not None and frames_out is not None:  # the carrier in the integrated frame
        pose = clip.sample(rig.skeleton, at + s)
        local = transform.trs_to_matrix(pose.translation[:, k], pose.rotation[:, k],
                                        pose.scale[:, k])
        so.t[:, k], so.r[:, k], so.s[:, k] = transform.matrix_to_trs(
            invert_rigid(frames_out) @ rig.parent_world @ local)
    vb = channel_velocity(rig, b, win.ts, dt)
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
    o_r = quat.rotation_log_near(quat.mul(so.r, quat.conj(sb.r)), x0r[None])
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


__all__ = ["TransitionQuality", "measure_transition"]
