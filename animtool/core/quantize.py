"""Quantizing track values to glTF's normalized integer formats.

Rotations go to normalized SHORT or BYTE (the formats every loader reads). Each quaternion is
rounded to the grid point, among the 16 neighbours (floor or ceil per component), closest to
the original *and* whose decoded length is closest to 1: players use the decoded quaternion as
it is, so a short one scales the bone a little (DESIGN.md section 9).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from animtool.core.storage import NORMALIZE_DIVISOR, UNSIGNED_BYTE, UNSIGNED_SHORT

FloatArray = NDArray[np.float64]

_CORNERS = np.array([[(i >> k) & 1 for k in range(4)] for i in range(16)], dtype=np.float64)
_CHUNK = 1 << 16  # quaternions per block, bounds the (N, 16, 4) temporary to 32 MB


def quantize_rotations(q: FloatArray, component_type: int) -> FloatArray:
    """Decoded values ``(N, 4)`` of unit quaternions ``q`` stored as normalized ints.

    The result is exactly what a reader decodes (``c / 32767`` or ``c / 127``).
    """
    div = NORMALIZE_DIVISOR[component_type]
    q = np.asarray(q, dtype=np.float64)
    out = np.zeros_like(q)
    for start in range(0, len(q), _CHUNK):
        block = q[start:start + _CHUNK] * div
        base = np.floor(block)
        cand = base[:, None, :] + _CORNERS[None]  # (n, 16, 4) integer grid points
        cand = np.clip(cand, -div, div)
        dec = cand / div
        dist = np.sum((dec - q[start:start + _CHUNK, None, :]) ** 2, axis=-1)
        length_dev = (np.sum(dec * dec, axis=-1) - 1.0) ** 2
        best = np.argmin(dist + length_dev, axis=1)
        out[start:start + _CHUNK] = np.take_along_axis(cand, best[:, None, None], axis=1)[:, 0]
    return np.maximum(out / div, -1.0)


def quantize_unit_range(values: FloatArray, component_type: int) -> FloatArray:
    """Decoded values of ``values`` stored as normalized ints (round to nearest)."""
    div = NORMALIZE_DIVISOR[component_type]
    lo = 0.0 if component_type in (UNSIGNED_BYTE, UNSIGNED_SHORT) else -1.0
    stored = np.round(np.clip(values, lo, 1.0) * div)
    return np.maximum(stored / div, -1.0)
