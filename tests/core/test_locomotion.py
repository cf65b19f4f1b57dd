"""The character frame, gait phase and velocity (animtool.core.locomotion) and motion matching
(animtool.core.matching), on hand-computed cases and the synthetic humanoid (a 1 Hz walk at
1.4 m/s, built from its own gait model, independent of these functions)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from core.core_helpers import PROP
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from animtool.core import locomotion as lo
from animtool.core.matching import best_pair, pair_cost
from animtool.synth import humanoid_asset


@pytest.fixture(scope="module")
def asset():
    return humanoid_asset()


@PROP
@given(yaw=hnp.arrays(np.float64, 4, elements=st.floats(-7.0, 7.0)),
       c=hnp.arrays(np.float64, (4, 3), elements=st.floats(-5.0, 5.0)),
       p=hnp.arrays(np.float64, (4, 2, 3), elements=st.floats(-5.0, 5.0)))
def test_to_frame_inverts_the_frames(yaw, c, p) -> None:
    frames = lo.frame_matrices(c, yaw)
    back = np.einsum("fij,fkj->fki", frames[:, :3, :3], lo.to_frame(frames, p)) \
        + frames[:, None, :3, 3]
    assert np.allclose(back, p, atol=1e-9)
    assert np.allclose(np.linalg.det(frames[:, :3, :3]), 1.0)


def test_integrate_ground_walks_a_quarter_circle() -> None:
    n = 90
    ground = np.tile([0.0, 0.0, 1.0], (n, 1))  # one unit forward (+Z) per step
    c, yaw = lo.integrate_ground(np.zeros(3), 0.0, ground, np.full(n, math.pi / 2 / n))
    assert yaw[-1] == pytest.approx(math.pi / 2)
    radius = n / (math.pi / 2)  # arc length n over a quarter turn
    assert c[-1] == pytest.approx([radius, 0.0, radius], rel=0.02)


def test_smooth_angle_keeps_a_ramp_and_removes_sway() -> None:
    t = np.arange(120) / 30.0
    sway = 0.2 * np.sin(2 * math.pi * 2 * t)  # a two-per-second sway
    got = lo.smooth_angle(0.5 * t + sway, 15.0)  # half a second
    assert np.abs(got - 0.5 * t)[10:-10].max() < 0.03


@PROP
@given(period=st.floats(0.4, 1.5), phase=st.floats(0.0, 1.0))
def test_cycle_period_of_a_sinusoid(period: float, phase: float) -> None:
    rate = 30.0
    t = np.arange(int(6 * rate)) / rate
    signal = np.cos(2 * math.pi * (t / period + phase))
    got = lo.cycle_period(signal, rate)
    assert got == pytest.approx(period, rel=0.02)  # clip_phase then snaps to whole cycles
    assert lo.cycle_period(np.random.default_rng(0).normal(size=20) * 0, rate) is None


def test_the_walk_has_the_gait_it_was_built_with(asset) -> None:
    walk, idle = asset.clip("Walk"), asset.clip("Idle")
    rig = lo.motion_rig(asset, (walk,), None, "align", "test")
    assert rig.skeleton.names[rig.hips] == "Hips" and len(rig.feet) == 2
    assert rig.travels and rig.carrier is not None
    ph = lo.clip_phase(rig, walk, 30.0)
    assert ph.method == "contacts" and ph.period == pytest.approx(1.0, abs=1e-6)
    assert not lo.motion_rig(asset, (idle,), None, "align", "test").travels
    st_ = lo.sample_state(rig, walk, np.linspace(0.0, 2.0, 61))
    speed = np.linalg.norm(st_.c[-1] - st_.c[0]) / 2.0
    assert speed == pytest.approx(1.4, rel=0.02)  # the walk's built-in ground speed
    assert np.abs(st_.c[:, 1]).max() == 0.0  # the ground plane
    v = lo.channel_velocity(rig, walk, 0.5, 1 / 30)
    assert np.linalg.norm(v.ground) == pytest.approx(1.4, rel=0.1)


@PROP
@given(fa=hnp.arrays(np.float64, (7, 6), elements=st.floats(-3, 3)),
       fb=hnp.arrays(np.float64, (5, 6), elements=st.floats(-3, 3)))
def test_best_pair_is_the_brute_force_argmin(fa, fb) -> None:
    cost = pair_cost(fa[:, None], fb[None], 2)
    i, j, c = best_pair(fa, fb, 2)
    assert c == pytest.approx(cost.min(), abs=1e-9)
    assert cost[i, j] == pytest.approx(cost.min(), abs=1e-9)
