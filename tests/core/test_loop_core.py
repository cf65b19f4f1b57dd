"""core.loop: the seam correction closes pose and velocity gaps of a hand-built track exactly
(property test), leaves the middle alone and keeps the travel; detection finds a planted
period."""

from __future__ import annotations

import numpy as np
from core.core_helpers import PROP
from hypothesis import given
from hypothesis import strategies as st

from animtool.core import loop, quat
from animtool.core.clip import Clip, Track
from animtool.core.skeleton import Skeleton


def _rig():
    names = ("Root", "Hips", "Leg")
    return Skeleton(names, np.array([-1, 0, 1]), np.arange(3),
                    np.array([[0, 0, 0], [0, 1.0, 0], [0, -0.5, 0]]),
                    np.tile([0.0, 0, 0, 1], (3, 1)), np.ones((3, 3)))


@PROP
@given(seed=st.integers(0, 5000), blend=st.floats(0.1, 0.5))
def test_seam_closed(seed, blend):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1.2, 37)
    travel = np.stack([t * 1.3, 1.0 + 0.05 * np.sin(5 * t + seed), 0 * t], axis=1)
    angles = 0.4 * np.sin(3 * t + rng.uniform(0, 6))[:, None] + rng.normal(0, 0.01, (37, 1))
    rot = quat.from_axis_angle(np.array([1.0, 0, 0]), angles[:, 0])
    clip = Clip("c", (Track(1, "translation", t, travel), Track(2, "rotation", t, rot)))
    res = loop.make_loop(_rig(), clip, blend)
    assert res.travel == 1
    out_t = res.clip.tracks[0].values
    out_r = res.clip.tracks[1].values
    # travel kept (x), vertical and rotation meet, velocities equal over the end intervals
    assert np.isclose(out_t[-1, 0] - out_t[0, 0], travel[-1, 0] - travel[0, 0])
    assert abs(out_t[-1, 1] - out_t[0, 1]) <= 1e-12
    assert float(quat.angle(out_r[0], out_r[-1])) <= 1e-9
    v0 = (out_t[1] - out_t[0]) / (t[1] - t[0])
    v1 = (out_t[-1] - out_t[-2]) / (t[-1] - t[-2])
    assert np.allclose(v0, v1, atol=1e-9)
    mid = (t > blend + 1e-9) & (t < t[-1] - blend - 1e-9)
    assert np.allclose(out_t[mid], travel[mid], atol=1e-15)


def test_detect_finds_planted_period():
    t = np.linspace(0, 6, 721)
    period = 1.1
    p = np.stack([np.stack([np.sin(2 * np.pi * t / period + k), np.cos(2 * np.pi * t / period),
                            0.1 * k + 0 * t], axis=1) for k in range(4)], axis=1)
    p += 0.02 * np.sin(0.7 * t)[:, None, None]  # slow drift: not every period is as good
    found = loop.detect_loop(p, t, None, 0.8, 1.5)
    assert abs(found.length - period) <= 2 * (t[1] - t[0])
