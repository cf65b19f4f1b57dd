"""Tracks, clips, and sampling them exactly as the glTF 2.0 spec defines.

A ``Track`` is one animated property of one node; a ``Clip`` is a named set of tracks (one glTF
animation). ``Clip.sample(skeleton, times)`` evaluates a clip to dense local TRS per the spec:

- STEP holds the value of the key at or before ``t``;
- LINEAR lerps translation, scale and weights and slerps rotations along the shortest path;
- CUBICSPLINE is the Hermite spline with tangents scaled by the key interval; rotations are
  normalised afterwards;
- before the first key and after the last the value is clamped to that key;
- a channel the clip does not animate takes the node's rest value.

Times are seconds; shapes are frames first, then bones, then components.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from animtool.core import quat
from animtool.core.skeleton import Skeleton

FloatArray = NDArray[np.float64]

PATHS = ("translation", "rotation", "scale", "weights")
INTERPOLATIONS = ("STEP", "LINEAR", "CUBICSPLINE")
PATH_WIDTH = {"translation": 3, "rotation": 4, "scale": 3}
TRS = ("translation", "rotation", "scale")
MIN_KEY_RATE = 10.0  # Hz: keys sparser than this are hand-set, not a sampling rate
MAX_KEY_RATE = 1000.0  # Hz: key rates above this are not taken as a sampling rate
DISTINCT_GAP = 1e-6  # s, or this fraction of the time: closer times collapse in float32


def _frozen(a: ArrayLike) -> FloatArray:
    arr = np.array(a, dtype=np.float64)
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True)
class OutputFormat:
    """How a track's output values are stored in glTF: component type and normalisation.

    ``component_type`` is the glTF enum (5126 FLOAT, 5120 BYTE, 5121 UNSIGNED_BYTE, 5122 SHORT,
    5123 UNSIGNED_SHORT). Writers use it for rebuilt tracks; ``FLOAT`` is the default. With
    ``filter`` set, a writer asked for EXT_meshopt_compression applies that meshopt filter (the
    track's values are then exactly what the filter decodes to); other writers ignore it.
    """

    component_type: int = 5126
    normalized: bool = False
    filter: str | None = None  # EXT_meshopt_compression filter: "QUATERNION" or "EXPONENTIAL"
    bits: int = 0  # the filter's bits (quaternion 4-16, exponential mantissa 1-24)


FLOAT_OUTPUT = OutputFormat()


@dataclass(frozen=True, eq=False)
class Track:
    """One animated property of one node.

    Attributes:
        node: target glTF node index.
        path: ``translation``, ``rotation``, ``scale`` or ``weights``.
        times: ``(K,)`` key times in seconds, increasing.
        values: ``(K, C)`` key values; for CUBICSPLINE ``(K, 3, C)`` holding in-tangent, value,
            out-tangent. ``C`` is 3 (translation, scale), 4 (rotation, xyzw) or the morph
            target count (weights).
        interpolation: ``STEP``, ``LINEAR`` or ``CUBICSPLINE``.
        output_format: how the values are stored when this track is written.
    """

    node: int
    path: str
    times: FloatArray
    values: FloatArray
    interpolation: str = "LINEAR"
    output_format: OutputFormat = field(default=FLOAT_OUTPUT)

    def __post_init__(self) -> None:
        if self.path not in PATHS:
            raise ValueError(f"Expected path in {PATHS}, got {self.path!r}")
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(
                f"Expected interpolation in {INTERPOLATIONS}, got {self.interpolation!r}"
            )
        times = _frozen(self.times).reshape(-1)
        values = _frozen(self.values)
        k = len(times)
        if k == 0:
            raise ValueError("Expected at least one key, got 0")
        if not np.all(np.isfinite(times)):
            raise ValueError(f"Expected finite key times, got {times[~np.isfinite(times)][:3]}")
        if k > 1 and np.any(np.diff(times) < 0):
            i = int(np.flatnonzero(np.diff(times) < 0)[0])
            raise ValueError(
                f"Expected non-decreasing key times, got {times[i]:.6g} then {times[i + 1]:.6g}"
            )
        want_ndim = 3 if self.interpolation == "CUBICSPLINE" else 2
        if values.ndim != want_ndim or values.shape[0] != k:
            raise ValueError(
                f"Expected values of shape ({k}, {'3, ' if want_ndim == 3 else ''}C) for "
                f"{self.interpolation}, got {values.shape}"
            )
        if want_ndim == 3 and values.shape[1] != 3:
            raise ValueError(
                f"Expected CUBICSPLINE values of shape ({k}, 3, C), got {values.shape}"
            )
        width = PATH_WIDTH.get(self.path)
        if width is not None and values.shape[-1] != width:
            raise ValueError(f"Expected {width} components for {self.path}, got {values.shape[-1]}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)

    @property
    def key_count(self) -> int:
        return len(self.times)

    @property
    def width(self) -> int:
        """Components per value ``C``."""
        return int(self.values.shape[-1])

    @property
    def key_values(self) -> FloatArray:
        """``(K, C)`` the values at the keys (the middle element for CUBICSPLINE)."""
        return self.values[:, 1] if self.interpolation == "CUBICSPLINE" else self.values

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def sample(self, times: ArrayLike) -> FloatArray:
        """Evaluate at ``times`` ``(F,)`` seconds; returns ``(F, C)``."""
        return sample_track(self.times, self.values, self.interpolation, self.path, times)


def _intervals(keys: FloatArray, t: FloatArray) -> tuple[NDArray[np.int64], FloatArray]:
    """Interval index ``i`` (``keys[i] <= t < keys[i+1]``, clamped) and local parameter ``u``."""
    i = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, len(keys) - 2)
    t0 = keys[i]
    td = keys[i + 1] - t0
    u = np.where(td > 0, (t - t0) / np.where(td > 0, td, 1.0), 0.0)
    return i, np.clip(u, 0.0, 1.0)


def sample_track(
    keys: FloatArray, values: FloatArray, interpolation: str, path: str, times: ArrayLike
) -> FloatArray:
    """Evaluate one sampler at ``times`` ``(F,)``; returns ``(F, C)``. See the module docstring.

    At a key time and outside the key range the key's stored value is returned as is (for
    CUBICSPLINE rotations, normalised), so sampling at the keys reproduces them exactly.
    """
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    cubic = interpolation == "CUBICSPLINE"
    points = values[:, 1] if cubic else values
    k = len(keys)
    if k == 1:
        out = np.repeat(points[:1], len(t), axis=0)
        return quat.normalize(out) if cubic and path == "rotation" else out
    before = t <= keys[0]
    after = t >= keys[-1]
    if interpolation == "STEP":
        i = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, k - 1)
        return points[i].copy()
    i, u = _intervals(keys, t)
    # only samples strictly inside an interval need arithmetic; at a key, and clamped outside
    # the range, the stored value is returned as it is
    inner = (u > 0.0) & ~before & ~after
    out = points[np.where(after, k - 1, np.where(before, 0, i))].copy()
    if not inner.any():
        return quat.normalize(out) if cubic and path == "rotation" else out
    ii = i[inner]
    ui = u[inner]
    a = points[ii]
    b = points[ii + 1]
    if cubic:
        td = (keys[ii + 1] - keys[ii])[:, None]
        u1 = ui[:, None]
        u2 = u1 * u1
        u3 = u2 * u1
        out[inner] = (
            (2 * u3 - 3 * u2 + 1) * a
            + td * (u3 - 2 * u2 + u1) * values[ii, 2]
            + (-2 * u3 + 3 * u2) * b
            + td * (u3 - u2) * values[ii + 1, 0]
        )
        return quat.normalize(out) if path == "rotation" else out
    if path == "rotation":
        out[inner] = quat.slerp(a, b, ui)
    else:
        out[inner] = (1.0 - ui[:, None]) * a + ui[:, None] * b
    return out


def sample_tracks(tracks: Sequence[Track], times: ArrayLike) -> list[FloatArray]:
    """Each track evaluated at ``times`` ``(F,)``: ``(F, C)`` per track, exactly
    :meth:`Track.sample`'s values; LINEAR tracks of a path with two keys or more are
    evaluated together (one interval search per track, the arithmetic for all at once)."""
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    out: list[FloatArray | None] = [None] * len(tracks)
    groups: dict[tuple[str, int], list[int]] = {}
    for n, tr in enumerate(tracks):
        if tr.interpolation == "LINEAR" and tr.key_count >= 2 and len(tracks) > 1:
            groups.setdefault((tr.path, tr.width), []).append(n)
        else:
            out[n] = tr.sample(t)
    for (path, _), members in groups.items():
        for n, values in zip(members, _sample_linear([tracks[n] for n in members], path, t),
                             strict=True):
            out[n] = values
    return [o for o in out if o is not None]


def _sample_linear(tracks: Sequence[Track], path: str, t: FloatArray) -> list[FloatArray]:
    """:func:`sample_track` of LINEAR tracks with >= 2 keys, the arithmetic batched."""
    counts = np.array([tr.key_count for tr in tracks])
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    keys = np.concatenate([tr.times for tr in tracks])
    points = np.concatenate([tr.values for tr in tracks])
    local = np.stack([np.searchsorted(tr.times, t, side="right") for tr in tracks]) - 1
    i = np.clip(local, 0, (counts - 2)[:, None]) + first[:, None]  # (N, F) global index
    t0 = keys[i]
    td = keys[i + 1] - t0
    u = np.clip(np.where(td > 0, (t - t0) / np.where(td > 0, td, 1.0), 0.0), 0.0, 1.0)
    before = t <= keys[first][:, None]
    after = t >= keys[first + counts - 1][:, None]
    inner = (u > 0.0) & ~before & ~after
    last = (first + counts - 1)[:, None]
    out = points[np.where(after, last, np.where(before, first[:, None], i))]  # (N, F, C)
    if inner.any():
        ii = i[inner]
        ui = u[inner]
        a = points[ii]
        b = points[ii + 1]
        if path == "rotation":
            out[inner] = quat.slerp(a, b, ui)
        else:
            out[inner] = (1.0 - ui[:, None]) * a + ui[:, None] * b
    return list(out)


def rest_channels(skeleton: Skeleton, frames: int) -> dict[str, FloatArray]:
    """``{"translation": (F, B, 3), "rotation": (F, B, 4), "scale": (F, B, 3)}``: the rest
    pose of ``skeleton`` repeated over ``frames`` frames, to fill in with tracks' samples."""
    return {
        "translation": np.repeat(skeleton.rest_translation[None], frames, axis=0),
        "rotation": np.repeat(skeleton.rest_rotation[None], frames, axis=0),
        "scale": np.repeat(skeleton.rest_scale[None], frames, axis=0),
    }


