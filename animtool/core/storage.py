"""How glTF stores numbers: component types, their dtypes, and normalized integers.

The storage facts of glTF 2.0 section 3.6.2 that the math needs as well as the file code:
component type constants, their little-endian dtypes, the normalized-integer divisors, the
spec's decoding equations (``f = max(c / 127.0, -1.0)`` for BYTE, ``c / 255.0`` for
UNSIGNED_BYTE, ``max(c / 32767.0, -1.0)`` for SHORT, ``c / 65535.0`` for UNSIGNED_SHORT) and
the matching encoding (round to nearest). ``animtool.io.accessors`` reads and writes accessors
with these; ``animtool.core.quantize`` and the compress pass choose formats with them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from animtool.core.asset import Asset
    from animtool.core.clip import Clip

BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126

COMPONENT_DTYPES: dict[int, np.dtype[Any]] = {
    BYTE: np.dtype("<i1"),
    UNSIGNED_BYTE: np.dtype("<u1"),
    SHORT: np.dtype("<i2"),
    UNSIGNED_SHORT: np.dtype("<u2"),
    UNSIGNED_INT: np.dtype("<u4"),
    FLOAT: np.dtype("<f4"),
}
COMPONENT_NAMES = {
    BYTE: "BYTE", UNSIGNED_BYTE: "UNSIGNED_BYTE", SHORT: "SHORT",
    UNSIGNED_SHORT: "UNSIGNED_SHORT", UNSIGNED_INT: "UNSIGNED_INT", FLOAT: "FLOAT",
}
NORMALIZE_DIVISOR = {BYTE: 127.0, UNSIGNED_BYTE: 255.0, SHORT: 32767.0, UNSIGNED_SHORT: 65535.0}


def normalize_integers(raw: NDArray[Any], component_type: int) -> NDArray[np.float64]:
    """Integer components to floats by the spec's equations (float64 result)."""
    div = NORMALIZE_DIVISOR.get(component_type)
    if div is None:
        raise ValueError(f"Expected a normalizable component type, got {component_type}")
    f = raw.astype(np.float64) / div
    if component_type in (BYTE, SHORT):
        f = np.maximum(f, -1.0)
    return f


def quantize_normalized(values: NDArray[np.float64], component_type: int) -> NDArray[Any]:
    """Floats to normalized integers (round to nearest), clipped to the type's range."""
    div = NORMALIZE_DIVISOR[component_type]
    dtype = COMPONENT_DTYPES[component_type]
    lo = -1.0 if component_type in (BYTE, SHORT) else 0.0
    q = np.round(np.clip(values, lo, 1.0) * div)
    return q.astype(dtype)


def encode(values: NDArray[Any], component_type: int, normalized: bool) -> tuple[bytes, list[Any],
                                                                                  list[Any]]:
    """Encode ``(count, components)`` values: returns ``(bytes, min, max)``.

    ``min``/``max`` are per component, of the stored values as the spec requires (for
    normalized integers, the integer values).
    """
    dtype = COMPONENT_DTYPES[component_type]
    if normalized:
        stored = quantize_normalized(np.asarray(values, dtype=np.float64), component_type)
    else:
        stored = np.asarray(values).astype(dtype)
    stored = np.ascontiguousarray(stored.reshape(len(stored), -1))
    if component_type == FLOAT:
        lo = [float(v) for v in stored.min(axis=0)]
        hi = [float(v) for v in stored.max(axis=0)]
    else:
        lo = [int(v) for v in stored.min(axis=0)]
        hi = [int(v) for v in stored.max(axis=0)]
    return stored.tobytes(), lo, hi


class MeasuredSource(Protocol):
    """What a loader's source handle (``Asset.source``) answers about the file it read."""

    def animation_bytes(self, index: int) -> int:
        """Bytes of animation ``index``'s input and output accessors in the file."""
        ...


def clip_bytes(asset: Asset, clip: Clip) -> int:
    """Bytes of animation data (input and output accessors) the clip takes in glTF.

    For a clip as loaded, measured on the file (the source handle's ``animation_bytes``:
    shared time accessors counted once, meshopt views by their share of the compressed
    length); for a new or changed clip, what the writer will store (FLOAT times, shared per
    clip; translation and scale FLOAT, rotations and weights in their stored format).
    """
    src_index = asset.is_source_clip(clip)
    measure = getattr(asset.source, "animation_bytes", None)
    if src_index is not None and measure is not None:
        return int(measure(src_index))
    total = 0
    seen: set[bytes] = set()
    for tr in clip.tracks:
        key = tr.times.astype(np.float32).tobytes()
        if key not in seen:
            seen.add(key)
            total += 4 * len(tr.times)
        size = COMPONENT_DTYPES[tr.output_format.component_type].itemsize
        if tr.path in ("translation", "scale"):
            size = 4
        total += tr.values.size * size
    for pt in clip.passthrough:  # written as stored; times shared like the tracks'
        key = pt.input.data.astype(np.float32).tobytes()
        if key not in seen:
            seen.add(key)
            total += int(pt.input.data.nbytes)
        total += int(pt.output.data.nbytes)
    return total
