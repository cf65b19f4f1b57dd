"""Compiled forward-kinematics kernel (numba), used by :mod:`animtool.core.transform`.

numba is used because FK is the innermost loop of every measure and pass (compression error,
foot contacts, IK), and numpy's stacked 3x3 products plus the quaternion-to-matrix step reach
only ~2-4 M bone-frames/s, where the fused loop reaches 20+ M on one core. The numpy version
in ``transform.py`` stays the reference; tests check that both agree. ``AVAILABLE`` is False
when numba cannot be imported, and callers then use the numpy path.
"""

from __future__ import annotations

import numpy as np

from animtool.core import jit

AVAILABLE = jit.AVAILABLE


@jit.lazy
def _fk_trs(parents, t, r, s, root, dirty, out):  # type: ignore[no-untyped-def]
    """World matrices ``out (F, B, 4, 4)`` of local TRS ``t (F,B,3)``, ``r (F,B,4)``, ``s (F,B,3)``.

    ``root`` is ``(R, 4, 4)`` with R = 1 or F: applied above every root bone. Only the bones
    with ``dirty (B,)`` set are computed; the others' matrices are read from ``out`` as they
    are (parents before children, as the skeleton orders bones).
    """
    frames, bones = t.shape[0], t.shape[1]
    per_frame_root = root.shape[0] > 1
    for f in range(frames):
        rf = root[f] if per_frame_root else root[0]
        for b in range(bones):
            if not dirty[b]:
                continue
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


def forward_kinematics_trs(parents: np.ndarray, t: np.ndarray, r: np.ndarray, s: np.ndarray,
                           root: np.ndarray) -> np.ndarray:
    """Run the compiled kernel; inputs float64 C-contiguous (copied here if not)."""
    out = np.zeros((t.shape[0], t.shape[1], 4, 4))
    recompute(parents, t, r, s, np.ones(len(parents), dtype=np.bool_), out, root)
    return out


def recompute(parents: np.ndarray, t: np.ndarray, r: np.ndarray, s: np.ndarray,
              dirty: np.ndarray, out: np.ndarray, root: np.ndarray | None = None) -> None:
    """World matrices of the ``dirty`` ``(B,)`` bones written into ``out`` ``(F, B, 4, 4)``
    (float64, C-contiguous), the other bones' read from it: after a pose change on some bones,
    only they and their descendants need marking. ``root`` ``(R, 4, 4)``: as for
    :func:`forward_kinematics_trs` (identity when None)."""
    if out.dtype != np.float64 or not out.flags.c_contiguous or out.shape[-2:] != (4, 4):
        raise ValueError("Expected out to be C-contiguous float64 (F, B, 4, 4)")
    _fk_trs(
        np.ascontiguousarray(parents, dtype=np.int64),
        np.ascontiguousarray(t, dtype=np.float64),
        np.ascontiguousarray(r, dtype=np.float64),
        np.ascontiguousarray(s, dtype=np.float64),
        np.eye(4)[None] if root is None else np.ascontiguousarray(root, dtype=np.float64),
        np.ascontiguousarray(dirty, dtype=np.bool_),
        out,
    )
