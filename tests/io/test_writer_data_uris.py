"""A ``.gltf`` whose buffer and image are data URIs, written as ``.glb`` (issue 21 item 2).

In a GLB the bytes belong in the BIN chunk: Khronos reports ``DATA_URI_GLB`` otherwise. The
file is built here: a triangle, a node animated by a translation track, and a 1x1 PNG.
"""

from __future__ import annotations

import base64
import json
import struct
import zlib
from pathlib import Path

import khronos
import numpy as np
import pytest

import animtool


def _png_1x1() -> bytes:
    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", 1, 1, 8, 2, 0, 0, 0)
    pixels = zlib.compress(b"\x00\xff\x80\x00")
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", pixels) + \
        chunk(b"IEND", b"")


def _data_uri(mime: str, data: bytes) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode()}"


def _build(tmp_path: Path) -> tuple[Path, bytes]:
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes()
    uvs = np.array([[0, 0], [1, 0], [0, 1]], np.float32).tobytes()
    times = np.array([0.0, 1.0], np.float32).tobytes()
    moves = np.array([[0, 0, 0], [0, 0.5, 0]], np.float32).tobytes()
    blob = positions + uvs + times + moves
    png = _png_1x1()
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "tri", "mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1},
                                    "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
        "textures": [{"source": 0, "sampler": 0}], "samplers": [{}],
        "images": [{"uri": _data_uri("image/png", png)}],
        "animations": [{"name": "Rise", "channels": [
            {"sampler": 0, "target": {"node": 0, "path": "translation"}}],
            "samplers": [{"input": 2, "output": 3}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR",
             "min": [0.0], "max": [1.0]},
            {"bufferView": 3, "componentType": 5126, "count": 2, "type": "VEC3"},
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36, "target": 34962},
            {"buffer": 0, "byteOffset": 36, "byteLength": 24, "target": 34962},
            {"buffer": 0, "byteOffset": 60, "byteLength": 8},
            {"buffer": 0, "byteOffset": 68, "byteLength": 24},
        ],
        "buffers": [{"byteLength": len(blob),
                     "uri": _data_uri("application/octet-stream", blob)}],
    }
    path = tmp_path / "inline.gltf"
    path.write_text(json.dumps(doc))
    return path, png


def _glb_json(data: bytes) -> dict:
    length = struct.unpack("<I", data[12:16])[0]
    return json.loads(data[20:20 + length])


@pytest.mark.parametrize("compress", [False, True])
def test_data_uris_go_into_the_bin_chunk(tmp_path: Path, compress: bool) -> None:
    source, png = _build(tmp_path)
    asset = animtool.load(source)
    if compress:
        from animtool.passes.compress import compress as run_compress

        asset = run_compress(asset)
    out = tmp_path / "out.glb"
    animtool.save(asset, out)
    data = out.read_bytes()
    doc = _glb_json(data)
    assert "data:" not in json.dumps(doc)
    image = doc["images"][0]
    assert image["mimeType"] == "image/png" and "uri" not in image
    view = doc["bufferViews"][image["bufferView"]]
    reread = animtool.load(out)
    assert reread.source.buffers[0][view.get("byteOffset", 0):][:view["byteLength"]] == png
    rise = reread.clip("Rise")
    pose = rise.sample(reread.scene, np.array([1.0]))
    np.testing.assert_allclose(pose.translation[0, 0], [0, 0.5, 0], atol=1e-6)

    ok, why = khronos.validator_available()
    if not ok:
        pytest.skip(f"Khronos validator: {why}")
    codes = khronos.issue_codes(khronos.validate(out), severities=(0, 1, 2))
    assert "DATA_URI_GLB" not in codes and "URI_GLB" not in codes
    assert not khronos.new_problems(khronos.validate(source), khronos.validate(out))


def test_a_gltf_output_keeps_its_data_uri_image(tmp_path: Path) -> None:
    source, _ = _build(tmp_path)
    out = tmp_path / "copy.gltf"
    animtool.save(animtool.load(source), out)
    assert json.loads(out.read_text())["images"][0]["uri"].startswith("data:image/png;base64,")
