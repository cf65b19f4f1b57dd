"""Humanoid bone map: the roles of a humanoid profile found on any rig, by name and by shape.

The profile (:data:`PROFILE`) names the roles a retarget maps: ``hips``, the ``spine`` and
``neck`` chains (any length, bottom first), ``head`` and per side (``left_`` / ``right_``)
``shoulder``, ``upper_arm``, ``lower_arm``, ``hand``, ``upper_leg``, ``lower_leg``, ``foot``,
``toes``. Fingers are optional: they are never required and never placed (they keep the
target's rest). A :class:`HumanoidMap` holds, per role, the bone indices of one rig.

:func:`map_humanoid` finds it:

1. **Hips** from :func:`animtool.core.humanoid.find_humanoid` (by name, leg-like children, or
   shape). The hips *role* is the bone the legs hang from (``legs_root``: Blender IK rigs such as
   Wizard.glb put a ``Body`` joint there, above ``Hips``); bones between it and the first spine
   bone join the spine chain.
2. **Names**, matched on the word *stem* of each bone (namespace, side, decoration and numbers
   dropped: ``mixamorig:LeftUpLeg`` -> ``upleg``, ``thigh_l`` -> ``thigh``, ``upperleg.l`` ->
   ``upperleg``, ``lfemur`` -> ``femur``), with the side from
   :func:`~animtool.core.humanoid.side_of`, in the conventions of Mixamo, Blender/Rigify/metarig,
   the Unreal mannequin, VRM, CMU (BVH and ASF), Kenney/Quaternius/KayKit and CesiumMan's
   ``leg_joint_L_1``.
3. **Topology and rest geometry** when names fail: the child subtrees of the hips that reach down
   are the legs, the one that rises is the spine; the bone where two sideways subtrees branch off
   the spine is the chest (its sideways subtrees are the arms, the rising one the neck and head);
   left and right are by side along the rig's left axis (+X for glTF characters facing +Z).
   Along a limb's main path (the child with the largest subtree), bones are assigned in order
   (``upper_leg, lower_leg, foot, toes``; ``shoulder, upper_arm, lower_arm, hand``), names
   winning where they say which segment a bone is; joint-named conventions (CMU's ``LeftHip >
   LeftKnee > LeftAnkle``, ``LeftCollar > LeftShoulder > LeftElbow > LeftWrist``) name the
   segment that starts at the joint.

Bones it does not place are classified: end sites, fingers (below a hand), head accessories
(below the head: jaw, eyes), helpers (IK targets, poles, controls, sockets, slots, twist and roll
bones, weapons), bones above the hips (root, armature), and *other*: a rig with other unplaced
joints (a tail, a fifth leg) or without hips and legs is not a humanoid auto can map
(:class:`MapError` names the bones).
"""

from __future__ import annotations

import itertools
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from animtool.core.humanoid import find_humanoid, name_tokens, side_of
from animtool.core.skeleton import Skeleton

SIDES = ("left", "right")
ARM_ROLES = ("shoulder", "upper_arm", "lower_arm", "hand")
LEG_ROLES = ("upper_leg", "lower_leg", "foot", "toes")
CHAIN_ROLES = ("spine", "neck")
PROFILE: tuple[str, ...] = (
    "hips", "spine", "neck", "head",
    *(f"{s}_{r}" for s in SIDES for r in ARM_ROLES),
    *(f"{s}_{r}" for s in SIDES for r in LEG_ROLES),
)
REQUIRED = ("hips", "left_upper_leg", "right_upper_leg")
LIMBS = tuple(r for r in PROFILE if r.startswith(("left_", "right_")))
SPINE_GROUP = ("hips", "spine", "neck", "head")

