"""Inverse kinematics on joint chains, vectorised over frames.

Two solvers, each returning the solved local rotations with a ``reached`` flag and the residual
distance per frame (:class:`IKResult`):

- :func:`ccd`: cyclic coordinate descent over ``n`` joints with per-joint limits
  (:class:`AngleLimit`, the classic clamp of a joint's turn; :class:`HingeLimit`;
  :class:`SwingTwistLimit`, a cone with a twist range), an iteration cap and a tolerance.
- :func:`two_bone`: the analytic two-bone solve (law of cosines) with a pole vector, an optional
  hinge axis for the middle joint, and softening near full extension.

Python loops run over chain joints and iterations only; every step works on all frames at once.

**A chain** has ``n`` rotating joints, root first, and an end effector:

- ``rotations`` ``(F, n, 4)``: the joints' local rotations (xyzw), the pose the solve starts from;
- ``offsets`` ``(n, 3)`` or ``(F, n, 3)``: ``offsets[k]`` is the position of joint ``k + 1`` (for
  ``k = n - 1``, of the effector) in joint ``k``'s frame, with the joints' uniform scales folded
  in (``s_0 ... s_k`` times the child's local translation);
- ``root`` ``(3,)`` or ``(F, 3)``: the position of joint 0, in *chain space*, the frame the
  target is given in;
- ``parent`` ``(4,)`` or ``(F, 4)``, optional: the rotation of joint 0's parent frame relative to
  chain space (identity when the target is already in the parent's local space).

So joint ``k``'s world rotation is ``G_k = parent * r_0 * ... * r_k`` and joint ``k + 1`` sits at
``p_k + G_k offsets[k]`` (:func:`forward`). Lengths are in chain-space units (scene units when the
pass works in the parent's space of an unscaled rig); angles are radians.

**CCD steps.** Joints are visited from the effector's parent toward the root. The classic step
(*aim*, the seed's) turns joint ``j`` so that the effector points at the target: smooth in the
target, but slow to converge (about 70% of random 2-4 joint targets within 16 sweeps). The *reach*
step does that only at the root; every other joint ``j`` turns, in the plane of its parent joint,
itself and the effector, so that the effector's distance to joint ``j - 1`` equals the target's;
the parent's turn keeps that distance, so when each step is feasible one sweep lands on the target
(the law of cosines joint by joint; an unlimited 2-joint chain is solved exactly, like
:func:`two_bone`). The default ``step="auto"`` runs :data:`AIM_SWEEPS` aim sweeps first (they
carry most of the correction smoothly) and finishes with reach sweeps (a small correction, far
from the straight-chain singularity). Reach requests of joints above joint 1 only prepare their
parent's reach, so they ease near the ends of their range (:data:`REACH_SOFTEN`) instead of
saturating, and a straight joint always bends the same way: the solve stays a smooth function
of the target (halving the target's step halves the joints' largest per-frame turn on a moving
target in the tests). A frame whose sweep does not improve moves on to the next
kind (aim, reach, aim again from its best pose, stop). The best pose seen is returned. An
unlimited chain whose target is out of reach is set straight toward it directly. Joints
limited to a hinge get their step about the hinge axis; other limits are applied to each joint
right after its step.

**Limits** constrain ``delta = conj(reference) * local`` (``reference`` defaults to identity:
the local rotation itself; passes use the rest pose or the animated pose). The input pose is
projected onto the limits first, so returned rotations always satisfy them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from animtool.core import quat
from animtool.core.quat import twist_angle

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

DEFAULT_TOLERANCE = 1e-5  # fraction of the chain length (sum of offset lengths): 9 um on 0.9 m
DEFAULT_MAX_ITERATIONS = 16  # CCD sweeps (Unreal's CCDIK docs: "values between 4 and 16")
STEPS = ("auto", "reach", "aim")
REACH_SOFTEN = 0.9  # cosine where reach steps of joints above joint 1 start easing (26 deg)
AIM_SWEEPS = 4  # with step "auto": classic aim sweeps before reach sweeps finish the solve
_TINY = 1e-12  # relative length below which a direction is undefined (dimensionless)
_IMPROVE = 1e-9  # a sweep counts as progress when it cuts the residual by this fraction


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class IKResult:
    """What a solve returns.

    Attributes:
        rotations: ``(F, n, 4)`` solved local rotations of the chain joints (xyzw, unit).
        reached: ``(F,)`` True where the effector ends within the tolerance of the target.
        residual: ``(F,)`` distance from the effector to the target, chain-space units.
        iterations: ``(F,)`` CCD sweeps run per frame (1 for :func:`two_bone`).
        tolerance: ``(F,)`` the tolerance used per frame, chain-space units.
    """

    rotations: FloatArray
    reached: BoolArray
    residual: FloatArray
    iterations: IntArray
    tolerance: FloatArray


# ---------------------------------------------------------------------------- limits
def _unit_axis(axis: ArrayLike, what: str) -> FloatArray:
    a = np.asarray(axis, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or not np.linalg.norm(a) > 0:
        raise ValueError(f"{what}: expected a finite non-zero 3-vector, got {axis!r}")
    a = a / np.linalg.norm(a)
    a.flags.writeable = False
    return a


def _check_range(lo: float, hi: float, what: str) -> None:
    if not (np.isfinite(lo) and np.isfinite(hi) and -np.pi <= lo <= hi <= np.pi):
        raise ValueError(f"{what}: expected -pi <= min <= max <= pi radians, got [{lo!r}, {hi!r}]")


def _wrap(a: FloatArray) -> FloatArray:
    """Angles wrapped to ``[-pi, pi)``."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def _clamp_circular(a: FloatArray, lo: float, hi: float) -> FloatArray:
    """Angles ``a`` in ``[-pi, pi]`` moved to the nearer end of ``[lo, hi]`` when outside it."""
    if lo <= -np.pi and hi >= np.pi:
        return a
    inside = (a >= lo) & (a <= hi)
    to_lo = np.abs(_wrap(lo - a))
    to_hi = np.abs(_wrap(a - hi))
    return np.where(inside, a, np.where(to_lo <= to_hi, lo, hi))


