"""validate.poses (stage 3b): clip-level semantics on what decoded: zero-length clips, bind
poses whose skinning matrices scale or throw the mesh, clips that blow the rig apart.

The rig is built with :func:`animtool.core.skeleton.build_skeleton` from the validator's own
node tree and sampled with :meth:`animtool.core.clip.Clip.sample` (the loader's glTF rules).
"""

from __future__ import annotations

import numpy as np

from animtool.core import quat, transform
from animtool.core.clip import Clip, Track
from animtool.core.skeleton import Skeleton, build_skeleton
from animtool.validate.common import bbox_diagonal, fmt
from animtool.validate.state import Sampler, State, node_label


def check(st: State) -> None:
    """Stage: clip durations, then bind and clip poses of every skin."""
    _check_clips(st, st.samplers)


def _check_clips(st: State, samplers: dict[tuple[int, int], Sampler]) -> None:
    tracks_by_anim: dict[int, list[Track]] = {}
    for (ai, _si), info in samplers.items():
        if info.times is None or info.output is None or info.interpolation is None:
            continue
        for _ci, node, path in info.channels:
            if path == "weights":
                continue
            track = _clip_track(st, info, node, path)
            if track is not None:
                tracks_by_anim.setdefault(ai, []).append(track)
    for ai, anim in enumerate(st.col["animations"]):
        if anim is None:
            continue
        times = [info.times for (a, _), info in samplers.items()
                 if a == ai and info.times is not None and info.channels]
        if times and all(len(t) for t in times):
            start = min(float(t[0]) for t in times)
            end = max(float(t[-1]) for t in times)
            if end - start <= 0:
                st.add("ANIMATION_ZERO_LENGTH", f"Expected keys spanning some time, all "
                                                f"keys are at {fmt(start)} s",
                       f"/animations/{ai}")
    _check_poses(st, tracks_by_anim)


def _clip_track(st: State, info: Sampler, node: int, path: str) -> Track | None:
    oi = info.output
    if oi is None or oi not in st.cache or st.cache[oi] is None:
        return None
    flat = st.cache[oi]
    per_key = 3 if info.interpolation == "CUBICSPLINE" else 1
    keys = len(info.times)
    if flat.shape[0] != keys * per_key or flat.shape[1] != {"translation": 3,
                                                            "rotation": 4,
                                                            "scale": 3}[path]:
        return None
    if not np.isfinite(flat).all():
        return None
    values = flat.reshape(keys, 3, -1) if per_key == 3 else flat
    if path == "rotation" and per_key == 1:
        values = quat.normalize(values)  # CUBICSPLINE rotations are normalized when sampled
    try:
        return Track(node=node, path=path, times=info.times, values=values,
                     interpolation=info.interpolation)
    except ValueError:
        return None


def _check_poses(st: State, tracks_by_anim: dict[int, list[Track]]) -> None:
    if not st.skins:
        return
    n = len(st.parents)
    t, r, s = st.trs
    for skin in st.skins:
        si, joints, ibm = skin.index, skin.joints, skin.ibm
        members: set[int] = set()
        for j in joints:
            while j != -1 and j not in members:
                members.add(j)
                j = st.parents[j]
        names = [f"n{i}" for i in range(n)]
        skin_tuple = (si, "", joints, ibm if ibm is not None else
                      np.tile(np.eye(4), (len(joints), 1, 1)), None)
        skeleton = build_skeleton(sorted(members), st.parents, st.children, names,
                                  (t, r, s), [skin_tuple])
        joint_bones = skeleton.skins[0].joints
        rest_world = skeleton.rest_world_matrices()
        rest_pos = rest_world[joint_bones][:, :3, 3]
        extent = bbox_diagonal(rest_pos)
        bind_pos = None
        if ibm is not None:
            bind_pos = np.linalg.inv(ibm)[:, :3, 3]
            if extent == 0.0:
                extent = bbox_diagonal(bind_pos)
            _check_bind_pose(st, si, joints, rest_world[joint_bones], ibm, rest_pos,
                             bind_pos, extent)
        if extent == 0.0:
            continue
        for ai, tracks in sorted(tracks_by_anim.items()):
            _check_clip_pose(st, ai, si, skeleton, joint_bones, tracks, extent)