@dataclass(frozen=True, eq=False)
class Pose:
    """Dense local TRS of a skeleton: ``translation (F, B, 3)``, ``rotation (F, B, 4)`` xyzw,
    ``scale (F, B, 3)``."""

    translation: FloatArray
    rotation: FloatArray
    scale: FloatArray

    @property
    def frame_count(self) -> int:
        return int(self.translation.shape[0])


@dataclass(frozen=True, eq=False)
class StoredArray:
    """An accessor's elements exactly as a file stored them (no normalisation applied).

    Attributes:
        data: ``(N, C)`` in the component type's dtype (read-only), sparse values substituted.
        component_type: the glTF enum (5126 FLOAT, 5120 BYTE, ...).
        type: ``SCALAR``, ``VEC2``, ``VEC3``, ``VEC4`` (animation data has no matrices).
        normalized: the accessor's ``normalized`` flag.
    """

    data: NDArray[Any]
    component_type: int
    type: str
    normalized: bool = False

    def __post_init__(self) -> None:
        data = np.array(self.data)
        data = data.reshape(len(data), -1)
        data.flags.writeable = False
        object.__setattr__(self, "data", data)

    @property
    def count(self) -> int:
        return int(self.data.shape[0])


@dataclass(frozen=True, eq=False)
class PassthroughChannel:
    """A channel the tracks do not model, carried with its clip and written back unchanged.

    ``KHR_animation_pointer`` channels (``target.path == "pointer"``), channels whose target
    an extension supplies, and paths this toolkit does not know. Passes leave them as they
    are; the writer gives them their own sampler and accessors holding the same elements.

    Attributes:
        target: the channel's ``target`` JSON object, as in the file.
        interpolation: the sampler's ``STEP``, ``LINEAR`` or ``CUBICSPLINE``.
        input: the key times ``(K, 1)`` as stored (FLOAT seconds).
        output: the key values as stored (``K`` or ``3K`` elements).
        channel_fields: the channel's other members (``extras``, ``extensions``), as in the file.
        sampler_fields: the sampler's other members (``extras``, ``extensions``).
    """

    target: Mapping[str, Any]
    interpolation: str
    input: StoredArray
    output: StoredArray
    channel_fields: Mapping[str, Any] = field(default_factory=dict)
    sampler_fields: Mapping[str, Any] = field(default_factory=dict)

    @property
    def path(self) -> str:
        return str(self.target.get("path"))

    @property
    def label(self) -> str:
        """What it animates: the JSON pointer of a KHR_animation_pointer channel, else path
        and node (``weights of node 3``, ``?`` without a node)."""
        ext = self.target.get("extensions")
        pointer = ext.get("KHR_animation_pointer", {}) if isinstance(ext, dict) else {}
        if isinstance(pointer, dict) and isinstance(pointer.get("pointer"), str):
            return str(pointer["pointer"])
        node = self.target.get("node")
        return f"{self.path} of node {node if node is not None else '?'}"

    @property
    def key_count(self) -> int:
        return self.input.count

    @property
    def start(self) -> float:
        return float(self.input.data[0, 0]) if self.input.count else 0.0

    @property
    def end(self) -> float:
        return float(self.input.data[-1, 0]) if self.input.count else 0.0

    @property
    def byte_count(self) -> int:
        """Bytes of its input and output elements."""
        return int(self.input.data.nbytes + self.output.data.nbytes)


