"""No channel is ever dropped: channels compress does not model travel with their clip.

The file is built here: the humanoid (skinned) with its Walk clip, plus a
``KHR_animation_pointer`` channel animating a material's ``baseColorFactor`` and a channel with
an unknown path. Compress (library, CLI, a pipeline's compress step; core and meshopt) must
write both back with the same target, interpolation and key bytes, the Khronos validator must
find nothing new, and ``info`` must list them. The check reads the written file's JSON and
bytes directly, not through animtool's loader.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import khronos
import numpy as np
import pytest
from passes.compress_helpers import accessor_raw, glb_document, read_document

import animtool
from animtool.cli.main import main
from animtool.io.container import glb_bytes
from animtool.passes.compress import CompressOptions, run
from animtool.synth import humanoid_asset

POINTER = "/materials/0/pbrMetallicRoughness/baseColorFactor"


def _append(doc: dict[str, Any], binary: bytearray, values: np.ndarray, type_: str,
            ctype: int = 5126, normalized: bool = False) -> int:
    """Append an accessor holding ``values`` (already in the component dtype)."""
    binary += b"\0" * (-len(binary) % 4)
    data = np.ascontiguousarray(values).tobytes()
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(binary), "byteLength": len(data)})
    binary += data
    flat = values.reshape(len(values), -1)
    cast = float if ctype == 5126 else int
    acc = {"bufferView": len(doc["bufferViews"]) - 1, "componentType": ctype,
           "count": len(values), "type": type_, "min": [cast(v) for v in flat.min(axis=0)],
           "max": [cast(v) for v in flat.max(axis=0)]}
    if normalized:
        acc["normalized"] = True
    doc["accessors"].append(acc)
    return len(doc["accessors"]) - 1


def pointer_glb() -> bytes:
    """The humanoid's Walk clip, with a pointer channel on a material and an unknown path."""
    asset = humanoid_asset()
    asset = asset.with_clips([c for c in asset.clips if c.name == "Walk"])
    doc, binary_bytes = glb_document(animtool.to_bytes(asset))
    binary = bytearray(binary_bytes)
    doc["materials"] = [{"name": "skin", "pbrMetallicRoughness": {
        "baseColorFactor": [0.8, 0.6, 0.5, 1.0]}}]
    for mesh in doc["meshes"]:
        for prim in mesh["primitives"]:
            prim["material"] = 0
    times = np.linspace(0.0, 0.9, 10, dtype=np.float32)  # its own times, off the clip's keys
    colours = np.stack([0.5 + 0.3 * np.sin(times * 7), 0.6 + 0.1 * np.cos(times * 3),
                        0.4 + 0.05 * times, np.ones_like(times)], axis=1).astype(np.float32)
    ti = _append(doc, binary, times, "SCALAR")
    ci = _append(doc, binary, colours, "VEC4")
    # an unknown path with a node and an extension object (as a vendor extension would write)
    hint = np.array([[3], [1], [4]], np.uint8)
    hi = _append(doc, binary, times[:3].copy(), "SCALAR")
    vi = _append(doc, binary, hint, "SCALAR", ctype=5121, normalized=True)
    anim = doc["animations"][0]
    anim["samplers"] += [{"input": ti, "output": ci, "interpolation": "LINEAR",
                          "extras": {"why": "tint"}},
                         {"input": hi, "output": vi, "interpolation": "STEP"}]
    anim["channels"] += [
        {"sampler": len(anim["samplers"]) - 2, "extras": {"kept": True},
         "target": {"path": "pointer", "extensions": {"KHR_animation_pointer": {
             "pointer": POINTER}}}},
        {"sampler": len(anim["samplers"]) - 1, "target": {"node": 1, "path": "x_hint"}},
    ]
    doc["extensionsUsed"] = sorted({*doc.get("extensionsUsed", []), "KHR_animation_pointer"})
    doc["buffers"][0]["byteLength"] = len(binary)
    return glb_bytes(doc, bytes(binary))


def _plain(doc: dict[str, Any], buffers: list[bytes]) -> tuple[dict[str, Any], list[bytes]]:
    """The document with every EXT_meshopt_compression view decoded (by the meshopt package
    itself) into a buffer of its own, so accessors read as plain data."""
    buffers = list(buffers)
    for view in doc.get("bufferViews", []):
        ext = view.get("extensions", {}).get("EXT_meshopt_compression")
        if ext is None:
            continue
        import meshopt

        start = ext.get("byteOffset", 0)
        stream = buffers[ext["buffer"]][start:start + ext["byteLength"]]
        filt = ext.get("filter", "NONE")
        data = meshopt.decode_gltf_buffer(bytes(stream), ext["count"], ext["byteStride"],
                                          ext.get("mode", "ATTRIBUTES"),
                                          None if filt == "NONE" else filt)
        buffers.append(np.ascontiguousarray(data).tobytes())
        view["buffer"] = len(buffers) - 1
        view["byteOffset"] = 0
    return doc, buffers


def _other_channels(doc: dict[str, Any], buffers: list[bytes]) -> list[Any]:
    """Every channel outside T/R/S/W: (target, channel fields, sampler fields, key bytes)."""
    doc, buffers = _plain(doc, buffers)
    out = []
    for anim in doc["animations"]:
        for ch in anim["channels"]:
            if ch["target"].get("path") in ("translation", "rotation", "scale", "weights"):
                continue
            s = anim["samplers"][ch["sampler"]]
            out.append({
                "target": ch["target"],
                "channel": {k: v for k, v in ch.items() if k not in ("sampler", "target")},
                "sampler": {k: v for k, v in s.items() if k not in ("input", "output")},
                "input": accessor_raw(doc, buffers, s["input"]),
                "output": accessor_raw(doc, buffers, s["output"]),
            })
    return out


