"""compress on hand-built clips: each test pins one rule of the guarantee on a small case.

Kept-as-it-came clips, clip ranges, STEP/CUBICSPLINE meaning, weights, in-memory assets, and
the Khronos validator on files made from rigs built in code.
"""

from __future__ import annotations

import functools
from pathlib import Path

import khronos
import numpy as np
import pytest
from passes.compress_helpers import (
    FLOAT,
    animation_fingerprint,
    chain_asset,
    check_guarantee,
    errors,
    glb_document,
    roundtrip,
    tree_asset,
    white_noise_clip,
)

import animtool
from animtool.core import quat
from animtool.core.clip import Clip, Track
from animtool.passes.compress import CompressOptions, run
from animtool.synth import chain_rig, humanoid_asset, humanoid_glb
from animtool.units import Length


@functools.cache
def humanoid_base() -> animtool.Asset:
    return animtool.load_bytes(humanoid_glb(), source_name="<humanoid>")


def on_humanoid(*tracks: Track, name: str = "clip") -> animtool.Asset:
    """The humanoid with one clip of ``tracks``, as decoded from a file."""
    return roundtrip(humanoid_base().with_clips([Clip(name, tracks)]))


def compress_file(original: animtool.Asset, options: CompressOptions | None = None):
    result, report = run(original, options)
    return result, report, roundtrip(result)


def _node(name: str) -> int:
    base = humanoid_base()
    return int(base.scene.nodes[base.scene.find(name)])


def _noisy_cubic(node: int, times: np.ndarray, seed: int) -> Track:
    """A rotation spline with large random tangents: no line through its keys fits it."""
    rng = np.random.default_rng(seed)
    k = len(times)
    q = quat.make_continuous(quat.from_axis_angle(rng.normal(size=(k, 3)),
                                                  rng.uniform(0.2, 0.8, size=k)))
    tangents = rng.normal(scale=3.0, size=(2, k, 4))
    return Track(node, "rotation", times, np.stack([tangents[0], q, tangents[1]], axis=1),
                 "CUBICSPLINE")


def _linear_cubic(node: int, path: str, k: int, seed: int) -> Track:
    """A spline that is a straight line (tangents equal the slope): exactly LINEAR."""
    rng = np.random.default_rng(seed)
    width = 4 if path == "rotation" else 3
    t = np.arange(k) / 10.0
    slope = rng.normal(scale=0.01, size=width)
    v = rng.normal(scale=0.1, size=width) + t[:, None] * slope
    if path == "rotation":
        v[:, 3] += 1.0
    tangent = np.broadcast_to(slope, v.shape)
    return Track(node, path, t, np.stack([tangent, v, tangent], axis=1), "CUBICSPLINE")


# ---------------------------------------------------------------------------- kept as it came
def _noise_chain(bones: int, seed: int, keys: int = 60) -> animtool.Asset:
    skeleton, smooth = chain_rig(bones, 30, seed)
    base = tree_asset(skeleton, [])
    noise = white_noise_clip(base, list(range(bones)), keys, seed)
    return roundtrip(base.with_clips([noise, smooth]))


# (bones, seed, bound as a fraction of rig height): white-noise rotations down a chain with a
# single attempt, where the per-node budgets let errors pile up past the bound down the chain
KEPT_SETUPS = [(6, 1, 1e-2), (12, 3, 1e-2), (12, 5, 1e-2), (6, 1, 3e-3), (12, 3, 3e-3)]


def test_clip_that_cannot_meet_the_bound_is_written_byte_identical() -> None:
    """A clip the pass cannot bring within the bound comes out exactly as it went in."""
    for bones, seed, bound in KEPT_SETUPS:
        original = _noise_chain(bones, seed)
        options = CompressOptions(max_error=Length(bound, relative=True), max_attempts=1)
        result, report = run(original, options)
        if report.clips[0].kept_original:
            break
    else:
        pytest.fail(f"none of {KEPT_SETUPS} makes compress keep a clip: find a harder setup")
    noise = report.clips[0]
    assert result.clips[0] is original.clips[0]
    assert (noise.bytes_after, noise.keys_after, noise.tracks_after) == \
        (noise.bytes_before, noise.keys_before, noise.tracks_before)
    assert noise.max_error == 0.0 and noise.stages == []
    data_in = animtool.to_bytes(original)
    data_out = animtool.to_bytes(result)
    doc_in, bin_in = glb_document(data_in)
    doc_out, bin_out = glb_document(data_out)
    assert animation_fingerprint(doc_out, [bin_out], 0) == \
        animation_fingerprint(doc_in, [bin_in], 0)
    check_guarantee(original, animtool.load_bytes(data_out), report)