# stem -> segment (after side, decoration and numbers are dropped)
_STEMS: dict[str, str] = {}
for _role, _words in {
    "upper_leg": ("upleg", "thigh", "upperleg", "femur", "hipjoint"),
    "lower_leg": ("calf", "shin", "lowerleg", "tibia", "knee", "loleg", "crus"),
    "foot": ("foot", "ankle", "feet"),
    "toes": ("toe", "toes", "toebase", "ball", "toe0"),
    "shoulder": ("shoulder", "clavicle", "collar", "clav", "collarbone"),
    "upper_arm": ("upperarm", "uparm", "humerus", "bicep"),
    "lower_arm": ("forearm", "lowerarm", "radius", "elbow", "loarm", "ulna"),
    "hand": ("hand", "wrist", "fist", "palm"),
    "spine": ("spine", "chest", "upperchest", "torso", "back", "lowerback", "upperback", "thorax",
              "abdomen", "abdomen2", "waist", "belly", "body", "bodylow", "bodyup", "stomach"),
    "neck": ("neck", "lowerneck", "upperneck"),
    "head": ("head",),
}.items():
    for _w in _words:
        _STEMS[_w] = _role
_AMBIGUOUS = {"leg": ("upper_leg", "lower_leg"), "arm": ("upper_arm", "lower_arm"),
              "hip": ("upper_leg",)}
_FINGER_WORDS = frozenset({"thumb", "index", "middle", "ring", "pinky", "little", "finger",
                           "fingers", "fingerbase", "handindex", "mid", "pinkie", "thumbs"})
_HELPER_WORDS = frozenset({"ik", "pole", "poletarget", "target", "control", "ctrl", "socket",
                           "slot", "handslot", "twist", "roll", "weapon", "prop", "helper",
                           "attach", "attachment", "grip", "mch", "handik", "kneeik", "elbowik",
                           "heelik", "vb", "offset", "light", "camera"})
_END_WORDS = frozenset({"end", "top", "nub", "tip", "null", "site", "headtop"})
_DECORATION = frozenset({
    "b", "bn", "bip", "biped", "def", "deform", "mixamorig", "joint", "jnt", "bone", "j", "sk",
    "skel", "skeleton", "c", "cc", "base", "rig", "org", "drv", "l", "r", "left", "right", "lf",
    "rt", "lft", "rgt", "n", "x",
})
_MIN_BONE = 1e-3  # of rig height: joints closer than this give no direction
_ARM_REACH = 0.15  # of rig height: a subtree reaching this far sideways from the chest is an arm
_LEG_REACH = 0.25  # of rig height: a subtree reaching this far down from the hips is a leg


class MapError(LookupError):
    """The rig is not a humanoid :func:`map_humanoid` can map; ``str()`` is one line."""


# unify with core.bonemap.normalize_bone_name at merge
def _normalize_bone_name(name: str) -> str:
    """Lower-case words of ``name`` joined by ``_``, namespace (``mixamorig:``, ``Armature|``)
    dropped, camelCase split: ``'mixamorig:LeftUpLeg'`` -> ``'left_up_leg'``."""
    return "_".join(name_tokens(name))


def stem(name: str) -> str:
    """The role word of a bone name: tokens without side, decoration and numbers, joined.

    ``'mixamorig:LeftUpLeg'`` -> ``'upleg'``; ``'thigh_l'`` -> ``'thigh'``; ``'lfemur'`` ->
    ``'femur'`` (ASF's glued side letter); ``'Skeleton_arm_joint_L__3_'`` -> ``'arm'``.
    """
    words = [t for t in _normalize_bone_name(name).split("_") if t and not t.isdigit()
             and t not in _DECORATION]
    text = "".join(words)
    if text not in _STEMS and text not in _AMBIGUOUS and len(text) > 2 and text[0] in "lr" and \
            (text[1:] in _STEMS or text[1:] in _AMBIGUOUS):
        return text[1:]  # ASF: lhumerus, rfemur, lhipjoint
    return text


def bone_side(name: str) -> str | None:
    """``'left'``/``'right'`` from the name's side token or ASF's glued letter, else None."""
    side = side_of(name)
    if side is not None:
        return side
    words = [t for t in _normalize_bone_name(name).split("_") if t and not t.isdigit()]
    text = "".join(w for w in words if w not in _DECORATION)
    if len(text) > 2 and text[0] in "lr" and (text[1:] in _STEMS or text[1:] in _AMBIGUOUS):
        return "left" if text[0] == "l" else "right"
    return None


