"""compress with default settings on every shared asset, checked on the WRITTEN file.

For each asset: compress, save (same container as the input), load the file back, and check
the guarantee against the input as loaded: world-space shell error <= 1e-4 x rig height on every
clip (every key + 120 Hz), morph weights within 1e-3, start/end/duration unchanged,
interpolation meaning kept, storage types allowed, bytes never grow, the report telling the
truth about the file, and no new Khronos validator errors or warnings.
"""

from __future__ import annotations

from pathlib import Path

import khronos
import numpy as np
import pytest
from passes.compress_helpers import (
    BOUND_SLACK,
    SHARED_GLTF,
    animation_fingerprint,
    asset_id,
    check_guarantee,
    errors,
    read_document,
    shared_assets,
)

import animtool
from animtool.core.clip import Track
from animtool.io.summary import clip_bytes
from animtool.passes.compress import (
    DEFAULT_WEIGHTS_TOLERANCE,
    CompressOptions,
    rig_height,
    run,
)
from animtool.units import Length

ASSETS = shared_assets()
ASSET_PARAMS = [pytest.param(p, id=asset_id(p)) for p in ASSETS] or [
    pytest.param(None, id="no-assets",
                 marks=pytest.mark.skip(reason=f"shared assets not found at {SHARED_GLTF}"))]
SIZE_RATIO_LIMIT = 0.2  # regression guard on summed bytes_after / bytes_before


@pytest.mark.parametrize("path", ASSET_PARAMS)
def test_guarantee_on_written_file(compressed_shared, path) -> None:
    c = compressed_shared(path)
    assert c.report.max_error == pytest.approx(1e-4 * rig_height(c.original), rel=1e-12)
    assert c.report.weights_tolerance == DEFAULT_WEIGHTS_TOLERANCE == 1e-3
    errs = check_guarantee(c.original, c.loaded, c.report, label=asset_id(path))
    for cr, err in zip(c.report.clips, errs, strict=True):
        # what the report says is what the file holds
        assert cr.max_error == pytest.approx(err.max, rel=1e-6, abs=1e-12 * c.report.max_error)
        assert cr.p99_error <= cr.max_error


@pytest.mark.parametrize("path", ASSET_PARAMS)
def test_report_bytes_match_written_file(compressed_shared, path) -> None:
    c = compressed_shared(path)
    for cr, oc, lc in zip(c.report.clips, c.original.clips, c.loaded.clips, strict=True):
        assert cr.bytes_before == clip_bytes(c.original, oc), cr.name
        assert cr.bytes_after == clip_bytes(c.loaded, lc), cr.name
        assert cr.keys_before == sum(t.key_count for t in oc.tracks)
        assert cr.keys_after == sum(t.key_count for t in lc.tracks)
        assert cr.tracks_after == len(lc.tracks)
    d = c.report.as_dict()
    assert d["bytes_after"] <= d["bytes_before"], f"{asset_id(path)}: animation bytes grew"


@pytest.mark.parametrize("path", ASSET_PARAMS)
def test_kept_clips_are_byte_identical(compressed_shared, path) -> None:
    """Clips kept as they came (usually none here; see test_compress_clips) keep their bytes."""
    c = compressed_shared(path)
    kept = [i for i, cr in enumerate(c.report.clips) if cr.kept_original]
    doc_in, bufs_in = read_document(path)
    doc_out, bufs_out = read_document(c.output)
    for i in kept:
        assert c.result.clips[i] is c.original.clips[i]
        assert animation_fingerprint(doc_out, bufs_out, i) == \
            animation_fingerprint(doc_in, bufs_in, i)


@khronos.requires_validator
@pytest.mark.parametrize("path", ASSET_PARAMS)
def test_no_new_validator_problems(compressed_shared, path) -> None:
    c = compressed_shared(path)
    before = khronos.validate(path)
    after = khronos.validate(c.output)
    new = khronos.new_problems(before, after)
    assert not new, khronos.format_issues(after, new)


def test_total_size_ratio(compressed_shared, capsys: pytest.CaptureFixture[str]) -> None:
    if not ASSETS:
        pytest.skip(f"shared assets not found at {SHARED_GLTF}")
    rows = []
    before = after = 0
    for path in ASSETS:
        c = compressed_shared(path)
        d = c.report.as_dict()
        before += d["bytes_before"]
        after += d["bytes_after"]
        worst = max((cr.max_error / c.report.max_error for cr in c.report.clips), default=0.0)
        rows.append(f"  {asset_id(path):<40} {d['bytes_before']:>8} -> {d['bytes_after']:>7} "
                    f"({d['bytes_after'] / max(d['bytes_before'], 1):6.1%})  "
                    f"max err/bound {worst:.3f}  {c.seconds:.2f}s")
    ratio = after / before
    table = "\n".join([f"compress on shared assets: {before} -> {after} bytes, "
                       f"ratio {ratio:.4f}", *rows])
    with capsys.disabled():
        print("\n" + table)
    assert ratio < SIZE_RATIO_LIMIT, table


CMU = SHARED_GLTF.parent / "bvh" / "131_01.bvh"


@pytest.mark.skipif(not CMU.exists(), reason=f"CMU clip not found at {CMU}")
def test_float64_key_times_are_measured_as_written() -> None:
    """A BVH clip keeps float64 key times (every 5th frame of CMU 131_01: 24 Hz);
    the file stores float32 ones, up to 4e-7 s away, and a stored key's non-unit quaternion
    shows at its own time. The written file, decoded, holds the ACL-metric bound against the
    float64 input on every key of both clips and a 120 Hz grid, with no clip kept as it came."""
    asset = animtool.load(CMU)
    clip = asset.clips[0]
    clip = clip.with_tracks([Track(t.node, t.path, t.times[::5], t.values[::5], t.interpolation)
                             for t in clip.tracks])
    asset = asset.with_clips([clip])
    assert not np.array_equal(clip.key_times().astype(np.float32), clip.key_times())
    for meshopt in (False, True):
        options = CompressOptions(max_error=Length(1e-4), shell=Length(0.03), meshopt=meshopt)
        result, report = run(asset, options)
        loaded = animtool.load_bytes(animtool.to_bytes(
            result, meshopt="required" if meshopt else None))
        (err,) = errors(asset, loaded, report.shell)
        assert not report.clips[0].kept_original
        assert err.max <= report.max_error * (1 + BOUND_SLACK), (meshopt, err.max)


def test_no_clip_kept_whole_for_a_trial_precision_miss() -> None:
    """humanoid's Idle with 16-bit meshopt rotations: the trials' best candidate is 1.00003x
    the bound when measured exactly (the trials use a float32 reference); one more search under
    a bound 0.1% tighter finds one within, instead of keeping the clip as it came."""
    sample = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"
    asset = animtool.load(sample)
    result, report = run(asset, CompressOptions(meshopt=True, rotation_bits=16))
    assert not any(c.kept_original for c in report.clips)
    (err, *_) = errors(asset, animtool.load_bytes(animtool.to_bytes(result, meshopt="required")),
                       report.shell)
    assert 0 < err.max <= report.max_error * (1 + BOUND_SLACK)
