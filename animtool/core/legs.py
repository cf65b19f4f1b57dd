"""Legs found by name and structure: the two-bone chains that hold planted feet.

A foot that ends its leg (``Hips > UpLeg > Leg > Foot``) is the effector of the chain of its
grandparent and parent. Legs are found by name (:func:`find_legs`) and by structure
(:func:`structural_legs`: the branches ending at the lowest joints of the rig over the motion,
so a quadruped's four legs, rigs whose names mean nothing and BVH rigs are found too).
A foot controller beside the leg (Blender IK rigs such as Wizard.glb
export ``Foot.L`` as a child of the root) is paired with the leg on its side; the chain's
effector is then the point of the shin that sits on the controller at rest.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core.chain import Chain, ChainFrames
from animtool.core.humanoid import find_humanoid, is_leg_name, side_of
from animtool.core.rig import similar_names
from animtool.core.skeleton import Skeleton

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Leg:
    """A leg two-bone IK can hold: its foot (held in world space) and its chain (thigh,
    shin); ``tip`` ``(3,)``: on controller rigs, the effector point in the shin's frame."""

    foot: int  # the foot bone (held in world space)
    chain: Chain  # thigh, shin; effector: the foot, or the shin's tip (controller rigs)
    tip: FloatArray | None  # controller rigs: the effector point in the shin's frame
    side: str | None

    @property
    def controller(self) -> bool:
        return self.tip is not None

    def describe(self, sk: Skeleton) -> dict[str, Any]:
        return {"foot": sk.names[self.foot], "leg": self.chain.names,
                "controller": self.controller}


def nearby_bones(sk: Skeleton, name: str, above: int | None) -> str:
    """The bones a mistyped ``name`` may have meant, for an error message: the children of
    ``above`` (the bone it should hang from) and bones of similar names; with neither, the
    bones below the one the legs hang from."""
    def listed(names: list[str]) -> str:
        return ", ".join(names[:8]) + (" ..." if len(names) > 8 else "") if names else "none"

    parts = []
    if above is not None:
        kids = [sk.names[int(k)] for k in sk.children(above)]
        parts.append(f"children of {sk.names[above]!r}: {listed(kids)}")
    low = name.lower()
    close = [n for n in sk.names if low in n.lower() or n.lower() in low]
    close += [n for n in difflib.get_close_matches(name, sk.names, n=5, cutoff=0.6)
              if n not in close]
    if close:
        parts.append(f"similar: {', '.join(close[:5])}")
    if not parts:
        try:
            root: int | None = find_humanoid(sk).legs_root
        except LookupError:
            root = None
        if root is not None:
            parts.append(f"bones below {sk.names[root]!r}: "
                         f"{listed([sk.names[int(k)] for k in sk.children(root)])}")
        else:
            parts.append(f"bones: {listed(list(sk.names))}")
    return "; " + "; ".join(parts)


def named_leg(sk: Skeleton, leg: tuple[str, str, str]) -> Leg | str:
    """The leg ``(thigh, shin, foot)`` as named, or why it is not one (naming the bone)."""
    where = f"leg {','.join(leg)!r}"
    bones: list[int] = []
    for n in leg:
        b = sk.get(n)
        if b is None:
            near = nearby_bones(sk, n, bones[-1] if bones else None)
            return f"{where}: no bone named {n!r}{near}"
        bones.append(b)
    thigh, shin, foot = bones
    if int(sk.parents[shin]) != thigh:
        kids = [sk.names[int(k)] for k in sk.children(thigh)]
        return (f"{where}: {leg[1]!r} is not a child of {leg[0]!r} (a leg is a parent line "
                f"thigh -> shin -> foot; children of {leg[0]!r}: "
                f"{', '.join(kids[:8]) or 'none'})")
    if int(sk.parents[foot]) == shin:
        return Leg(foot, Chain(sk, np.asarray([thigh, shin], dtype=np.int64), foot), None,
                    side_of(leg[2]))
    below_shin = sk.subtree(shin)
    if below_shin.start <= foot < below_shin.stop or foot in sk.chain(thigh):
        kids = [sk.names[int(k)] for k in sk.children(shin)]
        return (f"{where}: {leg[2]!r} is not a child of {leg[1]!r} nor a foot controller "
                f"beside the leg (children of {leg[1]!r}: {', '.join(kids[:8]) or 'none'})")
    # a foot controller beside the leg (Wizard's Foot.L): the shin's tip sits on it at rest
    rest = sk.rest_world_matrices()
    tip = (np.linalg.inv(rest[shin]) @ np.append(rest[foot, :3, 3], 1.0))[:3]
    chain = Chain(sk, np.asarray([thigh, shin], dtype=np.int64), shin)
    return Leg(foot, chain, tip, side_of(leg[2]))