def _tokens(name: str) -> set[str]:
    return set(_normalize_bone_name(name).split("_"))


def is_finger_name(name: str) -> bool:
    t = _tokens(name)
    return bool(t & _FINGER_WORDS) or stem(name) in _FINGER_WORDS


def is_helper_name(name: str) -> bool:
    t = _tokens(name)
    s = stem(name)
    return bool(t & _HELPER_WORDS) or s in _HELPER_WORDS or s.endswith("ik") or \
        s.startswith("ik")


def is_end_name(name: str) -> bool:
    return bool(_tokens(name) & _END_WORDS) or stem(name).endswith("end")


@dataclass(frozen=True)
class HumanoidMap:
    """Role -> bones of one rig (indices into its skeleton), for the roles it has.

    Attributes:
        roles: role name (:data:`PROFILE`) -> bone indices: one bone, or the chain bottom first
            for ``spine`` and ``neck``.
        unplaced: rig bones given no role, by class: ``end``, ``finger``, ``head``, ``helper``,
            ``link`` (between two placed bones: CMU's ``LHipJoint``), ``above`` (above the
            hips), ``other``.
    """

    roles: Mapping[str, tuple[int, ...]]
    unplaced: Mapping[str, tuple[int, ...]]

    def bone(self, role: str) -> int | None:
        bones = self.roles.get(role)
        return bones[-1] if bones else None

    def names(self, skeleton: Skeleton) -> dict[str, list[str]]:
        return {r: [skeleton.names[b] for b in bs] for r, bs in self.roles.items()}

    def missing(self) -> list[str]:
        return [r for r in PROFILE if r not in self.roles]


def _depths(sk: Skeleton) -> np.ndarray:
    depth = np.zeros(sk.bone_count, dtype=np.int64)
    for d, bones in enumerate(sk.levels):
        depth[bones] = d
    return depth


def _main_path(sk: Skeleton, start: int, stop: set[int] | None = None) -> list[int]:
    """``start`` and down through the child with the largest subtree (names of a finger,
    helper or end bone lose), stopping at a bone whose children branch two ways or more
    beyond ends and helpers (a hand), or at ``stop``."""
    path = [start]
    while True:
        kids = [int(k) for k in sk.children(path[-1])
                if not is_helper_name(sk.names[k]) and not is_end_name(sk.names[k])]
        if stop and path[-1] in stop:
            break
        if not kids:
            break
        if len(kids) >= 2 and all(not is_finger_name(sk.names[k]) for k in kids) and \
                len(path) > 1:
            break
        body = [k for k in kids if not is_finger_name(sk.names[k])]
        if len(kids) >= 2 and not body:
            break  # a hand: only fingers below
        pick = body or kids
        nxt = max(pick, key=lambda k: (sk.subtree(k).stop - k, -k))
        if is_finger_name(sk.names[nxt]):
            break
        path.append(nxt)
    return path


def _candidates(sk: Skeleton, b: int, roles: tuple[str, ...]) -> frozenset[str] | None:
    """The segments ``roles`` a bone's name allows: ``None`` when the name says nothing,
    empty when it names something else (a finger, a spine bone)."""
    name = sk.names[b]
    s = stem(name)
    if s in _AMBIGUOUS:
        return frozenset(r for r in _AMBIGUOUS[s] if r in roles)
    if s == "shoulder":  # the joint below a collar bone is the upper arm's
        return frozenset(r for r in ("shoulder", "upper_arm") if r in roles)
    seg = _STEMS.get(s)
    if seg is not None:
        return frozenset({seg}) & frozenset(roles)
    if is_finger_name(name) or is_helper_name(name) or is_end_name(name):
        return frozenset()
    return None