def _range_excess(a: FloatArray, lo: float, hi: float) -> FloatArray:
    inside = (a >= lo) & (a <= hi)
    return np.where(inside, 0.0, np.minimum(np.abs(_wrap(lo - a)), np.abs(_wrap(a - hi))))


@dataclass(frozen=True)
class AngleLimit:
    """The classic IK constraint: a joint turns at most ``max_angle`` radians from its reference.

    Projection keeps the rotation's axis and clamps its angle (:func:`quat.clamp_angle`: scale
    x, y, z by ``sin(MAX/2) / sin(angle/2)`` and set w to ``cos(MAX/2)``).
    """

    max_angle: float  # rad, in [0, pi]

    def __post_init__(self) -> None:
        if not (np.isfinite(self.max_angle) and 0.0 <= self.max_angle <= np.pi):
            raise ValueError(f"AngleLimit: expected 0 <= max_angle <= pi radians, "
                             f"got {self.max_angle!r}")

    def project(self, delta: FloatArray) -> FloatArray:
        """The nearest allowed rotation (same axis) for each ``delta`` ``(..., 4)``."""
        return quat.clamp_angle(delta, self.max_angle)

    def excess(self, delta: FloatArray) -> FloatArray:
        """``(...)`` radians by which each ``delta`` exceeds the limit (0 when within)."""
        return np.maximum(quat.angle(delta) - self.max_angle, 0.0)


@dataclass(frozen=True)
class HingeLimit:
    """A hinge: the joint turns only about ``axis`` (reference frame), by an angle in range.

    Projection keeps the twist about the axis (swing-twist decomposition) and clamps its signed
    angle to ``[min_angle, max_angle]`` radians (the nearer end, on the circle).
    """

    axis: tuple[float, float, float]
    min_angle: float = -np.pi  # rad
    max_angle: float = np.pi  # rad

    def __post_init__(self) -> None:
        object.__setattr__(self, "axis", tuple(float(v) for v in _unit_axis(self.axis,
                                                                            "HingeLimit axis")))
        _check_range(self.min_angle, self.max_angle, "HingeLimit")

    @property
    def unit_axis(self) -> FloatArray:
        return np.asarray(self.axis)

    def project(self, delta: FloatArray) -> FloatArray:
        a = _clamp_circular(twist_angle(delta, self.unit_axis), self.min_angle, self.max_angle)
        return quat.from_axis_angle(np.broadcast_to(self.unit_axis, (*a.shape, 3)), a)

    def excess(self, delta: FloatArray) -> FloatArray:
        """Swing off the axis plus the twist angle outside the range, radians."""
        swing, _ = quat.swing_twist(delta, self.unit_axis)
        a = twist_angle(delta, self.unit_axis)
        return quat.angle(swing) + _range_excess(a, self.min_angle, self.max_angle)


