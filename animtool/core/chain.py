"""Chains of bones: a parent line from a root joint down to an effector, found by name and
structure, and its solver inputs at sampled frames (for :mod:`animtool.core.ik`).

IK reaches with an arm's or a leg's chain (the bones above the effector); look-at turns the
head chain (head, neck, upper spine) found on a humanoid. Lengths are scene units, rotations
xyzw, arrays frames first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from animtool.core import ik, quat
from animtool.core.clip import Pose
from animtool.core.humanoid import find_humanoid, name_tokens
from animtool.core.skeleton import Skeleton

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

UNIFORM_SCALE = 1e-3  # relative spread of a bone's scale components still called uniform
# (files store scales as float32 products: 1e-5 spreads are common and shear nothing visible)
STRAIGHT = math.radians(2.0)  # a middle joint bent less than this has no bend plane of its own
HEAD_CHAIN_LENGTH = 4  # head, neck and two spine joints (ozz: Head, Spine3, Spine2, Spine1)


@dataclass(frozen=True)
class Chain:
    """A parent line of bones in ``skeleton``: ``joints`` root first, then the ``effector``."""

    skeleton: Skeleton
    joints: IntArray
    effector: int

    @property
    def parent(self) -> int:
        return int(self.skeleton.parents[self.joints[0]])

    @property
    def names(self) -> list[str]:
        return [self.skeleton.names[int(b)] for b in self.joints]

    def rest_length(self) -> float:
        """The chain's reach at rest: the sum of its bones' world-space lengths."""
        world = self.skeleton.rest_world_matrices()[:, :3, 3]
        pts = world[[*self.joints.tolist(), self.effector]]
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=-1).sum())


def chain_problems(sk: Skeleton, effector: str, root: str | None, length: int,
                   what: str = "effector") -> tuple[Chain | None, list[str]]:
    """The chain ending at ``effector``: every bone from ``root`` down to the effector's
    parent, or (``root`` None) the ``length`` bones above it; or the reasons it cannot be
    built (each naming the bone, with similar names)."""
    e = sk.get(effector)
    if e is None:
        return None, [f"no bone named {effector!r}{similar_hint(sk, effector)}"]
    ancestors = [int(b) for b in sk.chain(e)[1:]]  # parent first, up to the scene root
    if not ancestors:
        return None, [f"{what} {effector!r} is a root: it has no parent bone to turn"]
    if root is not None:
        r = sk.get(root)
        if r is None:
            return None, [f"no bone named {root!r}{similar_hint(sk, root)}"]
        if r == e:
            return None, [f"root {root!r} is the {what} itself: the {what} must be below it"]
        if r not in ancestors:
            return None, [f"{what} {effector!r} is not below root {root!r}: the chain must be "
                          f"a parent line (the {what}'s ancestors are "
                          f"{', '.join(sk.names[b] for b in ancestors[:6])}"
                          f"{' ...' if len(ancestors) > 6 else ''})"]
        joints = ancestors[:ancestors.index(r) + 1]
    else:
        n = int(length)
        if n > len(ancestors):
            return None, [f"chain_length {n}: {what} {effector!r} has only {len(ancestors)} "
                          f"bone(s) above it ({', '.join(sk.names[b] for b in ancestors)})"]
        joints = ancestors[:n]
    return Chain(sk, np.asarray(joints[::-1], dtype=np.int64), int(e)), []


def similar_hint(sk: Skeleton, name: str) -> str:
    """``"; similar: a, b"``: up to five bones whose names contain ``name`` or are contained
    in it (case-insensitive), for an error message; empty when none."""
    low = name.lower()
    close = [n for n in sk.names if low in n.lower() or n.lower() in low][:5]
    return f"; similar: {', '.join(close)}" if close else ""


def scale_problem(chain: Chain, pose: Pose) -> str | None:
    """Why the chain's bones cannot be turned by IK (a non-uniform scale), or None."""
    s = pose.scale[:, chain.joints]  # (F, n, 3)
    spread = np.abs(s - s[..., :1]).max(axis=-1) / np.maximum(np.abs(s).max(axis=-1), 1e-300)
    bad = spread > UNIFORM_SCALE
    if bad.any():
        f, k = np.unravel_index(int(np.argmax(spread)), spread.shape)
        return (f"bone {chain.skeleton.names[chain.joints[k]]!r} has a non-uniform scale "
                f"{np.round(s[f, k], 6).tolist()}: IK needs uniform scales on the chain")
    return None