def _limb_roles(sk: Skeleton, path: list[int], roles: tuple[str, ...]) -> dict[str, int]:
    """Assign the limb segments ``roles`` (top first) to bones of ``path`` (top first).

    Every order-keeping assignment is scored: a bone whose name allows only that segment
    scores 3, one of two segments 2, a bone without a telling name 1, a name of another part
    forbids it (``leg``/``arm`` name a limb, any of its segments scores 0.5); a named bone
    left out costs 1 (a link such as CMU's ``LHipJoint``), segments on
    consecutive bones add 0.5. Ties go to assignments that end the path with the last segment
    and sit lower on the path (extra bones are links at the top).
    """
    usable = list(path)
    if all(_candidates(sk, b, roles) is None for b in usable):
        while len(usable) > len(roles) and not len(sk.children(usable[-1])):
            usable.pop()  # an unnamed end site closes the chain
    cands = [_candidates(sk, b, roles) for b in usable]
    weak = [stem(sk.names[b]) in ("leg", "arm") for b in usable]
    n = len(usable)
    best: tuple[float, ...] | None = None
    best_pick: dict[str, int] = {}
    for k in range(min(n, len(roles)), 0, -1):
        for subset in itertools.combinations(range(len(roles)), k):
            for where in itertools.combinations(range(n), k):
                score = 0.0
                ok = True
                for r, i in zip(subset, where, strict=True):
                    c = cands[i]
                    if c is None:
                        score += 1.0
                    elif weak[i] and roles[r] not in c:
                        score += 0.5  # "leg", "arm": a limb word, not a segment
                    elif roles[r] in c:
                        score += 3.0 if len(c) == 1 else 2.0
                    else:
                        ok = False
                        break
                if not ok:
                    continue
                score -= sum(1.0 for i in range(n) if i not in where and cands[i] and not weak[i])
                score += 0.5 * sum(1 for j in range(k - 1) if where[j + 1] == where[j] + 1
                                   and subset[j + 1] == subset[j] + 1)
                ends = float(subset[-1] == len(roles) - 1 and where[-1] == n - 1)
                key = (score, ends, float(k), float(sum(where)))
                if best is None or key > best:
                    best = key
                    best_pick = {roles[r]: usable[i] for r, i in zip(subset, where, strict=True)}
    return best_pick


def _named_as(sk: Skeleton, b: int, role: str) -> bool:
    return _STEMS.get(stem(sk.names[b])) == role


def rig_axes(sk: Skeleton, world: np.ndarray, hips: int, left_points: Sequence[tuple[int, int]],
             top: int | None) -> np.ndarray:
    """``(3, 3)`` the rig frame as columns ``[left, up, forward]`` (right-handed) from rest
    world positions ``world (B, 3)``: up is glTF +Y unless the hips-to-``top`` direction is
    more than 45 degrees off it (a rig lying down), left is the mean of ``(left, right)``
    bone pairs' differences made square to up."""
    up = np.array([0.0, 1.0, 0.0])
    if top is not None:
        d = world[top] - world[hips]
        n = np.linalg.norm(d)
        if n > 0 and np.dot(d / n, up) < np.cos(np.pi / 4):
            up = d / n
    left = np.zeros(3)
    for a, b in left_points:
        left += world[a] - world[b]
    left -= np.dot(left, up) * up
    n = np.linalg.norm(left)
    if n < 1e-12:
        left = np.array([1.0, 0.0, 0.0]) - up[0] * up
        left /= np.linalg.norm(left)
    else:
        left /= n
    forward = np.cross(left, up)
    return np.stack([left, up, forward], axis=1)


