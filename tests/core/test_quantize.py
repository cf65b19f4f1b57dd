"""``animtool.core.quantize``: rotations and unit-range values as glTF normalized integers.

Rotations: the result is exactly what a reader decodes (an integer over 32767 or 127, and it
survives the writer's encode and the reader's decode bit for bit), each component within one
step of the input, and the decoded length no further from 1 than round-to-nearest's (players
use the decoded quaternion as it is, DESIGN.md section 9).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from animtool.core import quat
from animtool.core.quantize import quantize_rotations, quantize_unit_range
from animtool.core.storage import BYTE, SHORT, UNSIGNED_SHORT, encode, normalize_integers

DIVISOR = {SHORT: 32767.0, BYTE: 127.0, UNSIGNED_SHORT: 65535.0}
DTYPE = {SHORT: np.int16, BYTE: np.int8, UNSIGNED_SHORT: np.uint16}
PROPERTY = settings(max_examples=60, deadline=None)

unit_quats = hnp.arrays(np.float64, st.tuples(st.integers(1, 64), st.just(4)),
                        elements=st.floats(-1.0, 1.0, allow_nan=False)).filter(
    lambda a: np.all(np.linalg.norm(a, axis=-1) > 1e-3)).map(quat.normalize)


def _nearest(q: np.ndarray, ctype: int) -> np.ndarray:
    div = DIVISOR[ctype]
    return np.maximum(np.round(q * div) / div, -1.0)


def _decode_written(values: np.ndarray, ctype: int) -> np.ndarray:
    data, _, _ = encode(values, ctype, True)
    raw = np.frombuffer(data, dtype=DTYPE[ctype]).reshape(values.shape)
    return normalize_integers(raw, ctype)


@PROPERTY
@pytest.mark.parametrize("ctype", [SHORT, BYTE])
@given(q=unit_quats)
def test_rotations_exact_close_and_no_shorter_than_nearest(ctype: int, q: np.ndarray) -> None:
    div = DIVISOR[ctype]
    out = quantize_rotations(q, ctype)
    assert out.shape == q.shape and out.dtype == np.float64
    scaled = out * div
    # exactly representable: an integer step count, and bit-identical after encode/decode
    assert np.all(np.abs(scaled - np.rint(scaled)) < 1e-9), scaled
    assert np.array_equal(_decode_written(out, ctype), out)
    # within one step of the input, per component
    assert np.all(np.abs(out - q) <= 1.0 / div + 1e-15)
    # decoded length at least as close to 1 as round-to-nearest's
    dev = np.abs(np.linalg.norm(out, axis=-1) - 1.0)
    dev_nearest = np.abs(np.linalg.norm(_nearest(q, ctype), axis=-1) - 1.0)
    worse = dev > dev_nearest + 1e-15
    assert not worse.any(), (q[worse], out[worse], dev[worse], dev_nearest[worse])


@pytest.mark.parametrize("ctype", [SHORT, BYTE])
def test_axis_quaternions_are_exact(ctype: int) -> None:
    q = np.concatenate([np.eye(4), -np.eye(4)])
    out = quantize_rotations(q, ctype)
    assert np.array_equal(out, q)


def test_rotation_error_is_small() -> None:
    rng = np.random.default_rng(3)
    q = quat.normalize(rng.normal(size=(5000, 4)))
    short = quantize_rotations(q, SHORT)
    byte = quantize_rotations(q, BYTE)
    # angle error of a 1-step-per-component rounding: about 2 * sqrt(4) / (2 * div)
    assert quat.angle(short, q).max() < 2.0 * 2.0 / 32767
    assert quat.angle(byte, q).max() < 2.0 * 2.0 / 127
    # and the lengths are as close to 1 as the grid allows, on average better than rounding
    dev = np.abs(np.linalg.norm(short, axis=-1) - 1.0)
    dev_nearest = np.abs(np.linalg.norm(_nearest(q, SHORT), axis=-1) - 1.0)
    assert dev.mean() < dev_nearest.mean()


def test_large_batches_match_small_ones() -> None:
    """Work is done in blocks; the block boundary must not change any result."""
    rng = np.random.default_rng(4)
    q = quat.normalize(rng.normal(size=((1 << 16) + 7, 4)))
    whole = quantize_rotations(q, SHORT)
    tail = quantize_rotations(q[-7:], SHORT)
    assert np.array_equal(whole[-7:], tail)


@PROPERTY
@pytest.mark.parametrize("ctype", [UNSIGNED_SHORT, SHORT])
@given(values=hnp.arrays(np.float64, st.tuples(st.integers(1, 30), st.integers(1, 5)),
                         elements=st.floats(-1.5, 1.5, allow_nan=False)))
def test_unit_range_round_to_nearest(ctype: int, values: np.ndarray) -> None:
    div = DIVISOR[ctype]
    lo = 0.0 if ctype == UNSIGNED_SHORT else -1.0
    out = quantize_unit_range(values, ctype)
    assert np.array_equal(_decode_written(out, ctype), out)
    clipped = np.clip(values, lo, 1.0)
    assert np.all(np.abs(out - clipped) <= 0.5 / div + 1e-15)
