"""meshopt QUATERNION filter values (animtool.core.codec): the nearest-grid choice.

Checked with meshoptimizer's own encoder and decoder (the ``meshopt`` package): the values
chosen are fixed points of the filter, decode from the rows the writer encodes, and are on
average no further from the input rotation, as a player uses them (angle and length), than
the encoder's own rounding.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from animtool.core import codec

pytestmark = pytest.mark.skipif(not codec.AVAILABLE, reason="meshopt not installed")


def _score(values: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Squared angle to ``q`` plus squared scale error |v|^2 - 1, per row (small-angle)."""
    n2 = np.einsum("ij,ij->i", values, values)
    cos = np.abs(np.einsum("ij,ij->i", values, q)) / np.sqrt(n2)
    return 2.0 * (1.0 - np.minimum(cos, 1.0)) + (n2 - 1.0) ** 2


@given(seed=st.integers(0, 2**32 - 1), bits=st.integers(4, 16))
@settings(max_examples=40, deadline=None)
def test_nearest_values_are_fixed_points_no_further_than_the_encoders(seed: int,
                                                                      bits: int) -> None:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    plain = codec.quaternion_values(q, bits)
    nearest = codec.quaternion_values_nearest(q, bits)
    assert codec.is_fixed_point(nearest, "QUATERNION", bits)
    decoded = codec.decoded_quaternions(codec.quaternion_rows_for(nearest, bits))
    same = np.all(decoded == nearest, axis=1) | np.all(decoded == -nearest, axis=1)
    assert same.all()
    assert _score(nearest, q).mean() <= _score(plain, q).mean() * (1 + 1e-9)


def test_nearest_values_beat_the_encoders_worst_case_at_16_bits() -> None:
    """The encoder rounds the three stored components one by one; at 16 bits its worst
    rotation error is ~1.6e-4 rad on random rotations, the nearest choice's ~1e-4."""
    rng = np.random.default_rng(0)
    q = rng.normal(size=(20000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)

    def angle(v: np.ndarray) -> np.ndarray:
        cos = np.abs(np.einsum("ij,ij->i", v, q)) / np.linalg.norm(v, axis=1)
        return 2.0 * np.arccos(np.minimum(cos, 1.0))

    assert angle(codec.quaternion_values_nearest(q, 16)).max() < 0.7 * angle(
        codec.quaternion_values(q, 16)).max()


@given(seed=st.integers(0, 2**32 - 1), bits=st.integers(4, 16),
       sizes=st.lists(st.integers(1, 40), min_size=1, max_size=6))
@settings(max_examples=40, deadline=None)
def test_grouped_values_equal_one_call_per_group(seed: int, bits: int, sizes: list[int]) -> None:
    """Tracks quantized in one batched call (``groups``) get exactly, sign included, what a
    call per track gives: each group's fixed-point search settles on its own."""
    rng = np.random.default_rng(seed)
    tracks = [rng.normal(size=(n, 4)) for n in sizes]
    tracks = [t / np.linalg.norm(t, axis=1, keepdims=True) for t in tracks]
    groups = np.repeat(np.arange(len(tracks)), sizes)
    for fn in (codec.quaternion_values, codec.quaternion_values_nearest):
        batched = fn(np.concatenate(tracks), bits, groups)
        alone = np.concatenate([fn(t, bits) for t in tracks])
        np.testing.assert_array_equal(batched, alone)
