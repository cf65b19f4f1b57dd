"""Vectorised quaternion operations.

Conventions: quaternions are ``xyzw`` (glTF order, scalar last), stored in the last axis of an
array of shape ``(..., 4)``. All functions broadcast over leading axes and never loop in Python.
Angles are radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

IDENTITY: FloatArray = np.array([0.0, 0.0, 0.0, 1.0])
IDENTITY.flags.writeable = False

_TWIST_UNDEFINED = 1e-12  # twist quaternion length below which the twist is undefined
_TWIST_SERIES_UNDEFINED = 1e-9  # twist length below which a series frame takes its neighbour's
UP: FloatArray = np.array([0.0, 1.0, 0.0])  # glTF +Y up: the axis of yaw
UP.flags.writeable = False
_SLERP_LINEAR_COS = 1.0 - 1e-12  # below ~1.4e-6 rad the sine ratio is 0/0; lerp is exact there


def as_quat(q: ArrayLike) -> FloatArray:
    """Return ``q`` as a float64 array of shape ``(..., 4)``; raise ValueError otherwise."""
    arr = np.asarray(q, dtype=np.float64)
    if arr.shape[-1:] != (4,):
        raise ValueError(f"Expected quaternions of shape (..., 4), got {arr.shape}")
    return arr


def mul(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``); shapes ``(..., 4)``."""
    a = as_quat(a)
    b = as_quat(b)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ),
        axis=-1,
    )


def conj(q: ArrayLike) -> FloatArray:
    """Conjugate (the inverse of a unit quaternion), ``(..., 4)``."""
    q = as_quat(q)
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def norm(q: ArrayLike) -> FloatArray:
    """Euclidean length, shape ``(...)``."""
    return np.linalg.norm(as_quat(q), axis=-1)


def normalize(q: ArrayLike) -> FloatArray:
    """Unit-length copy of ``q``. Zero quaternions become the identity (never NaN)."""
    q = as_quat(q)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    safe = n > 0.0
    out = np.where(safe, q / np.where(safe, n, 1.0), IDENTITY)
    return out


