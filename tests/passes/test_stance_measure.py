"""The tests' own stance measure (stance_measure.py) against hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest
from passes import stance_measure as m

H = 2.0  # rig height of the hand-built cases, scene units


def _foot(times: np.ndarray, down: tuple[float, float], slide: float, lift: float = 0.1
          ) -> np.ndarray:
    """``(F, 1, 3)``: a foot down (y = 0) over ``down`` seconds sliding along x at ``slide``
    units/s, ``lift`` x H up elsewhere, moving forward fast while up."""
    t0, t1 = down
    inside = (times >= t0) & (times <= t1)
    x = slide * (np.clip(times, t0, t1) - t0) + 3.0 * (times - np.clip(times, t0, t1))
    y = np.where(inside, 0.0, lift * H)
    return np.stack([x, y, np.zeros_like(times)], axis=1)[:, None, :]


def test_a_travelling_foot_skates_its_slide_over_the_middle_60_percent():
    times = np.linspace(0.0, 1.0, 121)
    foot = _foot(times, (0.2, 0.6), slide=0.1 * H)
    st = m.stance(times, foot, H, travel=True)
    # the stance is 0.2-0.6 s, less the frames whose 1/60 s velocity window reaches the swing
    assert st.cores == pytest.approx(np.array([[0.28, 0.52]]), abs=2 / 120)
    skate = m.path_skate(times, foot[:, 0], st.down[0], travel=True)
    sampled = np.ptp(times[st.down[0]])  # the grid frames inside the core
    assert sampled == pytest.approx(st.cores[0, 1] - st.cores[0, 0], abs=2 / 120)
    assert skate == pytest.approx(0.1 * H * sampled, rel=1e-6)  # speed x time


def test_in_place_an_even_glide_does_not_skate_and_a_wobble_does():
    times = np.linspace(0.0, 1.0, 121)
    glide = _foot(times, (0.2, 0.6), slide=-1.5 * H)  # faster than SLOW: the ground moves
    st = m.stance(times, glide, H, travel=False)
    assert len(st.cores) == 1
    assert m.path_skate(times, glide[:, 0], st.down[0], travel=False) == pytest.approx(0, abs=1e-9)
    wobble = glide.copy()
    wobble[:, 0, 2] += 0.001 * H * np.sin(2 * np.pi * 20 * times)
    assert m.path_skate(times, wobble[:, 0], st.down[0], travel=False) > 0.01 * H * 0.24


def test_a_foot_sweeping_low_and_fast_is_no_stance():
    times = np.linspace(0.0, 1.0, 121)
    foot = _foot(times, (0.2, 0.6), slide=2.0 * H)  # travelling at 2 h/s while down
    assert len(m.stance(times, foot, H, travel=True).cores) == 0


def test_hysteresis_keeps_a_rolling_paw_down():
    y = np.array([0.05, 0.005, 0.015, 0.008, 0.019, 0.03, 0.004])[:, None]
    assert m.hysteresis(y, 0.01, 0.02)[:, 0].tolist() == [False, True, True, True, True, False,
                                                          True]
