"""Properties of animtool.core.quat (xyzw, Hamilton product, double-cover aware comparisons)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from core.core_helpers import (
    PROP,
    assert_quat_close,
    params01,
    quat_batches,
    unit,
    unit_quats,
    unit_vectors,
)
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from animtool.core import quat

ATOL = 1e-12  # dimensionless (quaternion components / radians), double-precision round-off


# ------------------------------------------------------------------------- helpers themselves
def test_assert_quat_close_is_double_cover_aware():
    q = unit(np.array([0.1, -0.2, 0.3, 0.9]))
    assert_quat_close(q, -q, atol=0.0)
    assert_quat_close(np.stack([q, -q]), np.stack([-q, q]), atol=0.0)
    with pytest.raises(AssertionError, match="differ"):
        assert_quat_close(q, q[[1, 0, 2, 3]], atol=1e-6)
    with pytest.raises(AssertionError):
        assert_quat_close(np.array([np.nan, 0, 0, 1.0]), quat.IDENTITY)


def test_identity_constant_is_read_only():
    with pytest.raises(ValueError):
        quat.IDENTITY[0] = 1.0


# ------------------------------------------------------------------------- normalize
@PROP
@given(hnp.arrays(np.float64, (3, 4), elements=st.floats(-1e6, 1e6)))
def test_normalize_unit_length_same_direction(q):
    n = np.linalg.norm(q, axis=-1)
    out = quat.normalize(q)
    ok = n > 1e-6
    np.testing.assert_allclose(np.linalg.norm(out[ok], axis=-1), 1.0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(out[ok] * n[ok, None], q[ok], rtol=1e-12, atol=1e-9)
    assert np.all(np.isfinite(out))


def test_normalize_zero_gives_identity_never_nan():
    q = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 2.0, 0.0], [-0.0, 0.0, -0.0, 0.0]])
    with np.errstate(divide="raise", invalid="raise"):  # no 0/0 warnings either
        out = quat.normalize(q)
    np.testing.assert_array_equal(out, [[0, 0, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1]])


def test_normalize_broadcasts_and_keeps_shape():
    q = np.zeros((2, 3, 4))
    q[..., 3] = 5.0
    out = quat.normalize(q)
    assert out.shape == (2, 3, 4)
    np.testing.assert_array_equal(out[..., 3], 1.0)


# ------------------------------------------------------------------------- mul
@PROP
@given(unit_quats, unit_quats, unit_quats)
def test_mul_associative(a, b, c):
    np.testing.assert_allclose(quat.mul(quat.mul(a, b), c), quat.mul(a, quat.mul(b, c)),
                               atol=ATOL)


@PROP
@given(unit_quats)
def test_mul_identity(q):
    np.testing.assert_allclose(quat.mul(q, quat.IDENTITY), q, atol=0)
    np.testing.assert_allclose(quat.mul(quat.IDENTITY, q), q, atol=0)


@PROP
@given(unit_quats, unit_quats)
def test_mul_composes_like_matrices_b_first(a, b):
    """``mul(a, b)`` applies b first: its matrix is ``R(a) @ R(b)``."""
    np.testing.assert_allclose(quat.to_matrix(quat.mul(a, b)),
                               quat.to_matrix(a) @ quat.to_matrix(b), atol=1e-12)


def test_mul_known_values():
    i, j, k = np.eye(4)[:3]
    assert_quat_close(quat.mul(i, j), k, atol=0)  # i * j = k (Hamilton)
    assert_quat_close(quat.mul(j, i), -k, atol=0)
    np.testing.assert_array_equal(quat.mul(i, i), [0, 0, 0, -1])


def test_mul_broadcasts():
    a = unit(np.random.default_rng(0).normal(size=(5, 1, 4)))
    b = unit(np.random.default_rng(1).normal(size=(1, 3, 4)))
    out = quat.mul(a, b)
    assert out.shape == (5, 3, 4)
    np.testing.assert_allclose(out[2, 1], quat.mul(a[2, 0], b[0, 1]), atol=0)


# ------------------------------------------------------------------------- conj
@PROP
@given(unit_quats)
def test_conj_is_inverse(q):
    assert_quat_close(quat.mul(q, quat.conj(q)), quat.IDENTITY, atol=ATOL)
    assert_quat_close(quat.mul(quat.conj(q), q), quat.IDENTITY, atol=ATOL)
    np.testing.assert_allclose(quat.to_matrix(quat.conj(q)), quat.to_matrix(q).T, atol=1e-12)


# ------------------------------------------------------------------------- rotate / matrices
@PROP
@given(unit_quats, hnp.arrays(np.float64, (4, 3), elements=st.floats(-100, 100)))
def test_rotate_agrees_with_matrix(q, v):
    np.testing.assert_allclose(quat.rotate(q, v), v @ quat.to_matrix(q).T, rtol=0, atol=1e-11)


@PROP
@given(unit_quats)
def test_to_matrix_is_a_rotation(q):
    m = quat.to_matrix(q)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(m) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(quat.to_matrix(-q), m, atol=0)


def test_rotate_known_value():
    q = quat.from_axis_angle([0.0, 0.0, 1.0], math.pi / 2)
    np.testing.assert_allclose(quat.rotate(q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-15)


def test_to_matrix_does_not_normalize():
    """A short (quantized) quaternion gives a slightly scaled matrix, as glTF players do."""
    q = 0.99 * unit(np.array([0.2, 0.1, -0.3, 0.9]))
    m = quat.to_matrix(q)
    assert abs(np.linalg.det(m) - 1.0) > 1e-3


@PROP
@given(unit_quats)
def test_from_matrix_round_trip(q):
    out = quat.from_matrix(quat.to_matrix(q))
    assert_quat_close(out, q, atol=1e-12)
    assert out[3] >= 0.0
    assert np.linalg.norm(out) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("axis", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [1, -2, 0.5]])
@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.3, math.pi / 2, 3.0, math.pi - 1e-9, math.pi])
def test_from_matrix_every_branch(axis, angle):
    """Shepperd's method picks w, x, y or z by the largest diagonal; all branches round-trip."""
    q = quat.from_axis_angle(axis, angle)
    assert_quat_close(quat.from_matrix(quat.to_matrix(q)), q, atol=1e-12)