def _check_bind_pose(st: State, si: int, joints: list[int], world: np.ndarray, ibm: np.ndarray,
                     rest_pos: np.ndarray, bind_pos: np.ndarray, extent: float) -> None:
    if extent == 0.0:
        return
    factor = st.limits.explode_factor
    skinning = world @ ibm  # (J, 4, 4): mesh space -> world, at rest
    sv = np.linalg.svd(skinning[:, :3, :3], compute_uv=False)
    center = 0.5 * (rest_pos.min(axis=0) + rest_pos.max(axis=0))
    # the mesh sits around the bind-pose joints: map the corners of their box (the farthest
    # point of an affine image of the box is a corner), O(J) for any rig size
    lo, hi = bind_pos.min(axis=0), bind_pos.max(axis=0)
    corners = np.array([[(lo, hi)[(c >> a) & 1][a] for a in range(3)] for c in range(8)])
    mapped = np.einsum("jab,kb->jka", skinning[:, :3, :3], corners) \
        + skinning[:, None, :3, 3]
    reach = np.linalg.norm(mapped - center, axis=2).max(axis=1) / extent
    scale_bad = (sv[:, 0] > factor) | (sv[:, 2] < 1.0 / factor)
    reach_bad = reach > factor
    bad = scale_bad | reach_bad
    if not bad.any():
        return
    k = int(np.argmax(np.where(bad, np.maximum(reach, sv[:, 0] + 1.0 / sv[:, 2]), -1)))
    what = (f"scales the mesh by {fmt(sv[k, 2])}..{fmt(sv[k, 0])}" if scale_bad[k]
            else f"throws mesh points {fmt(reach[k])} rig extents from the rig")
    st.add("SKIN_BIND_POSE_EXPLODES",
           f"Expected joint skinning matrices near a rigid motion at rest; joint {k} "
           f"({node_label(st, joints[k])}) {what} ({int(bad.sum())} joints; rig extent "
           f"{fmt(extent)})", f"/skins/{si}")


def _check_clip_pose(st: State, ai: int, si: int, skeleton: Skeleton, joint_bones: np.ndarray,
                     tracks: list[Track], extent: float) -> None:
    relevant = [tr for tr in tracks if skeleton.bone_of_node(tr.node) is not None]
    if not relevant:
        return
    clip = Clip(f"animation_{ai}", tuple(relevant))
    times = clip.key_times()
    mids = 0.5 * (times[1:] + times[:-1])
    times = np.union1d(times, mids)
    cap = max(2, st.limits.max_pose_samples // max(1, skeleton.bone_count))
    if skeleton.bone_count > st.limits.max_pose_samples // 2:
        st.add("CHECK_SKIPPED", f"Pose check of animation {ai} skipped: skin {si} has "
                                f"{skeleton.bone_count} bones", f"/animations/{ai}")
        return
    if len(times) > cap:
        times = times[np.linspace(0, len(times) - 1, cap).round().astype(np.int64)]
    pose = clip.sample(skeleton, times)
    # the numpy FK path: no numba load (~0.4 s) for at most max_pose_samples bone-frames
    world = transform.forward_kinematics_trs(skeleton.parents, pose.translation,
                                             pose.rotation, pose.scale,
                                             levels=skeleton.levels, compiled=False)
    pos = world[:, joint_bones][..., :3, 3]  # (F, J, 3)
    finite = np.isfinite(pos).all(axis=(1, 2))
    spread = np.where(finite, np.linalg.norm(pos.max(axis=1) - pos.min(axis=1), axis=1),
                      np.inf)
    ratio = spread / extent
    f = int(np.argmax(ratio))
    if ratio[f] > st.limits.explode_factor:
        st.add("ANIMATION_POSE_EXPLODES",
               f"Expected skin {si}'s joints to stay within "
               f"{fmt(st.limits.explode_factor)}x the rest extent ({fmt(extent)}), "
               f"at {fmt(times[f])} s they spread "
               f"over {fmt(spread[f])} ({fmt(ratio[f])}x)", f"/animations/{ai}")
