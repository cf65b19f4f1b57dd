"""animtool.core.foot_hold: the held foot stays put phase to phase and continuous across phase
changes (hand-built heel-toe rolls), the reach limit (law of cosines by hand) and properties:
a shifted hold comes within reach when a shift exists, keep_heading never lowers the toe."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from animtool.core import quat
from animtool.core.foot_hold import keep_heading, reach_limit, reachable_shift, stance_hold


@dataclass
class _Stance:
    start: int
    end: int
    velocity: np.ndarray
    heel: np.ndarray
    toe: np.ndarray


def _roll(n: int = 60, slide: float = 0.3):
    """A foot 0.2 long sliding along +Z at ``slide``/s, pitching onto its toe in the second
    half: heel down for the first 40 frames, the toe from frame 20."""
    t = np.arange(n) / 60.0
    pitch = np.where(t > 0.5, (t - 0.5) * 1.2, 0.0)  # rad, the heel lifting
    toe_rel = 0.2 * np.stack([np.zeros(n), -np.sin(pitch), np.cos(pitch)], axis=1)
    toe = np.stack([np.zeros(n), np.zeros(n), slide * t + 0.2], axis=1)
    heel = toe - toe_rel
    heel_down = np.arange(n) < 40
    toe_down = np.arange(n) >= 20
    return t, heel, toe, _Stance(0, n - 1, np.zeros(3), heel_down, toe_down)


def test_each_phase_holds_its_point_and_the_corrections_are_continuous():
    t, heel, toe, s = _roll()
    corr, rot = stance_hold(t, heel, toe, s)
    held_heel = heel + corr
    turn = quat.rotation_exp(rot)
    held_toe = held_heel + quat.rotate(turn, toe - heel)
    flat = lambda p: p[:, [0, 2]]  # noqa: E731 (horizontal)
    assert np.ptp(flat(held_heel)[:20], axis=0).max() < 1e-12  # heel only: heel still
    assert np.ptp(flat(held_heel)[20:40], axis=0).max() < 1e-12  # both: heel still ...
    assert np.ptp(flat(held_toe)[20:40], axis=0).max() < 1e-9  # ... and toe still
    assert np.ptp(flat(held_toe)[40:], axis=0).max() < 1e-9  # toe only: toe still
    # continuous: the correction changes at the phase changes no faster than within phases
    step = np.linalg.norm(np.diff(corr, axis=0), axis=-1)
    assert step[[18, 19, 20, 38, 39, 40]].max() <= 1.05 * np.delete(
        step, [18, 19, 20, 38, 39, 40]).max()


def test_in_place_the_hold_glides_at_the_stance_velocity():
    t, heel, toe, s = _roll(slide=-1.0)
    s.velocity = np.array([0.0, 0.0, -1.0])
    s.toe[:] = False
    s.heel[:] = True
    corr, _ = stance_hold(t, heel, toe, s)
    v = np.diff((heel + corr)[:, 2]) * 60.0
    assert v == pytest.approx(np.full(len(v), -1.0))


def test_reach_limit_by_the_law_of_cosines():
    top = np.array([[0.0, 1.0, 0.0]])
    knee = np.array([[0.0, 0.5, 0.1]])
    end = np.array([[0.0, 0.0, 0.0]])
    l1 = np.linalg.norm(knee - top)
    angle = np.arccos(np.dot((top - knee)[0], (end - knee)[0]) / l1 ** 2)
    slack = np.sqrt(2 * l1 ** 2 - 2 * l1 ** 2 * np.cos(min(angle + np.radians(2), np.pi)))
    assert reach_limit(top, knee, end)[0] == pytest.approx(max(slack, 0.93 * 2 * l1))


@settings(max_examples=40, deadline=None)
@given(st.floats(-0.3, 0.3), st.floats(0.5, 0.9))
def test_a_shifted_hold_is_within_reach(offset, limit):
    n = 30
    top = np.stack([np.zeros(n), np.ones(n), np.linspace(-0.2, 0.2, n)], axis=1)
    goal = np.tile([0.0, 0.3, offset], (n, 1))
    lim = np.full(n, limit)
    shift = reachable_shift(goal, top, np.zeros((n, 3)), lim)
    assert shift[1] == 0.0
    before = np.linalg.norm(goal - top, axis=-1)
    d = np.linalg.norm(goal + shift - top, axis=-1)
    assert d.max() <= before.max() + 1e-12  # never further than the hold asked
    # a shift exists when the goal's stretch fits the limit at both ends (0.7 up, 0.4 along):
    # a few projected steps get most of the way (the rest is pulled in frame by frame)
    if limit >= np.hypot(0.7, 0.2) + 1e-6 and before.max() > limit:
        assert d.max() - limit <= 0.5 * (before.max() - limit) + 1e-3


@settings(max_examples=60, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.1, 1), st.floats(-1, 1), st.floats(-1, 1),
       st.floats(-1, 1))
def test_keep_heading_never_lowers_the_toe(dx, dy, dz, hx, hy, hz):
    d = np.array([[dx, dy, dz]])
    held = np.array([hx, hy, hz])
    if np.linalg.norm(held) < 1e-3:
        return
    out = quat.rotate(keep_heading(d, held), d)
    assert out[0, 1] >= dy - 1e-9
    assert np.linalg.norm(out) == pytest.approx(np.linalg.norm(d))
