"""EXT_ and KHR_meshopt_compression: reading peers' files, writing our own, and the filters'
fixed points."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import khronos
import numpy as np
import pytest

import animtool
from animtool.core import codec, quat
from animtool.core.clip import OutputFormat, Track
from animtool.io import container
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


def _gltf_json(path: Path) -> dict:
    """The JSON chunk of a GLB, as the container layer splits it."""
    return container.parse_glb(path.read_bytes(), str(path))[0]


@pytest.mark.parametrize("mode", ["required", "fallback", "khr-required", "khr-fallback"])
@pytest.mark.parametrize("qbits", [6, 12, 16])
def test_filtered_tracks_decode_to_their_values(tmp_path: Path, mode: str, qbits: int) -> None:
    asset = _filtered(_fox(), qbits, 14)
    out = tmp_path / "fox.glb"
    animtool.save(asset, out, meshopt=mode)
    back = animtool.load(out)
    doc = _gltf_json(out)
    name, other = "EXT_meshopt_compression", "KHR_meshopt_compression"
    if mode.startswith("khr-"):
        name, other = other, name
    assert name in doc["extensionsUsed"] and other not in doc["extensionsUsed"]
    assert (name in doc.get("extensionsRequired", [])) == mode.endswith("required")
    views = [v["extensions"] for v in doc["bufferViews"] if "extensions" in v]
    assert views and all(list(ext) == [name] for ext in views)
    fallback = [b for b in doc["buffers"] if "extensions" in b]
    assert [b["extensions"] for b in fallback] == (
        [{name: {"fallback": True}}] if mode.endswith("required") else [])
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


def test_khr_streams_use_bitstream_version_1(tmp_path: Path) -> None:
    """KHR output carries version-1 streams (header byte 0xa1), EXT output version 0 (0xa0),
    as each extension allows; the same values, fewer bytes."""
    asset = _filtered(_fox(), 12, 14)
    sizes = {}
    for mode, header in (("required", 0xA0), ("khr-required", 0xA1)):
        out = tmp_path / f"{mode}.glb"
        animtool.save(asset, out, meshopt=mode)
        doc, binary = container.parse_glb(out.read_bytes(), str(out))
        assert binary is not None
        streams = [next(iter(v["extensions"].values())) for v in doc["bufferViews"]
                   if "extensions" in v]
        assert streams and {binary[e.get("byteOffset", 0)] for e in streams} == {header}
        sizes[mode] = sum(e["byteLength"] for e in streams)
    assert sizes["khr-required"] < sizes["required"]


@pytest.mark.parametrize("flags", [["-cc"], ["-cz"]], ids=["cc-EXT", "cz-KHR"])
def test_gltfpack_output_loads_and_converts(tmp_path: Path, flags: list[str]) -> None:
    gltfpack = shutil.which("gltfpack") or "/opt/peers/bin/gltfpack"
    if not Path(gltfpack).exists():
        pytest.skip("gltfpack not installed (../shared/tools/install-peers.sh)")
    src = _fox()
    packed = tmp_path / "fox_cc.glb"
    subprocess.run([gltfpack, "-i", str(src.source.path), "-o", str(packed), *flags, "-af", "0"],
                   check=True, capture_output=True, timeout=120)
    name = "KHR_meshopt_compression" if flags == ["-cz"] else "EXT_meshopt_compression"
    assert name in _gltf_json(packed)["extensionsRequired"]
    asset = animtool.load(packed)
    assert [c.name for c in asset.clips] == [c.name for c in src.clips]
    animtool.save(asset, tmp_path / "plain.glb")
    plain = animtool.load(tmp_path / "plain.glb")
    used = _gltf_json(tmp_path / "plain.glb").get("extensionsUsed", [])
    assert "EXT_meshopt_compression" not in used and "KHR_meshopt_compression" not in used
    for c0, c1 in zip(asset.clips, plain.clips, strict=True):
        for t0, t1 in zip(c0.tracks, c1.tracks, strict=True):
            assert np.array_equal(t0.values, t1.values)


@khronos.requires_validator
@pytest.mark.parametrize("mode", ["required", "fallback", "khr-required", "khr-fallback"])
def test_written_meshopt_files_have_no_new_validator_problems(tmp_path: Path, mode: str) -> None:
    """The Khronos validator finds nothing new in either extension's output: the fallback
    buffer, the views' byte lengths and the accessors' bounds as the spec asks."""
    src = _fox()
    out = tmp_path / "fox.glb"
    animtool.save(_filtered(src, 12, 14), out, meshopt=mode)
    before = khronos.validate(src.source.path)
    after = khronos.validate(out)
    new = khronos.new_problems(before, after)
    assert not new, khronos.format_issues(after, new)


def _with_json(path: Path, doc: dict, out: Path) -> Path:
    """A copy of GLB ``path`` at ``out`` with its JSON chunk replaced by ``doc``."""
    out.write_bytes(container.glb_bytes(doc, container.parse_glb(path.read_bytes(), str(path))[1]))
    return out


@pytest.mark.parametrize("mode", ["required", "khr-required"])
def test_an_unflagged_placeholder_buffer_is_read_as_the_spec_allows(tmp_path: Path,
                                                                    mode: str) -> None:
    """Both extensions let a placeholder buffer be only ``{"byteLength": N}`` (no uri, no
    ``fallback`` flag) when meshopt views alone use it: it loads and validates; a plain view on
    such a buffer is still an error."""
    from animtool.validate import validate_file

    asset = _filtered(_fox(), 12, 14)
    out = tmp_path / "fox.glb"
    animtool.save(asset, out, meshopt=mode)
    doc = _gltf_json(out)
    assert doc["buffers"][1].pop("extensions")
    bare = _with_json(out, doc, tmp_path / "bare.glb")
    back, ref = animtool.load(bare), animtool.load(out)
    for c0, c1 in zip(ref.clips, back.clips, strict=True):
        for t0, t1 in zip(c0.tracks, c1.tracks, strict=True):
            assert np.array_equal(t0.values, t1.values)
    assert "BUFFER_MISSING_DATA" not in {i.code for i in validate_file(bare)}
    plain = next(v for v in doc["bufferViews"] if "extensions" not in v)
    plain["buffer"] = 1
    broken = _with_json(out, doc, tmp_path / "broken.glb")
    assert "BUFFER_MISSING_DATA" in {i.code for i in validate_file(broken)}
    with pytest.raises(animtool.InputError, match="buffers/1"):
        animtool.load(broken)
