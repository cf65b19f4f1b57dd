"""Move a clip from one skeleton to a matched one: node remapping, or rest-pose re-expression.

When the two rigs have the same rest (local) transforms for every matched bone, a clip moves
by renaming its tracks' target nodes (:func:`remap_clip`, lossless: keys, interpolation and
storage kept). Otherwise (:func:`reexpress_clip`) each matched target bone takes the same
**world-space rotation change from its rest pose** as its source bone::

    Q_target(t) = Q_source(t) Q_source_rest^-1 Q_target_rest        (world rotations)

(the rest being the bind pose, from the inverse bind matrices, for skin joints: the pose the
mesh is bound in), and local rotations follow from the target's own hierarchy (unmatched
target bones keep their rest local rotation). Bone lengths stay the target's: a matched
bone's local translation is its target rest translation plus the source's offset from its
rest, carried from the source parent's rest frame into the target parent's (rotation and
uniform scale) and scaled by ``travel_scale`` (the leg-length ratio, for the hips' travel).
Scales keep the source's ratio to their rest. The result is baked LINEAR (STEP when every
source track is STEP) at the source clip's key times (lossy between keys where rotations
compose non-linearly).

Shapes: frames first, then bones; quaternions xyzw; scene units and seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.bonemap import BoneMatch
from animtool.core.clip import Clip, Track
from animtool.core.skeleton import Skeleton

FloatArray = NDArray[np.float64]

SAME_ROTATION = 1e-5  # rad: rest rotations closer than this are the same
SAME_LENGTH = 1e-5  # of rig height: rest translations closer than this are the same
SAME_SCALE = 1e-5  # relative: rest scales closer than this are the same


def world_rotation_scale(world: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Rotations ``(..., 4)`` and uniform scales ``(...,)`` of world matrices ``(..., 4, 4)``
    (the scale is the cube root of the determinant; non-uniform scale is averaged)."""
    m = world[..., :3, :3]
    det = np.linalg.det(m)
    s = np.cbrt(np.abs(det))
    s_safe = np.where(s > 0, s, 1.0)
    return quat.from_matrix(m / s_safe[..., None, None]), s


@dataclass(frozen=True)
class RestFrames:
    """World rest rotations ``(B, 4)`` and uniform scales ``(B,)`` of a skeleton's bones: the
    bind pose (inverse bind matrices) for skin joints, the node rest pose for other bones."""

    rotation: FloatArray
    scale: FloatArray


def rest_frames(scene: Skeleton, skinned: Sequence[Skeleton] = ()) -> RestFrames:
    """:class:`RestFrames` of ``scene`` (a skeleton over nodes) with the binds of ``skinned``'s
    skins (matched by glTF node; the first skin naming a joint wins)."""
    world = scene.rest_world_matrices().copy()
    seen: set[int] = set()
    for sk in skinned:
        for skin in sk.skins:
            bind = np.linalg.inv(skin.inverse_bind)
            for joint, m in zip(skin.joints, bind, strict=True):
                b = scene.bone_of_node(int(sk.nodes[joint]))
                if b is not None and b not in seen:
                    world[b] = m
                    seen.add(b)
    q, s = world_rotation_scale(world)
    return RestFrames(q, s)


def rests_differ(source: Skeleton, target: Skeleton, match: BoneMatch, clip: Clip,
                 source_rest: RestFrames | None = None,
                 target_rest: RestFrames | None = None) -> list[str]:
    """Names of matched source bones whose rest differs from their target's in a way that
    matters to ``clip``: the world rest (bind) rotation, a local rest channel the clip does
    not animate, or the rest translation (bone length). Empty: the clip can move by node
    remapping alone, losslessly."""
    source_rest = source_rest or rest_frames(source)
    target_rest = target_rest or rest_frames(target)
    if not match.pairs:
        return []
    height = max(target.rig_height(), 1e-12)
    paths: dict[int, set[str]] = {}
    for tr in clip.tracks:
        b = source.bone_of_node(tr.node)
        if b is not None:
            paths.setdefault(b, set()).add(tr.path)
    s = np.array([p.source for p in match.pairs])
    t = np.array([p.target for p in match.pairs])
    rotates = np.array([("rotation" in paths.get(int(i), ())) for i in s])
    scales = np.array([("scale" in paths.get(int(i), ())) for i in s])
    bad = quat.angle(source_rest.rotation[s], target_rest.rotation[t]) > SAME_ROTATION
    bad |= np.abs(source.rest_translation[s] - target.rest_translation[t]).max(-1) > \
        SAME_LENGTH * height
    bad |= ~rotates & (quat.angle(source.rest_rotation[s], target.rest_rotation[t])
                       > SAME_ROTATION)
    bad |= ~scales & (np.abs(source.rest_scale[s] / target.rest_scale[t] - 1).max(-1)
                      > SAME_SCALE)
    return [source.names[int(i)] for i in s[bad]]


def remap_clip(clip: Clip, source: Skeleton, target: Skeleton, match: BoneMatch,
               name: str | None = None) -> Clip:
    """``clip``'s tracks on matched bones, retargeted to the target's nodes (others dropped)."""
    s2t = match.source_to_target
    tracks = []
    for tr in clip.tracks:
        b = source.bone_of_node(tr.node)
        if b is None or b not in s2t:
            continue
        tracks.append(Track(int(target.nodes[s2t[b]]), tr.path, tr.times, tr.values,
                            tr.interpolation, tr.output_format))
    return Clip(clip.name if name is None else name, tuple(tracks), clip.extras)