def dot(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """4D dot product, shape ``(...)``."""
    return np.sum(as_quat(a) * as_quat(b), axis=-1)


def ensure_positive_w(q: ArrayLike) -> FloatArray:
    """Flip each quaternion to the ``w >= 0`` hemisphere. Lossless: q and -q are one rotation."""
    q = as_quat(q)
    return np.where(q[..., 3:4] < 0.0, -q, q)


def make_continuous(q: ArrayLike, axis: int = 0) -> FloatArray:
    """Flip signs along ``axis`` so consecutive quaternions share a hemisphere (dot >= 0).

    Lossless (same rotations). Vectorised: the sign of element k is the product of the signs of
    the dot products of all pairs before it.
    """
    q = np.moveaxis(as_quat(q), axis, 0)
    if q.shape[0] < 2:
        return np.moveaxis(q.copy(), 0, axis)
    d = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.where(d < 0.0, -1.0, 1.0)
    signs = np.concatenate([np.ones_like(flips[:1]), np.cumprod(flips, axis=0)], axis=0)
    return np.moveaxis(q * signs[..., None], 0, axis)


def angle(a: ArrayLike, b: ArrayLike | None = None) -> FloatArray:
    """Rotation angle in radians, in ``[0, pi]``: of ``a`` alone, or between ``a`` and ``b``.

    Double-cover aware: ``angle(q, -q) == 0``. Uses atan2 for accuracy near 0 and pi.
    """
    a = normalize(a)
    if b is not None:
        a = mul(conj(normalize(b)), a)
    v = np.linalg.norm(a[..., :3], axis=-1)
    return 2.0 * np.arctan2(v, np.abs(a[..., 3]))


UNIT_TOLERANCE = 0.00769  # |length - 1| of a stored rotation still called unit (the Khronos
# glTF-Validator's ROTATION_NON_UNIT threshold)


def slerp(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> FloatArray:
    """Spherical linear interpolation along the shortest path, as in the glTF 2.0 spec.

    ``a``, ``b``: ``(..., 4)`` unit quaternions; ``t``: ``(...)`` in [0, 1]. Follows the spec's
    appendix: ``s = sign(a.b)``, ``theta = acos(|a.b|)``, and the sine-weighted sum; when the
    angle is too small for the sine ratio, it falls back to the linear weights (exact in the
    limit). The result is normalised.
    """
    a = as_quat(a)
    b = as_quat(b)
    t = np.asarray(t, dtype=np.float64)
    d = np.sum(a * b, axis=-1)
    s = np.where(d < 0.0, -1.0, 1.0)
    tie = d == 0.0  # 180 degrees apart: both ways are shortest; pick one that neither a's nor
    if np.any(tie):  # b's sign can flip: the product of their canonical signs
        s = np.where(tie, _canonical_sign(a) * _canonical_sign(b), s)
    ad = np.minimum(np.abs(d), 1.0)
    theta = np.arccos(ad)
    sin_theta = np.sin(theta)
    small = ad > _SLERP_LINEAR_COS
    safe_sin = np.where(small, 1.0, sin_theta)
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe_sin)
    wb = np.where(small, t, np.sin(t * theta) / safe_sin) * s
    return normalize(wa[..., None] * a + wb[..., None] * b)


def _canonical_sign(q: FloatArray) -> FloatArray:
    """``(...)``: +1 or -1, the sign of the first non-zero component of ``q`` (w, x, y, z)."""
    order = q[..., [3, 0, 1, 2]]
    first = np.take_along_axis(order, np.argmax(order != 0.0, axis=-1)[..., None], -1)[..., 0]
    return np.where(first < 0.0, -1.0, 1.0)


def rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotate vectors ``v`` ``(..., 3)`` by unit quaternions ``q`` ``(..., 4)``."""
    q = as_quat(q)
    v = np.asarray(v, dtype=np.float64)
    u = q[..., :3]
    w = q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def to_matrix(q: ArrayLike) -> FloatArray:
    """Rotation matrices ``(..., 3, 3)`` of quaternions ``(..., 4)``.

    The quaternion is used as given, without normalising, as glTF players do (a quantized,
    slightly short quaternion yields a slightly scaled matrix, which is what a viewer shows).
    """
    q = as_quat(q)
    x, y, z, w = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.stack(
        (
            1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
            2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
            2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
        ),
        axis=-1,
    )
    return m.reshape((*q.shape[:-1], 3, 3))


def from_matrix(m: ArrayLike) -> FloatArray:
    """Unit quaternions ``(..., 4)`` of rotation matrices ``(..., 3, 3)`` (Shepperd's method)."""
    m = np.asarray(m, dtype=np.float64)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack(
        (
            np.stack((m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                      m[..., 1, 0] - m[..., 0, 1], 1.0 + tr), axis=-1),
            np.stack((1.0 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0],
                      m[..., 0, 2] + m[..., 2, 0], m[..., 2, 1] - m[..., 1, 2]), axis=-1),
            np.stack((m[..., 0, 1] + m[..., 1, 0], 1.0 - m00 + m11 - m22,
                      m[..., 1, 2] + m[..., 2, 1], m[..., 0, 2] - m[..., 2, 0]), axis=-1),
            np.stack((m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                      1.0 - m00 - m11 + m22, m[..., 1, 0] - m[..., 0, 1]), axis=-1),
        ),
        axis=-2,
    )
    pick = np.argmax(np.stack((tr, m00, m11, m22), axis=-1), axis=-1)
    q = np.take_along_axis(cand, pick[..., None, None], axis=-2)[..., 0, :]
    return ensure_positive_w(normalize(q))


def from_axis_angle(axis: ArrayLike, radians: ArrayLike) -> FloatArray:
    """Quaternions ``(..., 4)`` rotating by ``radians`` about unit ``axis`` ``(..., 3)``."""
    axis = np.asarray(axis, dtype=np.float64)
    half = 0.5 * np.asarray(radians, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    return np.concatenate([axis * np.sin(half)[..., None], np.cos(half)[..., None]], axis=-1)


def from_two_vectors(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Shortest-arc rotation taking direction ``a`` to direction ``b`` (both ``(..., 3)``).

    Half-vector construction: ``h = normalize(a + b)``, ``q = (a x h, a . h)``. Near opposite
    vectors ``a + b`` cancels and loses digits, so there the rotation is built as a half turn
    about ``p`` (the normalised ``a x b``, or any axis perpendicular to ``a`` when that is
    below 1e-9), which takes ``a`` to ``-a``, followed by the small rotation from ``-a`` to ``b``:
    both turn about ``p``, so the product is still the shortest arc.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    near_opposite = np.linalg.norm(a + b, axis=-1) < _OPPOSITE_HALF_VECTOR
    q = _half_vector_rotation(a, b)
    if np.any(near_opposite):
        axb = np.cross(a, b)
        n = np.linalg.norm(axb, axis=-1, keepdims=True)
        basis = np.eye(3)[np.argmin(np.abs(a), axis=-1)]
        perp = np.cross(a, basis)
        perp = perp / np.linalg.norm(perp, axis=-1, keepdims=True)
        p = np.where(n > 1e-9, axb / np.where(n > 1e-9, n, 1.0), perp)
        p = p - np.sum(p * a, axis=-1, keepdims=True) * a  # exactly perpendicular to a
        p = p / np.linalg.norm(p, axis=-1, keepdims=True)
        half_turn = np.concatenate([p, np.zeros_like(p[..., :1])], axis=-1)
        composed = mul(_half_vector_rotation(-a, b), half_turn)
        q = np.where(near_opposite[..., None], composed, q)
    return normalize(q)


_OPPOSITE_HALF_VECTOR = 1e-3  # |a + b| below this: a + b has lost too many digits


def _half_vector_rotation(a: FloatArray, b: FloatArray) -> FloatArray:
    """``(a x h, a . h)`` with ``h = normalize(a + b)``; unit ``a``, ``b`` not opposite."""
    h = a + b
    hn = np.linalg.norm(h, axis=-1, keepdims=True)
    h = h / np.where(hn > 0, hn, 1.0)
    return np.concatenate([np.cross(a, h), np.sum(a * h, axis=-1, keepdims=True)], axis=-1)


def swing_twist(q: ArrayLike, twist_axis: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Split ``q`` into ``swing * twist`` where ``twist`` turns about unit ``twist_axis``.

    Returns ``(swing, twist)``, both ``(..., 4)``, with ``q == mul(swing, twist)`` up to sign.
    """
    q = normalize(q)
    axis = np.asarray(twist_axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    proj = np.sum(q[..., :3] * axis, axis=-1, keepdims=True) * axis
    twist = np.concatenate([np.broadcast_to(proj, q[..., :3].shape), q[..., 3:4]], axis=-1)
    # a swing of 180 degrees leaves the twist undefined (its length -> 0): take none
    degenerate = np.linalg.norm(twist, axis=-1, keepdims=True) < _TWIST_UNDEFINED
    twist = np.where(degenerate, IDENTITY, normalize(np.where(degenerate, IDENTITY, twist)))
    swing = mul(q, conj(twist))
    return swing, twist


def clamp_angle(q: ArrayLike, max_angle: ArrayLike) -> FloatArray:
    """Limit each rotation's angle to ``max_angle`` radians, keeping its axis.

    The constraint from the classic IK texts: when the angle exceeds MAX, scale x, y, z by
    ``sin(MAX/2) / sin(angle/2)`` and set w to ``cos(MAX/2)``.
    """
    q = ensure_positive_w(normalize(q))
    limit = np.asarray(max_angle, dtype=np.float64)
    ang = angle(q)
    over = ang > limit
    s = np.sin(0.5 * ang)
    scale = np.where(over, np.sin(0.5 * limit) / np.where(s > 0, s, 1.0), 1.0)
    xyz = q[..., :3] * scale[..., None]
    w = np.where(over, np.cos(0.5 * limit), q[..., 3])
    return np.concatenate([xyz, w[..., None]], axis=-1)


def twist_angle(q: ArrayLike, axis: ArrayLike = UP) -> FloatArray:
    """Signed angle (rad, ``[-pi, pi)``) of the twist of ``q`` ``(..., 4)`` about unit ``axis``.

    The one twist (yaw, about the default +Y) angle of the package: the swing-twist
    decomposition's twist angle ``2 atan2(x . axis, w)``, wrapped to the half-open ``[-pi, pi)``
    so that ``q`` and ``-q`` (the same rotation) and a half turn either way give one value
    (``-pi``). (The ``w >= 0`` form core/ik had returned both ``pi`` and ``-pi`` for a half
    turn; elsewhere the two agree to 1e-15 rad.) A swing of 180 degrees leaves the twist
    undefined: :func:`twist_series` fills such frames from their neighbours.
    """
    q = normalize(q)
    return _twist(q, np.asarray(axis, dtype=np.float64))


def _twist(q: FloatArray, axis: FloatArray) -> FloatArray:
    """:func:`twist_angle` of unit ``q``."""
    a = 2.0 * np.arctan2(q[..., :3] @ axis, q[..., 3])
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def twist_series(q: ArrayLike, axis: ArrayLike = UP) -> FloatArray:
    """Continuous twist angle (rad) over frames of rotations ``q`` ``(F, 4)`` about ``axis``.

    :func:`twist_angle` per frame, then unwrapped over frames (``numpy.unwrap``), so a turn
    through 180 degrees or several full turns is continuous (steps under 180 degrees per frame
    are followed). Frames whose twist is undefined (a swing of exactly 180 degrees) take the
    angle of the nearest earlier frame (or of the first defined one); all zero when none is.
    """
    q = normalize(q)
    axis = np.asarray(axis, dtype=np.float64)
    valid = np.hypot(q[..., :3] @ axis, q[..., 3]) > _TWIST_SERIES_UNDEFINED
    angles = _twist(q, axis)
    if not valid.any():
        return np.zeros_like(angles)
    if not valid.all():
        idx = np.where(valid, np.arange(len(q)), -1)
        idx = np.maximum.accumulate(idx)
        idx = np.where(idx < 0, int(np.flatnonzero(valid)[0]), idx)
        angles = angles[idx]
    return np.unwrap(angles)


def rotation_log(q: ArrayLike) -> FloatArray:
    """Rotation vectors ``(..., 3)`` (axis x angle, radians, angle <= pi) of quaternions."""
    q = ensure_positive_w(normalize(q))
    v = q[..., :3]
    n = np.linalg.norm(v, axis=-1)
    ang = 2.0 * np.arctan2(n, q[..., 3])
    scale = np.where(n > 1e-12, ang / np.where(n > 1e-12, n, 1.0), 2.0)
    return v * scale[..., None]


def rotation_exp(r: ArrayLike) -> FloatArray:
    """Unit quaternions ``(..., 4)`` of rotation vectors ``(..., 3)`` (radians)."""
    r = np.asarray(r, dtype=np.float64)
    ang = np.linalg.norm(r, axis=-1)
    k = np.where(ang > 1e-12, np.sin(0.5 * ang) / np.where(ang > 1e-12, ang, 1.0), 0.5)
    return np.concatenate([r * k[..., None], np.cos(0.5 * ang)[..., None]], axis=-1)


def rotation_log_near(q: ArrayLike, ref: ArrayLike) -> FloatArray:
    """Rotation vectors ``(..., 3)`` of ``q`` on the branch nearest ``ref`` (``|x - ref|``
    smallest among ``x`` and ``x - 2 pi x / |x|``), so offsets stay continuous past pi."""
    x = rotation_log(q)
    # the axis, scaled first: a near-identity's |x|^2 underflows to a subnormal and loses digits
    m = np.abs(x).max(axis=-1, keepdims=True)
    u = x / np.where(m > 0, m, 1.0)
    n = np.linalg.norm(u, axis=-1, keepdims=True)
    alt = x - 2.0 * np.pi * u / np.where(n > 0, n, 1.0)
    far = np.linalg.norm(x - ref, axis=-1) > np.linalg.norm(alt - ref, axis=-1)
    return np.where(far[..., None], alt, x)


def yaw_rotation(yaw: ArrayLike) -> FloatArray:
    """Rotations ``(..., 4)`` about +Y by ``yaw`` ``(...)`` radians."""
    yaw = np.asarray(yaw, dtype=np.float64)
    return from_axis_angle(np.broadcast_to(UP, (*yaw.shape, 3)), yaw)