@dataclass(frozen=True, eq=False)
class Clip:
    """A named animation: a set of tracks, at most one per (node, path).

    Attributes:
        name: the clip name (the glTF animation name; ``animation_<i>`` when unnamed).
        tracks: the tracks, in channel order.
        extras: JSON-ready data the writer merges into the animation's ``extras`` when it
            rebuilds the animation (over the source animation's extras, key by key).
        passthrough: channels the tracks do not model (``KHR_animation_pointer`` and others),
            kept by every pass that rebuilds the clip with :meth:`with_tracks` or
            ``dataclasses.replace`` and written back unchanged.
    """

    name: str
    tracks: tuple[Track, ...]
    extras: Mapping[str, Any] | None = field(default=None, compare=False)
    passthrough: tuple[PassthroughChannel, ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "tracks", tuple(self.tracks))
        object.__setattr__(self, "passthrough", tuple(self.passthrough))

    @property
    def start(self) -> float:
        """First key time over all tracks, seconds (0 for an empty clip)."""
        return min((tr.start for tr in self.tracks), default=0.0)

    @property
    def end(self) -> float:
        """Last key time over all tracks, seconds (0 for an empty clip)."""
        return max((tr.end for tr in self.tracks), default=0.0)

    @property
    def duration(self) -> float:
        return self.end - self.start

    def key_times(self) -> FloatArray:
        """``(T,)`` sorted union of every track's key times."""
        if not self.tracks:
            return np.zeros(0)
        return np.unique(np.concatenate([tr.times for tr in self.tracks]))

    def track(self, node: int, path: str) -> Track | None:
        """The track animating ``path`` of ``node``, or ``None``."""
        for tr in self.tracks:
            if tr.node == node and tr.path == path:
                return tr
        return None

    def nodes(self) -> set[int]:
        return {tr.node for tr in self.tracks}

    def bone_tracks(self, skeleton: Skeleton) -> list[tuple[Track, int]]:
        """``(track, bone)`` of every TRS track on a bone of ``skeleton`` (weights left out)."""
        return [(tr, b) for tr in self.tracks if tr.path != "weights"
                and (b := skeleton.bone_of_node(tr.node)) is not None]

    def sample(self, skeleton: Skeleton, times: ArrayLike) -> Pose:
        """Dense local pose of ``skeleton`` at ``times`` ``(F,)`` seconds.

        Tracks on nodes outside the skeleton are ignored; bones without a track keep their rest
        value for that channel.
        """
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        out = rest_channels(skeleton, len(t))
        on = self.bone_tracks(skeleton)
        for (tr, bone), values in zip(on, sample_tracks([tr for tr, _ in on], t), strict=True):
            out[tr.path][:, bone] = values
        return Pose(out["translation"], out["rotation"], out["scale"])

    def with_tracks(self, tracks: Iterable[Track], name: str | None = None) -> Clip:
        """A clip with these tracks; name (unless given), extras and passthrough channels kept."""
        return Clip(self.name if name is None else name, tuple(tracks), self.extras,
                    self.passthrough)