def test_in_memory_clip_that_cannot_meet_a_tiny_bound_is_kept() -> None:
    """float64 values cannot be stored within 1e-12 m: the clip is kept, not degraded."""
    skeleton, clip = chain_rig(4, 20, seed=1)
    asset = tree_asset(skeleton, [clip])
    result, report = run(asset, CompressOptions(max_error=Length(1e-12)))
    assert report.clips[0].kept_original
    assert result.clips[0] is asset.clips[0]
    assert report.clips[0].bytes_after == report.clips[0].bytes_before


# ---------------------------------------------------------------------------- clip range
def test_dropped_step_track_comes_back_as_step() -> None:
    """Every track equals the rest pose: one is kept as a constant to hold the clip's range,
    and a STEP track stays STEP."""
    hips = _node("Hips")
    rest_t = humanoid_base().scene.rest_translation[humanoid_base().scene.find("Hips")]
    original = on_humanoid(Track(hips, "translation", [0.0, 0.5, 1.0], np.tile(rest_t, (3, 1)),
                                 "STEP"))
    _, report, loaded = compress_file(original)
    check_guarantee(original, loaded, report)


def test_range_kept_when_the_longest_track_is_cubic() -> None:
    """A cubic rotation on 0..1 s and a constant (non-rest) translation on 0..2 s: the
    translation collapses to one key, and the clip must still end at 2 s."""
    times = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    cubic = _noisy_cubic(_node("Spine"), times, seed=2)
    const = Track(_node("Hips"), "translation", [0.0, 1.0, 2.0], np.tile([0.1, 0.9, 0.2],
                                                                       (3, 1)))
    original = on_humanoid(cubic, const)
    _, report, loaded = compress_file(original)
    assert loaded.clips[0].track(_node("Spine"), "rotation").interpolation == "CUBICSPLINE"
    check_guarantee(original, loaded, report)


def test_late_and_early_tracks_keep_the_range() -> None:
    rng = np.random.default_rng(7)
    early = Track(_node("Spine"), "rotation", np.arange(10) / 30.0,
                  quat.from_axis_angle([1.0, 0.0, 0.0], rng.uniform(0, 0.5, 10)))
    late = Track(_node("Neck"), "rotation", 0.5 + np.arange(10) / 30.0,
                 np.tile(quat.from_axis_angle([0.0, 1.0, 0.0], 0.3), (10, 1)))
    at_rest = Track(_node("Head"), "rotation", [0.0, 2.0], np.tile(quat.IDENTITY, (2, 1)))
    original = on_humanoid(early, late, at_rest)
    _, report, loaded = compress_file(original)
    check_guarantee(original, loaded, report)
    assert loaded.clips[0].end == original.clips[0].end == 2.0


# ---------------------------------------------------------------------------- interpolation
def test_cubic_that_does_not_fit_a_line_stays_identical() -> None:
    times = np.array([0.0, 0.3, 0.7, 1.0])
    original = on_humanoid(_noisy_cubic(_node("LeftArm"), times, seed=4),
                           _noisy_cubic(_node("RightArm"), times, seed=5))
    _, report, loaded = compress_file(original)
    check_guarantee(original, loaded, report)
    for tr in loaded.clips[0].tracks:
        assert tr.interpolation == "CUBICSPLINE"


def test_straight_cubic_becomes_linear() -> None:
    original = on_humanoid(_linear_cubic(_node("Hips"), "translation", 12, seed=1))
    _, report, loaded = compress_file(original)
    check_guarantee(original, loaded, report)
    tr = loaded.clips[0].tracks[0]
    assert tr.interpolation == "LINEAR" and tr.key_count == 2
    assert "cubic-to-linear" in report.clips[0].stages


def test_several_straight_cubic_tracks() -> None:
    """Many splines that each become LINEAR, of different widths and key counts."""
    names = ["Spine", "Spine1", "Spine2", "Neck", "Head", "LeftShoulder", "LeftArm",
             "LeftForeArm", "RightShoulder", "RightArm", "RightForeArm"]
    tracks = [_linear_cubic(_node(n), "translation" if i % 2 else "rotation", 5 + i, seed=i)
              for i, n in enumerate(names)]
    original = on_humanoid(*tracks)
    _, report, loaded = compress_file(original)
    check_guarantee(original, loaded, report)


