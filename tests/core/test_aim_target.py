"""Aiming (animtool.core.aim) and targets (animtool.core.target): a ray turned by
``aim_rotation`` passes through its goal; target tracks sample like glTF LINEAR channels."""

from __future__ import annotations

import numpy as np
import pytest
from core.core_helpers import PROP
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from animtool.core import quat
from animtool.core.aim import aim_rotation, parse_direction, snap_to_axis, unit
from animtool.core.target import TargetTrack, target_points, target_track_from_json
from animtool.errors import UsageError

VEC = hnp.arrays(np.float64, 3, elements=st.floats(-2.0, 2.0))


@PROP
@given(eye=VEC, fwd=VEC, goal=VEC)
def test_aim_rotation_puts_the_goal_on_the_ray(eye: np.ndarray, fwd: np.ndarray,
                                               goal: np.ndarray) -> None:
    assume(np.linalg.norm(fwd) > 0.1 and np.linalg.norm(goal) > 0.1)
    f = unit(fwd[None])[0][0]
    q, ok = aim_rotation(np.zeros((1, 3)), eye[None], f[None], goal[None])
    if ok[0]:
        e = quat.rotate(q[0], eye)  # about the pivot at the origin
        d = quat.rotate(q[0], f)
        to_goal = goal - e
        along = to_goal @ d
        assert along >= -1e-9
        assert np.linalg.norm(to_goal - along * d) < 1e-7 * max(1.0, np.linalg.norm(goal))


def test_parse_direction_and_snap() -> None:
    assert parse_direction("z") == "+z" and parse_direction("auto") == "auto"
    assert parse_direction("1,0,0") == (1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="non-zero"):
        parse_direction([0, 0, 0])
    v, label = snap_to_axis(np.array([0.001, 0.0, 1.0]))
    assert label == "+z" and np.array_equal(v, [0.0, 0.0, 1.0])
    assert snap_to_axis(np.array([1.0, 0.0, 1.0]))[1].startswith("(")


def test_target_track_samples_linearly_and_holds_its_ends() -> None:
    tr = TargetTrack([0.0, 1.0], [[0.0, 0.0, 0.0], [2.0, 4.0, -2.0]])
    got = tr.sample([-1.0, 0.25, 1.0, 3.0])
    assert np.allclose(got, [[0, 0, 0], [0.5, 1.0, -0.5], [2, 4, -2], [2, 4, -2]])
    assert tr.problems() == []
    assert "non-decreasing" in TargetTrack([1.0, 0.0], np.zeros((2, 3))).problems()[0]
    with pytest.raises(ValueError):
        tr.times[0] = 5.0  # read-only


def test_target_track_from_json_names_what_is_wrong() -> None:
    ok = target_track_from_json({"times": [0, 1], "points": [[0, 0, 0], [1, 1, 1]]}, "ik")
    assert ok.points.shape == (2, 3)
    with pytest.raises(UsageError, match=r"^ik: target track: missing 'points'"):
        target_track_from_json({"times": [0]}, "ik")
    with pytest.raises(UsageError, match=r"point 1 is \[1, 2\]"):
        target_track_from_json({"times": [0, 1], "points": [[0, 0, 0], [1, 2]]}, "look_at")


def test_target_points_prefers_point_then_node_then_track() -> None:
    t = np.array([0.0, 0.5])
    tr = TargetTrack([0.0, 1.0], [[0, 0, 0], [2, 2, 2]])
    assert np.allclose(target_points(t, (1.0, 2.0, 3.0), None, tr), [[1, 2, 3]] * 2)
    assert np.allclose(target_points(t, None, np.ones((2, 3)), tr), 1.0)
    assert np.allclose(target_points(t, None, None, tr)[1], 1.0)
    with pytest.raises(ValueError):
        target_points(t)