@dataclass(frozen=True)
class SwingTwistLimit:
    """A cone with a twist range: ``delta = swing * twist`` about ``twist_axis`` (the bone's
    axis, reference frame); the swing's angle is at most ``max_swing`` and the twist's signed
    angle lies in ``[min_twist, max_twist]`` (radians)."""

    twist_axis: tuple[float, float, float]
    max_swing: float  # rad, in [0, pi]
    min_twist: float = -np.pi  # rad
    max_twist: float = np.pi  # rad

    def __post_init__(self) -> None:
        object.__setattr__(self, "twist_axis", tuple(
            float(v) for v in _unit_axis(self.twist_axis, "SwingTwistLimit twist_axis")))
        if not (np.isfinite(self.max_swing) and 0.0 <= self.max_swing <= np.pi):
            raise ValueError(f"SwingTwistLimit: expected 0 <= max_swing <= pi radians, "
                             f"got {self.max_swing!r}")
        _check_range(self.min_twist, self.max_twist, "SwingTwistLimit twist")

    @property
    def unit_axis(self) -> FloatArray:
        return np.asarray(self.twist_axis)

    def project(self, delta: FloatArray) -> FloatArray:
        swing, twist = quat.swing_twist(delta, self.unit_axis)
        swing = quat.clamp_angle(swing, self.max_swing)
        a = _clamp_circular(twist_angle(twist, self.unit_axis), self.min_twist, self.max_twist)
        twist = quat.from_axis_angle(np.broadcast_to(self.unit_axis, (*a.shape, 3)), a)
        return quat.mul(swing, twist)

    def excess(self, delta: FloatArray) -> FloatArray:
        swing, twist = quat.swing_twist(delta, self.unit_axis)
        a = twist_angle(twist, self.unit_axis)
        return (np.maximum(quat.angle(swing) - self.max_swing, 0.0)
                + _range_excess(a, self.min_twist, self.max_twist))


Limit = AngleLimit | HingeLimit | SwingTwistLimit


def limit_excess(rotations: ArrayLike, limits: Sequence[Limit | None],
                 reference: ArrayLike | None = None) -> FloatArray:
    """``(F, n)`` radians by which each joint's rotation exceeds its limit (0 when within)."""
    r = quat.as_quat(rotations)
    n = r.shape[-2]
    ref = _reference(reference, r.shape[:-2], n)
    out = np.zeros(r.shape[:-1])
    for k, lim in enumerate(limits):
        if lim is not None:
            out[..., k] = lim.excess(quat.mul(quat.conj(ref[..., k, :]), r[..., k, :]))
    return out


def _reference(reference: ArrayLike | None, lead: tuple[int, ...], n: int) -> FloatArray:
    if reference is None:
        return np.broadcast_to(quat.IDENTITY, (*lead, n, 4))
    ref = quat.normalize(reference)
    if ref.shape[-2:] != (n, 4):
        raise ValueError(f"Expected reference of shape (n, 4) or (F, n, 4) with n={n}, "
                         f"got {ref.shape}")
    return np.broadcast_to(ref, (*lead, n, 4))


# ---------------------------------------------------------------------------- the chain
def _optional(name: str, a: ArrayLike | None, frames: int, width: int) -> FloatArray | None:
    return None if a is None else _vectors(name, a, frames, width)


def _vectors(name: str, a: ArrayLike, frames: int, width: int) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape == (width,):
        arr = np.broadcast_to(arr, (frames, width))
    if arr.shape != (frames, width):
        raise ValueError(f"Expected {name} of shape ({width},) or ({frames}, {width}), "
                         f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Expected finite {name}")
    return arr


def _prepare(rotations: ArrayLike, offsets: ArrayLike, root: ArrayLike, target: ArrayLike,
             parent: ArrayLike | None) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray,
                                                FloatArray]:
    r = np.asarray(rotations, dtype=np.float64)
    if r.ndim == 2:
        r = r[None]
    if r.ndim != 3 or r.shape[-1] != 4 or r.shape[1] < 1:
        raise ValueError(f"Expected rotations of shape (F, n, 4) with n >= 1, got {r.shape}")
    n = r.shape[1]
    e = np.asarray(offsets, dtype=np.float64)
    if e.shape == (n, 3):
        e = e[None]
    tgt = np.asarray(target, dtype=np.float64)
    frames = max(r.shape[0], e.shape[0] if e.ndim == 3 else 1,
                 tgt.shape[0] if tgt.ndim == 2 else 1)
    if r.shape[0] == 1:
        r = np.broadcast_to(r, (frames, n, 4))
    if r.shape[0] != frames:
        raise ValueError(f"Expected rotations for {frames} frames, got {r.shape}")
    if e.ndim != 3 or e.shape[1:] != (n, 3) or e.shape[0] not in (1, frames):
        raise ValueError(f"Expected offsets of shape ({n}, 3) or ({frames}, {n}, 3), "
                         f"got {np.shape(offsets)}")
    if not np.all(np.isfinite(e)) or not np.all(np.isfinite(r)):
        raise ValueError("Expected finite rotations and offsets")
    e = np.broadcast_to(e, (frames, n, 3))
    p0 = _vectors("root", root, frames, 3)
    t = _vectors("target", tgt, frames, 3)
    par = _optional("parent", parent, frames, 4)
    par = np.broadcast_to(quat.IDENTITY, (frames, 4)) if par is None else quat.normalize(par)
    return quat.normalize(r), e, p0, t, par