def map_humanoid(sk: Skeleton, world: np.ndarray | None = None) -> HumanoidMap:
    """The humanoid roles of ``sk`` (see the module doc); ``world (B, 3)`` the rest positions
    used for shape (default: the node rest pose). Raises :class:`MapError` (one line naming
    the bones it could not place, or the roles it could not find) when ``sk`` is not a
    humanoid it can map."""
    pos = sk.rest_world_matrices()[:, :3, 3] if world is None else np.asarray(world)
    height = sk.rig_height() or 1.0
    try:
        h = find_humanoid(sk)
    except LookupError:
        h = None
    if h is None:
        raise MapError("no hips found (no bone named hips/pelvis, none with two legs below)")
    hips = h.legs_root
    roles: dict[str, tuple[int, ...]] = {"hips": (hips,)}
    kids = [int(k) for k in sk.children(hips)
            if not is_helper_name(sk.names[k]) and not is_end_name(sk.names[k])]
    # rig axes first from named sides, else +X
    lateral = np.array([1.0, 0.0, 0.0])

    def reach_down(k: int) -> float:
        sub = sk.subtree(k)
        return float(pos[hips, 1] - pos[sub, 1].min())

    def side_by_shape(k: int) -> str | None:
        sub = sk.subtree(k)
        dx = float(np.dot(pos[sub].mean(axis=0) - pos[hips], lateral))
        if abs(dx) < 1e-3 * height:
            return None
        return "left" if dx > 0 else "right"

    legs: dict[str, int] = {}
    up_kids: list[int] = []
    for k in kids:
        name = sk.names[k]
        s = _STEMS.get(stem(name))
        named_leg = s in LEG_ROLES or (stem(name) in ("leg", "hip") and bone_side(name))
        if named_leg or (s is None and reach_down(k) >= _LEG_REACH * height
                         and side_by_shape(k) is not None and stem(name) not in _STEMS):
            side = bone_side(name) or side_by_shape(k)
            if side is not None and side not in legs:
                legs[side] = k
                continue
        up_kids.append(k)
    for side, k in legs.items():
        path = _main_path(sk, k)
        seg = _limb_roles(sk, path, LEG_ROLES)
        for r, b in seg.items():
            roles[f"{side}_{r}"] = (b,)
    # spine: from the hips up, through the rising child
    if up_kids:
        spine_root = max(up_kids, key=lambda k: (sk.subtree(k).stop - k, -k))
        path = [spine_root]
        chest = None
        while True:
            b = path[-1]
            ch = [int(k) for k in sk.children(b)
                  if not is_helper_name(sk.names[k]) and not is_end_name(sk.names[k])]
            sideways = [k for k in ch if _is_arm_root(sk, k, b, pos, lateral, height)]
            if len(sideways) >= 2 or (sideways and len(ch) >= 2):
                chest = b
            rest = [k for k in ch if k not in sideways]
            if not rest:
                break
            nxt = max(rest, key=lambda k: (sk.subtree(k).stop - k, -k))
            if chest is not None and chest == b:
                path.append(nxt)
                break
            path.append(nxt)
        # split the rising path: spine up to the chest, then neck chain, then head
        names = [stem(sk.names[b]) for b in path]
        head_i = next((i for i, n in enumerate(names) if _STEMS.get(n) == "head"), None)
        chest_i = path.index(chest) if chest is not None else None
        if head_i is None and chest_i is not None and chest_i + 1 < len(path):
            # continue past the chest: the rising bones after it end at the head
            tail = _main_path(sk, path[chest_i + 1])
            path = path[:chest_i + 1] + tail
            names = [stem(sk.names[b]) for b in path]
            head_i = next((i for i, n in enumerate(names) if _STEMS.get(n) == "head"), None)
            if head_i is None:
                real = [i for i in range(chest_i + 1, len(path))
                        if not is_end_name(sk.names[path[i]])]
                if len(real) >= 2 and not len(sk.children(path[real[-1]])) and \
                        stem(sk.names[path[real[-1]]]) not in _STEMS:
                    real.pop()  # an unnamed end site above the head
                head_i = real[-1] if real else None
        elif head_i is not None and chest_i is not None and head_i <= chest_i:
            head_i = None
        if chest_i is None:
            chest_i = next((i for i, n in enumerate(names) if _STEMS.get(n) == "neck"),
                           head_i if head_i is not None else len(path)) - 1
        spine = path[:chest_i + 1]
        if spine:
            roles["spine"] = tuple(spine)
        if head_i is not None:
            roles["head"] = (path[head_i],)
            neck = path[chest_i + 1:head_i]
            if neck:
                roles["neck"] = tuple(neck)
        # arms off the chest (or any spine bone) by name first, then by shape
        arm_parents = [chest] if chest is not None else list(spine)
        for b in arm_parents:
            for k in sk.children(b):
                k = int(k)
                if k in path or not _is_arm_root(sk, k, b, pos, lateral, height):
                    continue
                side = bone_side(sk.names[k]) or side_by_shape(k)
                if side is None or f"{side}_upper_arm" in roles or f"{side}_hand" in roles:
                    continue
                arm = _main_path(sk, k)
                seg = _limb_roles(sk, arm, ARM_ROLES)
                for r, bb in seg.items():
                    roles[f"{side}_{r}"] = (bb,)
    # greenman-like rigs: a hand on a lower spine bone; arms named on any spine bone
    for b in roles.get("spine", ()):
        for k in sk.children(b):
            k = int(k)
            side = bone_side(sk.names[k])
            seg = _STEMS.get(stem(sk.names[k]))
            if side and seg in ARM_ROLES and not any(f"{side}_{r}" in roles for r in ARM_ROLES):
                arm = _main_path(sk, k)
                for r, bb in _limb_roles(sk, arm, ARM_ROLES).items():
                    roles[f"{side}_{r}"] = (bb,)
    return _finish(sk, roles, pos, height)