def test_from_matrix_batched():
    q = unit(np.random.default_rng(3).normal(size=(4, 5, 4)))
    out = quat.from_matrix(quat.to_matrix(q))
    assert out.shape == (4, 5, 4)
    assert_quat_close(out, q, atol=1e-12)


# ------------------------------------------------------------------------- slerp
@PROP
@given(unit_quats, unit_quats)
def test_slerp_endpoints(a, b):
    assert_quat_close(quat.slerp(a, b, 0.0), a, atol=1e-12)
    assert_quat_close(quat.slerp(a, b, 1.0), b, atol=1e-12)


@PROP
@given(unit_quats, unit_quats, params01, params01)
def test_slerp_constant_angular_speed(a, b, t1, t2):
    total = quat.angle(a, b)  # shortest arc, in [0, pi]
    got = quat.angle(quat.slerp(a, b, t1), quat.slerp(a, b, t2))
    # 1e-7 rad: angle() of nearly equal rotations is exact, but the slerp weights come from
    # arccos of a dot product, which near |d| = 1 carries ~1e-8 rad of round-off.
    assert got == pytest.approx(abs(t2 - t1) * total, abs=1e-7)


@PROP
@given(unit_quats, unit_quats, params01)
def test_slerp_takes_the_shortest_path(a, b, t):
    assert_quat_close(quat.slerp(a, -b, t), quat.slerp(a, b, t), atol=1e-12)
    assert_quat_close(quat.slerp(-a, b, t), quat.slerp(a, b, t), atol=1e-12)
    assert quat.angle(a, quat.slerp(a, b, t)) == pytest.approx(t * quat.angle(a, b), abs=1e-7)


@PROP
@given(unit_quats, unit_quats, params01)
def test_slerp_unit_and_finite(a, b, t):
    out = quat.slerp(a, b, t)
    assert np.all(np.isfinite(out))
    assert np.linalg.norm(out) == pytest.approx(1.0, abs=1e-14)


@PROP
@given(unit_quats, hnp.arrays(np.float64, 4, elements=st.floats(-1, 1)),
       st.sampled_from([0.0, 1e-16, 1e-14, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4]), params01)