def uniform_times(start: float, end: float, rate: float) -> FloatArray:
    """``(F,)`` times from ``start`` to ``end`` inclusive at ``rate`` Hz (end always included)."""
    if end <= start:
        return np.array([start])
    n = int(np.floor((end - start) * rate + 1e-9))
    t = start + np.arange(n + 1) / rate
    return t if t[-1] >= end - 1e-12 else np.append(t, end)


def bake_tracks(
    skeleton: Skeleton,
    times: ArrayLike,
    pose: Pose,
    bones: Sequence[int] | None = None,
    paths: Sequence[str] = ("translation", "rotation", "scale"),
) -> list[Track]:
    """LINEAR tracks holding a dense pose at ``times`` for ``bones`` (all when ``None``).

    Rotations are made hemisphere-continuous (lossless) so linear playback takes the short way.
    """
    t = np.asarray(times, dtype=np.float64)
    chosen = range(skeleton.bone_count) if bones is None else bones
    arrays = {"translation": pose.translation, "rotation": pose.rotation, "scale": pose.scale}
    tracks = []
    for b in chosen:
        node = int(skeleton.nodes[b])
        for path in paths:
            vals = arrays[path][:, b]
            if path == "rotation":
                vals = quat.make_continuous(vals)
            tracks.append(Track(node=node, path=path, times=t, values=vals))
    return tracks


