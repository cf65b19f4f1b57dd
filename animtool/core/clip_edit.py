"""Clip editing: cut a sub-clip exactly at its range ends, re-time by speed, resample at a rate.

Cuts are exact: each track gets a key sampled at the range start and end (not snapped to the
nearest key) and keeps its keys strictly inside. A LINEAR rotation cut inside an interval is a
sub-arc of the same slerp, a CUBICSPLINE cut is the same cubic: the new key holds the curve's
value and its time derivative (glTF tangents are per second, ``dp/dt``), and an unchanged key
keeps its own tangents, so every remaining interval's Hermite cubic is the source's. STEP holds.
CUBICSPLINE rotations are the exception: glTF stores unit quaternions, and the raw cubic at a
cut is not unit, so the cut interval is rebuilt from keys on the *normalised* curve (what a
player shows) with that curve's derivative as tangents, subdivided until it is within
``ROTATION_TOLERANCE`` of the source everywhere checked (midpoints of the new keys).

Times are seconds; values ``(K, C)`` (``(K, 3, C)`` for CUBICSPLINE); vectorised over keys.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.clip import Clip, Track, uniform_times

FloatArray = NDArray[np.float64]

TIME_EPS = 1e-9  # s: a range end this close to a key is that key
ROTATION_TOLERANCE = 1e-9  # quaternion components: a rebuilt CUBICSPLINE rotation interval
MAX_PIECES = 512  # sub-keys of one rebuilt interval, at most


def _unit_curve(track: Track, t: FloatArray, side: int = 1) -> tuple[FloatArray, FloatArray]:
    """Normalised cubic ``(N, 4)`` and its time derivative ``(N, 4)`` at ``t`` ``(N,)``.

    ``side`` -1 takes the derivative from the interval ending at a key (its in-tangent)."""
    keys, values = track.times, track.values
    out_p, out_d = [], []
    for x in t:
        if side < 0 and x <= keys[0] + TIME_EPS:  # into the first key: the clamp, constant
            p, d = values[0, 1].copy(), np.zeros(values.shape[-1])
        elif side < 0 and len(keys) > 1:
            i = int(np.searchsorted(keys, x, side="left"))
            if i < len(keys) and abs(keys[i] - x) <= TIME_EPS:
                p, d = values[i, 1].copy(), values[i, 0].copy()
            else:
                p, d = _cubic_at(keys, values, float(x))
        else:
            p, d = _cubic_at(keys, values, float(x))
        out_p.append(p)
        out_d.append(d)
    p, d = np.asarray(out_p), np.asarray(out_d)
    n = np.linalg.norm(p, axis=-1, keepdims=True)
    n = np.where(n > 0, n, 1.0)
    unit = p / n
    return unit, (d - unit * np.sum(unit * d, axis=-1, keepdims=True)) / n


def _rebuilt_rotation(track: Track, a: float, b: float, left_key: bool,
                      right_key: bool) -> tuple[FloatArray, FloatArray]:
    """Keys ``(m + 1,)`` and CUBICSPLINE values ``(m + 1, 3, 4)`` on ``[a, b]`` (inside one
    source interval) following the source's normalised rotation within the tolerance.

    ``left_key`` / ``right_key``: the end is a kept source key (its stored value stays, and only
    the tangent on this side is replaced)."""
    m = 1
    while True:
        t = np.linspace(a, b, m + 1)
        unit, d = _unit_curve(track, t[:-1])
        unit_end, d_end = _unit_curve(track, t[-1:], side=-1)
        unit, d = np.concatenate([unit, unit_end]), np.concatenate([d, d_end])
        if left_key:
            i = int(np.argmin(np.abs(track.times - a)))
            unit[0] = track.values[i, 1]
        if right_key:
            i = int(np.argmin(np.abs(track.times - b)))
            unit[-1] = track.values[i, 1]
        values = np.stack([d, unit, d], axis=1)
        mid = 0.5 * (t[1:] + t[:-1])
        if len(t) < 2 or b - a <= TIME_EPS:
            return t, values
        got = Track(0, "rotation", t, values, "CUBICSPLINE").sample(mid)
        want = track.sample(mid)
        err = np.minimum(np.abs(got - want).max(-1), np.abs(got + want).max(-1)).max()
        if err <= ROTATION_TOLERANCE or m >= MAX_PIECES:
            return t, values
        m *= 2


def _cubic_at(keys: FloatArray, values: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
    """Raw (unnormalised) cubic value ``(C,)`` and its time derivative ``(C,)`` at ``t``."""
    k = len(keys)
    if k == 1 or t < keys[0]:  # clamped before the first key: constant (at it: its out-tangent)
        return values[0, 1].copy(), np.zeros(values.shape[-1])
    if t >= keys[-1]:  # clamped after the last key: constant
        return values[-1, 1].copy(), np.zeros(values.shape[-1])
    i = int(np.clip(np.searchsorted(keys, t, side="right") - 1, 0, k - 2))
    td = keys[i + 1] - keys[i]
    u = (t - keys[i]) / td
    p0, b0 = values[i, 1], values[i, 2]
    p1, a1 = values[i + 1, 1], values[i + 1, 0]
    u2, u3 = u * u, u * u * u
    p = (2 * u3 - 3 * u2 + 1) * p0 + td * (u3 - 2 * u2 + u) * b0 \
        + (-2 * u3 + 3 * u2) * p1 + td * (u3 - u2) * a1
    dp = ((6 * u2 - 6 * u) * p0 + td * (3 * u2 - 4 * u + 1) * b0
          + (-6 * u2 + 6 * u) * p1 + td * (3 * u2 - 2 * u) * a1) / td
    return p, dp


def cut_track(track: Track, start: float, end: float, shift: float) -> Track:
    """``track`` restricted to ``[start, end]`` s, times moved by ``-shift``.

    Keys strictly inside the range are kept as they are; a key is added at each end holding
    the sampled value (CUBICSPLINE: the cubic's value and derivative as both tangents), unless
    a key already sits there (within ``TIME_EPS``).
    """
    keys = track.times
    inside = (keys > start + TIME_EPS) & (keys < end - TIME_EPS)
    at_start = np.flatnonzero(np.abs(keys - start) <= TIME_EPS)
    at_end = np.flatnonzero(np.abs(keys - end) <= TIME_EPS)
    cubic = track.interpolation == "CUBICSPLINE"

    def end_key(t: float, found: NDArray[np.int64], first: bool) -> FloatArray:
        if len(found):  # an existing key: kept as it is (the last one at start, first at end)
            return track.values[found[-1] if first else found[0]][None]
        if cubic:
            p, dp = _cubic_at(keys, track.values, t)
            return np.stack([dp, p, dp])[None]
        return track.sample([t])

    head = end_key(start, at_start, True)
    tail = end_key(end, at_end, False)
    if end - start <= TIME_EPS:  # a single instant
        return Track(track.node, track.path, np.array([start - shift]), head,
                     track.interpolation, track.output_format)
    if cubic and track.path == "rotation":
        return _cut_cubic_rotation(track, start, end, shift, inside, len(at_start) > 0,
                                   len(at_end) > 0)
    times = np.concatenate([[start], keys[inside], [end]]) - shift
    values = np.concatenate([head, track.values[inside], tail])
    if cubic and len(values) > 2:
        # a key added outside the track's own range holds it constant (the clamp): the kept
        # key beside it gets a zero tangent on that side
        values = values.copy()
        if start < keys[0] - TIME_EPS:
            values[1, 0] = 0.0
        if end > keys[-1] + TIME_EPS:
            values[-2, 2] = 0.0
    return Track(track.node, track.path, times, values, track.interpolation, track.output_format)


def _cut_cubic_rotation(track: Track, start: float, end: float, shift: float,
                        inside: NDArray[np.bool_], start_on_key: bool,
                        end_on_key: bool) -> Track:
    """:func:`cut_track` for a CUBICSPLINE rotation: partial intervals rebuilt on unit keys."""
    keys, vals = track.times, track.values
    kin = np.flatnonzero(inside)
    parts_t: list[FloatArray] = []
    parts_v: list[FloatArray] = []
    if len(kin) == 0:
        t, v = _rebuilt_rotation(track, start, end, start_on_key, end_on_key)
        parts_t.append(t)
        parts_v.append(v)
    else:
        first, last = int(kin[0]), int(kin[-1])
        if start_on_key:
            i = int(np.argmin(np.abs(keys - start)))
            parts_t.append(keys[i:i + 1])
            parts_v.append(vals[i:i + 1])
            middle_v = vals[first:last + 1].copy()
        else:
            t, v = _rebuilt_rotation(track, start, float(keys[first]), False, True)
            parts_t.append(t[:-1])
            parts_v.append(v[:-1])
            middle_v = vals[first:last + 1].copy()
            middle_v[0, 0] = v[-1, 0]  # the kept key's in-tangent on the normalised curve
        tail_t = tail_v = None
        if end_on_key:
            i = int(np.argmin(np.abs(keys - end)))
            tail_t, tail_v = keys[i:i + 1], vals[i:i + 1]
        else:
            t, v = _rebuilt_rotation(track, float(keys[last]), end, True, False)
            middle_v[-1, 2] = v[0, 2]  # its out-tangent
            tail_t, tail_v = t[1:], v[1:]
        parts_t += [keys[first:last + 1], tail_t]
        parts_v += [middle_v, tail_v]
    times = np.concatenate(parts_t) - shift
    values = np.concatenate(parts_v)
    return Track(track.node, track.path, times, values, track.interpolation, track.output_format)


def cut(clip: Clip, start: float, end: float, *, name: str | None = None,
        rebase: bool = True) -> Clip:
    """The part of ``clip`` on ``[start, end]`` s; times start at 0 when ``rebase``."""
    if not (end >= start):
        raise ValueError(f"Expected start <= end, got {start:g} > {end:g}")
    shift = start if rebase else 0.0
    return clip.with_tracks([cut_track(tr, start, end, shift) for tr in clip.tracks], name=name)


def retime(clip: Clip, speed: float, *, name: str | None = None) -> Clip:
    """``clip`` played ``speed`` times faster (``> 0``), about its start.

    Key times ``t -> start + (t - start) / speed``; CUBICSPLINE tangents (per second) scale by
    ``speed`` so the curve is the same one, reparametrised. Lossless (a reparametrisation).
    """
    if not (speed > 0 and np.isfinite(speed)):
        raise ValueError(f"Expected a speed > 0, got {speed!r}")
    start = clip.start
    tracks = []
    for tr in clip.tracks:
        values = tr.values
        if tr.interpolation == "CUBICSPLINE":
            values = values.copy()
            values[:, 0] *= speed
            values[:, 2] *= speed
        tracks.append(Track(tr.node, tr.path, start + (tr.times - start) / speed, values,
                            tr.interpolation, tr.output_format))
    return clip.with_tracks(tracks, name=name)


def resample(clip: Clip, rate: float, *, name: str | None = None) -> Clip:
    """``clip`` sampled every ``1 / rate`` s from its start to its end (end included).

    STEP tracks stay STEP; the others become LINEAR (rotations made hemisphere-continuous).
    Lossy unless the source is linear between the new keys. Weights are sampled the same way.
    """
    if not (rate > 0 and np.isfinite(rate)):
        raise ValueError(f"Expected a rate > 0 Hz, got {rate!r}")
    times = uniform_times(clip.start, clip.end, rate)
    tracks = []
    for tr in clip.tracks:
        values = tr.sample(times)
        if tr.path == "rotation":
            values = quat.make_continuous(values)
        interp = "STEP" if tr.interpolation == "STEP" else "LINEAR"
        fmt = tr.output_format
        tracks.append(Track(tr.node, tr.path, times, values, interp, fmt))
    return clip.with_tracks(tracks, name=name)
