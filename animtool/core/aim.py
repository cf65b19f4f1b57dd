"""Directions and aiming: signed axes, a bone's facing axis, and the rotation that aims a ray.

Vectors are ``(..., 3)`` in scene units (directions unit length), angles radians; glTF
characters face +Z with +Y up.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.skeleton import Skeleton

FloatArray = NDArray[np.float64]

SNAP_AXIS = math.radians(1.0)  # rad: an auto forward axis this close to a signed axis snaps to it
FACING = np.array([0.0, 0.0, 1.0])  # glTF characters face +Z
FACING.flags.writeable = False
EPS = 1e-12  # lengths (scene units) and sines below this are treated as zero
AXES = {"+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0),
        "-y": (0.0, -1.0, 0.0), "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0)}


def parse_direction(value: Any, vector_form: str = "X,Y,Z") -> str | tuple[float, ...]:
    """A forward axis as the CLI and pipelines take it: ``"auto"``, a signed axis (``"+z"``;
    ``"z"`` is ``"+z"``), or a non-zero vector (``"X,Y,Z"`` text or 3 numbers). ValueError
    otherwise, naming the vector as ``vector_form``."""
    given = value
    if isinstance(value, str):
        text = value.strip().lower()
        if text == "auto" or text in AXES:
            return text
        if text in ("x", "y", "z"):
            return "+" + text
        parts = text.split(",") if "," in text else None
        if parts is not None:
            try:
                value = [float(p) for p in parts]
            except ValueError:
                value = None
    if isinstance(value, list | tuple) and len(value) == 3 and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in value):
        if any(value):
            return tuple(float(v) for v in value)
        raise ValueError("expected a non-zero vector, got [0, 0, 0]")
    raise ValueError(f"expected auto, {', '.join(AXES)} or {vector_form}, got {given!r}")


def facing_axis(skeleton: Skeleton, head: int) -> tuple[FloatArray, str]:
    """Head-local forward axis: the direction of world +Z (the character's facing) in the head's
    rest frame, snapped to a signed axis when within 1 degree of it. Returns the unit vector and
    a label (``+z``, or the vector's components)."""
    world = skeleton.rest_world_matrices()[head]
    lin = world[:3, :3]
    local = np.linalg.solve(lin, FACING)  # exact for any world scale
    local = local / np.linalg.norm(local)
    return snap_to_axis(local)


def snap_to_axis(v: FloatArray) -> tuple[FloatArray, str]:
    """Unit ``v`` ``(3,)`` snapped to the signed axis within :data:`SNAP_AXIS` of it, and its
    label (``+z``, or the components)."""
    v = np.asarray(v, dtype=np.float64)
    v = v / np.linalg.norm(v)
    for label, axis in AXES.items():
        a = np.asarray(axis)
        if float(np.arccos(np.clip(v @ a, -1.0, 1.0))) <= SNAP_AXIS:
            return a.copy(), label
    return v, "(" + ", ".join(f"{x:.4f}" for x in v) + ")"


def unit(v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit vectors ``(..., 3)`` of ``v`` (unchanged where shorter than :data:`EPS`) and the
    lengths ``(...)``."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > EPS, n, 1.0), n[..., 0]


def aim_rotation(pivot: FloatArray, eye: FloatArray, forward: FloatArray,
                 goal: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """World rotations ``(F, 4)`` about ``pivot`` that make the ray from ``eye`` along
    ``forward`` pass through ``goal`` (all ``(F, 3)``, forward unit), and whether it exists.

    ozz-animation's offsetted forward: the point ``u`` on the eye's ray at the goal's distance
    from the pivot is found (``|o + t f| = |goal - pivot|``, the far root), and the shortest arc
    takes ``u`` onto the goal. When the goal is closer to the pivot than the ray comes, there is
    no such rotation (or only one that looks away from it); the ray's nearest point is used
    instead and the frame is flagged.
    """
    o = eye - pivot
    v = goal - pivot
    lv2 = np.sum(v * v, axis=-1)
    b = np.sum(o * forward, axis=-1)
    disc = b * b - np.sum(o * o, axis=-1) + lv2
    ok = (disc >= 0.0) & (lv2 > EPS * EPS)
    t = -b + np.sqrt(np.maximum(disc, 0.0))
    ok &= t >= 0.0  # else the goal lies on the line behind the eye
    u = o + t[:, None] * forward
    un, ul = unit(u)
    vn, vl = unit(v)
    degenerate = (ul <= EPS) | (vl <= EPS)
    un = np.where(degenerate[:, None], forward, un)
    vn = np.where(degenerate[:, None], forward, vn)
    return quat.from_two_vectors(un, vn), ok & ~degenerate


def angle_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """Angle (rad) between vectors ``(..., 3)`` (atan2 form, accurate near 0 and pi)."""
    c = np.linalg.norm(np.cross(a, b), axis=-1)
    d = np.sum(a * b, axis=-1)
    return np.arctan2(c, d)


__all__ = ["AXES", "FACING", "aim_rotation", "angle_between", "facing_axis", "parse_direction",
           "snap_to_axis", "unit"]
