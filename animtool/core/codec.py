"""meshoptimizer's filter math and encoded sizes: what a reader decodes, and what it costs.

The EXT_meshopt_compression filters are lossy, so a track meant for a filter must hold the
values a reader will decode: :func:`quaternion_values` and :func:`exponential_values` round-trip
the data through the filter until it is a fixed point, and the writer encodes those values
again (:func:`quaternion_rows_for`, :func:`exponential_rows`). :func:`packed_bytes` estimates
what rows add to a packed stream, for choosing formats. Reading and writing the extension's JSON
is ``animtool.io.meshopt``'s job.

Uses the optional ``meshopt`` package (meshoptimizer's encoder and decoder; extra
``animtool[meshopt]``), imported on first use; without it :func:`require` raises one line
naming the extra.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.errors import InputError, UsageError

EXTENSION = "EXT_meshopt_compression"
KHR_EXTENSION = "KHR_meshopt_compression"
EXTENSIONS = (EXTENSION, KHR_EXTENSION)  # what a reader decodes; a view uses one of them
INSTALL_HINT = "install the meshopt extra: pip install 'animtool[meshopt]'"
AVAILABLE = importlib.util.find_spec("meshopt") is not None


@dataclass(frozen=True)
class Flavour:
    """Which meshopt extension a writer declares, and the attribute bitstream it encodes.

    EXT_meshopt_compression allows only version 0 of the attribute bitstream.
    KHR_meshopt_compression also allows version 1: per-block control modes (1-bit deltas, no
    data for zero bytes) and per-channel modes (2-byte deltas, so a 16-bit component that
    changes by a few hundred steps is not coded as two unrelated bytes), with a smaller tail.
    """

    extension: str
    version: int  # attribute bitstream version: 0 or 1
    level: int = 2  # encoder effort for version 1 (meshoptimizer's default)


EXT = Flavour(EXTENSION, 0)
KHR = Flavour(KHR_EXTENSION, 1)


def extension_of(extensions: Any) -> tuple[str, Any] | None:
    """The meshopt extension a buffer or buffer view's ``extensions`` object holds:
    ``(name, its JSON)``, or ``None`` (also when ``extensions`` is not an object)."""
    if isinstance(extensions, dict):
        for name in EXTENSIONS:
            if name in extensions:
                return name, extensions[name]
    return None


def placeholder_buffers(document: dict[str, Any]) -> set[int]:
    """Indices of the buffers that only meshopt-compressed buffer views reference: the
    extensions' placeholder buffers, which may have no ``uri`` and no data whether or not they
    are flagged ``fallback`` (readers of the extension never read them)."""
    plain: set[int] = set()
    compressed: set[int] = set()
    for view in document.get("bufferViews") or []:
        index = view.get("buffer") if isinstance(view, dict) else None
        if isinstance(index, int) and not isinstance(index, bool):
            (compressed if extension_of(view.get("extensions")) else plain).add(index)
    return compressed - plain


def require(for_reading: bool = False) -> Any:
    """The ``meshopt`` module, or a one-line error saying which extra to install."""
    if AVAILABLE:
        try:
            import meshopt
        except ImportError:  # pragma: no cover - found but broken
            pass
        else:
            return meshopt
    if for_reading:
        raise InputError(f"The file uses {EXTENSION}; to read it, {INSTALL_HINT}")
    raise UsageError(f"--meshopt needs the meshopt package; {INSTALL_HINT}")


def encode_rows(rows: NDArray[np.uint8], flavour: Flavour = EXT) -> bytes:
    """Rows of bytes (``(count, stride)``, stride a multiple of 4) as an ATTRIBUTES stream in
    ``flavour``'s bitstream version."""
    rows = np.ascontiguousarray(rows)
    if flavour.version == 0:
        return bytes(require().encode_gltf_buffer(rows, "ATTRIBUTES"))
    return bytes(require().encode_vertex_buffer_level(rows, flavour.level, flavour.version))


def stream_overhead(stride: int, flavour: Flavour = EXT) -> int:
    """Bytes of an ATTRIBUTES stream that are not its rows' data: the header byte and the tail
    (the baseline row, version 1's channel modes, zero padding to 32 or 24 bytes)."""
    if flavour.version == 0:
        return 1 + max(32, stride)
    return 1 + max(24, stride + stride // 4)


def packed_bytes(rows: NDArray[np.uint8], flavour: Flavour = EXT) -> float:
    """Bytes ``rows`` ``(N, stride)`` add to a packed meshopt stream, roughly."""
    stream = len(encode_rows(rows, flavour))
    return max(stream - stream_overhead(rows.shape[1], flavour), rows.size / 16)


def quaternion_rows(q: NDArray[np.float64], bits: int) -> NDArray[np.uint8]:
    """QUATERNION filter rows (``(N, 8)`` bytes) of unit quaternions at ``bits`` (4-16)."""
    return require().encode_filter_quat(np.asarray(q, dtype=np.float64), 8, bits)


def quaternion_rows_for(values: NDArray[np.float64], bits: int) -> NDArray[np.uint8]:
    """QUATERNION filter rows that decode to ``values`` (up to sign) where possible.

    Near a tie between the two largest components, encoding a decoded quaternion may land on
    its neighbour on the grid (a 2-cycle A -> B -> A); for those rows, encoding the other
    member of the cycle decodes to ``values`` itself.
    """
    values = np.asarray(values, dtype=np.float64)
    rows = np.array(quaternion_rows(values, bits))
    dec = decoded_quaternions(rows)
    bad = ~(np.all(dec == values, axis=1) | np.all(dec == -values, axis=1))
    if bad.any():
        alt = np.array(quaternion_rows(dec[bad], bits))
        dec2 = decoded_quaternions(alt)
        vb = values[bad]
        fixed = np.all(dec2 == vb, axis=1) | np.all(dec2 == -vb, axis=1)
        idx = np.flatnonzero(bad)[fixed]
        rows[idx] = alt[fixed]
    return rows


def decoded_quaternions(rows: NDArray[np.uint8]) -> NDArray[np.float64]:
    """``(N, 4)`` quaternions a reader decodes from QUATERNION filter ``rows``."""
    dec = _decode_rows(rows, "QUATERNION")
    return np.maximum(np.frombuffer(dec.tobytes(), "<i2").reshape(-1, 4) / 32767.0, -1.0)


_STEPS = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)],
                  dtype=np.int64)
