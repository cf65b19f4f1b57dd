"""Blend weight curves on [0, 1]: the ramps of crossfades, blend-ins and eased windows.

Every function clips ``x`` to [0, 1] and returns weights 0..1 of the same shape (float64).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

CURVE_NAMES = ("linear", "smoothstep", "ease-in-out", "smootherstep")


def smoothstep(x: ArrayLike) -> FloatArray:
    """``3x^2 - 2x^3`` on ``x`` clipped to [0, 1] (zero slope at both ends)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def smootherstep(x: ArrayLike) -> FloatArray:
    """``6x^5 - 15x^4 + 10x^3`` on ``x`` clipped to [0, 1] (zero slope and curvature at ends)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def curve_weight(curve: str, x: ArrayLike) -> FloatArray:
    """Blend weight 0..1 of ``curve`` (one of :data:`CURVE_NAMES`) at ``x`` (clipped to
    [0, 1]): ``linear`` x, ``smoothstep``, ``ease-in-out`` (1 - cos pi x) / 2,
    ``smootherstep``. ValueError for another name."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    if curve == "linear":
        return x
    if curve == "smoothstep":
        return x * x * (3.0 - 2.0 * x)
    if curve == "ease-in-out":
        return 0.5 - 0.5 * np.cos(np.pi * x)
    if curve == "smootherstep":
        return x * x * x * (x * (6.0 * x - 15.0) + 10.0)
    raise ValueError(f"Expected a curve in {CURVE_NAMES}, got {curve!r}")


def window_weights(times: ArrayLike, start: float, end: float, blend_in: float,
                   blend_out: float | None = None, weight: float = 1.0) -> FloatArray:
    """``(F,)`` weights at ``times`` (s): ``weight`` inside [start, end] (1e-12 s slack), eased
    by smoothstep up over the first ``blend_in`` s and down over the last ``blend_out`` s
    (default ``blend_in``), 0 outside."""
    t = np.asarray(times, dtype=np.float64)
    blend_out = blend_in if blend_out is None else blend_out
    w = np.full(t.shape, float(weight))
    if blend_in > 0:
        w = w * smoothstep((t - start) / blend_in)
    if blend_out > 0:
        w = w * smoothstep((end - t) / blend_out)
    return np.where((t < start - 1e-12) | (t > end + 1e-12), 0.0, w)


__all__ = ["CURVE_NAMES", "curve_weight", "smootherstep", "smoothstep", "window_weights"]