def test_slerp_nearly_equal_is_finite(a, d, eps, t):
    b = unit(a + eps * d)
    with np.errstate(divide="raise", invalid="raise"):
        out = quat.slerp(a, b, t)
    assert np.all(np.isfinite(out))
    assert np.linalg.norm(out) == pytest.approx(1.0, abs=1e-14)
    # it lies between them: no farther from either than they are from each other
    ab = quat.angle(a, b)
    assert quat.angle(a, out) <= ab + 1e-7
    assert quat.angle(out, b) <= ab + 1e-7


def test_slerp_identical_and_opposite_inputs():
    q = unit(np.array([0.3, -0.1, 0.4, 0.8]))
    for t in (0.0, 0.25, 1.0):
        np.testing.assert_allclose(quat.slerp(q, q, t), q, atol=1e-15)
        assert_quat_close(quat.slerp(q, -q, t), q, atol=1e-15)


def test_slerp_midpoint_known_value():
    a = quat.IDENTITY
    b = quat.from_axis_angle([0, 0, 1], math.pi / 2)
    assert_quat_close(quat.slerp(a, b, 0.5), quat.from_axis_angle([0, 0, 1], math.pi / 4),
                      atol=1e-15)
    # b in the other hemisphere: still the 45 degree midpoint, not 135
    assert_quat_close(quat.slerp(a, -b, 0.5), quat.from_axis_angle([0, 0, 1], math.pi / 4),
                      atol=1e-15)


def test_slerp_vectorised_over_t():
    a = quat.IDENTITY
    b = quat.from_axis_angle([1, 0, 0], 2.0)
    t = np.linspace(0, 1, 11)
    out = quat.slerp(np.broadcast_to(a, (11, 4)), np.broadcast_to(b, (11, 4)), t)
    assert out.shape == (11, 4)
    np.testing.assert_allclose(quat.angle(out), 2.0 * t, atol=1e-12)


# ------------------------------------------------------------------------- make_continuous
@PROP
@given(quat_batches(12), st.lists(st.booleans(), min_size=12, max_size=12))
def test_make_continuous(q, flips):
    q = q * np.where(np.asarray(flips[: len(q)]), -1.0, 1.0)[:, None]
    out = quat.make_continuous(q)
    assert out.shape == q.shape
    assert np.all(np.sum(out[1:] * out[:-1], axis=-1) >= 0.0)
    assert_quat_close(out, q, atol=0.0)
    np.testing.assert_array_equal(out[0], q[0])  # the first one is kept


def test_make_continuous_other_axis_and_short_input():
    rng = np.random.default_rng(7)
    q = unit(rng.normal(size=(3, 10, 4)))
    out = quat.make_continuous(q, axis=1)
    assert np.all(np.sum(out[:, 1:] * out[:, :-1], axis=-1) >= 0.0)
    assert_quat_close(out, q, atol=0.0)
    one = unit(rng.normal(size=(1, 4)))
    np.testing.assert_array_equal(quat.make_continuous(one), one)
    assert quat.make_continuous(one) is not one


@PROP
@given(quat_batches())
def test_ensure_positive_w(q):
    out = quat.ensure_positive_w(q)
    assert np.all(out[:, 3] >= 0.0)
    assert_quat_close(out, q, atol=0.0)


# ------------------------------------------------------------------------- angle
@PROP
@given(unit_quats)
def test_angle_double_cover(q):
    assert quat.angle(q, -q) == pytest.approx(0.0, abs=1e-7)
    assert quat.angle(q, q) == pytest.approx(0.0, abs=1e-7)
    assert quat.angle(-q) == pytest.approx(quat.angle(q), abs=1e-15)
    assert 0.0 <= quat.angle(q) <= math.pi


@PROP
@given(unit_vectors, st.floats(0.0, math.pi))
def test_angle_of_axis_angle(axis, radians):
    q = quat.from_axis_angle(axis, radians)
    assert quat.angle(q) == pytest.approx(radians, abs=1e-12)
    assert quat.angle(q, quat.IDENTITY) == pytest.approx(radians, abs=1e-12)