def _raw(entry: dict[str, Any]) -> Any:
    """What must be identical: everything but min/max spellings (compared as numbers)."""
    acc_in, bytes_in = entry["input"]
    acc_out, bytes_out = entry["output"]
    strip = ("min", "max")
    return (entry["target"], entry["channel"], entry["sampler"],
            {k: v for k, v in acc_in.items() if k not in strip}, bytes_in,
            {k: v for k, v in acc_out.items() if k not in strip}, bytes_out)


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("pointer") / "pointer.glb"
    path.write_bytes(pointer_glb())
    return path


def _check_same_channels(src: Path, out: Path) -> None:
    before = _other_channels(*read_document(src))
    after = _other_channels(*read_document(out))
    assert len(before) == 2
    assert [_raw(e) for e in after] == [_raw(e) for e in before]
    doc, _ = read_document(out)
    assert "KHR_animation_pointer" in doc.get("extensionsUsed", [])


def test_the_loader_carries_the_channels_it_does_not_model(source: Path) -> None:
    asset = animtool.load(source)
    (clip,) = asset.clips
    assert [pt.label for pt in clip.passthrough] == [POINTER, "x_hint of node 1"]
    assert clip.passthrough[0].key_count == 10
    assert clip.passthrough[1].output.data.dtype == np.uint8


@pytest.mark.parametrize("meshopt", [False, True], ids=["core", "meshopt"])
def test_library_compress_keeps_pointer_channels_byte_for_byte(source: Path, tmp_path: Path,
                                                              meshopt: bool) -> None:
    asset = animtool.load(source)
    result, report = run(asset, CompressOptions(meshopt=meshopt))
    assert not report.clips[0].kept_original  # the clip was rebuilt, not copied
    out = tmp_path / "out.glb"
    animtool.save(result, out, meshopt="required" if meshopt else None)
    _check_same_channels(source, out)
    back = animtool.load(out)
    assert [pt.label for pt in back.clips[0].passthrough] == [POINTER, "x_hint of node 1"]


def test_a_pass_that_rebuilds_the_clip_keeps_them(source: Path) -> None:
    asset = animtool.load(source)
    clip = asset.clips[0]
    rebuilt = clip.with_tracks(clip.tracks[1:])
    assert rebuilt.passthrough == clip.passthrough
    back = animtool.load_bytes(animtool.to_bytes(asset.with_clips([rebuilt])))
    assert [pt.label for pt in back.clips[0].passthrough] == [POINTER, "x_hint of node 1"]
    for a, b in zip(back.clips[0].passthrough, clip.passthrough, strict=True):
        assert a.output.data.tobytes() == b.output.data.tobytes()
        assert a.input.data.tobytes() == b.input.data.tobytes()


@khronos.requires_validator
@pytest.mark.parametrize("extra", [[], ["--meshopt"]], ids=["core", "meshopt"])
def test_cli_compress_and_pipeline_keep_them_validator_clean(source: Path, tmp_path: Path,
                                                            extra: list[str],
                                                            capsys: pytest.CaptureFixture[str]
                                                            ) -> None:
    out = tmp_path / "cli.glb"
    with pytest.raises(SystemExit) as exc:
        main(["compress", str(source), "-o", str(out), *extra])
    assert exc.value.code in (0, None)
    _check_same_channels(source, out)
    before = khronos.validate(source)
    after = khronos.validate(out)
    assert khronos.new_problems(before, after) == [], khronos.format_issues(after)
    if extra:
        return
    toml = tmp_path / "p.toml"
    toml.write_text('[[pass]]\nname = "compress"\n')
    piped = tmp_path / "piped.glb"
    with pytest.raises(SystemExit) as exc:
        main(["run", str(toml), str(source), "-o", str(piped)])
    assert exc.value.code in (0, None)
    _check_same_channels(source, piped)
    assert khronos.new_problems(before, khronos.validate(piped)) == []


def test_info_lists_them(source: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for fmt in ("text", "json"):
        capsys.readouterr()
        with pytest.raises(SystemExit) as exc:
            main(["info", str(source), "--format", fmt])
        assert exc.value.code in (0, None)
        out = capsys.readouterr().out
        if fmt == "text":
            assert f"pointer channel: {POINTER} (10 keys, LINEAR)" in out
            assert "x_hint channel: x_hint of node 1 (3 keys, STEP)" in out
        else:
            clip = json.loads(out)["clips"][0]
            assert clip["other_channels"] == [
                {"target": POINTER, "path": "pointer", "interpolation": "LINEAR", "keys": 10},
                {"target": "x_hint of node 1", "path": "x_hint", "interpolation": "STEP",
                 "keys": 3}]
            assert clip["channels_by_path"]["pointer"] == 1


def test_an_animation_of_pointer_channels_only_is_kept(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """Nothing compress models: the clip comes out as it came (it used to raise IndexError)."""
    doc, binary = glb_document(pointer_glb())
    anim = doc["animations"][0]
    anim["channels"] = [c for c in anim["channels"] if c["target"]["path"] == "pointer"]
    src = tmp_path / "only_pointer.glb"
    src.write_bytes(glb_bytes(doc, binary))
    _, report = run(animtool.load(src), CompressOptions())
    assert report.clips[0].kept_original
    out = tmp_path / "out.glb"
    with pytest.raises(SystemExit) as exc:
        main(["compress", str(src), "-o", str(out)])
    assert exc.value.code in (0, None)
    after = _other_channels(*read_document(out))
    before = [e for e in _other_channels(*read_document(src)) if e["target"]["path"] == "pointer"]
    assert [_raw(e) for e in after] == [_raw(e) for e in before]
