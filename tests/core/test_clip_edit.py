"""core.clip_edit: a cut is the same curve on the range, for every interpolation (property
tests on random tracks), re-time reparametrises, resample hits the source at the new keys."""

from __future__ import annotations

import numpy as np
from core.core_helpers import PROP
from hypothesis import example, given
from hypothesis import strategies as st

from animtool.core import clip_edit, quat
from animtool.core.clip import Clip, Track


def _track(seed: int, interp: str, path: str, k: int) -> Track:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.05, 0.5, k))
    width = 4 if path == "rotation" else 3
    vals = rng.normal(size=(k, width))
    if path == "rotation":
        vals = quat.make_continuous(quat.normalize(vals))
    if interp == "CUBICSPLINE":
        vals = np.stack([rng.normal(size=(k, width)), vals, rng.normal(size=(k, width))], axis=1)
    return Track(0, path, times, vals, interp)


@PROP
@given(seed=st.integers(0, 10_000), interp=st.sampled_from(["STEP", "LINEAR", "CUBICSPLINE"]),
       path=st.sampled_from(["translation", "rotation", "scale"]), k=st.integers(2, 12),
       a=st.floats(0, 1), b=st.floats(0, 1))
# found by hypothesis: a cut from before the first key to inside its interval gave that key a
# zero out-tangent (the clamp's), 2.2e-5 off just after it
@example(seed=0, interp="CUBICSPLINE", path="rotation", k=3, a=0.0, b=0.509765625)
def test_cut_is_the_same_curve(seed, interp, path, k, a, b):
    tr = _track(seed, interp, path, k)
    span = tr.end - tr.start + 0.4  # the range may start before and end after the keys
    lo, hi = sorted((tr.start - 0.2 + a * span, tr.start - 0.2 + b * span))
    cut = clip_edit.cut_track(tr, lo, hi, lo)
    t = np.linspace(lo, hi, 257)
    if interp == "STEP":  # a STEP value changes at a key: compare away from the keys
        t = t[np.min(np.abs(t[:, None] - tr.times[None]), axis=1) > 1e-9]
    va, vb = tr.sample(t), cut.sample(t - lo)
    if path == "rotation":
        d = np.minimum(np.abs(va - vb).max(-1), np.abs(va + vb).max(-1))
    else:
        d = np.abs(va - vb).max(-1)
    assert d.max(initial=0.0) <= 1e-7
    assert cut.start == 0.0 and np.isclose(cut.end, hi - lo)


@PROP
@given(seed=st.integers(0, 10_000), interp=st.sampled_from(["LINEAR", "CUBICSPLINE"]),
       speed=st.floats(0.1, 10))
def test_retime_reparametrises(seed, interp, speed):
    tr = _track(seed, interp, "translation", 6)
    c = clip_edit.retime(Clip("c", (tr,)), speed)
    t = np.linspace(tr.start, tr.end, 101)
    out = c.tracks[0].sample(tr.start + (t - tr.start) / speed)
    assert np.allclose(out, tr.sample(t), atol=1e-9)


def test_resample_hits_source_at_new_keys():
    tr = _track(3, "CUBICSPLINE", "rotation", 8)
    c = clip_edit.resample(Clip("c", (tr,)), 24.0)
    new = c.tracks[0]
    assert new.interpolation == "LINEAR"
    got, want = new.values, tr.sample(new.times)
    assert np.allclose(np.abs(np.sum(got * want, axis=-1)), 1.0, atol=1e-12)
