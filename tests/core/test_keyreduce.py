"""``animtool.core.keyreduce``: error-bounded key removal for one curve.

The contract: ``reduce_keys`` returns sorted, unique indices that include the first and last
key, and the curve through the kept keys (interpolated the track's way) stays within the
tolerance of the reference at every original key (``track_error_at_keys``). For LINEAR
translation-like curves that also bounds the error between keys, so that is checked densely.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from animtool.core import keyreduce, quat
from animtool.core.keyreduce import (
    distance_error,
    interpolate,
    max_abs_error,
    reduce_keys,
    reduce_keys_many,
    reduction_thresholds,
    rotation_error,
    track_error_at_keys,
)
from animtool.core.quantize import quantize_rotations
from animtool.io.accessors import SHORT

PROPERTY = settings(max_examples=60, deadline=None)
SLACK = 1e-12  # absolute, on top of the tolerance: float noise of the error functions


def _random_times(rng: np.random.Generator, k: int, uniform: bool) -> np.ndarray:
    if uniform:
        return np.arange(k) / 30.0
    return np.cumsum(np.concatenate([[0.0], rng.uniform(0.001, 0.3, size=k - 1)]))


def _random_curves(rng: np.random.Generator, curves: int, mode: str, max_keys: int,
                   min_step: float) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """``curves`` random walks of 1 to ``max_keys`` keys (quaternions for ``slerp``) and their
    references, 1e-3 of noise off: ``(times, values, references)``."""
    times, values, refs = [], [], []
    for _ in range(curves):
        k = int(rng.integers(1, max_keys))
        times.append(np.cumsum(rng.uniform(min_step, 1.0, k)))
        if mode == "slerp":
            v = quat.normalize(np.cumsum(rng.normal(size=(k, 4)) * 0.05, axis=0) + quat.IDENTITY)
        else:
            v = np.cumsum(rng.normal(size=(k, 3)) * 0.05, axis=0)
        values.append(v)
        refs.append(v + rng.normal(size=v.shape) * 1e-3)
    return times, values, refs


def _check_kept(kept: np.ndarray, k: int) -> None:
    assert kept.dtype.kind == "i"
    assert kept[0] == 0 and kept[-1] == k - 1
    assert np.all(np.diff(kept) > 0), kept


def _dense_linear(times: np.ndarray, kept: np.ndarray, values: np.ndarray,
                  t: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t, times[kept], values[kept, c]) for c in
                     range(values.shape[1])], axis=-1)


# ---------------------------------------------------------------------------- examples
@pytest.mark.parametrize("uniform", [True, False])
def test_straight_line_reduces_to_two_keys(uniform: bool) -> None:
    rng = np.random.default_rng(1)
    times = _random_times(rng, 50, uniform)
    values = np.array([0.1, -0.2, 0.3]) + times[:, None] * np.array([1.0, 2.0, -0.5])
    kept = reduce_keys(times, values, values, 1e-9, "linear", distance_error)
    assert kept.tolist() == [0, 49]


def test_constant_reduces_to_two_keys_in_every_mode() -> None:
    times = np.arange(20) / 24.0
    q = np.tile(quat.from_axis_angle([0.0, 1.0, 0.0], 0.3), (20, 1))
    assert reduce_keys(times, q, q, 1e-9, "slerp", rotation_error).tolist() == [0, 19]
    v = np.full((20, 2), 0.25)
    assert reduce_keys(times, v, v, 0.0, "step", max_abs_error).tolist() == [0, 19]
    assert reduce_keys(times, v, v, 0.0, "linear", max_abs_error).tolist() == [0, 19]


def test_constant_angular_velocity_reduces_to_two_keys() -> None:
    times = np.arange(31) / 30.0
    angles = 2.5 * times  # rad; 2.5 rad in all, under pi, so slerp takes this path
    q = quat.from_axis_angle(np.array([0.3, 1.0, -0.2]), angles)
    kept = reduce_keys(times, q, q, 1e-9, "slerp", rotation_error)
    assert kept.tolist() == [0, 30]


@pytest.mark.parametrize("k", [1, 2])
def test_one_or_two_keys_are_kept(k: int) -> None:
    times = np.arange(k, dtype=float)
    v = np.arange(k, dtype=float)[:, None]
    assert reduce_keys(times, v, v, 10.0, "linear", max_abs_error).tolist() == list(range(k))


def test_corners_above_tolerance_are_kept() -> None:
    """A zigzag whose corners stick out far beyond the tolerance keeps every corner."""
    times = np.arange(21) / 10.0
    zig = np.where(np.arange(21) % 2 == 0, 0.0, 1.0)[:, None]
    kept = reduce_keys(times, zig, zig, 0.01, "linear", max_abs_error)
    assert kept.tolist() == list(range(21))


def test_polyline_keeps_its_vertices_only() -> None:
    """Three straight segments sampled densely reduce to their four vertices."""
    times = np.arange(31) / 10.0
    vertices_t = np.array([0.0, 1.0, 2.0, 3.0])
    vertices_v = np.array([0.0, 1.0, -1.0, 0.5])
    v = np.interp(times, vertices_t, vertices_v)[:, None]
    kept = reduce_keys(times, v, v, 1e-6, "linear", max_abs_error)
    assert kept.tolist() == [0, 10, 20, 30]


def test_step_keeps_the_changes() -> None:
    times = np.arange(12) / 10.0
    v = np.array([0, 0, 0, 1, 1, 1, 1, 5, 5, 2, 2, 2], dtype=float)[:, None]
    kept = reduce_keys(times, v, v, 0.1, "step", max_abs_error)
    err = track_error_at_keys(times, kept, v, v, "step", max_abs_error)
    assert err.max() == 0.0
    # every change of value needs its key; repeats do not (the last key is always kept)
    assert set(kept.tolist()) >= {0, 3, 7, 9, 11}
    assert len(kept) <= 6


def test_track_error_at_keys_of_all_keys_is_zero() -> None:
    rng = np.random.default_rng(5)
    times = _random_times(rng, 15, False)
    v = rng.normal(size=(15, 3))
    err = track_error_at_keys(times, np.arange(15), v, v, "linear", distance_error)
    assert err.shape == (15,) and np.all(err == 0.0)


def test_track_error_at_keys_step_reaches_last_key() -> None:
    """STEP through every key reproduces every key, the last one included."""
    times = np.array([0.0, 1.0, 2.0])
    v = np.array([[0.0], [0.0], [1.0]])
    err = track_error_at_keys(times, np.arange(3), v, v, "step", max_abs_error)
    assert err.tolist() == [0.0, 0.0, 0.0]


def test_track_error_at_keys_single_key() -> None:
    times = np.arange(4) / 10.0
    v = np.array([[0.0], [1.0], [2.0], [3.0]])
    err = track_error_at_keys(times, np.array([0]), v, v, "linear", max_abs_error)
    assert err.tolist() == [0.0, 1.0, 2.0, 3.0]


def test_error_functions() -> None:
    q = quat.from_axis_angle([0.0, 0.0, 1.0], np.array([0.0, 0.4]))
    assert rotation_error(q[:1], -q[:1])[0] == pytest.approx(0.0, abs=1e-12)  # double cover
    assert rotation_error(q[:1], q[1:])[0] == pytest.approx(0.4, abs=1e-12)
    a = np.array([[0.0, 0.0, 0.0]])
    b = np.array([[3.0, -4.0, 0.0]])
    assert distance_error(a, b)[0] == pytest.approx(5.0)
    assert max_abs_error(a, b)[0] == pytest.approx(4.0)


def test_interpolate_modes() -> None:
    va = np.array([[0.0, 2.0]])
    vb = np.array([[1.0, 4.0]])
    u = np.array([0.25])
    assert interpolate("linear", va, vb, u).tolist() == [[0.25, 2.5]]
    assert interpolate("step", va, vb, u).tolist() == [[0.0, 2.0]]
    qa = quat.from_axis_angle([1.0, 0.0, 0.0], 0.0)[None]
    qb = quat.from_axis_angle([1.0, 0.0, 0.0], 1.0)[None]
    mid = interpolate("slerp", qa, -qb, np.array([0.5]))  # shortest path, whatever the sign
    assert rotation_error(mid, quat.from_axis_angle([1.0, 0.0, 0.0], 0.5)[None])[0] < 1e-12


# ---------------------------------------------------------------------------- properties
@PROPERTY
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(3, 200), uniform=st.booleans(),
       step=st.floats(0.001, 0.5), tol_frac=st.floats(0.0, 2.0))
def test_linear_random_walk(seed: int, k: int, uniform: bool, step: float,
                            tol_frac: float) -> None:
    rng = np.random.default_rng(seed)
    times = _random_times(rng, k, uniform)
    values = np.cumsum(rng.normal(scale=step, size=(k, 3)), axis=0)
    tol = tol_frac * step
    kept = reduce_keys(times, values, values, tol, "linear", distance_error)
    _check_kept(kept, k)
    err = track_error_at_keys(times, kept, values, values, "linear", distance_error)
    assert err.max() <= tol + SLACK
    # piecewise linear against piecewise linear: the keys bound the error everywhere
    dense = np.unique(np.concatenate([times, np.linspace(times[0], times[-1], 4 * k)]))
    gap = distance_error(_dense_linear(times, kept, values, dense),
                         _dense_linear(times, np.arange(k), values, dense))
    assert gap.max() <= tol + SLACK


@PROPERTY
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(3, 200), uniform=st.booleans(),
       step=st.floats(0.001, 0.3), tol_frac=st.floats(0.0, 3.0), flips=st.booleans())
def test_slerp_random_walk(seed: int, k: int, uniform: bool, step: float, tol_frac: float,
                           flips: bool) -> None:
    rng = np.random.default_rng(seed)
    times = _random_times(rng, k, uniform)
    inc = quat.from_axis_angle(rng.normal(size=(k, 3)), rng.normal(scale=step, size=k))
    q = np.zeros((k, 4))
    acc = quat.normalize(rng.normal(size=4))
    for i in range(k):  # a loop over the keys of one test curve
        acc = quat.normalize(quat.mul(acc, inc[i]))
        q[i] = acc
    if flips:  # same rotations, random signs: the caller makes them continuous first
        q = q * np.where(rng.random(k) < 0.5, -1.0, 1.0)[:, None]
    ref = quat.make_continuous(q)
    tol = tol_frac * step
    kept = reduce_keys(times, ref, ref, tol, "slerp", rotation_error)
    _check_kept(kept, k)
    err = track_error_at_keys(times, kept, ref, ref, "slerp", rotation_error)
    assert err.max() <= tol + 1e-9  # rotation_error works through atan2 of float64 quats


@PROPERTY
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(3, 150), runs=st.integers(1, 20),
       noise=st.floats(0.0, 0.05), tol=st.floats(0.0, 0.2))
def test_step_random_segments(seed: int, k: int, runs: int, noise: float, tol: float) -> None:
    rng = np.random.default_rng(seed)
    times = _random_times(rng, k, False)
    level = rng.normal(size=(runs, 2))
    run_of = np.sort(rng.integers(0, runs, size=k))
    values = level[run_of] + rng.normal(scale=noise, size=(k, 2))
    kept = reduce_keys(times, values, values, tol, "step", max_abs_error)
    _check_kept(kept, k)
    err = track_error_at_keys(times, kept, values, values, "step", max_abs_error)
    assert err.max() <= tol + SLACK


@PROPERTY
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(3, 120))
def test_quantized_candidates_within_tolerance_of_reference(seed: int, k: int) -> None:
    """Reducing stored (quantized) values still bounds the error against the reference."""
    rng = np.random.default_rng(seed)
    times = np.arange(k) / 30.0
    angles = np.cumsum(rng.normal(scale=0.05, size=k))
    ref = quat.make_continuous(quat.from_axis_angle(rng.normal(size=3), angles))
    stored = quantize_rotations(ref, SHORT)
    q_err = rotation_error(stored, ref).max()
    tol = q_err + 1e-3
    kept = reduce_keys(times, stored, ref, tol, "slerp", rotation_error)
    _check_kept(kept, k)
    err = track_error_at_keys(times, kept, stored, ref, "slerp", rotation_error)
    assert err.max() <= tol + 1e-9


@given(seed=st.integers(0, 2**32 - 1), curves=st.integers(1, 8),
       mode=st.sampled_from(["linear", "slerp", "step"]), constant=st.booleans())
@settings(max_examples=60, deadline=None)
def test_many_curves_at_once_equal_one_call_each(seed: int, curves: int, mode: str,
                                                 constant: bool) -> None:
    """The batched reduction keeps exactly the keys one reduce_keys call per curve keeps
    (and the first key alone where the curve's first value holds everywhere)."""
    rng = np.random.default_rng(seed)
    times, values, refs = _random_curves(rng, curves, mode, 60, 0.01)
    tols = [float(rng.choice([1e-3, 0.01, 0.05, 0.2, 1.0])) for _ in range(curves)]
    error = rotation_error if mode == "slerp" else distance_error
    got = reduce_keys_many(times, values, refs, tols, mode, error, constant=constant)
    for t, v, r, tol, kept in zip(times, values, refs, tols, got, strict=True):
        flat = len(t) > 1 and error(np.broadcast_to(v[:1], r.shape), r).max() <= tol
        expected = np.array([0]) if constant and flat else reduce_keys(t, v, r, tol, mode, error)
        np.testing.assert_array_equal(kept, expected)


@given(seed=st.integers(0, 2**32 - 1), curves=st.integers(1, 8),
       mode=st.sampled_from(["linear", "slerp", "step"]), constant=st.booleans())
@settings(max_examples=60, deadline=None)
def test_thresholds_tell_when_every_key_stays(seed: int, curves: int, mode: str,
                                             constant: bool) -> None:
    """Just below a curve's threshold the reduction keeps every key; at it, fewer. Checked
    against reduce_keys_many itself at both tolerances, per curve."""
    rng = np.random.default_rng(seed)
    times, values, refs = _random_curves(rng, curves, mode, 40, 0.0)  # repeated times too
    error = rotation_error if mode == "slerp" else distance_error
    found = reduction_thresholds(times, values, refs, mode, error, constant=constant)
    assert found.shape == (curves,)
    for t, v, r, threshold in zip(times, values, refs, found, strict=True):
        if not np.isfinite(threshold):  # nothing can go: one or two keys, not constant
            assert len(t) <= 2 and not (constant and len(t) > 1)
            continue
        below = reduce_keys_many([t], [v], [r], [np.nextafter(threshold, 0.0)], mode, error,
                                 constant=constant)[0]
        at = reduce_keys_many([t], [v], [r], [threshold], mode, error, constant=constant)[0]
        np.testing.assert_array_equal(below, np.arange(len(t)))
        assert len(at) < len(t)


@given(costs=st.lists(st.one_of(st.floats(0.0, 10.0), st.just(np.inf)), min_size=0,
                      max_size=40))
@settings(max_examples=200, deadline=None)
def test_keys_removed_together_are_apart_and_cheapest_first(costs: list[float]) -> None:
    """No two neighbours go in one round; every removable key that stays has a neighbour going
    that costs no more (so the round is as full as it can be, cheapest first); a key cheaper
    than both neighbours always goes."""
    cost = np.array(costs, dtype=np.float64)
    remove = keyreduce._cheapest_apart(cost)
    assert not np.any(remove[1:] & remove[:-1])
    assert not np.any(remove & ~np.isfinite(cost))
    for i in np.flatnonzero(np.isfinite(cost) & ~remove):
        near = [j for j in (i - 1, i + 1) if 0 <= j < len(cost) and remove[j]]
        assert near and min(cost[j] for j in near) <= cost[i], (i, cost, remove)
    padded = np.concatenate([[np.inf], cost, [np.inf]])
    minima = np.isfinite(cost) & (cost < padded[:-2]) & (cost <= padded[2:])
    assert np.all(remove[minima])


def test_rising_costs_lose_every_other_key_in_one_round() -> None:
    """A curve whose removal errors rise along it (an accelerating line): one round removes
    about half of its interior keys, not only the cheapest one."""
    times = np.arange(21) / 20.0
    values = np.stack([times ** 3, np.zeros(21), np.zeros(21)], axis=-1)
    kept = reduce_keys(times, values, values, 1.0, "linear", distance_error, max_rounds=1)
    assert len(kept) <= 21 - 9, kept


def test_many_curves_of_none() -> None:
    assert reduce_keys_many([], [], [], [], "linear", distance_error) == []


def test_module_exports() -> None:
    assert callable(keyreduce.reduce_keys) and callable(keyreduce.track_error_at_keys)
