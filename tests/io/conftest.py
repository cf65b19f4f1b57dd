"""Shared fixtures for the io tests: real asset paths and a small glTF document builder.

The builder packs numpy arrays into one binary buffer by the glTF 2.0 layout rules, written
here independently of ``animtool.io.accessors`` (matrix columns padded to 4 bytes, optional
``byteStride``, junk bytes in every gap so a reader that ignores the layout decodes garbage).
It is handed to tests through fixtures (``gltf_builder``, ``make_rig``) because test modules
cannot import a conftest.
"""

from __future__ import annotations

import base64
import copy
import json
import struct
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

SHARED_ASSETS = Path(__file__).resolve().parents[2].parent / "shared" / "assets"
GLTF_ASSETS = SHARED_ASSETS / "gltf"

BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126
DTYPES = {
    BYTE: np.dtype("<i1"),
    UNSIGNED_BYTE: np.dtype("<u1"),
    SHORT: np.dtype("<i2"),
    UNSIGNED_SHORT: np.dtype("<u2"),
    UNSIGNED_INT: np.dtype("<u4"),
    FLOAT: np.dtype("<f4"),
}
# (columns, rows)
SHAPES = {
    "SCALAR": (1, 1), "VEC2": (1, 2), "VEC3": (1, 3), "VEC4": (1, 4),
    "MAT2": (2, 2), "MAT3": (3, 3), "MAT4": (4, 4),
}
VIEW_GAP = 0xEE  # filler between buffer views
ELEMENT_GAP = 0xCD  # filler inside strides and matrix column padding
OFFSET_GAP = 0xAB  # filler before an accessor's byteOffset


