"""Compiled forward-kinematics kernel (numba), used by :mod:`animtool.core.transform`.

numba is used because FK is the innermost loop of every measure and pass (compression error,
foot contacts, IK), and numpy's stacked 3x3 products plus the quaternion-to-matrix step reach
only ~2-4 M bone-frames/s, where the fused loop reaches 20+ M on one core. The numpy version
in ``transform.py`` stays the reference; tests check that both agree. ``AVAILABLE`` is False
when numba cannot be imported, and callers then use the numpy path.
"""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np

# numba is imported (and the kernel compiled, or loaded from its cache) on the first FK call,
# so commands that never run FK (info, convert) start ~0.15 s faster.
AVAILABLE = importlib.util.find_spec("numba") is not None
_compiled: Any = None


def _fk_trs(parents, t, r, s, root, out):  # type: ignore[no-untyped-def]
    """World matrices ``out (F, B, 4, 4)`` of local TRS ``t (F,B,3)``, ``r (F,B,4)``, ``s (F,B,3)``.

    ``root`` is ``(R, 4, 4)`` with R = 1 or F: applied above every root bone.
    """
    frames, bones = t.shape[0], t.shape[1]
    per_frame_root = root.shape[0] > 1
    for f in range(frames):
        rf = root[f] if per_frame_root else root[0]
        for b in range(bones):
            x, y, z, w = r[f, b, 0], r[f, b, 1], r[f, b, 2], r[f, b, 3]
            xx, yy, zz = x * x, y * y, z * z
            xy, xz, yz = x * y, x * z, y * z
            wx, wy, wz = w * x, w * y, w * z
            sx, sy, sz = s[f, b, 0], s[f, b, 1], s[f, b, 2]
            l00 = (1 - 2 * (yy + zz)) * sx
            l01 = 2 * (xy - wz) * sy
            l02 = 2 * (xz + wy) * sz
            l10 = 2 * (xy + wz) * sx
            l11 = (1 - 2 * (xx + zz)) * sy
            l12 = 2 * (yz - wx) * sz
            l20 = 2 * (xz - wy) * sx
            l21 = 2 * (yz + wx) * sy
            l22 = (1 - 2 * (xx + yy)) * sz
            tx, ty, tz = t[f, b, 0], t[f, b, 1], t[f, b, 2]
            p = parents[b]
            o = out[f, b]
            par = rf if p < 0 else out[f, p]
            for i in range(3):
                a0, a1, a2 = par[i, 0], par[i, 1], par[i, 2]
                o[i, 0] = a0 * l00 + a1 * l10 + a2 * l20
                o[i, 1] = a0 * l01 + a1 * l11 + a2 * l21
                o[i, 2] = a0 * l02 + a1 * l12 + a2 * l22
                o[i, 3] = a0 * tx + a1 * ty + a2 * tz + par[i, 3]
            o[3, 0] = 0.0
            o[3, 1] = 0.0
            o[3, 2] = 0.0
            o[3, 3] = 1.0


def _kernel() -> Any:
    global _compiled
    if _compiled is None:
        import numba

        _compiled = numba.njit(cache=True, nogil=True)(_fk_trs)
    return _compiled


def forward_kinematics_trs(parents: np.ndarray, t: np.ndarray, r: np.ndarray, s: np.ndarray,
                           root: np.ndarray) -> np.ndarray:
    """Run the compiled kernel; inputs float64 C-contiguous (copied here if not)."""
    out = np.zeros((t.shape[0], t.shape[1], 4, 4))
    _kernel()(
        np.ascontiguousarray(parents, dtype=np.int64),
        np.ascontiguousarray(t, dtype=np.float64),
        np.ascontiguousarray(r, dtype=np.float64),
        np.ascontiguousarray(s, dtype=np.float64),
        np.ascontiguousarray(root, dtype=np.float64),
        out,
    )
    return out
