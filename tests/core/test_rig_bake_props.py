"""Property tests: a NodeMap's key maps equal the matrix product ``A @ L @ B``."""

from __future__ import annotations

import numpy as np
from core.core_helpers import PROP, unit
from hypothesis import given
from hypothesis import strategies as st

from animtool.core import quat, transform
from animtool.core.clip import Track
from animtool.core.rig_bake import NodeMap, map_track

_AXES = [quat.from_axis_angle(a, t) for a in ([1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0])
         for t in (0.0, np.pi / 2, np.pi, -np.pi / 2)]


@PROP
@given(seed=st.integers(0, 2**32 - 1), k=st.floats(0.01, 100.0), kb=st.floats(0.01, 100.0),
       pb=st.integers(0, len(_AXES) - 1))
def test_node_map_is_the_matrix_product(seed: int, k: float, kb: float, pb: int) -> None:
    rng = np.random.default_rng(seed)
    a = NodeMap(rng.normal(size=3), unit(rng.normal(size=4)), np.full(3, k), kb, _AXES[pb])
    t, r, s = rng.normal(size=(5, 3)), unit(rng.normal(size=(5, 4))), rng.uniform(0.5, 2, (5, 3))
    got = transform.trs_to_matrix(a.translation(t), a.rotation(r), a.scale(s))
    am = transform.trs_to_matrix(a.t, a.q, a.s)
    bm = transform.trs_to_matrix(np.zeros(3), a.p, np.full(3, a.k))
    want = am @ transform.trs_to_matrix(t, r, s) @ bm
    np.testing.assert_allclose(got, want, atol=1e-9 * max(1.0, np.abs(want).max()))


@PROP
@given(seed=st.integers(0, 2**32 - 1), u=st.floats(0.0, 1.0))
def test_mapped_keys_interpolate_like_the_mapped_pose(seed: int, u: float) -> None:
    rng = np.random.default_rng(seed)
    a = NodeMap(rng.normal(size=3), unit(rng.normal(size=4)), np.full(3, 1.7), 0.5, _AXES[1])
    times = np.array([0.0, 1.0])
    for path, vals in (("translation", rng.normal(size=(2, 3))),
                       ("rotation", unit(rng.normal(size=(2, 4)))),
                       ("scale", rng.uniform(0.5, 2, (2, 3)))):
        tr = Track(0, path, times, vals)
        mapped = map_track(tr, a).sample([u])
        fn = {"translation": a.translation, "rotation": a.rotation, "scale": a.scale}[path]
        want = fn(tr.sample([u]))
        if path == "rotation":
            want = want * np.sign((want * mapped).sum())
        np.testing.assert_allclose(mapped, want, atol=1e-9)