@dataclass(frozen=True)
class Reexpressed:
    """A re-expressed clip and the bones it drives (target indices)."""

    clip: Clip
    driven: tuple[int, ...]


def reexpress_clip(clip: Clip, source: Skeleton, target: Skeleton, match: BoneMatch,
                   travel_scale: float = 1.0, name: str | None = None,
                   source_rest: RestFrames | None = None,
                   target_rest: RestFrames | None = None) -> Reexpressed:
    """``clip`` re-expressed on ``target`` (see the module docstring); the rest rotations
    are ``source_rest`` / ``target_rest`` (:func:`rest_frames`; default the node rest)."""
    times = clip.key_times()
    if len(times) == 0:
        return Reexpressed(Clip(clip.name if name is None else name, (), clip.extras), ())
    s2t = match.source_to_target
    animated: dict[str, set[int]] = {"translation": set(), "rotation": set(), "scale": set()}
    for tr in clip.tracks:
        b = source.bone_of_node(tr.node)
        if tr.path in animated and b is not None:
            animated[tr.path].add(b)
    # the target bones to drive: matched bones whose source bone or any ancestor rotates
    rotating = np.zeros(source.bone_count, dtype=bool)
    for b in range(source.bone_count):
        p = source.parents[b]
        rotating[b] = b in animated["rotation"] or (p >= 0 and rotating[p])
    driven = sorted(s2t[b] for b in s2t if rotating[b] or b in animated["translation"]
                    or b in animated["scale"])
    t2s = {t: s for s, t in s2t.items()}
    pose = clip.sample(source, times)
    ws = source.world_matrices(pose.translation, pose.rotation, pose.scale)
    qs, _ = world_rotation_scale(ws)  # (F, Bs, 4)
    source_rest = source_rest or rest_frames(source)
    target_rest = target_rest or rest_frames(target)
    qs_rest, ss_rest = source_rest.rotation, source_rest.scale
    qt_rest, st_rest = target_rest.rotation, target_rest.scale
    f = len(times)
    bt = target.bone_count
    local_r = np.repeat(target.rest_rotation[None], f, axis=0)
    local_t = np.repeat(target.rest_translation[None], f, axis=0)
    local_s = np.repeat(target.rest_scale[None], f, axis=0)
    world_q = np.zeros((f, bt, 4))
    driven_set = set(driven)
    for i in range(bt):  # one pass over bones, vectorised over frames
        parent = int(target.parents[i])
        parent_q = world_q[:, parent] if parent >= 0 else np.array([0.0, 0.0, 0.0, 1.0])
        j = t2s.get(i)
        if i in driven_set and j is not None:
            if rotating[j]:
                change = quat.mul(qs[:, j], quat.conj(qs_rest[j]))
                world_q[:, i] = quat.normalize(quat.mul(change, qt_rest[i]))
                local_r[:, i] = quat.normalize(quat.mul(quat.conj(parent_q), world_q[:, i]))
            else:
                world_q[:, i] = quat.mul(parent_q, local_r[:, i])
            if j in animated["translation"]:
                offset = pose.translation[:, j] - source.rest_translation[j]
                ps = int(source.parents[j])
                rot_s = qs_rest[ps] if ps >= 0 else np.array([0.0, 0.0, 0.0, 1.0])
                rot_t = qt_rest[parent] if parent >= 0 else np.array([0.0, 0.0, 0.0, 1.0])
                scale = (ss_rest[ps] if ps >= 0 else 1.0) / (st_rest[parent] if parent >= 0
                                                              else 1.0)
                carry = quat.mul(quat.conj(rot_t), rot_s)
                offset = quat.rotate(carry, offset) * scale * travel_scale
                local_t[:, i] = target.rest_translation[i] + offset
            if j in animated["scale"]:
                ratio = pose.scale[:, j] / np.where(source.rest_scale[j] != 0,
                                                    source.rest_scale[j], 1.0)
                local_s[:, i] = target.rest_scale[i] * ratio
        else:
            world_q[:, i] = quat.normalize(quat.mul(parent_q, local_r[:, i]))
    step = all(tr.interpolation == "STEP" for tr in clip.tracks)
    interp = "STEP" if step else "LINEAR"
    tracks = []
    for i in driven:
        j = t2s[i]
        node = int(target.nodes[i])
        if rotating[j]:
            tracks.append(Track(node, "rotation", times, quat.make_continuous(local_r[:, i]),
                                interp))
        if j in animated["translation"]:
            tracks.append(Track(node, "translation", times, local_t[:, i], interp))
        if j in animated["scale"]:
            tracks.append(Track(node, "scale", times, local_s[:, i], interp))
    out = Clip(clip.name if name is None else name, tuple(tracks), clip.extras)
    return Reexpressed(out, tuple(driven))


def leg_length(skeleton: Skeleton, hips: int | None) -> float | None:
    """Rest height of the hips above the lowest joint below them (scene units), or ``None``."""
    if hips is None:
        return None
    pos = skeleton.rest_world_matrices()[:, :3, 3]
    below = pos[skeleton.subtree(hips), 1]
    length = float(pos[hips, 1] - below.min())
    return length if length > 0 else None
