"""Inertialization (Bollo, GDC 2018): offsets from a target pose that decay to zero.

An offset ``x0`` with rate ``v0`` (units and units/s; rotations as rotation vectors, rad) at
the switch decays over ``duration`` s to exactly zero with zero rate and acceleration, never
changing sign (so the result never passes the target pose). Shapes: offsets ``(..., C)``,
times ``(F,)``, results ``(F, ..., C)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.locomotion import ChannelVelocity

FloatArray = NDArray[np.float64]

ONE_SIGNED_ORDER = 2.5
"""Approach rate (``n = -v0 T / x0``, the offset's speed toward zero in units of
``|x0| / T``) from which a component decays as ``x0 (1 - u)^n``: below it the quintic's
bracket stays one-signed."""


def _expand(s: FloatArray, ndim: int) -> FloatArray:
    return np.asarray(s, dtype=np.float64).reshape(-1, *([1] * ndim))


def quintic_offset(x0: FloatArray, v0: FloatArray, s: FloatArray,
                   duration: float) -> FloatArray:
    """Inertialization decay of offsets ``x0`` with rates ``v0`` ``(..., C)`` (units and
    units/s) at times ``s`` ``(F,)`` (s): ``(F, ..., C)``, component by component.

    Each component starts at ``x0`` with rate ``v0`` and reaches exactly zero, with zero rate
    and acceleration, at ``T = duration``, and never changes sign: the result never passes
    B's pose (Bollo's requirement, met without shortening the decay). With ``u = s / T``:

    - ``(1 - u)^3 (x0 (1 + 3u + 6u^2) + v0 T (u + 3u^2))``: the quintic with zero initial
      acceleration (``1 - smootherstep(u)`` when ``v0 = 0``). It is one-signed while the
      offset heads away from zero, or toward it with ``n = -v0 T / x0 < 2.5``;
    - ``x0 (1 - u)^n`` for faster approaches (``n >= 2.5``): the offset slows down to settle
      on B's pose instead of crossing it. Its initial deceleration, ``(n - 1) v0^2 / (n x0)``,
      is at most twice the least any curve that stops at zero can have (``v0^2 / 2 x0``).

    When A's motion heads through B's pose within a frame or two (``|x0|`` small against
    ``|v0| dt``), stopping at B costs a velocity change of about ``|v0|``; dead blending or
    crossfade keep that motion instead (they blend poses, not offsets).
    """
    x0 = np.asarray(x0, dtype=np.float64)
    v0 = np.asarray(v0, dtype=np.float64)
    u = np.clip(_expand(s, x0.ndim) / duration, 0.0, 1.0)
    vt = v0 * duration
    quintic = (1.0 - u) ** 3 * (x0 * (1.0 + 3.0 * u + 6.0 * u * u) + vt * (u + 3.0 * u * u))
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.where(x0 != 0.0, -vt / np.where(x0 != 0.0, x0, 1.0), 0.0)
    fast = n >= ONE_SIGNED_ORDER
    if not fast.any():
        return quintic
    power = x0 * (1.0 - u) ** np.where(fast, n, 3.0)
    return np.where(fast, power, quintic)


def damped_offset(x0: FloatArray, v0: FloatArray, s: FloatArray, half_life: float,
                  duration: float) -> FloatArray:
    """Critically damped inertialization of offsets ``x0`` with rates ``v0`` ``(..., C)`` at
    times ``s`` ``(F,)``: ``(F, ..., C)``.

    ``(1 + y s) exp(-y s)`` (the critically damped spring's response to a step: value 1, zero
    slope at the start, ``y = 2 ln 2 / half_life``) times :func:`quintic_offset`: the same
    start value and rate, exactly zero at ``duration``, and one-signed per component.
    """
    y = 2.0 * math.log(2.0) / half_life
    ss = _expand(s, np.asarray(x0).ndim)
    return (1.0 + y * ss) * np.exp(-y * ss) * quintic_offset(x0, v0, s, duration)


def decay_offset(decay: str, x0: FloatArray, v0: FloatArray, s: FloatArray, half_life: float,
                 duration: float) -> FloatArray:
    """:func:`quintic_offset` (``decay="quintic"``) or :func:`damped_offset` (else)."""
    if decay == "quintic":
        return quintic_offset(x0, v0, s, duration)
    return damped_offset(x0, v0, s, half_life, duration)


def decay_kernel(decay: str, s: FloatArray, half_life: float, duration: float) -> FloatArray:
    """The decay ``(F,)`` of a unit offset with zero initial rate at times ``s`` ``(F,)``."""
    return decay_offset(decay, np.ones(1), np.zeros(1), s, half_life, duration)[:, 0]


def inertial_offsets(va: ChannelVelocity, vb: ChannelVelocity, a0t: FloatArray,
                     b0t: FloatArray, a0s: FloatArray, b0s: FloatArray, dt: float
                     ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
                                FloatArray]:
    """The offsets of A from B at the switch and their rates, per bone ``(B, 3)``:
    ``x0t, v0t, x0r, v0r, x0s, v0s`` (translation, rotation vector of ``A B^-1``, scale; rates
    per second over the first frame of ``dt`` s, each clip moved one frame ahead by its own
    step)."""
    x0t, x0s = a0t - b0t, a0s - b0s
    v0t, v0s = va.t - vb.t, va.s - vb.s
    off0 = quat.mul(va.r, quat.conj(vb.r))
    x0r = quat.rotation_log(off0)
    off1 = quat.mul(quat.mul(va.step, va.r), quat.conj(quat.mul(vb.step, vb.r)))
    v0r = (quat.rotation_log_near(off1, x0r) - x0r) / dt
    return x0t, v0t, x0r, v0r, x0s, v0s


__all__ = [
    "ONE_SIGNED_ORDER",
    "damped_offset",
    "decay_kernel",
    "decay_offset",
    "inertial_offsets",
    "quintic_offset",
]