def key_rate(clips: Sequence[Clip]) -> float | None:
    """The key rate (Hz) of ``clips``: the finest median key interval over their tracks
    (rounded to a whole Hz within 0.1%), or ``None`` when outside
    [:data:`MIN_KEY_RATE`, :data:`MAX_KEY_RATE`] (sparse hand-set keys are no sampling rate)."""
    rates = []
    for c in clips:
        steps = [np.diff(tr.times) for tr in c.tracks if tr.key_count > 1]
        steps = [s[s > 0] for s in steps]
        flat = np.concatenate(steps) if steps else np.zeros(0)
        if len(flat):
            rates.append(1.0 / float(np.median(flat)))
    if not rates:
        return None
    rate = max(rates)
    if abs(rate - round(rate)) < 1e-3 * rate:
        rate = float(round(rate))
    return rate if MIN_KEY_RATE <= rate <= MAX_KEY_RATE else None


def sample_bones(sk: Skeleton, clip: Clip, bones: Sequence[int], times: FloatArray
                 ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Local TRS ``(F, n, 3|4|3)`` of ``bones`` only at ``times`` ``(F,)`` (rest where the
    clip does not animate them): cheaper than :meth:`Clip.sample` for a few bones."""
    f = len(times)
    b = np.asarray(bones, dtype=np.int64)
    out = {
        "translation": np.repeat(sk.rest_translation[b][None], f, axis=0),
        "rotation": np.repeat(sk.rest_rotation[b][None], f, axis=0),
        "scale": np.repeat(sk.rest_scale[b][None], f, axis=0),
    }
    where = {int(sk.nodes[bone]): i for i, bone in enumerate(bones)}
    for tr in clip.tracks:
        i = where.get(tr.node)
        if i is not None and tr.path in out:
            out[tr.path][:, i] = tr.sample(times)
    return out["translation"], out["rotation"], out["scale"]


def dense_tracks(sk: Skeleton, paths: Mapping[int, set[str]], times: FloatArray,
                 t: FloatArray, r: FloatArray, s: FloatArray) -> list[Track]:
    """LINEAR tracks of dense local TRS ``(F, B, 3|4|3)`` at ``times`` ``(F,)``: per bone (in
    bone order) the paths ``paths[bone]`` names; bones without a glTF node are skipped and
    rotations made hemisphere-continuous."""
    arrays = {"translation": t, "rotation": r, "scale": s}
    out = []
    for b in sorted(paths):
        node = int(sk.nodes[b])
        if node < 0:
            continue
        for path in TRS:
            if path not in paths[b]:
                continue
            values = arrays[path][:, b]
            if path == "rotation":
                values = quat.make_continuous(values)
            out.append(Track(node=node, path=path, times=times, values=values))
    return out


def replace_tracks(clip: Clip, tracks: Sequence[Track]) -> Clip:
    """``clip`` with ``tracks`` in place of its tracks on the same (node, path), in order; new
    (node, path) pairs appended."""
    new = {(t.node, t.path): t for t in tracks}
    out = [new.pop((tr.node, tr.path), tr) for tr in clip.tracks]
    out += [t for t in tracks if (t.node, t.path) in new]
    return clip.with_tracks(out)


def distinct_times(t: FloatArray) -> FloatArray:
    """Sorted ``t`` without near-duplicates (see :func:`distinct_mask`)."""
    t = np.unique(t)
    return t[distinct_mask(t)]


def distinct_mask(t: FloatArray) -> NDArray[np.bool_]:
    """For sorted times ``t`` ``(F,)``: False for each time within :data:`DISTINCT_GAP` s (or
    that fraction of itself) of the previous time kept, so float32 storage stays strictly
    increasing."""
    keep = np.ones(len(t), dtype=bool)
    if len(t) < 2:
        return keep
    gap = np.maximum(DISTINCT_GAP, DISTINCT_GAP * np.abs(t))
    for i in np.flatnonzero(np.diff(t) <= gap[1:]) + 1:  # only the few close pairs
        j = i - 1
        while not keep[j]:
            j -= 1
        if t[i] - t[j] <= gap[i]:
            keep[i] = False
    return keep