@dataclass(frozen=True, eq=False)
class ChainFrames:
    """A chain at sampled frames, in the chain root's parent space (see core/ik.py).

    ``parent_world`` ``(F, 4, 4)`` maps that space to world; ``rotations`` ``(F, n, 4)``;
    ``offsets`` ``(F, n, 3)``; ``root`` ``(F, 3)``; ``effector_rotation`` ``(F, 4)`` local.
    """

    parent_world: FloatArray
    parent_inverse: FloatArray
    rotations: FloatArray
    offsets: FloatArray
    root: FloatArray
    effector_rotation: FloatArray

    def to_local(self, points: FloatArray) -> FloatArray:
        return _apply(self.parent_inverse, points)

    def direction_to_local(self, d: FloatArray) -> FloatArray:
        return np.einsum("fij,fj->fi", self.parent_inverse[:, :3, :3],
                         np.broadcast_to(d, (len(self.root), 3)))

    def effector_world(self, rotations: FloatArray) -> FloatArray:
        pos = ik.forward(rotations, self.offsets, self.root)[0][:, -1]
        return _apply(self.parent_world, pos)

    def bend_axes(self) -> FloatArray | None:
        """Per frame, the middle joint's bend axis in its local frame (two-bone chains): the
        normal of its animated bend plane, or where the input is straight, the clip's mean
        axis (None when it never bends). Oriented so a positive turn bends the joint more."""
        pos, rot = ik.forward(self.rotations, self.offsets, self.root)
        w = pos[:, 1] - pos[:, 0]
        v = pos[:, 2] - pos[:, 1]
        n = np.cross(w, v)
        sin = np.linalg.norm(n, axis=-1) / np.maximum(
            np.linalg.norm(w, axis=-1) * np.linalg.norm(v, axis=-1), 1e-300)
        bent = sin > math.sin(STRAIGHT)
        if not bent.any():
            return None
        local = quat.rotate(quat.conj(rot[:, 1]), n)
        local /= np.maximum(np.linalg.norm(local, axis=-1, keepdims=True), 1e-300)
        mean = local[bent].sum(axis=0)
        if not np.linalg.norm(mean) > 0:
            return None
        mean /= np.linalg.norm(mean)
        return np.where(bent[:, None], local, mean)


def _apply(m: FloatArray, p: FloatArray) -> FloatArray:
    return np.einsum("fij,fj->fi", m[:, :3, :3], p) + m[:, :3, 3]


def chain_frames(chain: Chain, pose: Pose, world: FloatArray) -> ChainFrames:
    """The chain's solver inputs at every frame of ``pose`` (world matrices ``world``)."""
    f = pose.frame_count
    par = chain.parent
    pw = world[:, par] if par >= 0 else np.broadcast_to(np.eye(4), (f, 4, 4))
    inv = np.linalg.inv(pw)
    joints = chain.joints
    nxt = np.append(joints[1:], chain.effector)
    scale = np.cumprod(pose.scale[:, joints].mean(axis=-1), axis=1)  # uniform (checked)
    offsets = pose.translation[:, nxt] * scale[..., None]
    return ChainFrames(
        parent_world=np.ascontiguousarray(pw), parent_inverse=inv,
        rotations=quat.normalize(pose.rotation[:, joints]), offsets=offsets,
        root=pose.translation[:, joints[0]].copy(),
        effector_rotation=quat.normalize(pose.rotation[:, chain.effector]))