def forward(rotations: ArrayLike, offsets: ArrayLike, root: ArrayLike,
            parent: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """Chain forward kinematics: ``(positions (F, n + 1, 3), world rotations (F, n, 4))``.

    ``positions[:, k]`` is joint ``k`` (``positions[:, n]`` the effector), in chain space.
    """
    r = quat.as_quat(rotations)
    if r.ndim == 2:
        r = r[None]
    f, n = r.shape[:2]
    e = np.broadcast_to(np.asarray(offsets, dtype=np.float64), (f, n, 3))
    p = np.broadcast_to(np.asarray(root, dtype=np.float64), (f, 3))
    g = (np.broadcast_to(quat.IDENTITY, (f, 4)) if parent is None
         else np.broadcast_to(quat.as_quat(parent), (f, 4)))
    pos = np.zeros((f, n + 1, 3))
    rot = np.zeros((f, n, 4))
    pos[:, 0] = p
    for k in range(n):
        g = quat.mul(g, r[:, k])
        rot[:, k] = g
        pos[:, k + 1] = pos[:, k] + quat.rotate(g, e[:, k])
    return pos, rot


def chain_length(offsets: ArrayLike) -> FloatArray:
    """``(F,)`` or scalar: the chain's full reach, the sum of its offset lengths."""
    return np.linalg.norm(np.asarray(offsets, dtype=np.float64), axis=-1).sum(axis=-1)


def _tolerance(tolerance: float | ArrayLike | None, length: FloatArray) -> FloatArray:
    if tolerance is None:
        return DEFAULT_TOLERANCE * length
    tol = np.broadcast_to(np.asarray(tolerance, dtype=np.float64), length.shape)
    if not np.all(np.isfinite(tol)) or np.any(tol < 0):
        raise ValueError(f"Expected a finite tolerance >= 0, got {tolerance!r}")
    return tol


# ---------------------------------------------------------------------------- vector helpers
def _norm(v: FloatArray) -> FloatArray:
    return np.linalg.norm(v, axis=-1)


def _unit(v: FloatArray) -> FloatArray:
    n = _norm(v)[..., None]
    return v / np.where(n > 0.0, n, 1.0)


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.sum(a * b, axis=-1)


def _perpendicular(v: FloatArray) -> FloatArray:
    """A unit vector perpendicular to each ``v`` (any, stable: crossed with its least axis)."""
    basis = np.eye(3)[np.argmin(np.abs(v), axis=-1)]
    return _unit(np.cross(v, basis))


def _about(axis: FloatArray, angle: FloatArray) -> FloatArray:
    """Rotations ``(F, 4)`` by ``angle`` about unit ``axis`` ``(F, 3)``."""
    half = 0.5 * angle
    return np.concatenate([axis * np.sin(half)[..., None], np.cos(half)[..., None]], axis=-1)


def _signed_angle(a: FloatArray, b: FloatArray, axis: FloatArray) -> FloatArray:
    """Angle turning ``a`` to ``b`` about ``axis`` (both taken in the plane normal to it)."""
    return np.arctan2(_dot(axis, np.cross(a, b)), _dot(a, b))


def _aim_rotation(v: FloatArray, w: FloatArray, axis: FloatArray | None) -> FloatArray:
    """The turn taking direction ``v`` to ``w`` ``(F, 3)``: shortest arc, or about ``axis``.

    Identity where either vector (or its projection normal to ``axis``) vanishes.
    """
    scale = np.maximum(_norm(v), _norm(w))
    if axis is None:
        ok = (_norm(v) > _TINY * scale) & (_norm(w) > _TINY * scale)
        safe_v = np.where(ok[:, None], v, 1.0)
        safe_w = np.where(ok[:, None], w, 1.0)
        return np.where(ok[:, None], quat.from_two_vectors(safe_v, safe_w), quat.IDENTITY)
    vp = v - _dot(v, axis)[:, None] * axis
    wp = w - _dot(w, axis)[:, None] * axis
    ok = (_norm(vp) > _TINY * scale) & (_norm(wp) > _TINY * scale)
    return _about(axis, np.where(ok, _signed_angle(vp, wp, axis), 0.0))


def _angle_for_distance(w: FloatArray, v: FloatArray, axis: FloatArray,
                        distance: FloatArray, soft: float = 1.0,
                        prefer: float = 1.0) -> FloatArray:
    """The smallest turn ``delta`` of ``v`` about unit ``axis`` making ``|w + R v| = distance``.

    ``|w + R(axis, delta) v|^2 = |w|^2 + |v|^2 + 2 (A + B cos delta + C sin delta)``, with ``A,
    B, C`` the dot products of ``w`` with the parts of ``v`` along the axis, normal to it, and
    that normal part turned a quarter about the axis. When no angle gives ``distance`` the
    nearest reachable one is returned (the chain straightens or folds as far as it can). With
    ``soft < 1`` the cosine of the turn is softened beyond ``+-soft`` (:func:`soft_distance`'s
    curve), so requests near or past the ends of the range ease toward them instead of
    saturating: the turn stays a smooth function of ``distance``.
    """
    v_par = _dot(v, axis)[:, None] * axis
    v_perp = v - v_par
    a = _dot(w, v_par)
    b = _dot(w, v_perp)
    c = _dot(w, np.cross(axis, v_perp))
    k = 0.5 * (distance**2 - _dot(w, w) - _dot(v, v))
    rho = np.hypot(b, c)
    ok = rho > _TINY * np.maximum(_dot(w, w), _dot(v, v))
    phi = np.arctan2(c, b)
    cos_arg = (k - a) / np.where(ok, rho, 1.0)
    if soft < 1.0:
        # the easing starts at +-soft, or further out where the current pose already is, so
        # a request for the current distance is the current pose (no turn)
        now = np.where(ok, np.cos(phi), 0.0)  # the cosine at no turn
        hi = np.maximum(soft, np.minimum(now, 1.0))
        lo = np.maximum(soft, np.minimum(-now, 1.0))
        cos_arg = np.where(cos_arg > hi, _soft(cos_arg, hi), cos_arg)
        cos_arg = np.where(cos_arg < -lo, -_soft(-cos_arg, lo), cos_arg)
    cos_arg = np.clip(cos_arg, -1.0, 1.0)
    spread = np.arccos(cos_arg)
    d1 = _wrap(phi + spread)
    d2 = _wrap(phi - spread)
    # the smaller turn; on a tie (the chain straight or folded: both ways are as far), the one
    # whose sign is ``prefer``, so a straight input bends the same way on every frame
    tie = np.abs(np.abs(d1) - np.abs(d2)) <= 1e-9
    pick = np.where(tie, np.where(prefer * d1 >= prefer * d2, d1, d2),
                    np.where(np.abs(d1) < np.abs(d2), d1, d2))
    return np.where(ok, pick, 0.0)


def _soft(x: FloatArray, knee: FloatArray) -> FloatArray:
    """``x > knee`` eased toward 1: ``knee + (1 - knee)(1 - exp(-(x - knee) / (1 - knee)))``."""
    band = np.maximum(1.0 - knee, 1e-300)
    return knee + band * (1.0 - np.exp(-np.maximum(x - knee, 0.0) / band))


def _bend_axis(w: FloatArray, v: FloatArray, hint: FloatArray) -> FloatArray:
    """Unit normal of the plane of ``w`` and ``v``; where they are parallel, of ``w`` and
    ``hint``; failing that, any normal of ``w``."""
    n = np.cross(w, v)
    scale = _norm(w) * np.maximum(_norm(v), _norm(hint))
    flat = _norm(n) <= 1e-9 * scale
    n = np.where(flat[:, None], np.cross(w, hint), n)
    still = _norm(n) <= 1e-9 * scale
    n = np.where(still[:, None], _perpendicular(np.where(_norm(w)[:, None] > 0, w, v + hint)), n)
    return _unit(n)


# ---------------------------------------------------------------------------- CCD
def ccd(
    rotations: ArrayLike,
    offsets: ArrayLike,
    root: ArrayLike,
    target: ArrayLike,
    *,
    parent: ArrayLike | None = None,
    limits: Sequence[Limit | None] | None = None,
    reference: ArrayLike | None = None,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    tolerance: float | ArrayLike | None = None,
    max_step: float | None = None,
    step: str = "auto",
) -> IKResult:
    """Cyclic coordinate descent IK for a chain of ``n >= 1`` joints (see the module doc).

    Args:
        rotations, offsets, root, target, parent: the chain and the target (module doc).
        limits: per joint a :class:`AngleLimit`, :class:`HingeLimit`, :class:`SwingTwistLimit`
            or ``None`` (free); ``None`` for all free.
        reference: ``(n, 4)`` or ``(F, n, 4)``: limits constrain ``conj(reference) * local``
            (default identity).
        max_iterations: sweeps over the chain at most (default 16).
        tolerance: a frame is done when the effector is within this distance of the target,
            chain-space units (default 1e-5 x the chain length).
        max_step: the seed's clamp on each step: a joint turns at most this many radians per
            visit (``None``: unclamped).
        step: ``"auto"`` (default: :data:`AIM_SWEEPS` aim sweeps, then reach sweeps),
            ``"reach"`` (reach sweeps only: fewest sweeps) or ``"aim"`` (the classic step at
            every joint: smooth, but slow to converge).

    Returns:
        :class:`IKResult`; the best pose found per frame.
    """
    r, e, p0, t, par = _prepare(rotations, offsets, root, target, parent)
    frames, n = r.shape[:2]
    lims = _limits(limits, n)
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int | np.integer) \
            or max_iterations < 0:
        raise ValueError(f"Expected max_iterations >= 0, got {max_iterations!r}")
    if step not in STEPS:
        raise ValueError(f"Expected step in {STEPS}, got {step!r}")
    if max_step is not None and not (np.isfinite(max_step) and 0.0 < max_step <= np.pi):
        raise ValueError(f"Expected 0 < max_step <= pi radians, got {max_step!r}")
    ref = np.ascontiguousarray(_reference(reference, (frames,), n))
    r = _project_all(r.copy(), lims, ref)
    tol = _tolerance(tolerance, chain_length(e))

    iterations = np.zeros(frames, dtype=np.int64)
    length = chain_length(e)
    far = np.zeros(frames, dtype=bool)
    if all(lim is None for lim in lims):  # out of reach: the straight chain toward the target
        far = _norm(t - p0) >= length
        if far.any():
            r[far] = _straighten(r[far], e[far], p0[far], par[far], t[far])
            iterations[far] = 1
    pos, _ = forward(r, e, p0, par)
    best = r.copy()
    best_res = _norm(pos[:, n] - t)
    # per frame: 0 aim sweeps (the first AIM_SWEEPS with step "auto"), 1 reach, 2 aim again
    state = np.full(frames, {"auto": 0, "reach": 1, "aim": 2}[step], dtype=np.int64)
    active = np.flatnonzero((best_res > tol) & ~far)
    for sweep in range(max_iterations):
        if active.size == 0:
            break
        if step == "auto" and sweep == AIM_SWEEPS:
            state[state == 0] = 1
        trial, eff = _sweep(r[active], e[active], p0[active], par[active], t[active], lims,
                            ref[active], state[active] == 1, max_step)
        res = _norm(eff - t[active])
        iterations[active] += 1
        better = res < best_res[active] * (1.0 - _IMPROVE)
        keep = active[better]
        best[keep] = trial[better]
        best_res[keep] = res[better]
        r[keep] = trial[better]
        # no progress: aim -> reach -> aim from the best pose -> stop
        stuck = active[~better]
        state[stuck] += 1
        r[stuck] = best[stuck]
        done = (best_res[active] <= tol[active]) | (state[active] > 2)
        active = active[~done]
    pos, _ = forward(best, e, p0, par)  # the residual of the returned pose, not the tracked one
    res = _norm(pos[:, n] - t)
    return IKResult(best, res <= tol, res, iterations, tol)