@PROP
@given(unit_quats, unit_quats)
def test_angle_symmetric_and_matches_rotation_matrices(a, b):
    ab = quat.angle(a, b)
    assert ab == pytest.approx(quat.angle(b, a), abs=1e-12)
    rel = quat.to_matrix(a) @ quat.to_matrix(b).T
    cos = np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0)
    assert ab == pytest.approx(math.acos(cos), abs=1e-6)  # acos is poorly conditioned at 0, pi


def test_angle_accurate_for_tiny_rotations():
    q = quat.from_axis_angle([0, 1, 0], 1e-10)
    assert quat.angle(q) == pytest.approx(1e-10, rel=1e-9)


# ------------------------------------------------------------------------- from_two_vectors
@PROP
@given(unit_vectors, unit_vectors, st.floats(0.1, 10), st.floats(0.1, 10))
def test_from_two_vectors_maps_a_to_b(a, b, ka, kb):
    q = quat.from_two_vectors(ka * a, kb * b)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
    # round-off of the half vector a + b grows like eps / |a + b| as b nears -a
    tol = 1e-12 / max(np.linalg.norm(a + b), 1e-3)
    np.testing.assert_allclose(quat.rotate(q, a), b, atol=tol)
    # shortest arc: the rotation angle is the angle between the vectors
    between = math.atan2(np.linalg.norm(np.cross(a, b)), float(np.dot(a, b)))
    assert quat.angle(q) == pytest.approx(between, abs=1e-7)


@PROP
@given(unit_vectors, st.floats(0.1, 10))
def test_from_two_vectors_opposite(a, k):
    q = quat.from_two_vectors(a, -k * a)
    assert np.all(np.isfinite(q))
    np.testing.assert_allclose(quat.rotate(q, a), -a, atol=1e-12)
    assert quat.angle(q) == pytest.approx(math.pi, abs=1e-12)
    # the half-turn axis is perpendicular to a
    assert abs(float(np.dot(q[:3], a))) < 1e-12


@pytest.mark.parametrize("a", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1], [1, 1, 0]])
def test_from_two_vectors_axis_aligned_opposites(a):
    a = np.asarray(a, dtype=float)
    q = quat.from_two_vectors(a, -a)
    np.testing.assert_allclose(quat.rotate(q, unit(a)), -unit(a), atol=1e-15)


@PROP
@given(unit_vectors, unit_vectors, st.sampled_from([1e-3, 1e-5, 1e-7, 1e-8, 1e-9, 1e-10, 1e-12]))
def test_from_two_vectors_nearly_opposite(a, d, eps):
    b = unit(-a + eps * d)
    q = quat.from_two_vectors(a, b)
    assert np.all(np.isfinite(q))
    # nearly opposite directions are ill-conditioned for the half vector: 1e-6 here
    np.testing.assert_allclose(quat.rotate(q, a), b, atol=1e-6)


def test_from_two_vectors_same_and_batched():
    a = unit(np.random.default_rng(5).normal(size=(6, 3)))
    np.testing.assert_allclose(quat.from_two_vectors(a, a), np.tile(quat.IDENTITY, (6, 1)),
                               atol=1e-15)
    b = unit(np.random.default_rng(6).normal(size=(6, 3)))
    b[2] = -a[2]
    q = quat.from_two_vectors(a, b)
    assert q.shape == (6, 4)
    np.testing.assert_allclose(quat.rotate(q, a), b, atol=1e-12)


# ------------------------------------------------------------------------- swing_twist
@PROP
@given(unit_quats, unit_vectors)
def test_swing_twist(q, axis):
    swing, twist = quat.swing_twist(q, axis)
    assert_quat_close(quat.mul(swing, twist), q, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(twist), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(swing), 1.0, atol=1e-12)
    # the twist turns about the axis: its vector part is parallel to it
    np.testing.assert_allclose(np.cross(twist[:3], axis), 0.0, atol=1e-12)
    # the swing turns about an axis perpendicular to it
    assert abs(float(np.dot(swing[:3], axis))) < 1e-12
    # the twist axis is left where the swing alone would put it: q axis == swing axis
    np.testing.assert_allclose(quat.rotate(q, axis), quat.rotate(swing, axis), atol=1e-12)


