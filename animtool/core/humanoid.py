"""Humanoid lookup: hips, spine chain, neck, head and feet of a skeleton, by name and by shape.

Names are matched on *tokens*, so one rule covers the common conventions: the namespace before
``:`` or ``|`` is dropped (``mixamorig:Hips``, ``Armature|Hips``), camelCase and separators split
words (``LeftUpLeg`` -> ``left up leg``, ``b_Hip_01`` -> ``b hip 01``), and decoration tokens
(``b``, ``bip``, ``def``, ``mixamorig``, ``joint``, digits ...) are ignored. A side is a ``l``/
``left`` or ``r``/``right`` token (``Foot.L``, ``LeftFoot``, ``leg_joint_L_5``).

The hips are, in order of preference:

1. the bone the caller names;
2. the shallowest bone whose name is just ``hips``, ``hip`` or ``pelvis`` (no side): Mixamo
   ``mixamorig:Hips``, Blender/Wizard ``Hips``, Unreal ``pelvis``, Fox ``b_Hip_01``, 3ds Max
   ``Bip01 Pelvis``;
3. the first bone (depth-first) with two or more leg-like children (``leg``, ``thigh``,
   ``upleg``, or a sided ``hip``): CesiumMan's ``Skeleton_torso_joint_1``, greenman's ``root``;
4. the first bone with two children whose subtrees reach down by a quarter of the rig height,
   one on each side (+X and -X) of it, for rigs without meaningful names.

Blender IK rigs (Wizard.glb) carry a ``Body`` joint between the root and ``Hips`` from which the
legs hang, and the foot controllers (``Foot.L``) are children of the root beside the leg chain:
:class:`Humanoid` reports the bone the legs hang from (``legs_root``) apart from the hips, and
whether each foot ends its leg chain (``foot_in_leg``) instead of assuming it.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from animtool.core.skeleton import Skeleton

HIPS_WORDS = frozenset({"hips", "hip", "pelvis"})
LEG_WORDS = frozenset({"leg", "legs", "thigh", "upleg", "upperleg", "femur"})
LEFT = frozenset({"l", "left", "lf", "lft"})
RIGHT = frozenset({"r", "right", "rt", "rgt"})
_DECORATION = frozenset({
    "b", "bn", "bip", "biped", "def", "deform", "mixamorig", "joint", "jnt", "bone", "j", "sk",
    "skel", "skeleton", "c", "cc", "base", "rig", "org", "drv",
})
_END_WORDS = frozenset({"end", "top", "nub", "tip", "null", "site"})
_FOOT_WORDS = frozenset({"foot", "feet", "ankle"})
_TOE_WORDS = frozenset({"toe", "toes", "ball"})
LEG_REACH = 0.25  # of rig height: how far down a leg-like subtree reaches (geometric fallback)
ROLES = ("hips", "neck", "head", "left_foot", "right_foot")


def name_tokens(name: str) -> list[str]:
    """Lower-case word tokens of a bone name, namespace dropped, camelCase split.

    ``'mixamorig:LeftUpLeg'`` -> ``['left', 'up', 'leg']``; ``'b_Hip_01'`` -> ``['b', 'hip',
    '01']``; ``'Foot.L'`` -> ``['foot', 'l']``.
    """
    base = re.split(r"[:|]", name)[-1]
    base = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", base)
    base = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1 \2", base)
    return re.findall(r"[a-z]+|[0-9]+", base.lower())


def _words(name: str) -> list[str]:
    """Tokens without decoration and numbers (``b_Hip_01`` -> ``['hip']``)."""
    return [t for t in name_tokens(name) if t not in _DECORATION and not t.isdigit()]


def side_of(name: str) -> str | None:
    """``'left'``, ``'right'`` or ``None`` from a name's side token."""
    tokens = set(name_tokens(name))
    if tokens & LEFT:
        return "left"
    if tokens & RIGHT:
        return "right"
    return None


def is_hips_name(name: str) -> bool:
    """True for names that are just hips/hip/pelvis (any prefix or number), without a side."""
    words = _words(name)
    return bool(words) and set(words) <= HIPS_WORDS and side_of(name) is None