def _is_arm_root(sk: Skeleton, k: int, parent: int, pos: np.ndarray, lateral: np.ndarray,
                 height: float) -> bool:
    name = sk.names[k]
    seg = _STEMS.get(stem(name))
    if seg in ARM_ROLES or (stem(name) == "arm" and bone_side(name)):
        return True
    if seg is not None or is_finger_name(name):
        return False
    sub = sk.subtree(k)
    lat = (pos[sub] - pos[parent]) @ lateral  # an arm lies on one side and reaches out
    tol = 0.02 * height
    return bool((lat.max() >= _ARM_REACH * height and lat.min() > -tol) or
                (lat.min() <= -_ARM_REACH * height and lat.max() < tol))


def _finish(sk: Skeleton, roles: dict[str, tuple[int, ...]], pos: np.ndarray,
            height: float) -> HumanoidMap:
    missing = [r for r in REQUIRED if r not in roles]
    hips = roles["hips"][0]
    placed = {b for bs in roles.values() for b in bs}
    joints = {int(b) for b in sk.joint_bones()}
    hands = [roles[f"{s}_hand"][0] for s in SIDES if f"{s}_hand" in roles]
    head = roles.get("head", (None,))[0]
    above = {int(b) for b in sk.chain(hips)[1:]}
    unplaced: dict[str, list[int]] = {k: [] for k in ("end", "finger", "head", "link", "helper",
                                                     "above", "other")}
    hip_sub = sk.subtree(hips)
    for b in range(sk.bone_count):
        if b in placed:
            continue
        name = sk.names[b]
        anc = {int(a) for a in sk.chain(b)[1:]}
        if b in above or (not (hip_sub.start <= b < hip_sub.stop) and b not in joints):
            unplaced["above"].append(b)
        elif is_end_name(name) or (not len(sk.children(b)) and b not in joints):
            unplaced["end"].append(b)
        elif any(hd in anc for hd in hands) or is_finger_name(name):
            unplaced["finger"].append(b)
        elif head is not None and head in anc:
            unplaced["head"].append(b)
        elif anc & placed and any(d in placed for d in range(b + 1, sk.subtree(b).stop)):
            unplaced["link"].append(b)
        elif is_helper_name(name) or not (hip_sub.start <= b < hip_sub.stop):
            unplaced["helper"].append(b)
        else:
            unplaced["other"].append(b)
    top = next((roles[r][-1] for r in ("head", "neck", "spine") if r in roles), None)
    problems = []
    if missing:
        problems.append(f"no {', '.join(missing)} found")
    if top is None:
        problems.append("no spine or head found above the hips")
    else:
        start = roles["spine"][0] if "spine" in roles and roles["spine"][0] != top else hips
        d = pos[top] - pos[start]
        if np.linalg.norm(d) < 0.05 * height or d[1] < 0.7 * np.linalg.norm(d):
            problems.append(f"the spine ({sk.names[top]!r} from {sk.names[start]!r}) is not "
                            f"upright")
    if unplaced["other"]:
        names = [sk.names[b] for b in unplaced["other"]]
        listed = ", ".join(names[:12]) + (f" ... ({len(names)} bones)" if len(names) > 12 else "")
        problems.append(f"could not place {listed}")
    if problems:
        raise MapError("; ".join(problems))
    return HumanoidMap(roles=dict(roles), unplaced={k: tuple(v) for k, v in unplaced.items()})


