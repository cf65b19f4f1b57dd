"""Legs found by name and structure: the two-bone chains that hold planted feet.

A foot that ends its leg (``Hips > UpLeg > Leg > Foot``) is the effector of the chain of its
grandparent and parent. A foot controller beside the leg (Blender IK rigs such as Wizard.glb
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
               named: tuple[tuple[str, str, str], ...] = ()) -> tuple[list[Leg], list[str]]:
    """The legs named (``(thigh, shin, foot)`` each), else those of the feet named, else of
    the humanoid's feet; and the reasons some could not be found (each naming its bone)."""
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


def controller_frames(tip: FloatArray, frames: ChainFrames, scale: FloatArray) -> ChainFrames:
    """The chain with the shin's tip ``tip`` (shin-local) as effector, in place of a child;
    ``scale`` ``(F,)``: the thigh's and shin's scales multiplied (folded in as for a child)."""
    offsets = frames.offsets.copy()
    offsets[:, 1] = tip[None] * scale[:, None]
    return ChainFrames(frames.parent_world, frames.parent_inverse, frames.rotations, offsets,
                       frames.root, frames.effector_rotation)


__all__ = ["Leg", "controller_frames", "find_legs", "leg_of", "named_leg", "nearby_bones"]
