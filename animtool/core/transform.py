"""TRS arrays <-> 4x4 matrices, and forward kinematics over a parent-index array.

Shapes: translations ``(..., 3)`` in metres (scene units), rotations ``(..., 4)`` xyzw unit
quaternions, scales ``(..., 3)``. Matrices are ``(..., 4, 4)`` column-vector convention
(``p_world = M @ p_local``), ``M = T @ R @ S`` as glTF defines a node's local transform.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from animtool.core import _fk_kernel, quat

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

KERNEL_MIN_BONE_FRAMES = 100_000
"""Frames x bones from which FK uses the compiled kernel; smaller calls run in numpy, which
takes about what loading the kernel would (50 ms) at this size."""


SIMILARITY_TOLERANCE = 1e-5  # relative: how far a product of float32 TRS may stray from a
# rotation times a uniform scale and still be one (a float32 unit quaternion is off by ~1e-7;
# a shear anyone can see is 1e-3 and more)


def shear(linear: ArrayLike) -> FloatArray:
    """How far 3x3 blocks ``(..., 3, 3)`` are from a rotation times a uniform scale: the largest
    entry of ``|L^T L / s^2 - I|`` with ``s^2`` the mean squared column length, per block
    ``(...)`` (unitless; 0 for a similarity; compare with :data:`SIMILARITY_TOLERANCE`)."""
    lin = np.asarray(linear, dtype=np.float64)
    gram = np.swapaxes(lin, -1, -2) @ lin
    s2 = np.trace(gram, axis1=-2, axis2=-1) / 3.0
    s2 = np.where(s2 > 0, s2, 1.0)
    return np.abs(gram / s2[..., None, None] - np.eye(3)).max(axis=(-2, -1))


def trs_to_matrix(t: ArrayLike, r: ArrayLike, s: ArrayLike) -> FloatArray:
    """Compose ``T @ R @ S`` for every element: ``(..., 3), (..., 4), (..., 3) -> (..., 4, 4)``."""
    t = np.asarray(t, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    rot = quat.to_matrix(r)
    shape = np.broadcast_shapes(t.shape[:-1], rot.shape[:-2], s.shape[:-1])
    m = np.zeros((*shape, 4, 4))
    m[..., :3, :3] = rot * s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def matrix_to_trs(m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Decompose affine matrices ``(..., 4, 4)`` into translation, rotation (xyzw), scale.

    Exact for matrices built as ``T @ R @ S`` (no shear). A negative determinant is carried by a
    negative x scale. Zero-scale axes give the identity rotation on that axis.
    """
    m = np.asarray(m, dtype=np.float64)
    t = m[..., :3, 3].copy()
    basis = m[..., :3, :3]
    s = np.linalg.norm(basis, axis=-2)
    det = np.linalg.det(basis)
    s[..., 0] = np.where(det < 0, -s[..., 0], s[..., 0])
    zero = ~(np.abs(s) > 0)
    rot = basis / np.where(zero, 1.0, s)[..., None, :]
    if zero.any():
        rot = _complete_rotation(rot, zero)
    r = quat.from_matrix(rot)
    return t, r, s


def _complete_rotation(rot: FloatArray, zero: NDArray[np.bool_]) -> FloatArray:
    """Fill the columns of zero-scale axes so each ``(..., 3, 3)`` is a proper rotation."""
    rot = rot.copy()
    flat = rot.reshape(-1, 3, 3)
    zflat = zero.reshape(-1, 3)
    for n in np.flatnonzero(zflat.any(axis=1)):  # only matrices with a zero axis
        cols = [flat[n, :, k] for k in range(3)]
        keep = [k for k in range(3) if not zflat[n, k]]
        if not keep:
            flat[n] = np.eye(3)
            continue
        if len(keep) == 1:
            a = cols[keep[0]]
            helper = np.eye(3)[int(np.argmin(np.abs(a)))]
            nxt = (keep[0] + 1) % 3
            v = np.cross(a, helper)
            cols[nxt] = v / np.linalg.norm(v)
            keep.append(nxt)
        missing = 3 - sum(keep)  # the index not in keep (0 + 1 + 2 = 3)
        cols[missing] = np.cross(cols[(missing + 1) % 3], cols[(missing + 2) % 3])
        flat[n] = np.stack(cols, axis=-1)
    return flat.reshape(rot.shape)


