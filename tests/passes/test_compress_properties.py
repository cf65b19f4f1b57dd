"""Property tests of the compress guarantee on random rigs and clips.

Every original is decoded from GLB bytes first (float32, as in a file); every compressed
result is written to GLB bytes and decoded again before it is measured, so what is checked is
what a player would load. ``animtool.to_bytes`` is the same encoder ``animtool.save`` uses for
``.glb``; the shared-asset tests go through real files.
"""

from __future__ import annotations

import dataclasses
import functools
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from passes.compress_helpers import (
    FLOAT,
    SHORT,
    ClipSpec,
    TrackSpec,
    build_clip,
    chain_asset,
    check_guarantee,
    errors,
    roundtrip,
    tree_asset,
    white_noise_clip,
)

import animtool
from animtool.passes.compress import CompressOptions, run
from animtool.synth import chain_rig, humanoid_glb
from animtool.units import Length

EXAMPLES_SCALE = float(os.environ.get("ANIMTOOL_PROPERTY_SCALE", "1"))  # >1 for a deep run


def examples(n: int) -> settings:
    """Hypothesis settings for one property: ``n`` examples (times the scale), no deadline."""
    return settings(max_examples=max(1, round(n * EXAMPLES_SCALE)), deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


@functools.cache
def humanoid_base() -> animtool.Asset:
    """The humanoid rig with no clips (decoded once; Assets are immutable)."""
    return animtool.load_bytes(humanoid_glb(), source_name="<humanoid>")


def track_specs(nodes: list[int], paths: tuple[str, ...] = ("translation", "rotation", "scale"),
                cubic: bool = True) -> st.SearchStrategy[TrackSpec]:
    interps = ["LINEAR", "STEP"] + (["CUBICSPLINE"] if cubic else [])
    return st.builds(
        TrackSpec,
        node=st.sampled_from(nodes),
        path=st.sampled_from(paths),
        interpolation=st.sampled_from(interps),
        keys=st.integers(1, 40),
        times=st.sampled_from(["uniform", "random", "late"]),
        pattern=st.sampled_from(["walk", "constant", "segments", "flips", "noise", "rest",
                                 "sine"]),
        seed=st.integers(0, 2**32 - 1),
    )


def humanoid_clip_specs(cubic: bool = True) -> st.SearchStrategy[ClipSpec]:
    nodes = [int(n) for n in humanoid_base().skeletons[0].nodes]
    return st.builds(ClipSpec, tracks=st.lists(track_specs(nodes, cubic=cubic), min_size=1,
                                               max_size=6).map(tuple))


options_strategy = st.builds(
    CompressOptions,
    max_error=st.sampled_from([Length(1e-4, relative=True), Length(1e-3, relative=True),
                               Length(1e-5, relative=True), Length(2e-4)]),
    rotation_bits=st.sampled_from([None, 8, 16, 32]),
    keep_constant=st.booleans(),
)


def compress_and_reload(original: animtool.Asset, options: CompressOptions | None = None):
    result, report = run(original, options)
    return result, report, roundtrip(result)


# ---------------------------------------------------------------------------- the guarantee
@examples(40)
@given(bones=st.integers(2, 12), frames=st.integers(2, 60), seed=st.integers(0, 2**31 - 1))
def test_chain_rig_within_bound(bones: int, frames: int, seed: int) -> None:
    original = chain_asset(bones, frames, seed)
    _, report, loaded = compress_and_reload(original)
    check_guarantee(original, loaded, report, label=f"chain_rig({bones}, {frames}, {seed})")


@examples(20)
@given(bones=st.integers(2, 10), frames=st.integers(2, 40), seed=st.integers(0, 2**31 - 1),
       scale=st.sampled_from([0.01, 100.0]))
def test_scaled_armature_within_bound(bones: int, frames: int, seed: int, scale: float) -> None:
    """The same chain under a 0.01 (or 100) armature scale: the bound is still in world units."""
    original = chain_asset(bones, frames, seed, armature_scale=scale)
    plain = chain_asset(bones, frames, seed)
    _, report, loaded = compress_and_reload(original)
    _, plain_report, _ = compress_and_reload(plain)
    assert report.rig_height == pytest.approx(plain_report.rig_height, rel=1e-6)
    assert report.max_error == pytest.approx(plain_report.max_error, rel=1e-6)
    check_guarantee(original, loaded, report, label=f"armature x{scale}")


@examples(60)
@given(spec=humanoid_clip_specs(), options=options_strategy)
def test_random_clips_within_bound(spec: ClipSpec, options: CompressOptions) -> None:
    """Random key times, LINEAR/STEP/CUBICSPLINE, constant segments, hemisphere flips."""
    base = humanoid_base()
    original = roundtrip(base.with_clips([build_clip(spec, base)]))
    _, report, loaded = compress_and_reload(original, options)
    check_guarantee(original, loaded, report, label=str(spec))
    out = loaded.clips[0]
    for tr in out.tracks:
        fmt = tr.output_format.component_type
        if tr.path == "rotation" and options.rotation_bits == 32:
            assert fmt == FLOAT, tr
        if tr.path == "rotation" and options.rotation_bits == 16:
            assert fmt in (FLOAT, SHORT), tr
    if options.keep_constant:
        before = {(t.node, t.path) for t in original.clips[0].tracks}
        after = {(t.node, t.path) for t in out.tracks}
        assert after == before, "keep_constant dropped tracks"


@examples(30)
@given(bones=st.integers(1, 5), targets=st.integers(1, 4), seed=st.integers(0, 2**31 - 1),
       weights=track_specs([0], ("weights",)),
       others=st.lists(track_specs([0], ("rotation", "translation")), max_size=2))
def test_morph_weights_within_tolerance(bones: int, targets: int, seed: int,
                                        weights: TrackSpec, others: list[TrackSpec]) -> None:
    skeleton, _ = chain_rig(bones, 2, seed)
    base = tree_asset(skeleton, [], morph_targets=targets)
    # the morph node comes after the bones; its mesh's default weights are 0.25 each
    spec = ClipSpec((dataclasses.replace(weights, node=bones), *others))
    original = roundtrip(base.with_clips([build_clip(spec, base, morph_width=targets)]))
    _, report, loaded = compress_and_reload(original)
    check_guarantee(original, loaded, report, label=str(spec))


# ---------------------------------------------------------------------------- idempotence
@examples(25)
@given(spec=humanoid_clip_specs(), chain=st.none() | st.tuples(st.integers(2, 10),
                                                              st.integers(2, 50),
                                                              st.integers(0, 2**31 - 1)))
def test_recompress_stays_within_bound(spec: ClipSpec, chain) -> None:
    """compress(compress(x)): within 2x bound of x, 1x of compress(x), and no bigger."""
    if chain is None:
        base = humanoid_base()
        original = roundtrip(base.with_clips([build_clip(spec, base)]))
    else:
        original = chain_asset(*chain)
    _, first, once = compress_and_reload(original)
    _, second, twice = compress_and_reload(once)
    assert second.max_error == first.max_error  # same rig height, same bound
    check_guarantee(once, twice, second, label="second pass")
    for err in errors(original, twice, first.shell):
        assert err.max <= 2 * first.max_error * (1 + 1e-9), (err.max / first.max_error)
    for a, b in zip(first.clips, second.clips, strict=True):
        assert b.bytes_before == a.bytes_after
        assert b.bytes_after <= a.bytes_after, (a, b)


# ---------------------------------------------------------------------------- incompressible
@examples(10)
@given(bones=st.integers(1, 6), keys=st.integers(2, 40), seed=st.integers(0, 2**31 - 1),
       bound=st.sampled_from([Length(1e-7), Length(1e-9), Length(1e-6, relative=True)]))
def test_white_noise_never_grows(bones: int, keys: int, seed: int, bound: Length) -> None:
    skeleton, _ = chain_rig(bones, 2, seed)
    base = tree_asset(skeleton, [])
    original = roundtrip(base.with_clips([white_noise_clip(base, list(range(bones)), keys,
                                                           seed)]))
    _, report, loaded = compress_and_reload(original, CompressOptions(max_error=bound))
    cr = report.clips[0]
    assert cr.bytes_after <= cr.bytes_before, cr
    check_guarantee(original, loaded, report)
    assert np.all(np.isfinite([cr.max_error, cr.p99_error]))
