"""EXT_meshopt_compression: reading peers' files, writing our own, and the filters' fixed points."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import animtool
from animtool.core import codec, quat
from animtool.core.clip import OutputFormat, Track
from animtool.io import meshopt as mo

pytestmark = pytest.mark.skipif(not mo.AVAILABLE, reason="meshopt extra not installed")

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "assets" / "gltf"


def _fox() -> animtool.Asset:
    if not (SHARED / "Fox.glb").is_file():
        pytest.skip(f"shared assets not found at {SHARED}")
    return animtool.load(SHARED / "Fox.glb")


def _filtered(asset: animtool.Asset, qbits: int, ebits: int) -> animtool.Asset:
    clips = []
    for clip in asset.clips:
        tracks = []
        for tr in clip.tracks:
            if tr.path == "rotation":
                fmt = OutputFormat(5122, True, "QUATERNION", qbits)
                values = mo.quaternion_values(tr.values, qbits)
            else:
                fmt = OutputFormat(5126, False, "EXPONENTIAL", ebits)
                values = mo.exponential_values(tr.values, ebits)
            tracks.append(Track(tr.node, tr.path, tr.times, values, tr.interpolation, fmt))
        clips.append(clip.with_tracks(tracks))
    return asset.with_clips(clips)


def _same_up_to_sign(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(np.all(a == b, axis=1) | np.all(a == -b, axis=1)))


@pytest.mark.parametrize("mode", ["required", "fallback"])
@pytest.mark.parametrize("qbits", [6, 12, 16])
def test_filtered_tracks_decode_to_their_values(tmp_path: Path, mode: str, qbits: int) -> None:
    asset = _filtered(_fox(), qbits, 14)
    out = tmp_path / "fox.glb"
    animtool.save(asset, out, meshopt=mode)
    back = animtool.load(out)
    doc = back.source.document
    assert "EXT_meshopt_compression" in doc["extensionsUsed"]
    assert ("EXT_meshopt_compression" in doc.get("extensionsRequired", [])) == (
        mode == "required")
    for c0, c1 in zip(asset.clips, back.clips, strict=True):
        for t0, t1 in zip(c0.tracks, c1.tracks, strict=True):
            if t0.path == "rotation":
                assert _same_up_to_sign(t0.values, t1.values), (c0.name, t0.node)
            else:
                assert np.array_equal(t0.values, t1.values)


def test_fallback_file_reads_without_the_extension(tmp_path: Path) -> None:
    """The fallback data alone (what a reader without the extension uses) holds the values."""
    asset = _filtered(_fox(), 12, 14)
    out = tmp_path / "fox.glb"
    animtool.save(asset, out, meshopt="fallback")
    back = animtool.load(out)
    doc = back.source.document
    for view in doc["bufferViews"]:
        view.pop("extensions", None)
    doc.pop("extensionsUsed", None)
    plain = animtool.load_bytes(animtool.io.container.glb_bytes(doc, back.source.buffers[0]))
    for c0, c1 in zip(back.clips, plain.clips, strict=True):
        for t0, t1 in zip(c0.tracks, c1.tracks, strict=True):
            assert np.array_equal(t0.values, t1.values)


def test_quaternion_rows_for_breaks_two_cycles() -> None:
    """Near a tie of the two largest components, re-encoding can hop to a neighbour; the rows
    the writer picks decode to the stored values anyway."""
    rng = np.random.default_rng(3)
    q = quat.normalize(rng.normal(size=(4000, 4)))
    q[:, 3] = np.abs(q[:, 1]) * np.sign(q[:, 3])  # many ties between |y| and |w|
    q = quat.normalize(q)
    for bits in (8, 12, 16):
        values = mo.quaternion_values(q, bits)
        rows = mo.quaternion_rows_for(values, bits)
        dec = codec.decoded_quaternions(rows)
        assert _same_up_to_sign(dec, values)
        step = max(1.0 / (1 << bits), 1.0 / 32767)  # the filter grid, or SHORT storage
        assert quat.angle(values, q).max() < 8.0 * step  # a few grid steps, radians


def test_gltfpack_cc_output_loads_and_converts(tmp_path: Path) -> None:
    gltfpack = shutil.which("gltfpack") or "/opt/peers/bin/gltfpack"
    if not Path(gltfpack).exists():
        pytest.skip("gltfpack not installed (../shared/tools/install-peers.sh)")
    src = _fox()
    packed = tmp_path / "fox_cc.glb"
    subprocess.run([gltfpack, "-i", str(src.source.path), "-o", str(packed), "-cc", "-af", "0"],
                   check=True, capture_output=True, timeout=120)
    asset = animtool.load(packed)
    assert [c.name for c in asset.clips] == [c.name for c in src.clips]
    animtool.save(asset, tmp_path / "plain.glb")
    plain = animtool.load(tmp_path / "plain.glb")
    assert "EXT_meshopt_compression" not in plain.source.document.get("extensionsUsed", [])
    for c0, c1 in zip(asset.clips, plain.clips, strict=True):
        for t0, t1 in zip(c0.tracks, c1.tracks, strict=True):
            assert np.array_equal(t0.values, t1.values)