def _straighten(r: FloatArray, e: FloatArray, p0: FloatArray, par: FloatArray,
                t: FloatArray) -> FloatArray:
    """The chain turned joint by joint (root first, shortest arcs) to lie straight along the
    line from its root to the target: the closest pose to a target out of reach."""
    r = r.copy()
    u = t - p0
    g = par
    for k in range(r.shape[1]):
        gk = quat.mul(g, r[:, k])
        turn = _aim_rotation(quat.rotate(gk, e[:, k]), u, None)
        r[:, k] = quat.normalize(quat.mul(quat.conj(g), quat.mul(turn, gk)))
        g = quat.mul(g, r[:, k])
    return r


def _limits(limits: Sequence[Limit | None] | None, n: int) -> list[Limit | None]:
    if limits is None:
        return [None] * n
    lims = list(limits)
    if len(lims) != n:
        raise ValueError(f"Expected {n} limits (one per joint, None for free), got {len(lims)}")
    for lim in lims:
        if lim is not None and not isinstance(lim, AngleLimit | HingeLimit | SwingTwistLimit):
            raise ValueError(f"Expected AngleLimit, HingeLimit, SwingTwistLimit or None, "
                             f"got {type(lim).__name__}")
    return lims


def _project(rk: FloatArray, lim: Limit | None, refk: FloatArray) -> FloatArray:
    if lim is None:
        return quat.normalize(rk)
    return quat.normalize(quat.mul(refk, lim.project(quat.mul(quat.conj(refk), rk))))