_STEPS = _STEPS[np.argsort(np.abs(_STEPS).sum(axis=1), kind="stable")]  # (0, 0, 0) first


def quaternion_values_nearest(q: NDArray[np.float64], bits: int,
                              groups: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
    """:func:`quaternion_values`, each row the closest in angle to ``q`` among the grid points
    one step from the encoder's rounding (27 per row, the decoder's own reconstruction of the
    dropped component judged): the filter's encoder rounds the three stored components
    independently, which is not the closest decoded rotation. ``groups``: as for
    :func:`quaternion_values`."""
    q = np.asarray(q, dtype=np.float64)
    base = np.frombuffer(np.ascontiguousarray(quaternion_rows(q, bits)).tobytes(),
                         "<i2").reshape(-1, 4).astype(np.int64)
    limit = (1 << (bits - 1)) - 1
    cand = np.repeat(base[None], len(_STEPS), axis=0)  # (27, N, 4)
    cand[..., :3] = np.clip(cand[..., :3] + _STEPS[:, None, :], -limit, limit)
    rows = cand.reshape(-1, 4).astype("<i2").view(np.uint8).reshape(-1, 8)
    dec = decoded_quaternions(rows).reshape(len(_STEPS), len(q), 4)
    unit = q / np.linalg.norm(q, axis=-1, keepdims=True)
    # a player uses the decoded quaternion as it is: a vertex moves by the angle to q and by
    # the scale |d|^2 - 1 the unnormalised rotation matrix applies, both times the reach
    norm2 = np.einsum("knc,knc->kn", dec, dec)
    cos = np.abs(np.einsum("knc,nc->kn", dec, unit)) / np.sqrt(np.where(norm2 > 0, norm2, 1.0))
    score = 2.0 * (1.0 - np.minimum(cos, 1.0)) + (norm2 - 1.0) ** 2
    best = np.argmin(score, axis=0)  # the encoder's own rounding first, on ties
    chosen = dec[best, np.arange(len(q))]
    return quaternion_values(chosen, bits, groups)


def exponential_rows(v: NDArray[np.float64], bits: int) -> NDArray[np.uint8]:
    """EXPONENTIAL filter rows (shared exponent per vector) of ``(N, C)`` floats."""
    return require().encode_filter_exp(np.asarray(v, dtype=np.float64), bits, "SharedVector")


def _decode_rows(rows: NDArray[np.uint8], filt: str) -> NDArray[np.uint8]:
    mo = require()
    stride = rows.shape[1]
    data = mo.encode_gltf_buffer(np.ascontiguousarray(rows), "ATTRIBUTES")
    return mo.decode_gltf_buffer(data, len(rows), stride, "ATTRIBUTES", filt)


def quaternion_values(q: NDArray[np.float64], bits: int,
                      groups: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
    """What a reader decodes from ``q`` under the QUATERNION filter (normalized SHORT).

    Up to sign: re-encoding a decoded quaternion may decode to its negation (the same
    rotation, and the same shortest-path interpolation), so the fixed point is sought per row
    up to sign, and the rows settle together (a row equal up to sign stays as it is only when
    every row is settled). ``groups`` ``(N,)`` (group ids 0..G-1, rows of a group together):
    the groups settle independently, so a batch of tracks gets exactly what one call per
    track would.
    """
    values = np.array(q, dtype=np.float64)
    group = np.zeros(len(values), np.int64) if groups is None else np.asarray(groups)
    active = np.ones(len(values), dtype=bool)  # rows of groups not settled yet
    for _ in range(4):  # settle to a fixed point of encode(decode(.)), up to sign
        if not active.any():
            break
        current = values[active]
        dec = _decode_rows(quaternion_rows(current, bits), "QUATERNION")
        new = np.maximum(np.frombuffer(dec.tobytes(), "<i2").reshape(-1, 4) / 32767.0, -1.0)
        same = np.all(new == current, axis=1) | np.all(new == -current, axis=1)
        unsettled = np.bincount(group[active], weights=~same, minlength=group.max(initial=0) + 1)
        moving = unsettled[group[active]] > 0  # rows of groups with a row still moving
        rows = np.flatnonzero(active)
        values[rows[moving]] = new[moving]
        active[rows[~moving]] = False
    return values


def exponential_values(v: NDArray[np.float64], bits: int) -> NDArray[np.float64]:
    """What a reader decodes from ``v`` under the EXPONENTIAL filter (FLOAT)."""
    values = np.asarray(v, dtype=np.float64)
    width = values.shape[1]
    for _ in range(4):
        dec = _decode_rows(exponential_rows(values, bits), "EXPONENTIAL")
        new = np.frombuffer(dec.tobytes(), "<f4").reshape(-1, width).astype(np.float64)
        if np.array_equal(new, values):
            break
        values = new
    return values


def is_fixed_point(values: NDArray[np.float64], filt: str, bits: int) -> bool:
    """True when encoding ``values`` with the filter decodes to exactly ``values``."""
    if filt == "QUATERNION":
        return np.array_equal(quaternion_values(values, bits), values)
    return np.array_equal(exponential_values(values, bits), values)
