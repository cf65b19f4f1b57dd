"""Retargeting math: play a pose of one rig on another with other names, rests and proportions.

Rest-pose compensation, per frame (vectorised over frames, one Python loop over bones):

1. Each rig has a **reference pose** (:func:`reference`): its bind pose (the inverse bind
   matrices; node rest for bones outside any skin), its node rest, or a frame of a clip, and by
   default (``tpose``) that pose with every mapped bone that has a *tip* (the next role down the
   body: upper arm -> lower arm, hips -> spine) swung by the shortest arc onto the T-pose
   direction of its role (arms out to the side, legs down, spine, neck and head up, feet and
   toes forward; swings over :data:`MAX_SWING` are left out); a bone with left and right limbs
   hanging from it (hips, chest) is also turned about its direction to square them with the
   rig's left axis. T-pose and A-pose rigs, or a rig whose rest is any other pose, then share
   one reference.
2. Each rig has **axes** (:func:`animtool.core.humanoid_map.rig_axes`: left, up, forward from
   its reference). ``A = axes_target @ axes_source.T`` takes the source's world to the
   target's, so the rigs' facing and up are aligned first.
3. A mapped target bone takes the source bone's world rotation change from its reference:
   ``Q_t(f) = A (Q_s(f) Q_s0^-1) A^T Q_t0``. A chain mapped onto a chain of another length
   (``spine``, ``neck``) spreads the rotation: the target bone at fraction ``u`` of its chain's
   rest length takes the source's change at that fraction (slerped between the source bones'
   changes at their midpoints), so equal chains map bone for bone.
4. Unmapped bones keep the target's reference local rotation (its rest), mapped or not above.
5. The hips travel: ``P_t = G_t + k A (P_s - G_s)``, ``G`` the reference hips on the ground
   (``y = 0`` along up, glTF's ground), ``k`` the ratio of leg lengths (thigh plus shin of the
   reference, both sides averaged; the rig heights' ratio when a rig has no thigh, shin and
   foot), then moved along up by one constant that keeps the ground clearance of the lowest
   leg joints both rigs have (ankles and toes, else knees, else hip joints): none comes lower
   than its height in the target's base pose plus ``k`` times how far below its base height
   the source's came (zero for a base pose that does not stand on the
   ground, as BVH rests hang at the origin). A constant leaves the path length ``k`` times the
   source's.

Local rotations follow from the world ones as ``Q_parent^-1 Q`` (uniform scales assumed, as
humanoid rigs have). Units: scene units (metres), radians; arrays frames first.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat, transform
from animtool.core.clip import Pose
from animtool.core.humanoid_map import CHAIN_ROLES, LIMBS, rig_axes
from animtool.core.skeleton import Skeleton

FloatArray = NDArray[np.float64]
RoleMap = Mapping[str, tuple[int, ...]]

MAX_SWING = np.radians(120.0)  # rad: a reference swing larger than this is not applied
MIN_TIP = 1e-3  # of rig height: a tip closer than this gives no direction
GROUND_TOLERANCE = 0.05  # of rig height: a reference whose lowest leg joint is this near y=0
REST_KINDS = ("bind", "rest", "tpose")

_UP = np.array([0.0, 1.0, 0.0])
_NEXT = {
    "hips": ("spine", "neck", "head"), "spine": ("neck", "head"), "neck": ("head",),
    "shoulder": ("upper_arm",), "upper_arm": ("lower_arm",), "lower_arm": ("hand",),
    "upper_leg": ("lower_leg",), "lower_leg": ("foot",), "foot": ("toes",),
}


def canonical_direction(role: str) -> FloatArray | None:
    """The T-pose direction of ``role`` in rig axes ``[left, up, forward]``, or None."""
    side = 1.0 if role.startswith("left_") else -1.0
    base = role.split("_", 1)[1] if role.startswith(("left_", "right_")) else role
    if base in ("hips", "spine", "neck", "head"):
        return np.array([0.0, 1.0, 0.0])
    if base in ("shoulder", "upper_arm", "lower_arm", "hand"):
        return np.array([side, 0.0, 0.0])
    if base in ("upper_leg", "lower_leg"):
        return np.array([0.0, -1.0, 0.0])
    if base in ("foot", "toes"):
        return np.array([0.0, 0.0, 1.0])
    return None


def _base(role: str) -> tuple[str, str]:
    if role.startswith(("left_", "right_")):
        side, rest = role.split("_", 1)
        return side + "_", rest
    return "", role


# ---------------------------------------------------------------------------- reference
def bind_world(sk: Skeleton) -> FloatArray:
    """``(B, 4, 4)`` the bind pose in world space.

    A joint's bind matrix is the inverse of its inverse bind matrix (its first skin), which
    lives in the skinned mesh's space; the mesh is taken to sit where the skeleton's top joint
    hangs (under the same armature node: CesiumMan's ``Z_UP``), so joints are placed by that
    parent's rest world matrix. Non-joint bones keep their node rest below their parent.
    """
    rest_local = sk.rest_local_matrices()
    rest_world = sk.rest_world_matrices()
    bind: dict[int, FloatArray] = {}
    for skin in sk.skins:
        inv = np.linalg.inv(skin.inverse_bind)
        for j, b in enumerate(skin.joints):
            bind.setdefault(int(b), inv[j])
    mesh = np.eye(4)
    if bind:
        top = min(bind)
        if sk.parents[top] >= 0:
            mesh = rest_world[int(sk.parents[top])]
    out = np.zeros((sk.bone_count, 4, 4))
    for b in range(sk.bone_count):
        p = int(sk.parents[b])
        if b in bind:
            out[b] = mesh @ bind[b]
        else:
            out[b] = rest_local[b] if p < 0 else out[p] @ rest_local[b]
    return out


def _rotation(m: FloatArray) -> FloatArray:
    """Unit quaternions of the rotation part of ``(..., 4, 4)`` (columns normalised)."""
    basis = m[..., :3, :3]
    n = np.linalg.norm(basis, axis=-2, keepdims=True)
    return quat.from_matrix(basis / np.where(n > 0, n, 1.0))


def role_tips(sk: Skeleton, roles: RoleMap, world: FloatArray) -> dict[int, int]:
    """Bone -> tip (the child joint its direction points to) for the mapped bones that have
    one: the next chain bone, the first bone of the next role, else the only child; a tip is a
    direct child at least :data:`MIN_TIP` of rig height away, so the direction moves with the
    bone alone (CMU's hips, whose children all sit on the hips joint, have none)."""
    pos = world[:, :3, 3]
    height = sk.rig_height() or 1.0
    tips: dict[int, int] = {}
    for role, bones in roles.items():
        side, base = _base(role)
        for i, b in enumerate(bones):
            options = [bones[i + 1]] if i + 1 < len(bones) else []
            options += [roles[side + n][0] for n in _NEXT.get(base, ()) if roles.get(side + n)]
            kids = sk.children(b)
            if len(kids) == 1:
                options.append(int(kids[0]))
            for tip in options:
                if int(sk.parents[tip]) == b:
                    if np.linalg.norm(pos[tip] - pos[b]) >= MIN_TIP * height:
                        tips[b] = tip
                    break
    return tips


def chain_ends(sk: Skeleton, roles: RoleMap, tips: Mapping[int, int]) -> dict[str, int]:
    """Chain role -> the joint its chain ends at: the first bone of the next role (the neck
    above the spine, the head above the neck) below the chain, else the last bone's tip."""
    out = {}
    for role in CHAIN_ROLES:
        bones = roles.get(role)
        if not bones:
            continue
        last = bones[-1]
        sub = sk.subtree(last)
        end = next((roles[n][0] for n in _NEXT[role] if roles.get(n)
                    and sub.start < roles[n][0] < sub.stop), tips.get(last))
        if end is not None:
            out[role] = end
    return out


@dataclass(frozen=True, eq=False)
class Reference:
    """The reference pose of one rig (see the module doc).

    Attributes:
        world: ``(B, 4, 4)`` reference world matrices.
        base: ``(B, 4, 4)`` the pose it was made from: where the leg joints stand, for the
            ground clearance.
        rotation: ``(B, 4)`` their world rotations (xyzw).
        local_rotation: ``(B, 4)`` the reference local rotations (what unmapped bones keep).
        axes: ``(3, 3)`` columns ``[left, up, forward]`` in world.
        tips: bone -> tip bone of the mapped bones with a direction.
        ends: chain role -> the joint the chain ends at (:func:`chain_ends`).
        leg_length: mean thigh plus shin length, scene units (``None`` without thigh, shin
            and foot on both sides).
        on_ground: whether ``base`` stands on the ground (its lowest leg joint within
            :data:`GROUND_TOLERANCE` of rig height of y = 0).
        height: the rig height, scene units.
    """

    world: FloatArray
    base: FloatArray
    rotation: FloatArray
    local_rotation: FloatArray
    axes: FloatArray
    tips: Mapping[int, int]
    ends: Mapping[str, int]
    leg_length: float | None
    on_ground: bool
    height: float


def reference(sk: Skeleton, roles: RoleMap, base: FloatArray, tpose: bool = True) -> Reference:
    """The reference of ``sk`` from ``base (B, 4, 4)`` world matrices (:func:`bind_world`, the
    rest, or a frame), swung onto the T-pose when ``tpose`` (module doc, step 1)."""
    base = np.asarray(base, dtype=np.float64)
    height = sk.rig_height() or 1.0
    hips = roles["hips"][0]
    pairs = [(roles[f"left_{r}"][0], roles[f"right_{r}"][0])
             for r in ("upper_leg",)  # arms are posed (T, A): the hip joints give the side
             if f"left_{r}" in roles and f"right_{r}" in roles]
    top = next((roles[r][-1] for r in ("head", "neck", "spine") if roles.get(r)), None)
    axes = rig_axes(sk, base[:, :3, 3], hips, pairs, top)
    parents = sk.parents
    local = np.zeros_like(base)
    for b in range(sk.bone_count):
        p = int(parents[b])
        local[b] = base[b] if p < 0 else np.linalg.inv(base[p]) @ base[b]
    tips = role_tips(sk, roles, base)
    role_of = {b: r for r, bs in roles.items() for b in bs}
    sides = _side_children(sk, roles)
    world = _swung(sk, local, tips, role_of, axes, height, sides) if tpose else base.copy()
    local = np.zeros_like(base)
    for b in range(sk.bone_count):  # the reference's locals
        p = int(parents[b])
        local[b] = world[b] if p < 0 else np.linalg.inv(world[p]) @ world[b]
    rot = _rotation(world)
    local_rot = _rotation(local)
    leg = _leg_length(roles, world)
    low = _leg_joints(sk, roles)
    lowest = float(base[low, 1, 3].min()) if low else 0.0
    on_ground = abs(lowest) <= GROUND_TOLERANCE * height
    return Reference(world=world, base=base, rotation=rot, local_rotation=local_rot,
                     axes=axes, tips=tips, ends=chain_ends(sk, roles, tips), leg_length=leg,
                     on_ground=on_ground, height=height)


def _side_children(sk: Skeleton, roles: RoleMap) -> dict[int, tuple[int, int]]:
    """Bone -> (left, right) limb roots that are its direct children (the hips' thighs, the
    chest's collar bones or upper arms): they fix the bone's turn about its direction."""
    out = {}
    for limb in (("upper_leg",), ("shoulder", "upper_arm", "hand")):
        for b in range(sk.bone_count):
            pair = []
            for side in ("left", "right"):
                root = next((roles[f"{side}_{r}"][0] for r in limb if roles.get(f"{side}_{r}")),
                            None)
                pair.append(root if root is not None and int(sk.parents[root]) == b else None)
            if pair[0] is not None and pair[1] is not None and b not in out:
                out[b] = (pair[0], pair[1])
    return out


def _swung(sk: Skeleton, local: FloatArray, tips: Mapping[int, int], role_of: Mapping[int, str],
           axes: FloatArray, height: float,
           sides: Mapping[int, tuple[int, int]] | None = None) -> FloatArray:
    """``(B, 4, 4)`` world matrices of ``local`` with the bones of ``role_of`` swung by the
    shortest arc onto their roles' T-pose directions (in ``axes``), top down; a bone with left
    and right limbs below it (``sides``) is then turned about that direction until the line
    between them lies along the rig's left axis."""
    world = np.zeros_like(local)
    for b in range(sk.bone_count):
        p = int(sk.parents[b])
        world[b] = local[b] if p < 0 else world[p] @ local[b]
        tip = tips.get(b)
        want = canonical_direction(role_of[b]) if b in role_of else None
        if tip is None or want is None:
            continue
        m = world[b].copy()
        for c in _path(sk, b, tip):
            m = m @ local[c]
        d = m[:3, 3] - world[b, :3, 3]
        target = axes @ want
        n = np.linalg.norm(d)
        if n < MIN_TIP * height or \
                np.arccos(np.clip(np.dot(d / n, target), -1.0, 1.0)) > MAX_SWING:
            continue
        swing = quat.to_matrix(quat.from_two_vectors(d / n, target))
        world[b, :3, :3] = swing @ world[b, :3, :3]
        pair = (sides or {}).get(b)
        if pair is not None:
            lr = (world[b] @ local[pair[0]])[:3, 3] - (world[b] @ local[pair[1]])[:3, 3]
            lr -= np.dot(lr, target) * target
            want_lr = axes[:, 0] - np.dot(axes[:, 0], target) * target
            if np.linalg.norm(lr) > MIN_TIP * height and np.linalg.norm(want_lr) > 1e-6:
                turn = quat.to_matrix(quat.from_two_vectors(lr, want_lr))
                world[b, :3, :3] = turn @ world[b, :3, :3]
    return world


def _path(sk: Skeleton, top: int, tip: int) -> list[int]:
    """Bones from below ``top`` down to ``tip`` (inclusive), top first."""
    return [int(c) for c in sk.chain(tip, top)[:-1][::-1]]


def _leg_joints(sk: Skeleton, roles: RoleMap) -> list[int]:
    out: list[int] = []
    for s in ("left", "right"):
        for r in ("upper_leg", "lower_leg", "foot", "toes"):
            out += list(roles.get(f"{s}_{r}", ()))
    return out


def _leg_length(roles: RoleMap, world: FloatArray) -> float | None:
    pos = world[:, :3, 3]
    lengths = []
    for s in ("left", "right"):
        bones = [roles.get(f"{s}_{r}", (None,))[0] for r in ("upper_leg", "lower_leg", "foot")]
        if any(b is None for b in bones):
            return None
        a, b, c = bones
        lengths.append(np.linalg.norm(pos[b] - pos[a]) + np.linalg.norm(pos[c] - pos[b]))
    return float(np.mean(lengths))


def leg_ratio(src: Reference, dst: Reference) -> float:
    """The travel scale: target over source leg length (rig heights without legs)."""
    if src.leg_length and dst.leg_length:
        return dst.leg_length / src.leg_length
    return dst.height / src.height


# ---------------------------------------------------------------------------- pairing
@dataclass(frozen=True)
class Pairing:
    """Which target bones follow which source bones.

    Attributes:
        single: ``(target bone, source bone)`` one to one.
        chains: ``(target bones, source bones)`` chain onto chain (bottom first).
        hips: ``(target hips, source hips)`` or None (no travel).
    """

    single: tuple[tuple[int, int], ...]
    chains: tuple[tuple[tuple[int, ...], tuple[int, ...]], ...]
    hips: tuple[int, int] | None


def pair_roles(src_roles: RoleMap, dst_roles: RoleMap) -> Pairing:
    """Pair the roles both maps have (chains of any length on ``spine`` and ``neck``)."""
    single = []
    chains = []
    for role, dst in dst_roles.items():
        src = src_roles.get(role)
        if not src or not dst:
            continue
        if role in CHAIN_ROLES and (len(src) > 1 or len(dst) > 1):
            chains.append((tuple(dst), tuple(src)))
        else:
            single.append((dst[0], src[0]))
    hips = None
    if src_roles.get("hips") and dst_roles.get("hips"):
        hips = (dst_roles["hips"][0], src_roles["hips"][0])
    return Pairing(tuple(single), tuple(chains), hips)


def _fractions(world: FloatArray, bones: Sequence[int], tips: Mapping[int, int],
               end: int | None) -> FloatArray:
    """``(n,)`` the midpoint of each chain bone as a fraction of the chain's rest length."""
    pos = world[:, :3, 3]
    lengths = []
    for i, b in enumerate(bones):
        nxt = bones[i + 1] if i + 1 < len(bones) else end if end is not None else tips.get(b)
        lengths.append(0.0 if nxt is None else float(np.linalg.norm(pos[nxt] - pos[b])))
    ln = np.asarray(lengths)
    total = ln.sum()
    if total <= 0:
        return (np.arange(len(bones)) + 0.5) / len(bones)
    edges = np.concatenate([[0.0], np.cumsum(ln)]) / total
    return 0.5 * (edges[:-1] + edges[1:])


def _spread(deltas: FloatArray, u_src: FloatArray, u_dst: FloatArray) -> FloatArray:
    """``(F, n_dst, 4)`` source chain changes ``deltas (F, n_src, 4)`` at the target
    fractions ``u_dst``: slerped between the source bones at fractions ``u_src``."""
    f = deltas.shape[0]
    out = np.zeros((f, len(u_dst), 4))
    for j, u in enumerate(u_dst):
        k = int(np.searchsorted(u_src, u, side="right")) - 1
        if k < 0:
            out[:, j] = deltas[:, 0]
        elif k >= len(u_src) - 1:
            out[:, j] = deltas[:, -1]
        else:
            w = (u - u_src[k]) / (u_src[k + 1] - u_src[k])
            a = deltas[:, k]
            b = deltas[:, k + 1]
            b = np.where((quat.dot(a, b) < 0)[:, None], -b, b)
            out[:, j] = quat.slerp(a, b, np.full(f, w))
    return out


# ---------------------------------------------------------------------------- retarget
@dataclass(frozen=True, eq=False)
class Retargeted:
    """The target's dense local pose and what the retarget chose.

    Attributes:
        pose: ``(F, B, ...)`` local TRS of the target skeleton.
        bones: target bones whose rotation the pose sets (mapped, or off their node rest).
        hips: the target hips (its translation is set), or None.
        ratio: travel scale (target over source leg length).
        lift: the constant added along up to keep the ankles' clearance, scene units.
    """

    pose: Pose
    bones: tuple[int, ...]
    hips: int | None
    ratio: float
    lift: float


def retarget_pose(src_sk: Skeleton, src_world: FloatArray, src_ref: Reference,
                  dst_sk: Skeleton, dst_ref: Reference, pairing: Pairing,
                  src_roles: RoleMap, dst_roles: RoleMap, scale_travel: bool = True) -> Retargeted:
    """Retarget the source's world pose ``src_world (F, Bs, 4, 4)`` onto ``dst_sk``.

    See the module doc. ``scale_travel=False`` keeps the hips' travel at the source's size
    (``k = 1``; the height above the ground is still scaled).
    """
    src_world = np.asarray(src_world, dtype=np.float64)
    f = src_world.shape[0]
    a_mat = dst_ref.axes @ src_ref.axes.T
    q_a = quat.from_matrix(a_mat)
    q_s = _rotation(src_world)  # (F, Bs, 4)
    delta = quat.mul(q_s, quat.conj(src_ref.rotation)[None])  # world change from reference
    delta = quat.mul(quat.mul(q_a, delta), quat.conj(q_a))  # in the target's world
    b_t = dst_sk.bone_count
    want: dict[int, FloatArray] = {}  # target bone -> (F, 4) world rotation
    for t, s in pairing.single:
        want[t] = quat.mul(delta[:, s], dst_ref.rotation[t])
    for dst_chain, src_chain in pairing.chains:
        role = next(r for r in CHAIN_ROLES if tuple(dst_roles.get(r, ())) == dst_chain)
        u_s = _fractions(src_ref.world, src_chain, src_ref.tips, src_ref.ends.get(role))
        u_t = _fractions(dst_ref.world, dst_chain, dst_ref.tips, dst_ref.ends.get(role))
        spread = _spread(delta[:, list(src_chain)], u_s, u_t)
        for j, t in enumerate(dst_chain):
            want[t] = quat.mul(spread[:, j], dst_ref.rotation[t])
    hips_t = pairing.hips[0] if pairing.hips else None
    hip_sub = dst_sk.subtree(hips_t) if hips_t is not None else slice(0, 0)
    rest_rot = dst_sk.rest_rotation
    world_rot = np.zeros((f, b_t, 4))
    local_rot = np.repeat(rest_rot[None], f, axis=0)
    rest_world = dst_sk.rest_world_matrices()
    written = []
    for b in range(b_t):
        p = int(dst_sk.parents[b])
        inside = hip_sub.start <= b < hip_sub.stop
        if b in want:
            world_rot[:, b] = want[b]
            parent = world_rot[:, p] if p >= 0 else np.broadcast_to(quat.IDENTITY, (f, 4))
            local_rot[:, b] = quat.normalize(quat.mul(quat.conj(parent), want[b]))
            written.append(b)
        elif inside:  # unmapped below the hips: the reference local rotation
            lr = dst_ref.local_rotation[b]
            local_rot[:, b] = lr
            world_rot[:, b] = quat.mul(world_rot[:, p], lr) if p >= 0 else lr
            if quat.angle(lr, rest_rot[b]) > 1e-9:
                written.append(b)
        else:  # above the hips, helpers: the node rest
            world_rot[:, b] = _rotation(rest_world[b])
    translation = np.repeat(dst_sk.rest_translation[None], f, axis=0)
    ratio = leg_ratio(src_ref, dst_ref)
    lift = 0.0
    if pairing.hips is not None:
        t, s = pairing.hips
        k = ratio if scale_travel else 1.0
        up_s = src_ref.axes[:, 1]
        up_t = dst_ref.axes[:, 1]
        g_s = src_ref.world[s, :3, 3] - np.dot(src_ref.world[s, :3, 3], up_s) * up_s
        g_t = dst_ref.world[t, :3, 3] - np.dot(dst_ref.world[t, :3, 3], up_t) * up_t
        rel = src_world[:, s, :3, 3] - g_s
        along = rel @ up_s
        flat = rel - along[:, None] * up_s
        p_t = g_t + k * flat @ a_mat.T + (ratio * along)[:, None] * up_t
        p = int(dst_sk.parents[t])
        parent_world = rest_world[p] if p >= 0 else np.eye(4)
        inv = np.linalg.inv(parent_world)
        translation[:, t] = p_t @ inv[:3, :3].T + inv[:3, 3]
        low = _lowest_common(src_roles, dst_roles)
        if low:  # keep the ground clearance of the lowest leg joints both rigs have
            s_low = [src_roles[r][0] for r in low]
            t_low = [dst_roles[r][0] for r in low]
            s_min = (src_world[:, s_low][..., :3, 3] @ up_s).min(axis=0)  # (J,)
            s_clear = s_min - src_ref.base[s_low, :3, 3] @ up_s if src_ref.on_ground else 0.0
            want_min = dst_ref.base[t_low, :3, 3] @ up_t + ratio * s_clear
            trial = Pose(translation, local_rot, np.repeat(dst_sk.rest_scale[None], f, axis=0))
            got = (positions(dst_sk, trial, t_low) @ up_t).min(axis=0)
            lift = float(np.max(want_min - got))
            translation[:, t] = (p_t + lift * up_t) @ inv[:3, :3].T + inv[:3, 3]
    pose = Pose(translation, local_rot, np.repeat(dst_sk.rest_scale[None], f, axis=0))
    return Retargeted(pose=pose, bones=tuple(written), hips=hips_t, ratio=ratio, lift=lift)


def _lowest_common(src: RoleMap, dst: RoleMap) -> list[str]:
    """The lowest leg roles both maps have: feet and toes, else shins, else thighs."""
    for group in (("foot", "toes"), ("lower_leg",), ("upper_leg",)):
        roles = [f"{s}_{r}" for s in ("left", "right") for r in group
                 if src.get(f"{s}_{r}") and dst.get(f"{s}_{r}")]
        if roles:
            return roles
    return []


# ---------------------------------------------------------------------------- measure pairs
def direction_pairs(src_roles: RoleMap, src_ref: Reference, dst_roles: RoleMap,
                    dst_ref: Reference) -> list[tuple[str, str, tuple[int, int], tuple[int, int]]]:
    """The bone directions the retarget metric compares: ``(group, role, (source bone, tip),
    (target bone, tip))`` for every role both rigs map with a tip (a chain: its first bone to
    the joint it ends at). Groups: ``limbs`` (arms, legs) and ``spine`` (hips, spine, neck,
    head)."""
    out = []
    for role in dst_roles:
        s_bones = src_roles.get(role)
        t_bones = dst_roles.get(role)
        if not s_bones or not t_bones:
            continue
        if role in CHAIN_ROLES:
            s_tip = src_ref.ends.get(role)
            t_tip = dst_ref.ends.get(role)
        else:
            s_tip = src_ref.tips.get(s_bones[0])
            t_tip = dst_ref.tips.get(t_bones[0])
        if s_tip is None or t_tip is None:
            continue
        group = "limbs" if role in LIMBS else "spine"
        out.append((group, role, (s_bones[0], s_tip), (t_bones[0], t_tip)))
    return out


def positions(sk: Skeleton, pose: Pose, bones: Sequence[int]) -> FloatArray:
    """``(F, n, 3)`` world positions of ``bones`` under a dense pose, composing only the
    chains from the roots down to them."""
    need = sorted({int(c) for b in bones for c in sk.chain(int(b))})
    mats: dict[int, FloatArray] = {}
    for b in need:  # parents come first (depth-first order)
        m = transform.trs_to_matrix(pose.translation[:, b], pose.rotation[:, b], pose.scale[:, b])
        p = int(sk.parents[b])
        mats[b] = m if p < 0 else mats[p] @ m
    return np.stack([mats[int(b)][:, :3, 3] for b in bones], axis=1)


def world_from_pose(sk: Skeleton, pose: Pose) -> FloatArray:
    """``(F, B, 4, 4)`` world matrices of a dense local pose."""
    return transform.forward_kinematics_trs(sk.parents, pose.translation, pose.rotation,
                                            pose.scale, levels=sk.levels)


def prepare(src_sk: Skeleton, src_roles: RoleMap, src_base: FloatArray, dst_sk: Skeleton,
            dst_roles: RoleMap, dst_base: FloatArray, src_tpose: bool = True,
            dst_tpose: bool = True) -> tuple[Reference, Reference, Pairing]:
    """Both rigs' references and the pairing of their roles."""
    return (reference(src_sk, src_roles, src_base, src_tpose),
            reference(dst_sk, dst_roles, dst_base, dst_tpose),
            pair_roles(src_roles, dst_roles))
