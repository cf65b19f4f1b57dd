"""core/root_path: the root-motion math, checked against hand-computed cases."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from animtool.core import quat, root_path


def test_path_length_of_a_polyline() -> None:
    points = np.array([[0.0, 0, 0], [3, 4, 0], [3, 4, 12]])
    assert root_path.path_length(points) == 17.0
    assert root_path.path_length(points[:1]) == 0.0


@given(st.lists(st.integers(1, 5), min_size=1, max_size=6))
def test_subdivide_cuts_each_interval_into_its_parts(parts: list[int]) -> None:
    base = np.cumsum(np.r_[0.0, np.linspace(0.5, 1.5, len(parts))])
    times, mids, interval = root_path.subdivide(base, np.array(parts))
    assert len(mids) == sum(parts) and np.all(np.diff(times) > 0)
    assert np.all(base[interval] < mids) and np.all(mids < base[interval + 1])


def test_slerp_mid_is_the_half_way_rotation() -> None:
    q = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.array([0.0, np.pi / 2]))
    mid = root_path.slerp_mid(q)
    want = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 4)
    assert np.allclose(np.abs(np.sum(mid[0] * want)), 1.0)