def invert_affine(m: ArrayLike) -> FloatArray:
    """Inverse of affine matrices ``(..., 4, 4)``."""
    return np.linalg.inv(np.asarray(m, dtype=np.float64))


def invert_rigid(m: ArrayLike) -> FloatArray:
    """Inverse of rigid matrices ``(..., 4, 4)`` (rotation and translation only): ``R^T``,
    ``-R^T t``; exact, and cheaper than a general inverse."""
    m = np.asarray(m, dtype=np.float64)
    out = np.zeros_like(m)
    rt = np.swapaxes(m[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def rotation_of(m: ArrayLike) -> FloatArray:
    """Unit quaternions ``(..., 4)`` of the rotation part of matrices ``(..., 4, 4)`` (each
    basis column divided by its length, so uniform or per-axis scales drop out)."""
    lin = np.asarray(m, dtype=np.float64)[..., :3, :3]
    n = np.linalg.norm(lin, axis=-2, keepdims=True)
    return quat.from_matrix(lin / np.where(n > 0, n, 1.0))


def depth_levels(parents: ArrayLike) -> list[IntArray]:
    """Group bone indices by depth: ``levels[d]`` holds the bones ``d`` steps below a root.

    ``parents`` is ``(B,)`` with ``parents[i] < i`` and ``-1`` for roots.
    """
    parents = np.asarray(parents, dtype=np.int64)
    depth = np.zeros(len(parents), dtype=np.int64)
    for i, p in enumerate(parents):  # one pass over bones (not frames): depth-first order
        if p >= 0:
            depth[i] = depth[p] + 1
    return [np.flatnonzero(depth == d) for d in range(int(depth.max(initial=-1)) + 1)]


def forward_kinematics(
    parents: ArrayLike,
    local: ArrayLike,
    root_world: ArrayLike | None = None,
    levels: list[IntArray] | None = None,
) -> FloatArray:
    """World matrices of every bone at every frame.

    Args:
        parents: ``(B,)`` parent indices, depth-first (``parents[i] < i``), ``-1`` for roots.
        local: ``(F, B, 4, 4)`` local matrices (or ``(B, 4, 4)`` for one pose).
        root_world: optional ``(4, 4)`` or ``(F, 4, 4)`` transform applied above the roots.
        levels: precomputed ``depth_levels(parents)``, to save the bone walk on repeat calls.

    Returns:
        ``(F, B, 4, 4)`` world matrices (``(B, 4, 4)`` for a single pose).

    Vectorised over frames and over all bones of one depth level: the Python loop runs once
    per hierarchy level, not per bone or frame.
    """
    local = np.asarray(local, dtype=np.float64)
    single = local.ndim == 3
    if single:
        local = local[None]
    parents = np.asarray(parents, dtype=np.int64)
    if local.shape[1] != len(parents):
        raise ValueError(f"Expected {len(parents)} bones in local, got {local.shape[1]}")
    if levels is None:
        levels = depth_levels(parents)
    world = np.zeros_like(local)
    roots = levels[0] if levels else np.zeros(0, dtype=np.int64)
    if root_world is None:
        world[:, roots] = local[:, roots]
    else:
        rw = np.asarray(root_world, dtype=np.float64)
        rw = rw[:, None] if rw.ndim == 3 else rw
        world[:, roots] = rw @ local[:, roots]
    for bones in levels[1:]:
        world[:, bones] = world[:, parents[bones]] @ local[:, bones]
    return world[0] if single else world


def fk_kernel_available() -> bool:
    """True when the compiled FK kernel can be used (numba is installed)."""
    return bool(_fk_kernel.AVAILABLE)


def load_fk_kernel() -> None:
    """Load (or compile) the FK kernel now, when it is available: before forking workers
    that will use it, so they share one load instead of each paying for it."""
    if _fk_kernel.AVAILABLE:
        forward_kinematics_trs([-1], np.zeros((1, 1, 3)), np.array([[[0.0, 0, 0, 1]]]),
                               np.ones((1, 1, 3)), compiled=True)


def recompute_world_compiled(parents: IntArray, t: FloatArray, r: FloatArray, s: FloatArray,
                             dirty: NDArray[np.bool_], world: FloatArray) -> None:
    """The compiled kernel's world matrices of the ``dirty`` ``(B,)`` bones, in place in
    ``world`` ``(F, B, 4, 4)`` (C-contiguous float64, as the kernel's own output): the other
    bones' matrices are used as they are, so after a change to some bones' local TRS, marking
    them and their descendants gives exactly what a full compiled FK call would (no root
    transform). Needs numba (:func:`fk_kernel_available`)."""
    _fk_kernel.recompute(parents, t, r, s, dirty, world)


def forward_kinematics_trs(
    parents: ArrayLike,
    t: ArrayLike,
    r: ArrayLike,
    s: ArrayLike,
    root_world: ArrayLike | None = None,
    levels: list[IntArray] | None = None,
    *,
    compiled: bool | None = None,
) -> FloatArray:
    """World matrices ``(F, B, 4, 4)`` from local TRS ``(F, B, 3)``, ``(F, B, 4)``, ``(F, B, 3)``.

    Rotations are used as given (not normalised), as players do. ``root_world`` is an optional
    ``(4, 4)`` or ``(F, 4, 4)`` transform above the roots. Uses the compiled kernel
    (:mod:`animtool.core._fk_kernel`, 20+ M bone-frames/s on one core) when numba is present
    and the call has at least :data:`KERNEL_MIN_BONE_FRAMES` bone-frames, else the numpy path
    (one step per hierarchy level, 1-4 M bone-frames/s); ``compiled`` forces either. The choice
    depends on the call alone, so results never depend on what ran before.
    """
    t = np.asarray(t, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    if t.ndim != 3 or t.shape[1] != len(parents):
        raise ValueError(f"Expected translations of shape (F, {len(parents)}, 3), got {t.shape}")
    if compiled is None:  # loading the kernel costs ~0.9 s: worth it for large calls only
        compiled = _fk_kernel.AVAILABLE and t.shape[0] * t.shape[1] >= KERNEL_MIN_BONE_FRAMES
    use_kernel = compiled
    if use_kernel:
        root = np.eye(4)[None] if root_world is None else np.asarray(root_world, np.float64)
        root = root.reshape(-1, 4, 4)
        if root.shape[0] not in (1, t.shape[0]):
            raise ValueError(f"Expected root_world of shape (4, 4) or ({t.shape[0]}, 4, 4), "
                             f"got {np.shape(root_world)}")
        return _fk_kernel.forward_kinematics_trs(parents, t, r, s, root)
    return _forward_kinematics_trs_numpy(parents, t, r, s, root_world, levels)


def _forward_kinematics_trs_numpy(
    parents: IntArray,
    t: FloatArray,
    r: FloatArray,
    s: FloatArray,
    root_world: ArrayLike | None,
    levels: list[IntArray] | None,
) -> FloatArray:
    """The numpy reference: 3x4 affine products, vectorised over frames and each depth level."""
    parents = np.asarray(parents, dtype=np.int64)
    t = np.asarray(t, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    lin = quat.to_matrix(r) * s[..., None, :]  # (F, B, 3, 3)
    if levels is None:
        levels = depth_levels(parents)
    wl = np.zeros_like(lin)
    wt = np.zeros_like(t)
    roots = levels[0] if levels else np.zeros(0, dtype=np.int64)
    if root_world is None:
        wl[:, roots] = lin[:, roots]
        wt[:, roots] = t[:, roots]
    else:
        rw = np.asarray(root_world, dtype=np.float64)
        rw = rw[:, None] if rw.ndim == 3 else rw
        wl[:, roots] = rw[..., :3, :3] @ lin[:, roots]
        wt[:, roots] = np.einsum("...ij,...j->...i", rw[..., :3, :3], t[:, roots]) + rw[..., :3, 3]
    for bones in levels[1:]:
        p = parents[bones]
        pl = wl[:, p]
        wl[:, bones] = pl @ lin[:, bones]
        wt[:, bones] = (pl @ t[:, bones, :, None])[..., 0] + wt[:, p]
    out = np.zeros((*t.shape[:-1], 4, 4))
    out[..., :3, :3] = wl
    out[..., :3, 3] = wt
    out[..., 3, 3] = 1.0
    return out
