"""Blending two character states over a window: crossfade, inertialization, dead blending.

A's and B's :class:`~animtool.core.locomotion.CharacterState` over the window's times ``s``
``(N+1,)`` (s from its start, ``duration`` s long) become blended local channels
``(N+1, B, 3|4|3)`` (translation, xyzw rotation, scale) and, for the root, per-interval ground
displacements in the facing frame ``(N, 3)`` and yaw changes ``(N,)`` (rad), which the caller
integrates. Rotations mix by slerp or rotation vectors (shortest path), the rest linearly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.curves import curve_weight
from animtool.core.inertialize import decay_kernel, decay_offset, inertial_offsets
from animtool.core.locomotion import ChannelVelocity, CharacterState, ground_deltas

FloatArray = NDArray[np.float64]
Blended = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]

METHOD_NAMES = ("crossfade", "inertialize", "dead-blend")


@dataclass
class BlendedWindow:
    """A blended window: A at ``at`` to B at ``ts`` (s) over ``s`` ``(N+1,)`` s (a uniform grid
    of ``n`` steps of ``dt`` plus the sources' keys), the blended local channels ``t``, ``r``,
    ``sc``, the integrated character frames (``None`` without root handling) and the rigid
    move of B after the window ``align`` ``(4, 4)``."""

    at: float
    ts: float
    n: int
    dt: float
    s: FloatArray
    sa: CharacterState
    sb: CharacterState
    t: FloatArray
    r: FloatArray
    sc: FloatArray
    frames_out: FloatArray | None
    align: FloatArray
    half_life: float | None


def blend_states(method: str, curve: str, decay: str, sa: CharacterState, sb: CharacterState,
                 va: ChannelVelocity | None, vb: ChannelVelocity | None, s: FloatArray,
                 duration: float, half_life: float, dt: float) -> Blended:
    """``(t, r, sc, ground, yaw)`` of A blended into B by ``method``:

    - ``crossfade``: ``mix(A, B, w(s / duration))`` with ``w`` the ``curve``;
    - ``inertialize``: B plus A's offset from B at the start (and its rate over the first
      frame of ``dt`` s, from the velocities ``va``, ``vb``) decaying to zero by ``decay``
      (:func:`animtool.core.inertialize.decay_offset`, ``half_life`` s for ``damped``);
    - ``dead-blend``: A extrapolated from its pose and velocity with the velocity decaying at
      ``half_life``, crossfaded to B with the curve.
    """
    w = curve_weight(curve, s / duration)[:, None, None]
    mid = 0.5 * (s[1:] + s[:-1])
    wm = curve_weight(curve, mid / duration)[:, None]
    da, ya = ground_deltas(sa)
    db, yb = ground_deltas(sb)
    step = np.diff(s)
    if method == "crossfade":
        t = (1.0 - w) * sa.t + w * sb.t
        sc = (1.0 - w) * sa.s + w * sb.s
        r = quat.slerp(sa.r, sb.r, w[..., 0])
        ground = (1.0 - wm) * da + wm * db
        yaw = (1.0 - wm[:, 0]) * ya + wm[:, 0] * yb
        return t, r, sc, ground, yaw
    assert va is not None and vb is not None
    if method == "inertialize":
        return _inertialize(decay, sa, sb, va, vb, s, (db, yb), mid, duration, half_life, dt)
    # dead blending: A extrapolated with decaying velocity, crossfaded to B
    a0t, a0r, a0s = sa.t[0], sa.r[0], sa.s[0]
    c = math.log(2.0) / half_life
    e = ((1.0 - np.exp(-c * s)) / c)[:, None, None]
    et = a0t + va.t * e
    es = a0s + va.s * e
    er = quat.mul(quat.rotation_exp(va.w * e), a0r)
    t = (1.0 - w) * et + w * sb.t
    sc = (1.0 - w) * es + w * sb.s
    r = quat.slerp(er, sb.r, w[..., 0])
    ground = (1.0 - wm) * (va.ground[None] * step[:, None]) + wm * db
    yaw = (1.0 - wm[:, 0]) * (va.yaw * step) + wm[:, 0] * yb
    return t, r, sc, ground, yaw


def _inertialize(decay: str, sa: CharacterState, sb: CharacterState, va: ChannelVelocity,
                 vb: ChannelVelocity, s: FloatArray, b_deltas: tuple[FloatArray, FloatArray],
                 mid: FloatArray, duration: float, half_life: float, dt: float) -> Blended:
    """B plus A's decaying offset; the offsets of the ground and yaw rates from B's
    (``b_deltas``: B's per-interval ground displacements and yaw changes) decay by the
    kernel."""
    db, yb = b_deltas
    step = np.diff(s)
    x0t, v0t, x0r, v0r, x0s, v0s = inertial_offsets(va, vb, sa.t[0], sb.t[0], sa.s[0],
                                                    sb.s[0], dt)
    ot, os_, orr = (decay_offset(decay, x0, v0, s, half_life, duration)
                    for x0, v0 in ((x0t, v0t), (x0s, v0s), (x0r, v0r)))
    k = decay_kernel(decay, mid, half_life, duration)[:, None]
    ground = db + k * (va.ground - vb.ground)[None] * step[:, None]
    yaw = yb + k[:, 0] * (va.yaw - vb.yaw) * step
    return sb.t + ot, quat.mul(quat.rotation_exp(orr), sb.r), sb.s + os_, ground, yaw


__all__ = ["METHOD_NAMES", "BlendedWindow", "blend_states"]