def is_leg_name(name: str) -> bool:
    """True for leg-like names: ``leg``/``thigh``/``upleg`` words, or a sided ``hip``."""
    words = set(_words(name))
    if words & LEG_WORDS:
        return True
    return bool(words & HIPS_WORDS) and side_of(name) is not None


def _depths(skeleton: Skeleton) -> np.ndarray:
    depth = np.zeros(skeleton.bone_count, dtype=np.int64)
    for d, bones in enumerate(skeleton.levels):
        depth[bones] = d
    return depth


def _joint_set(skeleton: Skeleton) -> set[int]:
    return {int(b) for b in skeleton.joint_bones()}


def _hips_by_name(skeleton: Skeleton) -> int | None:
    depth = _depths(skeleton)
    found = [i for i, n in enumerate(skeleton.names) if is_hips_name(n)]
    if not found:
        return None
    joints = _joint_set(skeleton)
    # joints before plain nodes, then the shallowest, then file order
    return min(found, key=lambda i: (i not in joints, int(depth[i]), i))


def _hips_by_leg_names(skeleton: Skeleton) -> int | None:
    for i in range(skeleton.bone_count):
        kids = skeleton.children(i)
        if sum(is_leg_name(skeleton.names[k]) for k in kids) >= 2:
            return i
    return None


def _hips_by_shape(skeleton: Skeleton) -> int | None:
    height = skeleton.rig_height()
    if height <= 0:
        return None
    pos = skeleton.rest_world_matrices()[:, :3, 3]
    for i in range(skeleton.bone_count):
        sides = set()
        for k in skeleton.children(i):
            sub = skeleton.subtree(int(k))
            if pos[i, 1] - pos[sub, 1].min() >= LEG_REACH * height:
                dx = pos[sub, 0].mean() - pos[i, 0]
                if abs(dx) > 1e-6 * height:
                    sides.add(dx > 0)
        if len(sides) == 2:
            return i
    return None


def find_hips(skeleton: Skeleton, name: str | None = None) -> int | None:
    """The hips bone: ``name`` when given (KeyError if absent), else found (see module doc).

    Returns ``None`` when no rule finds one; :func:`hips_candidates` then lists likely bones.
    """
    if name is not None:
        return skeleton.find(name)
    for rule in (_hips_by_name, _hips_by_leg_names, _hips_by_shape):
        found = rule(skeleton)
        if found is not None:
            return found
    return None


_CANDIDATE_WORDS = frozenset({"hips", "hip", "pelvis", "root", "body", "torso", "spine", "cog",
                              "center", "centre", "waist"})


def hips_candidates(skeleton: Skeleton, limit: int = 8) -> list[str]:
    """Names of bones that could be the hips, most likely first, for error messages.

    Bones with hip-, pelvis-, root- or body-like names, then the shallowest joints.
    """
    depth = _depths(skeleton)
    joints = _joint_set(skeleton)
    named = [i for i, n in enumerate(skeleton.names) if set(_words(n)) & _CANDIDATE_WORDS]
    shallow = sorted(joints, key=lambda i: (int(depth[i]), i))
    out: list[int] = []
    for i in sorted(named, key=lambda i: (int(depth[i]), i)) + shallow:
        if i not in out:
            out.append(i)
    return [skeleton.names[i] for i in out[:limit]]


@dataclass(frozen=True)
class Humanoid:
    """Key bones of a humanoid (bone indices into its skeleton; ``None`` when not found).

    Attributes:
        hips: the hips (root of the upper body and, usually, of the legs).
        legs_root: the bone the legs hang from: the hips, or for Blender IK rigs the ``Body``
            joint above them.
        spine: the chain from the hips (exclusive) up to the neck (exclusive), bottom first.
        neck, head: the neck and head bones.
        left_foot, right_foot: the feet, by name when possible, else the lowest bone of each leg.
        foot_in_leg: per side, whether the foot lies in the leg chain below ``legs_root``
            (False for IK foot controllers parented beside the leg, as in Wizard.glb).
    """

    hips: int
    legs_root: int
    spine: tuple[int, ...]
    neck: int | None
    head: int | None
    left_foot: int | None
    right_foot: int | None
    foot_in_leg: Mapping[str, bool]

    def names(self, skeleton: Skeleton) -> dict[str, str | None]:
        """Role -> bone name, for reports."""
        def n(i: int | None) -> str | None:
            return None if i is None else skeleton.names[i]

        return {"hips": n(self.hips), "legs_root": n(self.legs_root), "neck": n(self.neck),
                "head": n(self.head), "left_foot": n(self.left_foot),
                "right_foot": n(self.right_foot)}