def spec_layout(component_type: int, type_: str) -> tuple[int, int, int]:
    """``(column_bytes, column_stride, element_size)`` by the spec's data-alignment rules."""
    cols, rows = SHAPES[type_]
    column_bytes = rows * DTYPES[component_type].itemsize
    column_stride = column_bytes if cols == 1 else -(-column_bytes // 4) * 4
    return column_bytes, column_stride, cols * column_stride


def pack_elements(values: np.ndarray, component_type: int, type_: str,
                  byte_stride: int | None = None) -> bytes:
    """``(count, components)`` values (matrices column-major) as accessor bytes.

    Exactly ``(count - 1) * stride + element_size`` bytes long: the smallest view that holds them.
    """
    cols, rows = SHAPES[type_]
    values = np.asarray(values)
    count = values.shape[0]
    values = values.reshape(count, cols * rows)
    column_bytes, column_stride, element_size = spec_layout(component_type, type_)
    stride = byte_stride or element_size
    out = bytearray([ELEMENT_GAP]) * ((count - 1) * stride + element_size)
    dtype = DTYPES[component_type]
    for e in range(count):
        for c in range(cols):
            start = e * stride + c * column_stride
            column = values[e, c * rows:(c + 1) * rows].astype(dtype)
            out[start:start + column_bytes] = column.tobytes()
    return bytes(out)


class GltfBuilder:
    """Accumulates one binary buffer, its bufferViews and accessors."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.buffer_views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def add_view(self, data: bytes, *, byte_stride: int | None = None, lead: int = 0,
                 target: int | None = None) -> int:
        """A bufferView holding ``data``, starting ``lead`` junk bytes after 4-byte alignment."""
        self.blob += bytes([VIEW_GAP]) * (-len(self.blob) % 4 + lead)
        view: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.blob),
                                "byteLength": len(data)}
        if byte_stride is not None:
            view["byteStride"] = byte_stride
        if target is not None:
            view["target"] = target
        self.blob += data
        self.buffer_views.append(view)
        return len(self.buffer_views) - 1

    def add_accessor(self, values: Any, component_type: int, type_: str, *,
                     normalized: bool = False, byte_stride: int | None = None,
                     byte_offset: int = 0, lead: int = 0, min_max: bool = False,
                     target: int | None = None) -> int:
        """An accessor (in a bufferView of its own) holding ``values``."""
        values = np.asarray(values)
        if values.ndim == 1:
            values = values[:, None]
        data = bytes([OFFSET_GAP]) * byte_offset + pack_elements(values, component_type, type_,
                                                                 byte_stride)
        view = self.add_view(data, byte_stride=byte_stride, lead=lead, target=target)
        acc: dict[str, Any] = {"bufferView": view, "componentType": component_type,
                               "count": int(values.shape[0]), "type": type_}
        if byte_offset:
            acc["byteOffset"] = byte_offset
        if normalized:
            acc["normalized"] = True
        if min_max:
            stored = values.astype(DTYPES[component_type])
            conv = float if component_type == FLOAT else int
            acc["min"] = [conv(v) for v in stored.min(axis=0)]
            acc["max"] = [conv(v) for v in stored.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def add_raw_accessor(self, acc: dict[str, Any]) -> int:
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def buffer(self) -> bytes:
        return bytes(self.blob) + b"\0" * (-len(self.blob) % 4)

    def document(self, **fields: Any) -> dict[str, Any]:
        doc: dict[str, Any] = {"asset": {"version": "2.0"}}
        if self.blob:
            doc["buffers"] = [{"byteLength": len(self.buffer())}]
        if self.buffer_views:
            doc["bufferViews"] = copy.deepcopy(self.buffer_views)
        if self.accessors:
            doc["accessors"] = copy.deepcopy(self.accessors)
        doc.update(copy.deepcopy(fields))
        return doc


def data_uri(data: bytes) -> str:
    return "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")


def write_gltf(path: Path, doc: dict[str, Any], binary: bytes | None = None,
               bin_name: str | None = None) -> Path:
    """Write ``doc`` as .gltf; ``binary`` goes to ``bin_name`` beside it, or a data URI."""
    doc = copy.deepcopy(doc)
    if binary is not None:
        if bin_name is None:
            doc["buffers"][0]["uri"] = data_uri(binary)
        else:
            doc["buffers"][0]["uri"] = bin_name
            (path.parent / bin_name).write_bytes(binary)
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def glb_bytes(doc: dict[str, Any], binary: bytes | None, *, version: int = 2) -> bytes:
    """A GLB assembled by hand (JSON padded with spaces, BIN with zeros)."""
    text = json.dumps(doc).encode("utf-8")
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text
    if binary is not None:
        binary = binary + b"\0" * (-len(binary) % 4)
        body += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<4sII", b"glTF", version, 12 + len(body)) + body


def split_glb(data: bytes) -> tuple[dict[str, Any], bytes | None]:
    """JSON and BIN chunk of a GLB, parsed by hand (test oracle, not animtool's parser)."""
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and length == len(data)
    jlen, jtype = struct.unpack_from("<II", data, 12)
    assert jtype == 0x4E4F534A
    doc = json.loads(data[20:20 + jlen])
    binary = None
    off = 20 + jlen
    if off < length:
        blen, btype = struct.unpack_from("<II", data, off)
        assert btype == 0x004E4942
        binary = data[off + 8:off + 8 + blen]
    return doc, binary


def read_document(path: Path) -> dict[str, Any]:
    data = path.read_bytes()
    if data[:4] == b"glTF":
        return split_glb(data)[0]
    return json.loads(data)


def _identity_ibm(translations: np.ndarray) -> np.ndarray:
    """Column-major inverse bind matrices of joints at world ``translations``."""
    out = np.tile(np.eye(4), (len(translations), 1, 1))
    out[:, :3, 3] = -translations
    return out.transpose(0, 2, 1).reshape(len(translations), 16)


def make_rig() -> tuple[dict[str, Any], bytes, GltfBuilder]:
    """A small, valid, skinned and animated glTF: ``(document, buffer bytes, builder)``.

    Nodes: 0 ``root`` -> 1 ``hip`` -> 2 ``leg``; 3 ``body`` holds the skinned mesh. Animation 0
    ``Wave`` (LINEAR rotation of ``hip`` + translation of ``root``, shared input accessor),
    animation 1 ``Hop`` (STEP scale of ``leg``). Accessor indices: 0 positions, 1 joints,
    2 weights, 3 indices, 4 inverse bind matrices, 5 Wave times, 6 Wave rotations,
    7 Wave translations, 8 Hop times, 9 Hop scales.
    """
    b = GltfBuilder()
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0]], dtype=np.float32)
    b.add_accessor(pos, FLOAT, "VEC3", min_max=True, target=34962)
    b.add_accessor(np.array([[0, 0, 0, 0], [1, 2, 0, 0], [2, 0, 0, 0]]), UNSIGNED_BYTE, "VEC4",
                   target=34962)
    b.add_accessor(np.array([[1, 0, 0, 0], [0.5, 0.5, 0, 0], [1, 0, 0, 0]]), FLOAT, "VEC4",
                   target=34962)
    b.add_accessor(np.array([0, 1, 2]), UNSIGNED_SHORT, "SCALAR", target=34963)
    b.add_accessor(_identity_ibm(np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0]])), FLOAT, "MAT4")
    times = np.array([0.0, 0.5, 1.0])
    b.add_accessor(times, FLOAT, "SCALAR", min_max=True)
    s = np.sqrt(0.5)
    b.add_accessor(np.array([[0, 0, 0, 1], [0, 0, s, s], [0, 0, 1, 0]]), FLOAT, "VEC4")
    b.add_accessor(np.array([[0, 0, 0], [0, 0.25, 0], [0, 0, 0]]), FLOAT, "VEC3")
    b.add_accessor(np.array([0.0, 0.25]), FLOAT, "SCALAR", min_max=True)
    b.add_accessor(np.array([[1, 1, 1], [1, 2, 1]]), FLOAT, "VEC3")
    doc = b.document(
        scene=0,
        scenes=[{"nodes": [0, 3]}],
        nodes=[
            {"name": "root", "children": [1]},
            {"name": "hip", "translation": [0, 1, 0], "children": [2]},
            {"name": "leg", "translation": [0, 1, 0]},
            {"name": "body", "mesh": 0, "skin": 0},
        ],
        meshes=[{"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2},
                                 "indices": 3}]}],
        skins=[{"joints": [0, 1, 2], "inverseBindMatrices": 4, "skeleton": 0}],
        animations=[
            {"name": "Wave",
             "samplers": [{"input": 5, "output": 6}, {"input": 5, "output": 7}],
             "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}},
                          {"sampler": 1, "target": {"node": 0, "path": "translation"}}]},
            {"name": "Hop",
             "samplers": [{"input": 8, "output": 9, "interpolation": "STEP"}],
             "channels": [{"sampler": 0, "target": {"node": 2, "path": "scale"}}]},
        ],
    )
    return doc, b.buffer(), b


