"""The one twist (yaw) angle and the rotation vectors of animtool.core.quat.

Checked against hand-built rotations (a known yaw composed with a known tilt) and against the
``w >= 0`` form core/ik used before, so the choice of wrapping (half-open ``[-pi, pi)``) is
pinned down.
"""

from __future__ import annotations

import math

import numpy as np
from core.core_helpers import PROP, assert_quat_close, unit_quats
from hypothesis import example, given
from hypothesis import strategies as st

from animtool.core import quat

ANGLE = st.floats(-math.pi + 1e-6, math.pi - 1e-6)
TILT = st.floats(-1.4, 1.4)  # rad, a swing well short of 180 degrees
X = np.array([1.0, 0.0, 0.0])


def _yaw_tilt(yaw: np.ndarray, tilt: np.ndarray) -> np.ndarray:
    yaw, tilt = np.atleast_1d(yaw), np.atleast_1d(tilt)
    return quat.mul(quat.yaw_rotation(yaw),
                    quat.from_axis_angle(np.broadcast_to(X, (len(tilt), 3)), tilt))


@PROP
@given(yaw=ANGLE, tilt=TILT)
def test_twist_angle_is_the_yaw_under_any_tilt(yaw: float, tilt: float) -> None:
    q = _yaw_tilt(np.array([yaw]), np.array([tilt]))
    assert abs(quat.twist_angle(q)[0] - yaw) < 1e-12
    assert abs(quat.twist_angle(-q)[0] - yaw) < 1e-12  # double cover


@PROP
@given(q=unit_quats)
def test_twist_angle_range_and_the_positive_w_form(q: np.ndarray) -> None:
    got = float(quat.twist_angle(q))
    assert -math.pi <= got < math.pi
    # the w >= 0 form core/ik had: the same angle up to rounding (and the sign of a half turn)
    p = q if q[3] >= 0 else -q
    other = 2.0 * math.atan2(float(p[1]), float(p[3]))
    diff = (got - other + math.pi) % (2.0 * math.pi) - math.pi
    assert abs(diff) < 1e-12


def test_a_half_turn_has_one_twist_angle() -> None:
    half = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0]])  # q and -q, exactly
    assert np.all(quat.twist_angle(half) == -math.pi)


@PROP
@given(start=ANGLE, steps=st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=40),
       tilt=TILT)
def test_twist_series_follows_turns_past_180_degrees(start: float, steps: list[float],
                                                     tilt: float) -> None:
    yaw = start + np.concatenate([[0.0], np.cumsum(steps)])  # steps under 180 degrees
    q = _yaw_tilt(yaw, np.full(len(yaw), tilt))
    assert np.abs(quat.twist_series(q) - yaw).max() < 1e-9


def test_twist_series_fills_undefined_frames_from_the_previous_one() -> None:
    flip = quat.from_axis_angle(X, math.pi)  # a swing of 180 degrees: no twist
    q = np.stack([quat.yaw_rotation(0.3), flip, quat.yaw_rotation(0.5)])
    got = quat.twist_series(q)
    assert got[1] == got[0] and abs(got[2] - 0.5) < 1e-12
    assert np.all(quat.twist_series(np.stack([flip, flip])) == 0.0)


@PROP
@given(q=unit_quats)
def test_rotation_log_exp_round_trip(q: np.ndarray) -> None:
    v = quat.rotation_log(q)
    assert np.linalg.norm(v) <= math.pi + 1e-12
    assert_quat_close(quat.rotation_exp(v), q, atol=1e-12)


@PROP
@given(q=unit_quats, ref=st.lists(st.floats(-6.0, 6.0), min_size=3, max_size=3))
# found by hypothesis: a near-identity whose |log|^2 is subnormal took a branch 2 pi - 5e-9 long
@example(q=np.array([1.9087621e-158, 1.9087621e-158, 1.9087621e-158, 1.0]), ref=[0.0, 0.0, -6.0])
def test_rotation_log_near_picks_the_branch_nearest_the_reference(q: np.ndarray,
                                                                   ref: list[float]) -> None:
    r = np.asarray(ref)
    x = quat.rotation_log(q)
    got = quat.rotation_log_near(q, r)
    assert_quat_close(quat.rotation_exp(got), q, atol=1e-12)  # the same rotation
    n = np.linalg.norm(x)
    if n > 1e-9:
        alt = x - 2.0 * math.pi * x / n
        assert np.linalg.norm(got - r) <= min(np.linalg.norm(x - r),
                                              np.linalg.norm(alt - r)) + 1e-12