def keep_world_rotation(frames: ChainFrames, solved: FloatArray) -> FloatArray:
    """``(F, 4)`` effector local rotations that keep its animated world rotation after the
    chain turned from ``frames.rotations`` to ``solved``."""
    before = ik.forward(frames.rotations, frames.offsets, frames.root)[1][:, -1]
    after = ik.forward(solved, frames.offsets, frames.root)[1][:, -1]
    return quat.normalize(quat.mul(quat.conj(after), quat.mul(before,
                                                              frames.effector_rotation)))


_CHAIN_WORDS = frozenset({"head", "neck", "spine", "chest", "torso", "abdomen", "thorax",
                          "upperchest", "back"})


_END_WORDS = frozenset({"end", "top", "nub", "tip", "null", "site"})


def head_chain(skeleton: Skeleton, length: int = HEAD_CHAIN_LENGTH) -> list[int] | None:
    """The head chain, tip first: head, neck, then spine joints down to ``length`` bones.

    Uses :func:`animtool.core.humanoid.find_humanoid` (Mixamo, Blender, Fox ``b_Head_05`` /
    ``b_Neck_04`` / ``b_Spine02_03`` ...); when it finds a neck but no head, the neck's only
    child joint is the head (CesiumMan's ``Skeleton_neck_joint_2``); without hips, the
    shallowest bone named ``head`` and its ancestors up to ``length`` bones. ``None`` when no
    head is found.
    """
    joints = {int(b) for b in skeleton.joint_bones()}
    head = neck = None
    spine: tuple[int, ...] = ()
    try:
        hum = find_humanoid(skeleton)
    except LookupError:
        hum = None
    if hum is not None:
        head, neck, spine = hum.head, hum.neck, hum.spine
        if head is None and neck is not None:
            kids = [int(k) for k in skeleton.children(neck) if int(k) in joints]
            if len(kids) == 1:
                head = kids[0]
    if head is None:
        named = [i for i, n in enumerate(skeleton.names)
                 if "head" in (tok := set(name_tokens(n))) and not tok & _END_WORDS]
        if not named:
            return None
        depth = {int(b): d for d, level in enumerate(skeleton.levels) for b in level}
        head = min(named, key=lambda i: (i not in joints, depth[i], i))
        neck, spine = None, ()
    chain = [int(head)]
    if hum is not None and neck is not None and neck != head and \
            int(neck) in skeleton.chain(int(head)).tolist():
        chain.append(int(neck))
        for b in reversed(spine):
            if len(chain) >= length:
                break
            if int(b) in skeleton.chain(chain[-1]).tolist():
                chain.append(int(b))
    stop = {hum.hips, hum.legs_root} if hum is not None else set()
    while len(chain) < length:  # fill up with ancestors (joints only, never the hips)
        p = int(skeleton.parents[chain[-1]])
        if p < 0 or p in stop or p not in joints:
            break
        chain.append(p)
    return chain


def head_chain_candidates(skeleton: Skeleton, limit: int = 10) -> list[str]:
    """Bones that could be in a head chain (head-, neck-, spine-like names), for messages."""
    out = [n for n in skeleton.names if set(name_tokens(n)) & _CHAIN_WORDS]
    if not out:
        depth = {int(b): d for d, level in enumerate(skeleton.levels) for b in level}
        out = [skeleton.names[i] for i in sorted(skeleton.joint_bones().tolist(),
                                                 key=lambda i: -depth[i])]
    return out[:limit]


__all__ = [
    "HEAD_CHAIN_LENGTH",
    "Chain",
    "ChainFrames",
    "chain_frames",
    "chain_problems",
    "head_chain",
    "head_chain_candidates",
    "keep_world_rotation",
    "scale_problem",
    "similar_hint",
]