@pytest.fixture(scope="session")
def gltf_builder() -> type[GltfBuilder]:
    return GltfBuilder


@pytest.fixture(scope="session")
def tools() -> Any:
    """The module-level helpers of this conftest (pack_elements, write_gltf, glb_bytes, ...)."""
    return SimpleNamespace(
        DTYPES=DTYPES, SHAPES=SHAPES, spec_layout=spec_layout, pack_elements=pack_elements,
        data_uri=data_uri, write_gltf=write_gltf, glb_bytes=glb_bytes, split_glb=split_glb,
        read_document=read_document, make_rig=make_rig, GltfBuilder=GltfBuilder,
    )


@pytest.fixture
def rig() -> tuple[dict[str, Any], bytes, GltfBuilder]:
    return make_rig()


@pytest.fixture(scope="session")
def gltf_assets() -> Path:
    if not GLTF_ASSETS.is_dir():
        pytest.skip(f"shared glTF assets missing: {GLTF_ASSETS}")
    return GLTF_ASSETS


@pytest.fixture(scope="session")
def shared_asset(gltf_assets: Path) -> Any:
    """``shared_asset("Fox.glb")`` -> path, skipping (with the path) when it is missing."""

    def get(relative: str) -> Path:
        path = gltf_assets / relative
        if not path.is_file():
            pytest.skip(f"shared asset missing: {path}")
        return path

    return get


@pytest.fixture(scope="session")
def fox_path(shared_asset: Any) -> Path:
    return shared_asset("Fox.glb")