def _project_all(r: FloatArray, lims: list[Limit | None], ref: FloatArray) -> FloatArray:
    for k, lim in enumerate(lims):
        if lim is not None:
            r[:, k] = _project(r[:, k], lim, ref[:, k])
    return r


def _sweep(r: FloatArray, e: FloatArray, p0: FloatArray, par: FloatArray, t: FloatArray,
           lims: list[Limit | None], ref: FloatArray, reach: BoolArray,
           max_step: float | None) -> tuple[FloatArray, FloatArray]:
    """One CCD pass from the effector's parent to the root: ``(rotations, effector)``."""
    r = r.copy()
    n = r.shape[1]
    g = [par]  # g[k]: world rotation of joint k's parent frame; g[k + 1]: of joint k
    pos = [p0]
    for k in range(n):
        g.append(quat.mul(g[k], r[:, k]))
        pos.append(pos[k] + quat.rotate(g[k + 1], e[:, k]))
    eff = pos[n]
    for j in range(n - 1, -1, -1):
        pj = pos[j]
        v = eff - pj
        lim = lims[j]
        axis = (quat.rotate(quat.mul(g[j], ref[:, j]), np.broadcast_to(lim.unit_axis, v.shape))
                if isinstance(lim, HingeLimit) else None)
        turn = _aim_rotation(v, t - pj, axis)
        if j > 0 and reach.any() and not isinstance(lims[j - 1], HingeLimit):
            w = pj - pos[j - 1]
            ok = reach & (_norm(w) > _TINY * _norm(v))
            if ok.any():
                bend = axis if axis is not None else _bend_axis(w, v, t - pj)
                # joints above joint 1 only prepare the reach of their parent: their requests
                # are softened near the ends of their range (no saturating, no kinks)
                delta = _angle_for_distance(w, v, bend, _norm(t - pos[j - 1]),
                                            REACH_SOFTEN if j > 1 else 1.0)
                turn = np.where(ok[:, None], _about(bend, delta), turn)
        if max_step is not None:
            turn = quat.clamp_angle(turn, max_step)
        old = g[j + 1]
        rj = _project(quat.mul(quat.conj(g[j]), quat.mul(turn, old)), lim, ref[:, j])
        r[:, j] = rj
        eff = pj + quat.rotate(quat.mul(quat.mul(g[j], rj), quat.conj(old)), v)
    return r, eff