def _by_words(skeleton: Skeleton, words: frozenset[str], within: slice | None,
              side: str | None = None, exclude: frozenset[str] = frozenset()) -> int | None:
    depth = _depths(skeleton)
    idx = range(skeleton.bone_count) if within is None else range(within.start, within.stop)
    found = []
    for i in idx:
        w = set(_words(skeleton.names[i]))
        if w & words and not w & exclude and (side is None or side_of(skeleton.names[i]) == side):
            found.append(i)
    return min(found, key=lambda i: (int(depth[i]), i)) if found else None


def _in_subtree(skeleton: Skeleton, bone: int, root: int) -> bool:
    sub = skeleton.subtree(root)
    return sub.start <= bone < sub.stop


def find_humanoid(skeleton: Skeleton, overrides: Mapping[str, str] | None = None) -> Humanoid:
    """Find the key bones of a humanoid; ``overrides`` maps a role (:data:`ROLES`) to a name.

    Raises KeyError for an unknown role or bone name, LookupError when no hips are found.
    """
    overrides = dict(overrides or {})
    unknown = set(overrides) - set(ROLES)
    if unknown:
        raise KeyError(f"Unknown humanoid roles {sorted(unknown)}; expected some of {ROLES}")
    given = {role: skeleton.find(name) for role, name in overrides.items()}
    hips = given.get("hips", find_hips(skeleton))
    if hips is None:
        raise LookupError(
            f"No hips found; candidates: {', '.join(hips_candidates(skeleton)) or 'none'}"
        )
    legs_root = hips
    for b in skeleton.chain(hips):  # the hips or an ancestor with two leg-like children
        kids = skeleton.children(int(b))
        if sum(is_leg_name(skeleton.names[k]) for k in kids) >= 2:
            legs_root = int(b)
            break
    below = skeleton.subtree(hips)
    head = given.get("head", _by_words(skeleton, frozenset({"head"}), below, exclude=_END_WORDS))
    neck = given.get("neck", _by_words(skeleton, frozenset({"neck"}), below, exclude=_END_WORDS))
    if neck is None and head is not None and skeleton.parents[head] > hips:
        neck = int(skeleton.parents[head])
    spine: tuple[int, ...] = ()
    top = neck if neck is not None else head
    if top is not None and _in_subtree(skeleton, top, hips) and top != hips:
        chain = skeleton.chain(top, hips)  # top first, hips last
        spine = tuple(int(b) for b in chain[1:-1][::-1])
    feet: dict[str, int | None] = {}
    in_leg: dict[str, bool] = {}
    legs = skeleton.subtree(legs_root)
    pos = skeleton.rest_world_matrices()[:, :3, 3]
    for side in ("left", "right"):
        role = f"{side}_foot"
        foot = given.get(role)
        if foot is None:  # by name: inside the legs first, anywhere next (IK controllers)
            foot = _by_words(skeleton, _FOOT_WORDS, legs, side, exclude=_TOE_WORDS | _END_WORDS)
        if foot is None:
            foot = _by_words(skeleton, _FOOT_WORDS, None, side, exclude=_TOE_WORDS | _END_WORDS)
        if foot is None:  # by shape: the lowest bone of the leg on that side
            leg = [int(k) for k in skeleton.children(legs_root) if is_leg_name(skeleton.names[k])
                   and side_of(skeleton.names[k]) == side]
            if leg:
                sub = skeleton.subtree(leg[0])
                foot = sub.start + int(np.argmin(pos[sub, 1]))
        feet[side] = foot
        in_leg[side] = foot is not None and _in_subtree(skeleton, foot, legs_root)
    return Humanoid(hips=int(hips), legs_root=int(legs_root), spine=spine, neck=neck, head=head,
                    left_foot=feet["left"], right_foot=feet["right"], foot_in_leg=in_leg)
