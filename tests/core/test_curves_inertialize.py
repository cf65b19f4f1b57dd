"""Blend curves (animtool.core.curves) and inertialization decays (animtool.core.inertialize):
end values, monotony, one-signed decays, checked on hand formulas and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from core.core_helpers import PROP
from hypothesis import given
from hypothesis import strategies as st

from animtool.core.curves import CURVE_NAMES, curve_weight, smootherstep, window_weights
from animtool.core.inertialize import damped_offset, decay_kernel, quintic_offset

X = np.linspace(-0.5, 1.5, 401)


@pytest.mark.parametrize("curve", CURVE_NAMES)
def test_curves_go_from_0_to_1_monotonically_and_clip(curve: str) -> None:
    w = curve_weight(curve, X)
    assert w[0] == 0.0 and w[-1] == 1.0
    assert np.all(np.diff(w) >= -1e-15)
    assert curve_weight(curve, 0.5) == pytest.approx(0.5)  # all are symmetric


def test_smootherstep_has_zero_slope_and_curvature_at_its_ends() -> None:
    h = 1e-4
    for x in (0.0, 1.0):
        d1 = (smootherstep(x + h) - smootherstep(x - h)) / (2 * h)
        d2 = (smootherstep(x + h) - 2 * smootherstep(x) + smootherstep(x - h)) / h**2
        assert abs(d1) < 1e-6 and abs(d2) < 1e-2
    with pytest.raises(ValueError, match="Expected a curve"):
        curve_weight("cubic", 0.5)


@PROP
@given(start=st.floats(0.0, 1.0), length=st.floats(0.5, 2.0),
       blend=st.one_of(st.just(0.0), st.floats(1e-3, 0.25)), weight=st.floats(0.0, 1.0))
def test_window_weights(start: float, length: float, blend: float, weight: float) -> None:
    end = start + length
    t = np.linspace(start - 1.0, end + 1.0, 301)
    w = window_weights(t, start, end, blend, blend, weight)
    assert np.all(w[(t < start - 1e-9) | (t > end + 1e-9)] == 0.0)
    # strictly inside: at an eased end the weight is 0
    inner = (t > start + blend) & (t < end - blend)
    assert np.allclose(w[inner], weight)
    assert np.all((w >= 0.0) & (w <= weight + 1e-15))


OFFSET = st.floats(-2.0, 2.0).filter(lambda v: abs(v) > 1e-3)
RATE = st.floats(-40.0, 40.0)


@PROP
@given(x0=OFFSET, v0=RATE, duration=st.floats(0.1, 1.0))
def test_quintic_offset_starts_at_x0_ends_at_zero_and_never_passes_it(x0: float, v0: float,
                                                                      duration: float) -> None:
    s = np.linspace(0.0, duration, 201)
    y = quintic_offset(np.array([x0]), np.array([v0]), s, duration)[:, 0]
    assert y[0] == pytest.approx(x0, abs=1e-12)
    assert abs(y[-1]) < 1e-12
    assert np.all(y * x0 >= -1e-12)  # one-signed: the result never passes B's pose
    if -v0 * duration / x0 < 2.5:  # the quintic branch keeps the rate
        h = 1e-6 * duration
        rate = (quintic_offset(np.array([x0]), np.array([v0]), np.array([h]), duration)[0, 0]
                - x0) / h
        assert rate == pytest.approx(v0, rel=1e-3, abs=1e-3)


@PROP
@given(x0=OFFSET, v0=RATE, duration=st.floats(0.1, 1.0), share=st.floats(0.1, 1.0))
def test_damped_offset_is_one_signed_and_exact_at_the_end(x0: float, v0: float,
                                                          duration: float, share: float) -> None:
    s = np.linspace(0.0, duration, 201)
    y = damped_offset(np.array([x0]), np.array([v0]), s, share * duration, duration)[:, 0]
    assert y[0] == pytest.approx(x0) and abs(y[-1]) < 1e-12
    assert np.all(y * x0 >= -1e-12)


def test_the_quintic_kernel_is_one_minus_smootherstep() -> None:
    s = np.linspace(0.0, 0.3, 31)
    assert np.allclose(decay_kernel("quintic", s, 0.15, 0.3), 1.0 - smootherstep(s / 0.3),
                       atol=1e-15)
