"""root_path: the math of moving a rig's travel from its hips to a root node.

Pure functions over batches of frames (no skeletons, no files) that the root-motion pass stands
on: TRS to matrices, the in-place solve of a tilting root, path lengths, key-interval
subdivision and the midpoint checks of the bake. Lengths in scene units, rotations xyzw.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat, transform

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

FULL_BLEND = (0.25, 0.5)  # determinant range where a tilting root blends to the pivot


def matrices(t: FloatArray, r: FloatArray, s: FloatArray) -> FloatArray:
    return transform.trs_to_matrix(t, r, s)


def solve_in_place(p: FloatArray, p0: FloatArray, rot: FloatArray, s: FloatArray,
                    pivot: FloatArray) -> FloatArray:
    """Root translation for a full (tilting) root rotation and some extracted axes.

    Solves ``p = c + R rel`` per frame with ``rel`` equal to ``p0`` on the extracted axes (in
    place in the tilted root frame) and ``c`` equal to the pivot value on the others: a 3x3
    system whose columns are ``e_j`` (extracted ``j``: unknown ``c_j``) or ``R e_j`` (unknown
    ``rel_j``). The system degenerates as the root tilts towards 90 degrees, so where its
    determinant falls from 0.5 to 0.25 (about 60 to 75 degrees of tilt) the solution blends
    continuously into ``pivot``, the translation that turns about the hips' reference position.
    """
    f = len(p)
    basis = quat.rotate(rot[:, None], np.broadcast_to(np.eye(3), (f, 3, 3)))  # R e_j, (F, j, 3)
    cols = np.where(s[None, :, None] > 0, np.eye(3)[None], basis)  # (F, j, 3)
    a = np.swapaxes(cols, -1, -2)  # columns
    fixed = (1.0 - s) * pivot
    b = p - fixed - quat.rotate(rot, s * p0)
    weight = np.clip((np.abs(np.linalg.det(a)) - FULL_BLEND[0]) / (FULL_BLEND[1] - FULL_BLEND[0]),
                     0.0, 1.0)
    ok = weight > 0
    u = np.zeros_like(p)
    if ok.any():
        u[ok] = np.linalg.solve(a[ok], b[ok][..., None])[..., 0]
    return weight[:, None] * (s * u + fixed) + (1.0 - weight[:, None]) * pivot


def path_length(points: FloatArray) -> float:
    if len(points) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points, axis=0), axis=-1).sum())


def subdivide(base: FloatArray, n: IntArray) -> tuple[FloatArray, FloatArray, IntArray]:
    """Times with base interval ``i`` cut into ``n[i]`` parts, their midpoints, and the
    interval of each midpoint."""
    if len(base) < 2:
        return base.copy(), np.zeros(0), np.zeros(0, dtype=np.int64)
    a = base[:-1]
    d = np.diff(base)
    idx = np.repeat(np.arange(len(a)), n)
    first = np.concatenate([[0], np.cumsum(n)[:-1]])
    j = np.arange(len(idx)) - first[idx]
    times = np.append(a[idx] + d[idx] * j / n[idx], base[-1])
    mids = a[idx] + d[idx] * (j + 0.5) / n[idx]
    return times, mids, idx


def lerp_mid(v: FloatArray) -> FloatArray:
    return 0.5 * (v[:-1] + v[1:])


def slerp_mid(q: FloatArray) -> FloatArray:
    return quat.slerp(q[:-1], q[1:], np.full((q.shape[0] - 1, *q.shape[1:-1]), 0.5))


def frame_error(exact: FloatArray, approx: FloatArray, reach: float) -> FloatArray:
    """World error bound of approximate matrices ``(..., 4, 4)``: translation difference plus
    ``reach`` times the relative change of each basis column."""
    dt = np.linalg.norm(approx[..., :3, 3] - exact[..., :3, 3], axis=-1)
    col = np.linalg.norm(exact[..., :3, :3], axis=-2)
    dcol = np.linalg.norm(approx[..., :3, :3] - exact[..., :3, :3], axis=-2)
    rel = (dcol / np.where(col > 0, col, 1.0)).max(axis=-1)
    return dt + reach * rel