def find_legs(sk: Skeleton, names: tuple[str, ...],
              named: tuple[tuple[str, str, str], ...] = (), world: FloatArray | None = None,
              height: float = 0.0) -> tuple[list[Leg], list[str]]:
    """The legs named (``(thigh, shin, foot)`` each), else those of the feet named, else of
    the humanoid's feet and, with poses ``world`` ``(F, B, 4, 4)`` and the rig ``height``,
    the legs found by structure (:func:`structural_legs`) on other branches; and the reasons
    some could not be found (each naming its bone)."""
    if named or names or world is None:
        return _find_legs(sk, names, named)
    legs, _ = _find_legs(sk, names, named)
    found = structural_legs(sk, world, height)
    legs = merge_legs(legs, found, sk)
    if legs:
        return legs, []
    return [], ["no feet found (no humanoid hips and feet by name or shape, no leg ending at "
                "the lowest joints of the rig); name them with --feet, or the legs with --leg "
                "THIGH,SHIN,FOOT"]


def _find_legs(sk: Skeleton, names: tuple[str, ...],
               named: tuple[tuple[str, str, str], ...] = ()) -> tuple[list[Leg], list[str]]:
    if named:
        found = [named_leg(sk, leg) for leg in named]
        return [g for g in found if isinstance(g, Leg)], [g for g in found if isinstance(g, str)]
    problems: list[str] = []
    feet: list[int] = []
    legs_root: int | None = None
    if names:
        for n in names:
            b = sk.get(n)
            if b is None:
                close = similar_names(sk, n)
                problems.append(f"no bone named {n!r}"
                                + (f"; similar: {', '.join(close)}" if close else ""))
            else:
                feet.append(b)
        if problems:
            return [], problems
    try:
        h = find_humanoid(sk)
    except LookupError:
        h = None
    if h is not None:
        legs_root = h.legs_root
        if not names:
            feet = [f for f in (h.left_foot, h.right_foot) if f is not None]
    if not feet:
        return [], ["no feet found (no humanoid hips and feet by name or shape); name them "
                    "with --feet, or the legs with --leg THIGH,SHIN,FOOT"]
    legs = []
    for f in feet:
        leg = leg_of(sk, f, legs_root)
        if isinstance(leg, str):
            problems.append(leg)
        else:
            legs.append(leg)
    return legs, problems


def leg_of(sk: Skeleton, foot: int, legs_root: int | None) -> Leg | str:
    """The leg of ``foot``: its grandparent and parent when it ends a leg, else (a foot
    controller beside the leg) the leg-named child of ``legs_root`` on its side, down to the
    deepest bone; or why there is none."""
    name = sk.names[foot]
    side = side_of(name)
    anc = [int(b) for b in sk.chain(foot)[1:]]
    in_leg = legs_root is not None and legs_root in anc and anc.index(legs_root) >= 2
    if legs_root is None and len(anc) >= 2:
        in_leg = True
    if in_leg:
        chain = Chain(sk, np.asarray([anc[1], anc[0]], dtype=np.int64), foot)
        return Leg(foot, chain, None, side)
    # a controller beside the leg: the leg-named child of the legs' root on the same side
    if legs_root is None:
        return f"foot {name!r}: no leg found for it (it has fewer than two bones above it)"
    kids = [int(k) for k in sk.children(legs_root) if is_leg_name(sk.names[k])
            and side_of(sk.names[k]) == side]
    if not kids:
        return (f"foot {name!r} is not at the end of a leg and no {side or 'unsided'} leg "
                f"hangs from {sk.names[legs_root]!r}")
    path = [kids[0]]
    while len(sk.children(path[-1])):
        path.append(int(sk.children(path[-1])[0]))
    if len(path) < 2:
        return f"foot {name!r}: the leg {sk.names[kids[0]]!r} has one bone, two are needed"
    thigh, shin = path[-2], path[-1]
    rest = sk.rest_world_matrices()
    tip = (np.linalg.inv(rest[shin]) @ np.append(rest[foot, :3, 3], 1.0))[:3]
    chain = Chain(sk, np.asarray([thigh, shin], dtype=np.int64), shin)
    return Leg(foot, chain, tip, side)


