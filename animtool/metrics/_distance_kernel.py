"""Compiled shell distance (numba): per time and bone, the largest distance between a
candidate's virtual vertices and the reference's, used by :class:`animtool.metrics.ShellReference`
when its measurements run the compiled FK kernel.

The numpy form (:func:`animtool.metrics.transform_points`, then the norm and the maximum)
makes four ``(T, B, 3, 3)`` temporaries per call; the fused loop makes none and gives the same
values bit for bit: each vertex is ``origin + axis x offset``, its squared distance summed
x, y, z in order as numpy's reduction does, and the largest distance is the square root of the
largest squared one (the square root is monotonic and correctly rounded). A NaN anywhere makes
the result NaN, as numpy's maximum does.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from animtool.core import jit

AVAILABLE = jit.AVAILABLE


@jit.lazy
def _largest_distance(world, offsets, reference, bones, out):  # type: ignore[no-untyped-def]
    """``out[t, b]`` for ``b`` in ``bones``: the largest distance over the three vertices."""
    for t in range(out.shape[0]):
        for j in range(len(bones)):
            b = bones[j]
            best = 0.0
            nan = False
            for k in range(3):
                s = offsets[t, b, k]
                d0 = (world[t, b, 0, 3] + world[t, b, 0, k] * s) - reference[t, b, k, 0]
                d1 = (world[t, b, 1, 3] + world[t, b, 1, k] * s) - reference[t, b, k, 1]
                d2 = (world[t, b, 2, 3] + world[t, b, 2, k] * s) - reference[t, b, k, 2]
                sq = d0 * d0 + d1 * d1 + d2 * d2
                if sq != sq:
                    nan = True
                elif sq > best:
                    best = sq
            out[t, b] = np.nan if nan else np.sqrt(best)


def largest_distance(world: NDArray[np.float64], offsets: NDArray[np.float64],
                     reference: NDArray[np.float64], bones: NDArray[np.int64] | None = None,
                     out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """``(T, B)`` largest distance between the vertices of candidate matrices ``world``
    ``(T, B, 4, 4)`` placed by the reference's local ``offsets`` ``(T, B, 3)`` and the
    reference vertices ``(T, B, 3, 3)`` (both float64, or both float32 as a cache keeps them);
    with ``bones``, only those columns of ``out`` (float64
    ``(T, B)``, C-contiguous) are written."""
    count = world.shape[1]
    if out is None:
        out = np.zeros(world.shape[:2])
    elif out.dtype != np.float64 or not out.flags.c_contiguous or out.shape != world.shape[:2]:
        raise ValueError(f"Expected out to be C-contiguous float64 {world.shape[:2]}")
    _largest_distance(np.ascontiguousarray(world, dtype=np.float64),
                      _as_float(offsets), _as_float(reference),
                      np.arange(count) if bones is None else np.asarray(bones, dtype=np.int64),
                      out)
    return out


def _as_float(a: NDArray[np.floating]) -> NDArray[np.floating]:
    """``a`` C-contiguous, float32 kept as it is (the kernel widens it exactly), else float64."""
    return np.ascontiguousarray(a, dtype=np.float32 if a.dtype == np.float32 else np.float64)


def load() -> None:
    """Compile (or load from the cache) the kernel now, for float64 and for float32
    references: before forking workers."""
    if AVAILABLE:
        for dtype in (np.float64, np.float32):
            largest_distance(np.zeros((1, 1, 4, 4)), np.zeros((1, 1, 3), dtype),
                             np.zeros((1, 1, 3, 3), dtype))
