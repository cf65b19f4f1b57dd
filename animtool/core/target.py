"""Targets to aim or reach at: a fixed point, a node's world position, or a track of points.

Look-at aims a head at a target and IK puts an effector on one; both take the same three
kinds and sample them per frame to world positions ``(F, 3)`` (scene units).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from animtool.errors import UsageError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class TargetTrack:
    """A target moving along points: ``times`` ``(K,)`` seconds, ``points`` ``(K, 3)`` world
    positions (scene units); linearly interpolated, clamped before the first and after the last
    time (the glTF sampling rule)."""

    times: FloatArray
    points: FloatArray

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=np.float64).reshape(-1)
        points = np.array(self.points, dtype=np.float64)
        times.flags.writeable = False
        points.flags.writeable = False
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "points", points)

    @classmethod
    def checked(cls, times: ArrayLike, points: ArrayLike, where: str) -> TargetTrack:
        """A track of ``times`` ``(K,)`` and ``points`` ``(K, 3)``; UsageError
        ``"<where>: <every problem>"`` when it cannot be used (for readers of track files)."""
        track = cls(np.asarray(times, dtype=np.float64),
                    np.asarray(points, dtype=np.float64).reshape(-1, 3))
        problems = track.problems()
        if problems:
            raise UsageError(f"{where}: " + "; ".join(problems))
        return track

    def problems(self) -> list[str]:
        """Every reason the track cannot be used (empty when it is fine)."""
        t, p = self.times, self.points
        out = []
        if len(t) == 0:
            out.append("target track: expected at least one time, got none")
        if p.ndim != 2 or p.shape[-1:] != (3,) or len(p) != len(t):
            out.append(f"target track: expected points of shape ({len(t)}, 3), got {p.shape}")
        if not np.all(np.isfinite(t)) or not np.all(np.isfinite(p)):
            out.append("target track: expected finite times and points")
        elif len(t) > 1 and np.any(np.diff(t) < 0):
            i = int(np.flatnonzero(np.diff(t) < 0)[0])
            out.append(f"target track: expected non-decreasing times, got {t[i]:g} then "
                       f"{t[i + 1]:g}")
        return out

    def sample(self, times: ArrayLike) -> FloatArray:
        """``(F, 3)`` positions at ``times`` ``(F,)`` seconds."""
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        return np.stack([np.interp(t, self.times, self.points[:, c]) for c in range(3)], axis=-1)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _is_point(p: Any) -> bool:
    return isinstance(p, list) and len(p) == 3 and all(_is_number(v) for v in p)


def target_track_from_json(data: Any, prefix: str) -> TargetTrack:
    """A :class:`TargetTrack` from ``{"times": [t, ...], "points": [[x, y, z], ...]}``.

    Raises UsageError (``"<prefix>: target track: ..."``) saying what was expected and what
    was found.
    """
    if not isinstance(data, Mapping):
        raise UsageError(f"{prefix}: target track: expected an object with 'times' and "
                         f"'points', got {type(data).__name__}")
    missing = [k for k in ("times", "points") if k not in data]
    if missing:
        raise UsageError(f"{prefix}: target track: missing "
                         f"{', '.join(repr(k) for k in missing)} "
                         "(expected {\"times\": [t, ...], \"points\": [[x, y, z], ...]})")
    times, points = data["times"], data["points"]
    if not isinstance(times, list) or not all(_is_number(v) for v in times):
        raise UsageError(f"{prefix}: target track: 'times' must be a list of numbers (seconds)")
    if not isinstance(points, list) or not all(_is_point(p) for p in points):
        bad = next((i for i, p in enumerate(points) if not _is_point(p)), 0) \
            if isinstance(points, list) else None
        where = f" (point {bad} is {points[bad]!r})" if bad is not None else ""
        raise UsageError(f"{prefix}: target track: 'points' must be a list of [x, y, z] "
                         f"numbers{where}")
    if len(times) != len(points):
        raise UsageError(f"{prefix}: target track: expected as many points as times, got "
                         f"{len(points)} points and {len(times)} times")
    return TargetTrack.checked(times, points, prefix)


def target_points(times: FloatArray, point: ArrayLike | None = None,
                  node_world: FloatArray | None = None,
                  track: TargetTrack | None = None) -> FloatArray:
    """World target positions ``(F, 3)`` at ``times`` ``(F,)``: the fixed ``point`` ``(3,)``,
    else ``node_world`` (a node's world positions at those times, ``(F, 3)``), else the
    ``track`` sampled there. ValueError when none is given."""
    if point is not None:
        return np.broadcast_to(np.asarray(point, dtype=np.float64), (len(times), 3))
    if node_world is not None:
        return node_world
    if track is not None:
        return track.sample(times)
    raise ValueError("Expected a target point, node positions or track, got none")


__all__ = ["TargetTrack", "target_points", "target_track_from_json"]
