"""The rig a motion pass works on: one description (skeleton, height, hips, feet, root carrier).

Every pass that needs to know "which bones are the character" asks here, so the passes agree:
the rig height (:func:`rig_height`, the one length scale of relative tolerances), the hips and
their chain up to the scene root, the feet, the skin joints and, for passes that move the
character over the ground (transition, blend), the root carrier: the topmost animated node of
the hips' chain, blended in the character frame. Lengths are scene units; rotations xyzw.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.asset import Asset
from animtool.core.clip import Clip
from animtool.core.humanoid import find_humanoid
from animtool.core.skeleton import Skeleton
from animtool.core.transform import rotation_of
from animtool.errors import PassError, UsageError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def rig_height(asset: Asset, skeletons: Iterable[Skeleton] | None = None) -> float:
    """The rig height (scene units, never 0) that relative lengths resolve against.

    The tallest of ``skeletons`` (default: every skeleton of the asset; see
    :meth:`Skeleton.rig_height`); when that is 0 (no joints, or all at one point), the height of
    the whole node tree; when that is 0 too, 1.0.
    """
    return tallest(asset.skeletons if skeletons is None else tuple(skeletons), asset.scene)


def tallest(skeletons: Iterable[Skeleton], scene: Skeleton | None = None) -> float:
    """The largest :meth:`Skeleton.rig_height` of ``skeletons``, else ``scene``'s (the node
    tree), else 1.0: the rule of :func:`rig_height` without an asset."""
    height = max((sk.rig_height() for sk in skeletons), default=0.0)
    if height <= 0 and scene is not None:
        height = scene.rig_height()
    return height if height > 0 else 1.0


def skeleton_height(asset: Asset, node: int) -> float:
    """:func:`rig_height` of the skeleton holding glTF ``node`` (else of the node tree)."""
    sk = asset.skeleton_of_node(node)
    return rig_height(asset, () if sk is None else (sk,))


def clip_skeleton(asset: Asset, clip: Clip) -> Skeleton | None:
    """The skeleton holding most of ``clip``'s animated nodes (``None`` when none)."""
    nodes = {tr.node for tr in clip.tracks if tr.path != "weights"}
    best, count = None, 0
    for sk in asset.skeletons:
        n = sum(sk.bone_of_node(node) is not None for node in nodes)
        if n > count:
            best, count = sk, n
    return best


def common_skeleton(asset: Asset, clips: Sequence[Clip], name: str) -> Skeleton:
    """The one skeleton all ``clips`` animate; PassError (prefixed ``name``) when they differ.
    The whole node tree when no clip animates a skeleton."""
    found = [(c, clip_skeleton(asset, c)) for c in clips]
    distinct: list[Skeleton] = []
    for _, sk in found:
        if sk is not None and all(sk is not d for d in distinct):
            distinct.append(sk)
    if len(distinct) > 1:
        parts = ", ".join(f"{c.name!r} animates the skeleton of {sk.names[0]!r}"
                          for c, sk in found if sk is not None)
        raise PassError(f"{name}: the clips animate different skeletons ({parts})")
    return distinct[0] if distinct else asset.scene


def animated_paths(sk: Skeleton, clips: Iterable[Clip]) -> dict[int, set[str]]:
    """Bone -> the TRS paths (``translation``, ``rotation``, ``scale``) some clip animates."""
    out: dict[int, set[str]] = {}
    for c in clips:
        for tr in c.tracks:
            if tr.path == "weights":
                continue
            b = sk.bone_of_node(tr.node)
            if b is not None:
                out.setdefault(b, set()).add(tr.path)
    return out


def similar_names(sk: Skeleton, name: str, limit: int = 5) -> list[str]:
    """Bone names containing ``name`` (case-insensitive), for "did you mean" messages."""
    return [n for n in sk.names if name.lower() in n.lower()][:limit]


def named_bone(sk: Skeleton, name: str, what: str, prefix: str) -> int:
    """The bone called ``name``; UsageError ``"<prefix>: <what>: no bone named ..."`` listing
    similar names otherwise."""
    bone = sk.get(name)
    if bone is None:
        close = similar_names(sk, name)
        raise UsageError(f"{prefix}: {what}: no bone named {name!r}"
                         + (f"; similar: {', '.join(close)}" if close else ""))
    return bone


def humanoid_feet(sk: Skeleton, hips: int | None) -> IntArray:
    """The humanoid's left and right feet ``(<= 2,)`` (those found), given its hips."""
    try:
        hum = find_humanoid(sk, {"hips": sk.names[hips]} if hips is not None else None)
    except (LookupError, KeyError):
        return np.zeros(0, dtype=np.int64)
    return np.asarray([f for f in (hum.left_foot, hum.right_foot) if f is not None],
                      dtype=np.int64)


@dataclass(frozen=True, eq=False)
class Rig:
    """One character rig: its skeleton and the bones the motion passes work with.

    Attributes:
        skeleton: the skeleton (depth-first bones).
        height: :func:`rig_height` of the skeleton, scene units (never 0).
        hips: the hips bone, or ``None`` when none was found.
        hips_rest: ``(4,)`` the hips' rest world rotation (identity without hips).
        joints: ``(J,)`` the skin joints (every bone without a skin).
        feet: ``(<= 2,)`` the humanoid's left and right feet found.
        carrier: the root carrier (the topmost animated node of the hips' chain, blended in
            the character frame), ``None`` when the root is not handled.
        parent_world: ``(4, 4)`` the carrier's parent's rest world matrix (identity without).
        animated: bone -> TRS paths animated by the clips the rig was built for.
        frame_features: motion-matching features are in the character frame (else world).
        travels: some of those clips move the hips over the ground or turn them.
    """

    skeleton: Skeleton
    height: float
    hips: int | None
    hips_rest: FloatArray
    joints: IntArray
    feet: IntArray
    carrier: int | None = None
    parent_world: FloatArray = field(default_factory=lambda: np.eye(4))
    animated: dict[int, set[str]] = field(default_factory=dict)
    frame_features: bool = False
    travels: bool = False

    @classmethod
    def of(cls, skeleton: Skeleton, hips: int | None, scene: Skeleton | None = None) -> Rig:
        """The rig of ``skeleton`` with ``hips`` (no root carrier; see
        :func:`animtool.core.locomotion.motion_rig` for one); its height falls back on the
        node tree ``scene`` (the asset's) as :func:`rig_height` does."""
        rest = rotation_of(skeleton.rest_world_matrices()[hips]) if hips is not None \
            else quat.IDENTITY.copy()
        return cls(skeleton, float(tallest((skeleton,), scene)), hips, rest,
                   skeleton.joint_bones(), humanoid_feet(skeleton, hips))

    @property
    def hips_chain(self) -> IntArray:
        """``(n,)`` bones from the scene root down to the hips, top first (hips needed)."""
        if self.hips is None:
            raise ValueError("Expected a rig with hips, got none")
        return self.skeleton.chain(self.hips)[::-1].copy()

    @property
    def top(self) -> int:
        """The topmost bone of the hips' chain (the hips themselves when they are a root)."""
        return int(self.hips_chain[0])


__all__ = [
    "Rig",
    "animated_paths",
    "clip_skeleton",
    "common_skeleton",
    "humanoid_feet",
    "named_bone",
    "rig_height",
    "similar_names",
    "skeleton_height",
    "tallest",
]