def test_step_segments_stay_step_and_shrink() -> None:
    levels = quat.from_axis_angle([0.0, 0.0, 1.0], np.array([0.0, 0.4, -0.2, 0.9]))
    run_of = np.repeat(np.arange(4), 8)
    q = levels[run_of] * np.where(np.arange(32) % 3 == 0, -1.0, 1.0)[:, None]  # sign flips too
    original = on_humanoid(Track(_node("Spine"), "rotation", np.arange(32) / 30.0, q, "STEP"))
    _, report, loaded = compress_file(original)
    check_guarantee(original, loaded, report)
    tr = loaded.clips[0].tracks[0]
    assert tr.interpolation == "STEP"
    assert tr.key_count <= 5  # one key per level, and the last key


def test_hemisphere_flips_are_lossless() -> None:
    times = np.arange(40) / 30.0
    q = quat.from_axis_angle([0.0, 1.0, 0.0], 0.02 * np.arange(40))
    flipped = q * np.where(np.arange(40) % 2 == 0, 1.0, -1.0)[:, None]
    original = on_humanoid(Track(_node("Spine"), "rotation", times, flipped))
    _, report, loaded = compress_file(original)
    check_guarantee(original, loaded, report)
    assert loaded.clips[0].tracks[0].key_count == 2  # a constant angular velocity


# ---------------------------------------------------------------------------- weights
def test_weights_tracks() -> None:
    skeleton, _ = chain_rig(2, 2, seed=0)
    base = tree_asset(skeleton, [], morph_targets=3)
    node = 2
    times = np.arange(30) / 30.0
    at_default = Track(node, "weights", times, np.full((30, 3), 0.25))
    ramp = Track(node, "weights", times, np.stack([times, 1 - times, 0.5 * times], axis=1))
    wide = Track(node, "weights", times, np.stack([2 * times, -times, times], axis=1))
    for tr, format_ok in ((at_default, None), (ramp, {5123, FLOAT}), (wide, {FLOAT})):
        original = roundtrip(base.with_clips([Clip("w", (tr,))]))
        _, report, loaded = compress_file(original)
        check_guarantee(original, loaded, report)
        out = loaded.clips[0].track(node, "weights")
        if format_ok is not None and out is not None:
            assert out.output_format.component_type in format_ok


# ---------------------------------------------------------------------------- in memory
def test_in_memory_humanoid_saved_and_reloaded(tmp_path: Path) -> None:
    """synth -> compress -> save -> load, measured against the in-memory float64 clips."""
    asset = humanoid_asset()
    result, report = run(asset)
    animtool.save(result, tmp_path / "h.glb")
    loaded = animtool.load(tmp_path / "h.glb")
    for oc, lc, err in zip(asset.clips, loaded.clips, errors(asset, loaded, report.shell),
                           strict=True):
        assert err.max <= report.max_error, (oc.name, err.max / report.max_error)
        assert lc.start == pytest.approx(oc.start, abs=1e-6)
        assert lc.end == pytest.approx(oc.end, abs=1e-6)


# ---------------------------------------------------------------------------- validator
@khronos.requires_validator
def test_validator_on_rigs_built_in_code(tmp_path: Path) -> None:
    originals = {"chain": chain_asset(9, 45, seed=11), "morph": None}
    skeleton, clip = chain_rig(3, 20, seed=2)
    base = tree_asset(skeleton, [], morph_targets=2)
    times = np.arange(20) / 30.0
    weights = Track(3, "weights", times, np.stack([times, 0.5 * np.ones(20)], axis=1))
    originals["morph"] = roundtrip(base.with_clips([clip.with_tracks([*clip.tracks,
                                                                      weights])]))
    for name, original in originals.items():
        src = tmp_path / f"{name}.glb"
        out = tmp_path / f"{name}.compressed.glb"
        animtool.save(original, src)
        result, report = run(original)
        animtool.save(result, out)
        check_guarantee(original, animtool.load(out), report, label=name)
        before, after = khronos.validate(src), khronos.validate(out)
        new = khronos.new_problems(before, after)
        assert not new, khronos.format_issues(after, new)


@pytest.mark.parametrize("bits", [None, 16, 32])
def test_keeping_the_range_never_grows_bytes(bits) -> None:
    """A constant translation on 0..1 s collapses to one key; a FLOAT rotation on 0.1..0.5 s
    is then the only track to carry the clip's range. Whatever holds the range, the clip must
    not come out bigger than it went in."""
    rng = np.random.default_rng(0)
    const = Track(_node("Hips"), "translation", [0.0, 1.0], np.tile([0.1, 0.95, 0.05], (2, 1)))
    wobble = Track(_node("Spine"), "rotation", [0.1, 0.2, 0.3, 0.4, 0.5],
                   quat.from_axis_angle(rng.normal(size=(5, 3)), rng.uniform(0.2, 0.6, 5)))
    original = on_humanoid(const, wobble)
    _, report, loaded = compress_file(original, CompressOptions(rotation_bits=bits))
    check_guarantee(original, loaded, report)
