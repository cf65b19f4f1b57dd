"""animtool.metrics.stance: the shared stance detector on hand-built feet (hand-computed
stances and skate) and properties (hysteresis, runs, invariance to the ground's height and
to a uniform ground velocity in place)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from animtool.metrics.stance import (
    detect_stances,
    ground_levels,
    hysteresis,
    runs,
    stance_mask,
    stance_skate,
    stances_from_intervals,
)

H = 2.0  # rig height of the hand-built feet, scene units
RATE = 120.0


def _foot(times: np.ndarray, downs: list[tuple[float, float]], slide: float = 0.0,
          ground: float = 0.0, swing: float = 3.0) -> np.ndarray:
    """``(F, 1, 3)``: a foot at ``ground`` during ``downs`` (sliding along +Z at ``slide``
    units/s), 10% of H up and moving at ``swing`` units/s elsewhere."""
    inside = np.zeros(len(times), dtype=bool)
    for a, b in downs:
        inside |= (times >= a) & (times <= b)
    v = np.where(inside, slide, swing)
    z = np.concatenate([[0.0], np.cumsum(v[1:] * np.diff(times))])
    y = np.where(inside, ground, ground + 0.1 * H)
    return np.stack([np.zeros_like(times), y, z], axis=1)[:, None, :]


def test_a_travelling_foot_has_one_stance_per_plant_and_its_slide_is_the_skate():
    t = np.arange(241) / RATE
    foot = _foot(t, [(0.2, 0.6), (1.2, 1.6)], slide=0.2 * H)
    found = detect_stances(t, foot, H)[0]
    assert [x for s in found for x in (s.t0, s.t1)] == pytest.approx([0.2, 0.6, 1.2, 1.6],
                                                                     abs=2 / RATE)
    assert all(np.all(s.velocity == 0) for s in found)  # travelling: the ground is still
    skate = stance_skate(t, foot, [found])[0]
    duration = sum(s.t1 - s.t0 for s in found)
    assert skate == pytest.approx(0.2 * H * duration, rel=0.02)  # speed x time, hand-computed
    core = stance_skate(t, foot, [found], core=0.6)[0]
    assert core == pytest.approx(0.6 * skate, rel=0.05)
    mask = stance_mask([found], len(t))
    assert mask[:, 0].sum() == sum(s.end - s.start + 1 for s in found)


def test_a_low_sweep_faster_than_slow_is_no_stance():
    t = np.arange(121) / RATE
    foot = _foot(t, [(0.2, 0.6)], slide=2.0 * H)  # low, but moving at 2 rig heights/s
    assert detect_stances(t, foot, H)[0] == []


def test_in_place_the_ground_velocity_is_per_stance():
    """A treadmill that speeds up: each stance glides back at its own speed; both are found
    and gliding evenly is no skate."""
    t = np.arange(241) / RATE
    foot = _foot(t, [(0.2, 0.6)], slide=-1.0 * H, swing=2.0 * H)
    later = _foot(t, [(1.2, 1.6)], slide=-1.6 * H, swing=2.0 * H)
    foot[t >= 1.0] = later[t >= 1.0] + (foot[t < 1.0][-1] - later[t < 1.0][-1])
    found = detect_stances(t, foot, H, travel=False)[0]
    assert len(found) == 2
    assert found[0].velocity[2] == pytest.approx(-1.0 * H, rel=0.02)
    assert found[1].velocity[2] == pytest.approx(-1.6 * H, rel=0.02)
    assert stance_skate(t, foot, [found], core=0.6)[0] == pytest.approx(0.0, abs=1e-9)


def test_the_toe_keeps_a_foot_planted_while_the_heel_lifts():
    t = np.arange(121) / RATE
    heel = _foot(t, [(0.2, 0.5)])
    toe = _foot(t, [(0.2, 0.7)]) + np.array([0.0, 0.0, 0.1])
    found = detect_stances(t, heel, H, toes=toe)[0]
    assert len(found) == 1 and found[0].t1 == pytest.approx(0.7, abs=2 / RATE)
    s = found[0]
    assert s.heel[t[s.start:s.end + 1] < 0.45].all() and not s.heel[-5:].any()
    assert s.toe.all()


def test_a_contacts_file_sets_the_stances():
    t = np.arange(121) / RATE
    foot = _foot(t, [(0.2, 0.6)], slide=-1.0 * H)
    given = stances_from_intervals(t, foot, H, [[(0.25, 0.5)]], travel=False)[0]
    assert [x for s in given for x in (s.t0, s.t1)] == pytest.approx([0.25, 0.5], abs=1 / RATE)
    assert given[0].velocity[2] == pytest.approx(-1.0 * H, rel=0.02)


def test_ground_levels_ignore_a_stray_frame():
    h = np.zeros((200, 1))
    h[17] = -5.0  # one bad frame (a T-pose at frame 0 of a capture, a glitch)
    assert ground_levels(h)[0] == pytest.approx(0.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-0.05, 0.05, allow_nan=False), min_size=1, max_size=60),
       st.floats(0.0, 0.01), st.floats(0.0, 0.02))
def test_hysteresis_matches_the_loop_it_vectorises(values, enter, extra):
    leave = enter + extra
    state, want = False, []
    for v in values:
        state = v < enter or (state and v <= leave)
        want.append(state)
    assert hysteresis(np.array(values), enter, leave).tolist() == want


@settings(max_examples=60, deadline=None)
@given(st.lists(st.booleans(), max_size=50))
def test_runs_cover_exactly_the_true_frames(mask):
    m = np.array(mask, dtype=bool)
    covered = np.zeros(len(m), dtype=bool)
    for a, b in runs(m):
        assert a <= b and m[a:b + 1].all()
        covered[a:b + 1] = True
    assert (covered == m).all()


@settings(max_examples=25, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(-0.9, 0.5))
def test_stances_do_not_depend_on_the_floor_height_or_a_uniform_glide(lift, glide):
    """Raising the whole motion or (in place) adding a uniform ground velocity moves no stance
    and changes no skate (while the ground is slower than the trimming speed: beyond it the
    ends are trimmed at the ground's own speed)."""
    t = np.arange(181) / RATE
    foot = _foot(t, [(0.2, 0.6), (0.9, 1.3)], slide=0.1 * H)
    moved = foot + np.array([0.0, lift, 0.0]) + np.outer(t, [0.0, 0.0, glide])[:, None, :]
    a = detect_stances(t, foot, H, travel=False)[0]
    b = detect_stances(t, moved, H, travel=False)[0]
    assert [(s.start, s.end) for s in a] == [(s.start, s.end) for s in b]
    assert stance_skate(t, moved, [b])[0] == pytest.approx(stance_skate(t, foot, [a])[0],
                                                           abs=1e-9)