# ---------------------------------------------------------------------------- TOML form
def map_to_toml(pairs: Mapping[str, tuple[Sequence[str], Sequence[str]]]) -> str:
    """The map as TOML: a ``[map]`` table, role = ``{ source = [...], target = [...] }``.

    ``pairs`` maps a role to (source bone names, target bone names); empty lists are written
    (an unmapped role), so the file lists every profile role to fill in by hand.
    """
    def arr(names: Sequence[str]) -> str:
        return "[" + ", ".join(_toml_str(n) for n in names) + "]"

    lines = ["# animtool retarget bone map: role = { source = [bones], target = [bones] }",
             "# spine and neck are chains (bottom first, any length on either side); a role",
             "# with an empty list on either side is not retargeted (the target keeps its rest)",
             "[map]"]
    for role in [*PROFILE, *sorted(set(pairs) - set(PROFILE))]:
        src, dst = pairs.get(role, ((), ()))
        lines.append(f"{role} = {{ source = {arr(src)}, target = {arr(dst)} }}")
    return "\n".join(lines) + "\n"


def _toml_str(s: str) -> str:
    out = s.replace("\\", "\\\\").replace('"', '\\"')
    return f'"{out}"'


def parse_map(table: Mapping[str, object]) -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    """A bone map from its TOML table (``[map]`` or the table itself): role -> (source names,
    target names). A role's value is ``{ source = [...], target = [...] }`` (a string for one
    bone); a role not in :data:`PROFILE` names any one-to-one bone pair. Raises ValueError
    naming the role and what was expected."""
    if "map" in table and isinstance(table["map"], Mapping):
        table = table["map"]  # type: ignore[assignment]
    out: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {}
    for role, value in table.items():
        if not isinstance(value, Mapping) or set(value) - {"source", "target"} or \
                not {"source", "target"} <= set(value):
            raise ValueError(f"map.{role}: expected {{ source = [bones], target = [bones] }}, "
                             f"got {value!r}")
        sides = []
        for key in ("source", "target"):
            v = value[key]
            if isinstance(v, str):
                v = [v]
            if not isinstance(v, list | tuple) or not all(isinstance(n, str) and n for n in v):
                raise ValueError(f"map.{role}.{key}: expected an array of bone names, got {v!r}")
            sides.append(tuple(v))
        if role not in CHAIN_ROLES and (len(sides[0]) > 1 or len(sides[1]) > 1):
            raise ValueError(f"map.{role}: only spine and neck are chains; expected one bone "
                             f"per side, got {len(sides[0])} and {len(sides[1])}")
        if not re.fullmatch(r"[A-Za-z0-9_]+", role):
            raise ValueError(f"map: expected role names of letters, digits and _, got {role!r}")
        out[role] = (sides[0], sides[1])
    return out


def map_from_toml(text: str) -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    """A bone map from the text of a map file (what :func:`map_to_toml` writes). Raises
    ValueError with the TOML error or the table's (the command's ``--map FILE`` reads the
    file and gives its text here)."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"not a TOML map file: {exc}") from None
    return parse_map(table)