LOW_JOINT = 0.16  # of rig height: joints this close to the lowest joint's ground are "low"
MIN_BONE = 0.08  # of rig height: a leg's thigh and shin are each at least this long
MIN_DROP = 0.12  # of rig height: a leg's top sits at least this far above its foot
NEAR_CONTROLLER = 0.12  # of rig height: a controller's shin tip is at most this far from it


def lowest_heights(world: FloatArray) -> FloatArray:
    """``(B,)`` each joint's lowest height (+Y) over poses ``(F, B, 4, 4)``."""
    return np.asarray(world)[:, :, 1, 3].min(axis=0)


def toe_of(sk: Skeleton, foot: int, low: FloatArray) -> int | None:
    """The foot's toe: the lowest of its children (``low`` ``(B,)`` lowest heights; the ball
    of the foot, about which it rolls at toe-off, not the toe's tip), ``None`` for a foot
    without children."""
    kids = [int(k) for k in sk.children(foot)]
    return min(kids, key=lambda k: low[k]) if kids else None


def structural_legs(sk: Skeleton, world: FloatArray, height: float) -> list[Leg]:
    """Legs found by structure over poses ``world`` ``(F, B, 4, 4)`` (the rest pose and the
    clips' frames): every branch ending at a joint within :data:`LOW_JOINT` of the lowest
    joint; its foot is the topmost low joint of the branch whose parent is not low, the chain
    its grandparent and parent (each at least :data:`MIN_BONE` long, the top at least
    :data:`MIN_DROP` above the foot). A low joint hanging from a bone above the hips (a foot
    controller under the root) is paired with the bone whose tip sits nearest to it at rest,
    the chain then ending at that point of the shin (as for Blender IK rigs)."""
    n = sk.bone_count
    parents = np.asarray(sk.parents)
    low_h = lowest_heights(world)
    leaves = [b for b in range(n) if not len(sk.children(b)) and len(sk.chain(b)) >= 3]
    if not leaves:
        return []
    ground = min(low_h[b] for b in leaves)
    rest = sk.rest_world_matrices()
    pos = rest[:, :3, 3]
    span = world[:, :, :3, 3]
    feet: list[int] = []
    controllers: list[int] = []
    for b in leaves:
        if low_h[b] - ground >= LOW_JOINT * height:
            continue
        line = [int(x) for x in sk.chain(b)]  # b first, up to the root
        # the foot: of the leaf and the two joints above it, the lowest whose leg hangs from
        # a branching bone (hips, chest); else the lowest whose two bones above are a leg at
        # least half as long as the longest one (a toe's chain has the short foot bone in
        # it; an elbow's the shoulder blade)
        fits = [(_shortest(span, f, parents), f) for f in line[:3]
                if len(sk.chain(f)) >= 3 and low_h[f] - ground < 2 * LOW_JOINT * height
                and _is_leg(span, int(parents[int(parents[f])]), int(parents[f]), f, height)]
        branch = [f for _, f in fits if _branches(sk, int(parents[int(parents[f])]))]
        best = max((f[0] for f in fits), default=0.0)
        foot = branch[0] if branch else next((f for length, f in fits
                                              if length >= 0.5 * best), None)
        if foot is None:
            controllers.append(b)
        elif foot not in feet:
            feet.append(foot)
    legs: list[Leg] = []
    for f in sorted(feet):
        p = int(parents[f])
        legs.append(Leg(f, Chain(sk, np.asarray([int(parents[p]), p], dtype=np.int64), f),
                        None, side_of(sk.names[f])))
    taken = {int(j) for leg in legs for j in leg.chain.joints}
    for c in controllers:
        leg = _controller_leg(sk, c, pos, span, height, feet + controllers)
        if leg is not None and not taken & set(leg.chain.joints.tolist()):
            legs.append(leg)
            taken |= set(leg.chain.joints.tolist())
    return legs