def test_swing_twist_pure_cases():
    axis = np.array([0.0, 1.0, 0.0])
    pure_twist = quat.from_axis_angle(axis, 0.7)
    swing, twist = quat.swing_twist(pure_twist, axis)
    assert_quat_close(twist, pure_twist, atol=1e-15)
    assert_quat_close(swing, quat.IDENTITY, atol=1e-15)
    pure_swing = quat.from_axis_angle([1.0, 0.0, 0.0], math.pi)  # half turn, w = 0: no twist
    swing, twist = quat.swing_twist(pure_swing, axis)
    assert np.all(np.isfinite(twist))
    assert_quat_close(twist, quat.IDENTITY, atol=1e-15)
    assert_quat_close(swing, pure_swing, atol=1e-15)


def test_swing_twist_batched():
    rng = np.random.default_rng(11)
    q = unit(rng.normal(size=(7, 4)))
    swing, twist = quat.swing_twist(q, [0.0, 0.0, 2.0])  # axis need not be unit
    assert swing.shape == twist.shape == (7, 4)
    assert_quat_close(quat.mul(swing, twist), q, atol=1e-12)
    np.testing.assert_allclose(twist[:, :2], 0.0, atol=1e-15)


# ------------------------------------------------------------------------- clamp_angle
@PROP
@given(unit_quats, st.floats(0.0, math.pi))
def test_clamp_angle(q, limit):
    out = quat.clamp_angle(q, limit)
    ang = quat.angle(q)
    assert np.linalg.norm(out) == pytest.approx(1.0, abs=1e-12)
    assert quat.angle(out) == pytest.approx(min(ang, limit), abs=1e-9)
    if ang <= limit:
        assert_quat_close(out, q, atol=1e-15)
    else:
        # same axis, same sense: the vector parts point the same way (in the w >= 0 hemisphere)
        pw = quat.ensure_positive_w(q)
        if np.linalg.norm(pw[:3]) > 1e-9 and limit > 1e-9:
            np.testing.assert_allclose(unit(out[:3]), unit(pw[:3]), atol=1e-9)


def test_clamp_angle_batched_limits():
    q = quat.from_axis_angle(np.eye(3), np.array([0.5, 2.0, 3.0]))
    out = quat.clamp_angle(q, np.array([1.0, 1.0, 0.25]))
    np.testing.assert_allclose(quat.angle(out), [0.5, 1.0, 0.25], atol=1e-12)
    assert_quat_close(out[1], quat.from_axis_angle([0, 1, 0], 1.0), atol=1e-15)


# ------------------------------------------------------------------------- errors
BAD_SHAPE = r"Expected quaternions of shape \(\.\.\., 4\), got \(3,\)"


@pytest.mark.parametrize("fn", [
    quat.as_quat, quat.conj, quat.norm, quat.normalize, quat.ensure_positive_w,
    quat.make_continuous, quat.to_matrix, quat.angle,
    lambda q: quat.mul(q, quat.IDENTITY), lambda q: quat.mul(quat.IDENTITY, q),
    lambda q: quat.dot(q, q), lambda q: quat.slerp(q, quat.IDENTITY, 0.5),
    lambda q: quat.angle(quat.IDENTITY, q), lambda q: quat.rotate(q, [1.0, 0.0, 0.0]),
], ids=lambda f: getattr(f, "__name__", "lambda"))
def test_wrong_shape_error_message(fn):
    with pytest.raises(ValueError, match=BAD_SHAPE):
        fn(np.zeros(3))


def test_wrong_shape_error_reports_the_shape():
    with pytest.raises(ValueError, match=r"got \(2, 5, 3\)$"):
        quat.normalize(np.zeros((2, 5, 3)))
    with pytest.raises(ValueError, match=r"got \(\)"):
        quat.as_quat(1.0)


def test_slerp_tie_at_a_half_turn_ignores_both_signs():
    """Found by hypothesis: a.b == 0 (a half turn apart), both ways are shortest; the path
    chosen must be the same rotation whatever the signs of a and b."""
    a = unit(np.array([0.0, 1.0, 1.0, 1.0]))
    b = np.array([1.0, 0.0, 0.0, 0.0])
    for t in (0.25, 0.5, 0.75):
        ref = quat.slerp(a, b, t)
        for sa, sb in ((1, -1), (-1, 1), (-1, -1)):
            assert_quat_close(quat.slerp(sa * a, sb * b, t), ref, atol=1e-12)
