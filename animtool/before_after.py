"""Before/after pictures of what a pass changed, as PNG bytes (the ``--plot`` option of the
pass commands; needs animtool[plot]).

Each function takes the asset the pass was given, the asset it returned and its report, and
draws only measured quantities, in world space unless said otherwise (scene units, seconds,
degrees):

- :func:`compress_png`: error over time per bone group of the output against the input
  (:mod:`animtool.diff`, the compress metric), the bound as a line.
- :func:`root_motion_png`: per clip, from above, the hips' world path before and after and the
  root's path after; beside it the hips seen from the root (the travel before, the in-place
  remainder after).
- :func:`look_at_png`: per clip, the head's facing (yaw and pitch of its forward axis) before
  and after, and each chain joint's added rotation, the look-at window shaded.
- :func:`transition_png`: around the window, the rotation angle from rest of the bones where
  A and B differ most, for A, B (on the new clip's clock) and the result.
- :func:`foot_lock_png`: per clip, each foot's height and horizontal speed before and after,
  the detected contacts shaded.
- :func:`retarget_png`: per clip, the source rig and the result rig side by side as stick
  figures from the front and the side, a few frames overlaid.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from animtool.core import quat
from animtool.core.clip import uniform_times
from animtool.plot import _angle_from, _png, diff_png, require_matplotlib
from animtool.preview import project

if TYPE_CHECKING:
    from animtool.core.asset import Asset
    from animtool.core.clip import Clip

RATE = 60.0  # Hz, sampling of every curve
BEFORE = {"color": "0.55", "linestyle": "--", "linewidth": 1.4}
AFTER = {"linewidth": 1.3}
FOOT_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
MAX_TRANSITION_BONES = 4


def _times(clip: Clip, lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """``(D,)`` seconds at :data:`RATE` over ``[lo, hi]`` (default: the clip's range)."""
    a = clip.start if lo is None else lo
    b = clip.end if hi is None else hi
    return uniform_times(a, b, RATE) if b > a else np.array([a])


def world(asset: Asset, clip: Clip, times: np.ndarray, names: list[str]) -> np.ndarray:
    """``(F, n, 4, 4)`` world matrices of the nodes called ``names`` under ``clip`` at
    ``times`` ``(F,)`` seconds (scene units)."""
    scene = asset.scene
    pose = clip.sample(scene, times)
    w = scene.world_matrices(pose.translation, pose.rotation, pose.scale)
    return w[:, [scene.find(n) for n in names]]


def _figure(rows: int, cols: int, width: float, height: float) -> tuple[Any, np.ndarray]:
    plt = require_matplotlib()
    fig, axes = plt.subplots(max(rows, 1), cols, figsize=(width, height * max(rows, 1)),
                             squeeze=False)
    return fig, axes


def _nothing(fig: Any, ax: Any, text: str) -> bytes:
    ax.text(0.5, 0.5, text, ha="center", va="center")
    ax.set_axis_off()
    return _png(fig)


def _finish(ax: Any, title: str, xlabel: str, ylabel: str) -> None:
    ax.set_title(title, fontsize=9)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")


# ---------------------------------------------------------------------------- compress
def compress_png(before: Asset, after: Asset, max_error: float | None = None,
                 shell: float | None = None) -> bytes:
    """The error of ``after``'s clips against ``before``'s, per bone group over time, with the
    bound ``max_error`` (scene units) as a line; ``shell`` as in compress (scene units)."""
    from animtool.diff import diff

    return diff_png(diff(before, after, max_error=max_error, shell=shell))


# ---------------------------------------------------------------------------- root motion
def compress_draw(before: Asset, after: Asset, report: Any) -> bytes:
    """:func:`compress_png` as a pass's ``PLOT``: ``after`` is the result as written and read
    back, ``report`` a :class:`animtool.passes.compress.CompressReport`."""
    data = report.as_dict()
    return compress_png(before, after, data["max_error"], data["shell"])


def root_motion_png(before: Asset, after: Asset, report: Any) -> bytes:
    """From above, per extracted clip: hips (and root) paths before and after, and the hips
    relative to the root. ``report`` is a :class:`animtool.passes.root_motion.RootMotionReport`.
    """
    clips = [c for c in report.clips if c.status == "extracted"]
    fig, axes = _figure(len(clips), 2, 11.0, 4.2)
    if not clips:
        return _nothing(fig, axes[0, 0], "no clip had root motion extracted")
    for row, c in zip(axes, clips, strict=False):
        t = _times(before.clip(c.name))
        hips_b = world(before, before.clip(c.name), t, [c.source])[:, 0]
        names = [c.source] + ([c.root] if c.root else [])
        w_after = world(after, after.clip(c.name), t, names)
        ax = row[0]
        for label, path, style in (
                (f"{c.source} before", hips_b[:, :3, 3], BEFORE),
                (f"{c.source} after", w_after[:, 0, :3, 3], {**AFTER, "color": "tab:blue"}),
                *([(f"{c.root} after (root)", w_after[:, 1, :3, 3],
                    {**AFTER, "color": "tab:orange"})] if c.root else [])):
            p = project(path, "top")
            ax.plot(p[:, 0], p[:, 1], label=label, **style)
            ax.plot(p[0, 0], p[0, 1], "s", color=style.get("color", "k"), markersize=4)
        ax.set_aspect("equal", adjustable="datalim")
        _finish(ax, f"{c.name}: world paths from above (■ start)", "-x (scene units)",
                "z, forward (scene units)")
        ax = row[1]
        root_b = world(before, before.clip(c.name), t, [c.root])[:, 0] if c.root else None
        for label, hips, root, style in (
                ("before", hips_b, root_b, BEFORE),
                ("after", w_after[:, 0], w_after[:, 1] if c.root else None,
                 {**AFTER, "color": "tab:blue"})):
            rel = hips[:, :3, 3] if root is None else np.einsum(
                "fij,fj->fi", np.linalg.inv(root), hips[:, :, 3])[:, :3]
            p = project(rel, "top")
            ax.plot(p[:, 0], p[:, 1], label=label, **style)
            ax.plot(p[0, 0], p[0, 1], "s", color=style.get("color", "k"), markersize=4)
        ax.set_aspect("equal", adjustable="datalim")
        frame = f"in {c.root}'s frame" if c.root else "in world space"
        _finish(ax, f"{c.source} {frame}: travel {c.distance:.3g} -> drift {c.hips_drift:.3g}",
                "-x (scene units)", "z (scene units)")
    fig.tight_layout()
    return _png(fig)


# ---------------------------------------------------------------------------- look-at
def facing(matrices: np.ndarray, forward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Yaw (about +Y, 0 = +Z, positive toward +X) and pitch (positive up) in degrees of the
    head-local ``forward`` axis ``(3,)`` under world matrices ``(F, 4, 4)``; yaw unwrapped."""
    d = np.einsum("fij,j->fi", matrices[:, :3, :3], forward)
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    yaw = np.degrees(np.unwrap(np.arctan2(d[:, 0], d[:, 2])))
    pitch = np.degrees(np.arcsin(np.clip(d[:, 1], -1.0, 1.0)))
    return yaw, pitch


def look_at_png(before: Asset, after: Asset, report: Any) -> bytes:
    """Per clip: head yaw and pitch before and after, and each chain joint's added rotation
    (degrees) over time. ``report`` is a :class:`animtool.passes.look_at.LookAtReport`."""
    fig, axes = _figure(len(report.clips), 3, 15.0, 3.6)
    if not report.clips:
        return _nothing(fig, axes[0, 0], "no clip changed")
    for row, c in zip(axes, report.clips, strict=False):
        clip_b, clip_a = before.clip(c.name), after.clip(c.output_name)
        t = _times(clip_b)
        head = c.chain[0]
        fwd = np.asarray(c.forward, dtype=np.float64)
        yaw_b, pitch_b = facing(world(before, clip_b, t, [head])[:, 0], fwd)
        yaw_a, pitch_a = facing(world(after, clip_a, t, [head])[:, 0], fwd)
        for ax, label, b, a in ((row[0], "yaw", yaw_b, yaw_a), (row[1], "pitch", pitch_b,
                                                                 pitch_a)):
            ax.axvspan(c.window[0], c.window[1], color="0.93", zorder=0, label="window")
            ax.plot(t, b, label="before", **BEFORE)
            ax.plot(t, a, label="after", color="tab:blue", **AFTER)
            _finish(ax, f"{c.name}: {head} {label} (forward {c.forward_label})", "time (s)",
                    "degrees")
        ax = row[2]
        ax.axvspan(c.window[0], c.window[1], color="0.93", zorder=0)
        sk = before.scene
        pose_b, pose_a = clip_b.sample(sk, t), clip_a.sample(after.scene, t)
        for name in c.chain:
            qb = pose_b.rotation[:, sk.find(name)]
            qa = pose_a.rotation[:, after.scene.find(name)]
            ax.plot(t, np.degrees(quat.angle(qb, qa)), label=name, **AFTER)
        _finish(ax, f"added rotation per joint (max angle {max(c.limits):g} deg)", "time (s)",
                "degrees")
    fig.tight_layout()
    return _png(fig)


# ---------------------------------------------------------------------------- transition
def transition_png(before: Asset, after: Asset, report: Any) -> bytes:
    """Around the window: angle from rest of the bones where A and B differ most, for A (at
    the new clip's time), B (at ``t - at + target_start``) and the result. ``report`` is a
    :class:`animtool.passes.transition.TransitionReport`."""
    a_clip, b_clip = before.clip(report.from_clip), before.clip(report.to_clip)
    r_clip = after.clip(report.name)
    at, dur = float(report.at), float(report.duration)
    margin = max(dur, 0.5)
    t = _times(r_clip, max(r_clip.start, at - margin), min(r_clip.end, at + dur + margin))
    tb = t - at + float(report.target_start)
    sk = before.scene
    pa, pb = a_clip.sample(sk, t), b_clip.sample(sk, tb)
    pr = r_clip.sample(after.scene, t)
    rest = sk.rest_rotation
    ang_a = np.stack([_angle_from(pa.rotation[:, i], rest[i]) for i in range(sk.bone_count)], 1)
    ang_b = np.stack([_angle_from(pb.rotation[:, i], rest[i]) for i in range(sk.bone_count)], 1)
    in_window = (t >= at) & (t <= at + dur)
    animated = sorted({sk.bone_of_node(tr.node) for c in (a_clip, b_clip) for tr in c.tracks
                       if tr.path == "rotation"} - {None})
    gap = np.abs(ang_a - ang_b)[in_window if in_window.any() else slice(None)].max(axis=0)
    bones = sorted(animated, key=lambda i: -gap[i])[:MAX_TRANSITION_BONES]
    fig, axes = _figure(len(bones), 1, 10.0, 2.4)
    if not bones:
        return _nothing(fig, axes[0, 0], "no rotation tracks in A or B")
    a_ok, b_ok = t <= a_clip.end + 1e-9, (tb >= b_clip.start - 1e-9) & (tb <= b_clip.end + 1e-9)
    for ax, i in zip(axes[:, 0], bones, strict=False):
        name = sk.names[i]
        r_ang = _angle_from(pr.rotation[:, after.scene.find(name)], rest[i])
        ax.axvspan(at, at + dur, color="0.93", zorder=0, label="window")
        ax.plot(t[a_ok], ang_a[a_ok, i], color="tab:orange", linestyle="--", linewidth=1.2,
                label=f"A {report.from_clip}")
        ax.plot(t[b_ok], ang_b[b_ok, i], color="tab:green", linestyle=":", linewidth=1.5,
                label=f"B {report.to_clip}")
        ax.plot(t, r_ang, color="black", linewidth=1.4, label=f"result {report.name}")
        _finish(ax, f"{name}: angle from rest", "time in the new clip (s)", "degrees")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle(f"{report.name}: {report.method} at {at:.3g} s for {dur:.3g} s, B from "
                 f"{float(report.target_start):.3g} s", fontsize=10)
    fig.tight_layout()
    return _png(fig)


# ---------------------------------------------------------------------------- foot lock
def ground_speed(points: np.ndarray, times: np.ndarray) -> np.ndarray:
    """``(F, n)`` speed over the ground (x, z) in scene units/s of ``(F, n, 3)`` points at
    ``times`` ``(F,)`` seconds (central differences, one-sided at the ends)."""
    if len(times) < 2:
        return np.zeros(points.shape[:2])
    v = np.gradient(points[..., [0, 2]], times, axis=0)
    return np.linalg.norm(v, axis=-1)


def foot_lock_png(before: Asset, after: Asset, report: Any) -> bytes:
    """Per locked clip: foot heights and horizontal foot speeds before and after, the stances
    found shaded per foot, and each foot's skate inside its stances before -> after in the
    legend. ``report`` is a :class:`animtool.passes.foot_lock.FootLockReport`."""
    clips = [c for c in report.clips if c.status == "locked"]
    feet = [f["foot"] for f in report.feet]
    fig, axes = _figure(len(clips), 2, 13.0, 3.6)
    if not clips or not feet:
        return _nothing(fig, axes[0, 0], "no clip was foot-locked")
    for row, c in zip(axes, clips, strict=False):
        t = _times(before.clip(c.name))
        pos_b = world(before, before.clip(c.name), t, feet)[..., :3, 3]  # (F, n, 3)
        pos_a = world(after, after.clip(c.name), t, feet)[..., :3, 3]
        sb, sa = ground_speed(pos_b, t), ground_speed(pos_a, t)
        skates = {f["foot"]: f for f in getattr(c, "feet_skate", [])}
        for k, foot in enumerate(feet):
            color = FOOT_COLORS[k % len(FOOT_COLORS)]
            fs = skates.get(foot)
            many = "" if fs and fs["stances"] == 1 else "s"
            note = (f" ({fs['stances']} stance{many}, skate {fs['before']:.3g} -> "
                    f"{fs['after']:.3g})" if fs else "")
            for contact in (x for x in c.contacts if x.foot == foot):
                for ax in row:
                    ax.axvspan(contact.start, contact.end, color=color, alpha=0.08, zorder=0)
            for ax, b, a in ((row[0], pos_b[:, k, 1], pos_a[:, k, 1]),
                             (row[1], sb[:, k], sa[:, k])):
                ax.plot(t, b, color=color, linestyle="--", linewidth=1.1, alpha=0.6,
                        label=f"{foot} before")
                ax.plot(t, a, color=color, linewidth=1.3, label=f"{foot} after{note}")
        _finish(row[0], f"{c.name}: foot height (stances shaded)", "time (s)",
                "height y (scene units)")
        _finish(row[1], f"{c.name}: horizontal foot speed, skate {c.skate_before:.3g} -> "
                f"{c.skate_after:.3g}", "time (s)", "scene units/s")
    fig.tight_layout()
    return _png(fig)


# ---------------------------------------------------------------------------- ragdoll
RAGDOLL_LEAD = 0.5  # s of the source drawn before the hand-off
RAGDOLL_STEP = 0.2  # s between the stick figures


def side_axis(points: np.ndarray) -> np.ndarray:
    """``(3,)`` unit horizontal axis along which ``(F, 3)`` points travel most from their first
    to their last position (+Z when they hardly move): the fall is drawn along it."""
    d = points[-1] - points[0]
    d[1] = 0.0
    n = float(np.linalg.norm(d))
    return d / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])


def ragdoll_png(before: Asset, after: Asset, report: Any) -> bytes:
    """The fall from the side and the centre of mass height and kinetic energy over time.

    ``report`` is a :class:`animtool.passes.ragdoll.RagdollReport` or its ``as_dict()``. The
    curves are measured from the new clip (capsule centres, the report's masses); the report
    gives the hand-off and rest times, the ground height and the bodies.
    """
    data = report.as_dict() if hasattr(report, "as_dict") else dict(report)
    clip = after.clip(data["name"])
    bodies = data["bodies"]
    names = [b["bone"] for b in bodies]
    at = float(data["at"])
    end = float(data["end"])
    t = _times(clip, max(clip.start, at - RAGDOLL_LEAD), end)
    w = world(after, clip, t, names)  # (F, N, 4, 4)
    rot = w[..., :3, :3] / np.maximum(np.linalg.norm(w[..., :3, :3], axis=-2, keepdims=True),
                                      1e-12)
    seg = np.asarray([b["segment"] for b in bodies], dtype=np.float64)
    centre = np.einsum("fnij,nj->fni", rot, seg.mean(axis=1)) + w[..., :3, 3]
    mass = np.asarray([b["mass"] for b in bodies], dtype=np.float64)
    com = (centre * mass[None, :, None]).sum(axis=1) / mass.sum()
    v = np.gradient(centre, t, axis=0) if len(t) > 1 else np.zeros_like(centre)
    kinetic = 0.5 * (mass[None] * (v ** 2).sum(-1)).sum(-1)
    axis = side_axis(com[t >= at - 1e-9])
    pos = w[..., :3, 3]
    horiz = pos @ axis
    height = pos[..., 1]
    index = {n: i for i, n in enumerate(names)}
    links = [(index[b["parent"]], i) for i, b in enumerate(bodies)
             if b["parent"] is not None and b["parent"] in index]

    fig, axes = _figure(1, 2, 13.0, 4.6)
    ax = axes[0, 0]
    show = sorted({*np.flatnonzero(np.isclose(np.mod(t - at, RAGDOLL_STEP), 0.0, atol=0.5 /
                                              RATE)), len(t) - 1})
    hand_off = int(np.argmin(np.abs(t - at)))
    for k in show:
        color, width, alpha = "tab:blue", 0.9, 0.35 + 0.5 * (t[k] >= at)
        if k == hand_off:
            color, width, alpha = "tab:red", 1.8, 1.0
        elif k == len(t) - 1:
            color, width, alpha = "black", 1.6, 1.0
        for a, b in links:
            ax.plot(horiz[k, [a, b]], height[k, [a, b]], color=color, linewidth=width,
                    alpha=alpha)
    ax.plot([], [], color="tab:red", label=f"hand-off {at:.3g} s")
    ax.plot([], [], color="black", label=f"end {end:.3g} s")
    ax.plot([], [], color="tab:blue", alpha=0.6, label=f"every {RAGDOLL_STEP:g} s")
    ax.axhline(float(data["ground"]), color="0.4", linewidth=1.0, label="ground")
    ax.plot(com[:, :] @ axis, com[:, 1], color="tab:orange", linewidth=1.0, linestyle=":",
            label="centre of mass")
    ax.set_aspect("equal", adjustable="datalim")
    _finish(ax, f"{data['name']}: the fall from the side", "along the fall (scene units)",
            "height y (scene units)")
    ax = axes[0, 1]
    ax.plot(t, com[:, 1], color="tab:orange", label="centre of mass height")
    ax.set_ylabel("height (scene units)", fontsize=8)
    ax.axvline(at, color="tab:red", linewidth=1.0, label="hand-off")
    if data.get("rest_time") is not None:
        ax.axvline(float(data["rest_time"]), color="black", linewidth=1.0, linestyle="--",
                   label="at rest")
    twin = ax.twinx()
    twin.plot(t, kinetic, color="tab:blue", linewidth=1.0, label="kinetic energy")
    twin.set_ylabel("kinetic energy (J)", fontsize=8)
    twin.tick_params(labelsize=7)
    twin.legend(fontsize=7, loc="center right")
    _finish(ax, f"{len(bodies)} bodies, {data['total_mass']:.3g} kg, step "
            f"{1000 * data['timestep']:.3g} ms", "time (s)", "height (scene units)")
    fig.tight_layout()
    return _png(fig)


def retarget_png(before: Asset, after: Asset, report: Any) -> bytes:
    """Per retargeted clip (up to three), the source and the result side by side as stick
    figures from the front (x-y) and the side (z-y), a few frames overlaid, each rig in its
    own world space. ``report`` is a :class:`animtool.passes.retarget.RetargetReport`."""
    clips = list(report.clips)[:3]
    fig, axes = _figure(len(clips), 4, 15.0, 3.8)
    if not clips:
        return _nothing(fig, axes[0, 0], "no clip was retargeted")
    for row, c in zip(axes, clips, strict=False):
        t = _times(before.clip(c.name))
        picks = t[np.linspace(0, len(t) - 1, 5).astype(int)]
        for k, (asset, label) in enumerate(((before, "source"), (after, "result"))):
            sk = max(asset.skeletons, key=lambda s: s.bone_count) if asset.skeletons \
                else asset.scene
            pose = asset.clip(c.name).sample(sk, picks)
            p = sk.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]
            for view, (ax, axis) in enumerate(((row[2 * k], 0), (row[2 * k + 1], 2))):
                for f in range(len(picks)):
                    shade = 0.25 + 0.75 * f / max(len(picks) - 1, 1)
                    for b, parent in enumerate(sk.parents):
                        if parent >= 0 and sk.parents[parent] >= 0:  # no line from the root
                            ax.plot(p[f, [parent, b], axis], p[f, [parent, b], 1],
                                    color=(0.1, 0.3 * shade, shade), linewidth=1.0)
                ax.set_aspect("equal", adjustable="datalim")
                ax.set_title(f"{c.name}: {label}, {'front' if view == 0 else 'side'}",
                             fontsize=9)
                ax.set_xlabel("x" if axis == 0 else "z", fontsize=8)
                ax.set_ylabel("y (up)", fontsize=8)
                ax.tick_params(labelsize=7)
                ax.grid(True, alpha=0.3)
        e = c.error.get("limbs") or c.error.get("spine") or {}
        if e:
            row[3].text(0.02, 0.02, f"direction error median {e['median']:.2f} deg, "
                        f"p99 {e['p99']:.2f} deg", transform=row[3].transAxes, fontsize=7)
    fig.tight_layout()
    return _png(fig)


def loop_png(before: Asset, after: Asset, report: Any) -> bytes:
    """The loop played twice, before and after: the joints with the largest seam gap (world
    position less the travelling bone's horizontal travel, per axis) around the seam, and
    their speed. ``report`` is a :class:`animtool.passes.loop.LoopReport`."""
    from animtool.core import loop as core_loop
    from animtool.passes.loop import positions, skeleton_of

    fig, axes = _figure(1, 2, 13.0, 3.8)
    src, res = before.clip(report.clip), after.clip(report.clip)
    sk = skeleton_of(before, src)
    travel = sk.find(report.travel_bone) if report.travel_bone else None
    mask = core_loop.travel_mask(sk, travel)
    t_b = np.unique(np.concatenate([uniform_times(report.start, report.end, RATE),
                                    [report.start, report.end]]))
    t_a = t_b - report.start + res.start
    curves = []
    for clip, t in ((src, t_b), (res, t_a)):
        p = positions(sk, clip, t)
        flat = core_loop.without_travel(p, travel, mask)
        # two cycles: the second starts where the first ended (the travel carried on)
        p2 = np.concatenate([flat, flat[1:]])
        t2 = np.concatenate([t - t[0], t[1:] - t[0] + (t[-1] - t[0])])
        curves.append((t2, p2))
    gap = np.linalg.norm(curves[0][1][len(t_b) - 1] - curves[0][1][0], axis=-1)
    worst = np.argsort(gap)[::-1][:3]
    for k, j in enumerate(worst):
        color = FOOT_COLORS[k % len(FOOT_COLORS)]
        for (t2, p2), style, tag in ((curves[0], BEFORE, "before"), (curves[1], AFTER, "after")):
            axes[0, 0].plot(t2, p2[:, j, 1], **{**style, "color": color},
                            label=f"{sk.names[j]} y {tag}")
            speed = np.linalg.norm(np.gradient(p2[:, j], t2, axis=0), axis=-1)
            axes[0, 1].plot(t2, speed, **{**style, "color": color}, label=f"{sk.names[j]} {tag}")
    cycle = report.end - report.start
    for ax in axes[0]:
        ax.axvline(cycle, color="0.3", linewidth=0.8)
    h = report.rig_height or 1.0
    _finish(axes[0, 0], f"{report.clip}: seam pose jump {report.seam_pose_before / h:.3g} -> "
            f"{report.seam_pose_after / h:.3g} x rig height (seam at the line)", "time (s)",
            "height y (scene units)")
    _finish(axes[0, 1], f"velocity jump {report.seam_velocity_before:.3g} -> "
            f"{report.seam_velocity_after:.3g} units/s", "time (s)", "speed (scene units/s)")
    fig.tight_layout()
    return _png(fig)


__all__ = ["compress_png", "facing", "foot_lock_png", "ground_speed", "look_at_png",
           "loop_png", "ragdoll_png", "retarget_png", "root_motion_png", "side_axis",
           "transition_png", "world"]
