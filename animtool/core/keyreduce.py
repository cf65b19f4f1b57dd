"""Error-bounded keyframe reduction for one sampled curve, vectorised over keys.

Given key times, candidate values (possibly quantized) and the reference values at the same
keys, find a subset of keys such that interpolating the kept candidate values reproduces every
reference key within a tolerance. Works in rounds: each round computes, for every kept interior
key at once, the worst error that removing it would cause (over every original key between its
neighbours, with numpy segment reductions; only for keys whose neighbours changed), then
removes a non-adjacent subset of the keys that stay within tolerance, cheapest first. About
log2(K) rounds, each O(K) in numpy; no Python loop over keys.

For LINEAR translation/scale/weights the difference between two piecewise-linear curves is
largest at a breakpoint, and every breakpoint is an original key, so checking the keys bounds
the error everywhere. For rotations (slerp) it holds up to second order; the compress pass
measures the result again on a dense grid.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
ErrorFn = Callable[[FloatArray, FloatArray], FloatArray]


def rotation_error(a: FloatArray, b: FloatArray) -> FloatArray:
    """Angle between rotations, radians ``(N,)``, double-cover aware.

    ``4 asin(|a' - b'| / 2)`` for the unit quaternions ``a'``, ``b'`` on one hemisphere: no
    quaternion product (this is the inner loop of every reduction), and the difference keeps
    small angles exact to rounding; :func:`animtool.core.quat.angle` is the general form.
    """
    a = a / np.sqrt(np.einsum("ij,ij->i", a, a))[:, None]
    b = b / np.sqrt(np.einsum("ij,ij->i", b, b))[:, None]
    side = np.where(np.einsum("ij,ij->i", a, b) < 0.0, -1.0, 1.0)
    d = a - b * side[:, None]
    return 4.0 * np.arcsin(np.minimum(0.5 * np.sqrt(np.einsum("ij,ij->i", d, d)), 1.0))


def distance_error(a: FloatArray, b: FloatArray) -> FloatArray:
    """Euclidean distance ``(N,)``."""
    return np.linalg.norm(a - b, axis=-1)


def max_abs_error(a: FloatArray, b: FloatArray) -> FloatArray:
    """Largest absolute component difference ``(N,)``."""
    return np.abs(a - b).max(axis=-1)


def interpolate(mode: str, va: FloatArray, vb: FloatArray, u: FloatArray) -> FloatArray:
    """Values between ``va`` and ``vb`` ``(N, C)`` at fractions ``u`` ``(N,)``.

    ``mode``: ``"linear"`` (lerp), ``"slerp"`` (rotations, shortest path) or ``"step"``.
    """
    if mode == "step":
        return va
    if mode == "slerp":
        return quat.slerp(va, vb, u)
    return va + (vb - va) * u[:, None]


def reduce_keys(
    times: FloatArray,
    values: FloatArray,
    reference: FloatArray,
    tolerance: float,
    mode: str,
    error: ErrorFn,
    max_rounds: int = 64,
) -> IntArray:
    """Indices of the keys to keep (sorted; the first and last always kept).

    Args:
        times: ``(K,)`` key times, seconds, non-decreasing.
        values: ``(K, C)`` candidate values at the keys (what will be stored).
        reference: ``(K, C)`` values the result must stay within ``tolerance`` of.
        tolerance: in the unit of ``error`` (radians, scene units ...).
        mode: ``"linear"``, ``"slerp"`` or ``"step"``.
        error: per-row error between two ``(N, C)`` arrays.

    Each round removes, among the keys whose removal keeps every original key within
    ``tolerance``, a set of non-adjacent ones, cheapest first (:func:`_cheapest_apart`;
    :func:`reduce_keys_many` runs the rounds for many curves at once).
    """
    if len(times) <= 2:
        return np.arange(len(times))
    return reduce_keys_many([times], [values], [reference], [tolerance], mode, error,
                            max_rounds=max_rounds)[0]


def track_error_at_keys(
    times: FloatArray,
    kept: IntArray,
    values: FloatArray,
    reference: FloatArray,
    mode: str,
    error: ErrorFn,
) -> FloatArray:
    """``(K,)`` error at every original key of the curve through ``values[kept]``."""
    kt = times[kept]
    i = np.clip(np.searchsorted(kt, times, side="right") - 1, 0, max(len(kept) - 2, 0))
    if len(kept) == 1:
        approx = np.repeat(values[kept[:1]], len(times), axis=0)
        return error(approx, reference)
    ta = kt[i]
    td = kt[i + 1] - ta
    u = np.clip(np.where(td > 0, (times - ta) / np.where(td > 0, td, 1.0), 0.0), 0.0, 1.0)
    approx = interpolate(mode, values[kept[i]], values[kept[i + 1]], u)
    exact = u == 0.0
    approx = np.where(exact[:, None], values[kept[i]], approx)
    approx = np.where((times >= kt[-1])[:, None], values[kept[-1]], approx)  # clamped after
    return error(approx, reference)


def _joined(times: Sequence[FloatArray], values: Sequence[FloatArray],
            reference: Sequence[FloatArray]) -> tuple[IntArray, IntArray, IntArray, FloatArray,
                                                      FloatArray, FloatArray]:
    """Many curves end to end: ``(counts (N,), starts (N,), curve (K,), times (K,),
    values (K, C), reference (K, C))``, ``curve`` the curve of each joined key."""
    counts = np.array([len(t) for t in times], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    curve = np.repeat(np.arange(len(counts)), counts)
    t_all = np.concatenate([np.asarray(t, dtype=np.float64) for t in times])
    v_all = np.concatenate([np.asarray(v, dtype=np.float64) for v in values])
    r_all = np.concatenate([np.asarray(r, dtype=np.float64) for r in reference])
    return counts, starts, curve, t_all, v_all, r_all


def _first_value_error(v_all: FloatArray, r_all: FloatArray, starts: IntArray,
                       curve: IntArray, error: ErrorFn) -> FloatArray:
    """Per joined curve ``(N,)``: the worst error of its first value against every key."""
    return np.maximum.reduceat(error(v_all[starts[curve]], r_all), starts)


def reduction_thresholds(
    times: Sequence[FloatArray],
    values: Sequence[FloatArray],
    reference: Sequence[FloatArray],
    mode: str,
    error: ErrorFn,
    constant: bool = False,
) -> FloatArray:
    """Per curve ``(N,)``: the smallest tolerance at which :func:`reduce_keys_many` (same
    arguments) keeps fewer than every key. Below it the result is every key, so the
    reduction need not run: no single interior key can go (its removal error, against the
    neighbours on both sides, is what the first round tests) and, with ``constant``, the first
    value is not within it of every reference key. ``inf`` for curves that always keep every
    key (fewer than three keys, and not ``constant``)."""
    if len(times) == 0:
        return np.full(0, np.inf)
    counts, starts, curve, t_all, v_all, r_all = _joined(times, values, reference)
    out = np.full(len(counts), np.inf)
    if constant:
        out = np.where(counts > 1, _first_value_error(v_all, r_all, starts, curve, error),
                       np.inf)
    interior = np.ones(len(t_all), dtype=bool)
    interior[starts] = False
    interior[starts + counts - 1] = False
    c = np.flatnonzero(interior)
    if len(c):
        ta = t_all[c - 1]
        td = t_all[c + 1] - ta
        u = np.where(td > 0, (t_all[c] - ta) / np.where(td > 0, td, 1.0), 0.0)
        err = error(interpolate(mode, v_all[c - 1], v_all[c + 1], u), r_all[c])
        np.minimum.at(out, curve[c], err)
    return out


def _cheapest_apart(cost: FloatArray) -> NDArray[np.bool_]:
    """Which of a row of keys to remove together, from their removal costs ``(N,)`` (``inf``:
    may not go): no two neighbours, cheapest first. The keys cheaper than both neighbours go,
    their neighbours stay, and among the keys left free the same again, until none is: a round
    removes about every other removable key, not only the local minima (a curve whose costs
    rise along it would otherwise lose one key per round)."""
    remove = np.zeros(len(cost), dtype=bool)
    free = np.isfinite(cost)
    while free.any():
        free_cost = np.where(free, cost, np.inf)
        left_free = np.concatenate([[np.inf], free_cost[:-1]])
        right_free = np.concatenate([free_cost[1:], [np.inf]])
        pick = free & (cost < left_free) & (cost <= right_free)
        if not pick.any():
            break
        remove |= pick
        free &= ~pick
        free[1:] &= ~pick[:-1]
        free[:-1] &= ~pick[1:]
    return remove


def reduce_keys_many(
    times: Sequence[FloatArray],
    values: Sequence[FloatArray],
    reference: Sequence[FloatArray],
    tolerances: Sequence[float],
    mode: str,
    error: ErrorFn,
    constant: bool = False,
    max_rounds: int = 64,
) -> list[IntArray]:
    """:func:`reduce_keys` on many curves at once: the kept key indices of each curve.

    The curves are concatenated and reduced in the same rounds (each curve's first and last
    keys are fixed, so no segment spans two curves): the result equals one
    :func:`reduce_keys` call per curve, with one set of numpy calls per round for all of them.

    Args:
        times, values, reference: per curve ``(K_i,)``, ``(K_i, C)``, ``(K_i, C)`` as in
            :func:`reduce_keys` (every curve the same width ``C``).
        tolerances: per curve, in the unit of ``error``.
        constant: a curve whose first value stays within its tolerance of every reference
            key becomes that one key (``[0]``).
    """
    if len(times) == 0:
        return []
    counts, starts, curve, t_all, v_all, r_all = _joined(times, values, reference)
    tol_key = np.repeat(np.asarray(tolerances, dtype=np.float64), counts)
    single = np.zeros(len(counts), dtype=bool)
    if constant:
        worst = _first_value_error(v_all, r_all, starts, curve, error)
        single = (counts > 1) & (worst <= np.asarray(tolerances, dtype=np.float64))
    fixed = np.zeros(len(t_all), dtype=bool)
    fixed[starts] = True
    fixed[starts + counts - 1] = True
    active = ~single[curve]
    kept = np.flatnonzero(active)
    # each kept key's removal error, valid while its neighbours stay: a round recomputes it
    # only for the keys next to the ones the last round removed
    removal = np.full(len(t_all), np.inf)
    stale = np.ones(len(t_all), dtype=bool)
    for _ in range(max_rounds):
        n = len(kept)
        if n <= 2:
            break
        a, c, b = kept[:-2], kept[1:-1], kept[2:]
        movable = np.flatnonzero(~fixed[c])
        if len(movable) == 0:
            break
        todo = movable[stale[c[movable]]]
        if len(todo):
            am, bm = a[todo], b[todo]
            lengths = bm - am - 1
            offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
            total = int(lengths.sum())
            seg = np.repeat(np.arange(len(todo)), lengths)
            m = am[seg] + 1 + (np.arange(total) - offsets[seg])
            ta = t_all[am[seg]]
            td = t_all[bm[seg]] - ta
            u = np.where(td > 0, (t_all[m] - ta) / np.where(td > 0, td, 1.0), 0.0)
            approx = interpolate(mode, v_all[am[seg]], v_all[bm[seg]], u)
            err = error(approx, r_all[m])
            removal[c[todo]] = np.maximum.reduceat(err, offsets)
            stale[c[todo]] = False
        cand_err = removal[c[movable]]
        ok = cand_err <= tol_key[c[movable]]
        if not ok.any():
            break
        e = np.full(n - 2, np.inf)
        e[movable[ok]] = cand_err[ok]
        remove = _cheapest_apart(e)
        # a curve that loses no key this round never will: its keys are fixed from now on
        changed = np.zeros(len(counts), dtype=bool)
        changed[curve[c[remove]]] = True
        settled = c[movable]
        fixed[settled[~changed[curve[settled]]]] = True
        gone = np.flatnonzero(remove) + 1  # positions in kept; never adjacent, never an end
        stale[kept[gone - 1]] = True
        stale[kept[gone + 1]] = True
        keep_mask = np.ones(n, dtype=bool)
        keep_mask[1:-1] = ~remove
        kept = kept[keep_mask]
    kept_curve = curve[kept]
    out: list[IntArray] = []
    bounds = np.searchsorted(kept_curve, np.arange(len(counts) + 1))
    for i in range(len(counts)):
        if single[i]:
            out.append(np.array([0], dtype=np.int64))
        else:
            out.append(kept[bounds[i]:bounds[i + 1]] - starts[i])
    return out