def _branches(sk: Skeleton, top: int) -> bool:
    """Whether the leg's top bone hangs from a bone with other children (hips, chest)."""
    up = int(sk.parents[top])
    return up >= 0 and len(sk.children(up)) >= 2


def _shortest(span: FloatArray, foot: int, parents: NDArray[np.int64]) -> float:
    mid = int(parents[foot])
    top = int(parents[mid])
    return float(min(np.linalg.norm(span[:, mid] - span[:, top], axis=-1).mean(),
                     np.linalg.norm(span[:, foot] - span[:, mid], axis=-1).mean()))


def _is_leg(span: FloatArray, top: int, mid: int, foot: int, height: float) -> bool:
    thigh = np.linalg.norm(span[:, mid] - span[:, top], axis=-1).mean()
    shin = np.linalg.norm(span[:, foot] - span[:, mid], axis=-1).mean()
    drop = (span[:, top, 1] - span[:, foot, 1]).mean()
    return bool(thigh >= MIN_BONE * height and shin >= MIN_BONE * height
                and drop >= MIN_DROP * height)


def _controller_leg(sk: Skeleton, ctrl: int, pos: FloatArray, span: FloatArray, height: float,
                    feet: list[int]) -> Leg | None:
    """The leg a foot controller ``ctrl`` drives: the bone (not related to it, not one of the
    ``feet`` and controllers) whose position is nearest the controller's at rest; a leaf is
    the shin itself, else its parent is."""
    related = {int(x) for x in sk.chain(ctrl)}
    sub = sk.subtree(ctrl)
    related |= set(range(sub.start, sub.stop))
    best, dist = -1, np.inf
    for b in range(sk.bone_count):
        if b in related or b in feet or len(sk.chain(b)) < 3:
            continue
        d = float(np.linalg.norm(pos[b] - pos[ctrl]))
        if d < dist:
            best, dist = b, d
    if best < 0:
        return None
    leaf = not len(sk.children(best))
    shin = best if leaf and dist > 1e-6 * height else int(sk.parents[best])
    if shin < 0 or int(sk.parents[shin]) < 0:
        return None
    thigh = int(sk.parents[shin])
    if dist > NEAR_CONTROLLER * height and not leaf:
        return None
    if not _is_leg(span, thigh, shin, ctrl, height):
        return None
    rest = sk.rest_world_matrices()
    tip = (np.linalg.inv(rest[shin]) @ np.append(rest[ctrl, :3, 3], 1.0))[:3]
    chain = Chain(sk, np.asarray([thigh, shin], dtype=np.int64), shin)
    return Leg(ctrl, chain, tip, side_of(sk.names[ctrl]))


def merge_legs(named: list[Leg], found: list[Leg], sk: Skeleton) -> list[Leg]:
    """The legs found by name, then those found by structure on other branches (a structural
    leg whose foot, chain or foot's line overlaps a named one is the same leg)."""
    out = list(named)
    for leg in found:
        line = {int(x) for x in sk.chain(leg.foot)} | set(leg.chain.joints.tolist())
        if any(g.foot in line or leg.foot in {int(x) for x in sk.chain(g.foot)}
               or set(g.chain.joints.tolist()) & set(leg.chain.joints.tolist())
               for g in out):
            continue
        out.append(leg)
    return out


def controller_frames(tip: FloatArray, frames: ChainFrames, scale: FloatArray) -> ChainFrames:
    """The chain with the shin's tip ``tip`` (shin-local) as effector, in place of a child;
    ``scale`` ``(F,)``: the thigh's and shin's scales multiplied (folded in as for a child)."""
    offsets = frames.offsets.copy()
    offsets[:, 1] = tip[None] * scale[:, None]
    return ChainFrames(frames.parent_world, frames.parent_inverse, frames.rotations, offsets,
                       frames.root, frames.effector_rotation)


__all__ = ["Leg", "controller_frames", "find_legs", "leg_of", "lowest_heights", "merge_legs",
           "named_leg", "nearby_bones", "structural_legs", "toe_of"]
