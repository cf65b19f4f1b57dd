"""Clip editing: cut a sub-clip exactly at its range ends, re-time by speed, resample at a rate.

Cuts are exact: each track gets a key sampled at the range start and end (not snapped to the
nearest key) and keeps its keys strictly inside. A LINEAR rotation cut inside an interval is a
sub-arc of the same slerp, a CUBICSPLINE cut is the same cubic: the new key holds the curve's
value and its time derivative (glTF tangents are per second, ``dp/dt``), and an unchanged key
keeps its own tangents, so every remaining interval's Hermite cubic is the source's. STEP holds.

Times are seconds; values ``(K, C)`` (``(K, 3, C)`` for CUBICSPLINE); vectorised over keys.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.clip import Clip, Track, uniform_times

FloatArray = NDArray[np.float64]

TIME_EPS = 1e-9  # s: a range end this close to a key is that key


def _cubic_at(keys: FloatArray, values: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
    """Raw (unnormalised) cubic value ``(C,)`` and its time derivative ``(C,)`` at ``t``."""
    k = len(keys)
    if k == 1 or t <= keys[0]:  # clamped before the first key: constant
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