# ---------------------------------------------------------------------------- two-bone
def soft_distance(distance: ArrayLike, length: ArrayLike, soften: float) -> FloatArray:
    """The distance a softened two-bone chain reaches for a target at ``distance``.

    Soft IK: below ``soften x length`` targets are reached; beyond, the reach approaches the full
    ``length`` exponentially (``ds + (L - ds)(1 - exp(-(d - ds) / (L - ds)))``, continuous with a
    continuous slope), so the knee straightens smoothly instead of snapping ("knee pop") as the
    target crosses full extension. ``soften = 1`` turns it off.
    """
    d = np.asarray(distance, dtype=np.float64)
    big = np.asarray(length, dtype=np.float64)
    if soften >= 1.0:
        return np.minimum(d, big)
    start = soften * big
    band = np.maximum(big - start, np.finfo(float).tiny)
    soft = start + band * (1.0 - np.exp(-(d - start) / band))
    return np.where(d > start, soft, d)


def two_bone(
    rotations: ArrayLike,
    offsets: ArrayLike,
    root: ArrayLike,
    target: ArrayLike,
    *,
    parent: ArrayLike | None = None,
    pole: ArrayLike | None = None,
    mid_axis: ArrayLike | None = None,
    soften: float = 1.0,
    tolerance: float | ArrayLike | None = None,
) -> IKResult:
    """Analytic two-bone IK (upper joint, middle joint, effector), vectorised over frames.

    1. Soften the target distance (:func:`soft_distance`) and clamp it to the chain's range.
    2. Turn the middle joint about its bend axis so the effector lies at that distance from
       the upper joint: the axis is ``mid_axis`` (a hinge, in the middle joint's local frame)
       when given, else the normal of the current bend plane (closed form, smallest turn).
    3. Turn the upper joint (shortest arc) so the effector lies on the line to the target.
    4. Twist the upper joint about that line so the middle joint lies in the plane of the line
       and ``pole`` (a direction in chain space), on the pole's side. Without a pole the bend
       plane of the input pose is carried along the shortest arc from the input effector's
       direction to the target's, so the knee keeps pointing where the animation pointed it.

    Args:
        rotations: ``(F, 2, 4)`` local rotations of the upper and middle joints.
        offsets: ``(2, 3)`` or ``(F, 2, 3)``: the middle joint in the upper joint's frame, the
            effector in the middle joint's frame (scales folded in).
        root, target, parent: as for :func:`ccd` (module doc).
        pole: ``(3,)`` or ``(F, 3)`` direction the middle joint should bend toward, or ``None``.
        mid_axis: ``(3,)`` or ``(F, 3)`` the middle joint's hinge axis in its local frame,
            oriented so that a positive turn about it bends the joint (a straight input chain
            bends that way).
        soften: fraction of the full reach where softening starts, ``(0, 1]`` (1: off).
        tolerance: ``reached`` threshold, chain-space units (default 1e-5 x chain length).

    Targets out of reach end with the chain straight (or folded) along the line to the target
    and ``reached`` False. Degenerate cases (target at the upper joint, pole along the line to
    the target) keep the corresponding turn at identity; they never give NaN.
    """
    r, e, a, t, par = _prepare(rotations, offsets, root, target, parent)
    frames = r.shape[0]
    if r.shape[1] != 2:
        raise ValueError(f"Expected 2 joints for two_bone, got {r.shape[1]}")
    if not (np.isfinite(soften) and 0.0 < soften <= 1.0):
        raise ValueError(f"Expected 0 < soften <= 1, got {soften!r}")
    pole_v = _optional("pole", pole, frames, 3)
    axis_v = _optional("mid_axis", mid_axis, frames, 3)
    if axis_v is not None and np.any(_norm(axis_v) == 0):
        raise ValueError("Expected a non-zero mid_axis")
    length = chain_length(e)
    tol = _tolerance(tolerance, length)

    g0 = quat.mul(par, r[:, 0])
    b = a + quat.rotate(g0, e[:, 0])
    g1 = quat.mul(g0, r[:, 1])
    c = b + quat.rotate(g1, e[:, 1])
    l1, l2 = _norm(e[:, 0]), _norm(e[:, 1])
    to_t = t - a
    dist = _norm(to_t)
    want = np.clip(soft_distance(dist, l1 + l2, soften), np.abs(l1 - l2), l1 + l2)

    # 2. the middle joint
    w, v = b - a, c - b
    if axis_v is not None:
        bend = _unit(quat.rotate(g1, axis_v))
    else:
        hint = to_t if pole_v is None else pole_v
        bend = _bend_axis(w, v, hint)
    # a straight input bends by a positive turn about mid_axis, else with the knee toward the pole
    # (without one: toward the target)
    delta = _angle_for_distance(w, v, bend, want, prefer=1.0 if axis_v is not None else -1.0)
    turn_mid = _about(bend, delta)
    r1 = quat.normalize(quat.mul(quat.conj(g0), quat.mul(turn_mid, g1)))
    c2 = b + quat.rotate(turn_mid, v)

    # 3. aim the upper joint, 4. twist toward the pole
    aim = _aim_rotation(c2 - a, to_t, None)
    u = _unit(to_t)
    knee = quat.rotate(aim, w)
    if pole_v is None:
        orig = c - a
        carry = _aim_rotation(orig, to_t, None)
        wp = w - _dot(w, _unit(orig))[:, None] * _unit(orig)
        hint_dir = quat.rotate(carry, wp)
    else:
        hint_dir = pole_v
    kp = knee - _dot(knee, u)[:, None] * u
    hp = hint_dir - _dot(hint_dir, u)[:, None] * u
    scale = np.maximum(_norm(w), 1e-300)
    ok = (dist > _TINY * length) & (_norm(kp) > 1e-9 * scale) \
        & (_norm(hp) > 1e-9 * np.maximum(_norm(hint_dir), 1e-300))
    twist = _about(u, np.where(ok, _signed_angle(kp, hp, u), 0.0))
    r0 = quat.normalize(quat.mul(quat.conj(par), quat.mul(twist, quat.mul(aim, g0))))

    out = np.stack([r0, r1], axis=1)
    pos, _ = forward(out, e, a, par)
    res = _norm(pos[:, 2] - t)
    return IKResult(out, res <= tol, res, np.ones(frames, dtype=np.int64), tol)


# ---------------------------------------------------------------------------- blending
def blend(original: ArrayLike, solved: ArrayLike, weight: ArrayLike) -> FloatArray:
    """``slerp(original, solved, weight)`` per frame: rotations ``(F, n, 4)``, weight ``(F,)``
    in [0, 1] (0 keeps the input, 1 the solve)."""
    a = quat.normalize(original)
    b = quat.normalize(solved)
    w = np.asarray(weight, dtype=np.float64)
    w = np.broadcast_to(w.reshape(w.shape + (1,) * (a.ndim - 1 - w.ndim)), a.shape[:-1])
    out = quat.slerp(a, b, w)
    return np.where((w >= 1.0)[..., None], b, np.where((w <= 0.0)[..., None], a, out))


__all__ = [
    "DEFAULT_MAX_ITERATIONS",
    "DEFAULT_TOLERANCE",
    "STEPS",
    "AngleLimit",
    "HingeLimit",
    "IKResult",
    "Limit",
    "SwingTwistLimit",
    "blend",
    "ccd",
    "chain_length",
    "forward",
    "limit_excess",
    "soft_distance",
    "twist_angle",
    "two_bone",
]
