"""The corpus of the validate tests: one small valid rig built in code (:func:`make_rig`) and
:data:`CASES`, files generated from it with one defect each (or none), with the rule each must
raise and whether it is broken.

``tests/validate/test_validate.py`` checks every case in-process, ``tests/cli/test_cli_validate.py``
runs the same corpus through the CLI and compares verdicts with the Khronos glTF-Validator.
"""

from __future__ import annotations

import base64
import copy
import json
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from animtool.validate import (
    ERROR,
    Issue,
)

TESTS = Path(__file__).resolve().parents[1]
SHARED_GLTF = TESTS.parent.parent / "shared" / "assets" / "gltf"
SAMPLES = TESTS.parent / "sample_assets"

BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126
_DTYPE = {BYTE: "<i1", UNSIGNED_BYTE: "<u1", SHORT: "<i2", UNSIGNED_SHORT: "<u2",
          UNSIGNED_INT: "<u4", FLOAT: "<f4"}


# ---------------------------------------------------------------------------- the rig
@dataclass
class Rig:
    """A glTF document, its one binary buffer, and accessor indices by name."""

    doc: dict[str, Any]
    bin: bytearray
    acc: dict[str, int] = field(default_factory=dict)

    def add_view(self, data: bytes, **extra: Any) -> int:
        self.bin += b"\0" * (-len(self.bin) % 4)
        view = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data), **extra}
        self.bin += data
        self.doc.setdefault("bufferViews", []).append(view)
        self.doc["buffers"][0]["byteLength"] = len(self.bin) + (-len(self.bin) % 4)
        return len(self.doc["bufferViews"]) - 1

    def add(self, name: str, values: Any, ctype: int = FLOAT, type_: str = "SCALAR",
            min_max: bool = False, normalized: bool = False) -> int:
        arr = np.asarray(values, dtype=np.float64)
        arr = arr.reshape(len(arr), -1)
        stored = arr.astype(_DTYPE[ctype])
        view = self.add_view(stored.tobytes())
        acc: dict[str, Any] = {"bufferView": view, "componentType": ctype, "count": len(arr),
                               "type": type_}
        if normalized:
            acc["normalized"] = True
        if min_max:
            conv = float if ctype == FLOAT else int
            acc["min"] = [conv(v) for v in stored.min(axis=0)]
            acc["max"] = [conv(v) for v in stored.max(axis=0)]
        self.doc.setdefault("accessors", []).append(acc)
        self.acc[name] = len(self.doc["accessors"]) - 1
        return self.acc[name]

    def accessor(self, name: str) -> dict[str, Any]:
        return self.doc["accessors"][self.acc[name]]

    def view_of(self, name: str) -> dict[str, Any]:
        return self.doc["bufferViews"][self.accessor(name)["bufferView"]]

    def write_values(self, name: str, values: Any) -> None:
        """Overwrite an accessor's data in place (same count, component type)."""
        acc = self.accessor(name)
        view = self.view_of(name)
        arr = np.asarray(values, dtype=np.float64).astype(_DTYPE[acc["componentType"]])
        data = arr.tobytes()
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        self.bin[start:start + len(data)] = data

    def glb(self) -> bytes:
        return glb_bytes(self.doc, bytes(self.bin))

    def gltf_embedded(self) -> bytes:
        doc = copy.deepcopy(self.doc)
        doc["buffers"][0]["uri"] = ("data:application/octet-stream;base64,"
                                    + base64.b64encode(self.padded()).decode("ascii"))
        return json.dumps(doc).encode("utf-8")

    def padded(self) -> bytes:
        return bytes(self.bin) + b"\0" * (-len(self.bin) % 4)


def glb_bytes(doc: dict[str, Any], binary: bytes | None) -> bytes:
    text = json.dumps(doc).encode("utf-8")
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text
    if binary is not None:
        binary = binary + b"\0" * (-len(binary) % 4)
        body += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def _rot_z(deg: float) -> list[float]:
    h = math.radians(deg) / 2
    return [0.0, 0.0, math.sin(h), math.cos(h)]


def _ibm(translations: list[list[float]]) -> np.ndarray:
    """Column-major inverse bind matrices of joints at world ``translations``."""
    out = np.tile(np.eye(4), (len(translations), 1, 1))
    out[:, :3, 3] = -np.asarray(translations, dtype=np.float64)
    return out.transpose(0, 2, 1).reshape(len(translations), 16)


def make_rig() -> Rig:
    """A small valid rig with no issue at all (not even infos).

    Nodes: 0 ``root`` -> 1 ``hip`` -> 2 ``leg``; 3 ``body`` (skinned mesh 0, skin 0);
    4 ``face`` (mesh 1 with 2 morph targets). Animations: 0 ``Wave`` (LINEAR rotation of hip,
    translation of root), 1 ``Hop`` (STEP scale of leg), 2 ``Blink`` (LINEAR weights of face),
    3 ``Swing`` (CUBICSPLINE translation of leg).
    """
    r = Rig({"asset": {"version": "2.0", "generator": "animtool tests"},
             "buffers": [{"byteLength": 0}]}, bytearray())
    r.add("positions", [[0, 0, 0], [1, 0, 0], [0, 2, 0]], FLOAT, "VEC3", min_max=True)
    r.add("joints", [[0, 0, 0, 0], [1, 2, 0, 0], [2, 0, 0, 0]], UNSIGNED_BYTE, "VEC4")
    r.add("weights", [[1, 0, 0, 0], [0.5, 0.5, 0, 0], [1, 0, 0, 0]], FLOAT, "VEC4")
    r.add("indices", [0, 1, 2], UNSIGNED_SHORT, "SCALAR")
    r.add("ibm", _ibm([[0, 0, 0], [0, 1, 0], [0, 2, 0]]), FLOAT, "MAT4")
    r.add("face_positions", [[0, 0, 0], [1, 0, 0], [0, 1, 0]], FLOAT, "VEC3", min_max=True)
    r.add("morph0", [[0, 0, 1], [0, 0, 0], [0, 0, 0]], FLOAT, "VEC3", min_max=True)
    r.add("morph1", [[0, 0, 0], [0, 0, 1], [0, 0, 0]], FLOAT, "VEC3", min_max=True)
    r.add("wave_times", [0.0, 0.5, 1.0], min_max=True)
    r.add("wave_rot", [_rot_z(0), _rot_z(30), _rot_z(60)], FLOAT, "VEC4")
    r.add("wave_move", [[0, 0, 0], [0, 0.25, 0], [0, 0, 0.1]], FLOAT, "VEC3")
    r.add("hop_times", [0.0, 0.25], min_max=True)
    r.add("hop_scale", [[1, 1, 1], [1, 2, 1]], FLOAT, "VEC3")
    r.add("blink_times", [0.0, 1.0], min_max=True)
    r.add("blink_weights", [0, 0, 1, 0.5], FLOAT, "SCALAR")
    r.add("swing_times", [0.0, 1.0], min_max=True)
    r.add("swing_move", [[0, 0, 0], [0, 1, 0], [0.1, 0, 0],
                         [0, 0, 0], [0, 1.2, 0.1], [0, 0, 0]], FLOAT, "VEC3")
    a = r.acc
    r.doc.update({
        "scene": 0,
        "scenes": [{"nodes": [0, 3, 4]}],
        "nodes": [
            {"name": "root", "children": [1]},
            {"name": "hip", "translation": [0, 1, 0], "children": [2]},
            {"name": "leg", "translation": [0, 1, 0]},
            {"name": "body", "mesh": 0, "skin": 0},
            {"name": "face", "mesh": 1},
        ],
        "meshes": [
            {"name": "body", "primitives": [{"attributes": {
                "POSITION": a["positions"], "JOINTS_0": a["joints"],
                "WEIGHTS_0": a["weights"]}, "indices": a["indices"]}]},
            {"name": "face", "primitives": [{"attributes": {"POSITION": a["face_positions"]},
                                             "targets": [{"POSITION": a["morph0"]},
                                                         {"POSITION": a["morph1"]}]}],
             "weights": [0.0, 0.0]},
        ],
        "skins": [{"name": "rig", "joints": [0, 1, 2], "inverseBindMatrices": a["ibm"],
                   "skeleton": 0}],
        "animations": [
            {"name": "Wave",
             "samplers": [{"input": a["wave_times"], "output": a["wave_rot"]},
                          {"input": a["wave_times"], "output": a["wave_move"]}],
             "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}},
                          {"sampler": 1, "target": {"node": 0, "path": "translation"}}]},
            {"name": "Hop",
             "samplers": [{"input": a["hop_times"], "output": a["hop_scale"],
                           "interpolation": "STEP"}],
             "channels": [{"sampler": 0, "target": {"node": 2, "path": "scale"}}]},
            {"name": "Blink",
             "samplers": [{"input": a["blink_times"], "output": a["blink_weights"]}],
             "channels": [{"sampler": 0, "target": {"node": 4, "path": "weights"}}]},
            {"name": "Swing",
             "samplers": [{"input": a["swing_times"], "output": a["swing_move"],
                           "interpolation": "CUBICSPLINE"}],
             "channels": [{"sampler": 0, "target": {"node": 2, "path": "translation"}}]},
        ],
    })
    return r


# ---------------------------------------------------------------------------- the corpus
@dataclass(frozen=True)
class Case:
    """One generated file: ``build(rig)`` edits the rig and returns the file bytes (or None for
    the rig as GLB). ``code`` must be reported; ``broken`` cases must fail ``validate``."""

    name: str
    group: str
    code: str | None
    build: Callable[[Rig, Path], bytes | None]
    broken: bool = True
    suffix: str = ".glb"
    khronos_differs: str = ""  # why the Khronos verdict (has errors) differs, when it does
    loader_crash: str = ""  # a former io bug (the loader raised a non-AnimtoolError), now fixed


def _edit(fn: Callable[[Rig], Any]) -> Callable[[Rig, Path], bytes | None]:
    def build(rig: Rig, _folder: Path) -> bytes | None:
        fn(rig)
        return None
    return build


def _raw(data: Callable[[Rig], bytes]) -> Callable[[Rig, Path], bytes | None]:
    return lambda rig, _folder: data(rig)


def _anim(rig: Rig, i: int) -> dict[str, Any]:
    return rig.doc["animations"][i]


def _set(path: str, value: Any) -> Callable[[Rig], None]:
    """Set a property by JSON pointer (``/nodes/1/translation``)."""
    def fn(rig: Rig) -> None:
        obj: Any = rig.doc
        parts = path.strip("/").split("/")
        for p in parts[:-1]:
            obj = obj[int(p)] if isinstance(obj, list) else obj[p]
        last = parts[-1]
        if isinstance(obj, list):
            obj[int(last)] = value
        else:
            obj[last] = value
    return fn


def _delete(path: str) -> Callable[[Rig], None]:
    def fn(rig: Rig) -> None:
        obj: Any = rig.doc
        parts = path.strip("/").split("/")
        for p in parts[:-1]:
            obj = obj[int(p)] if isinstance(obj, list) else obj[p]
        del obj[parts[-1]]
    return fn


def _external(uri: str, setup: Callable[[Path], None] | None = None
              ) -> Callable[[Rig, Path], bytes | None]:
    """A .gltf whose buffer has ``uri``; ``setup(folder)`` prepares files around it."""
    def build(rig: Rig, folder: Path) -> bytes:
        if setup is not None:
            setup(folder)
        doc = copy.deepcopy(rig.doc)
        doc["buffers"][0]["uri"] = uri
        return json.dumps(doc).encode("utf-8")
    return build


def _outside_bin(folder: Path) -> None:
    (folder.parent / "secret.bin").write_bytes(b"\0" * 4096)


def _symlink_out(folder: Path) -> None:
    _outside_bin(folder)
    (folder / "link.bin").symlink_to(folder.parent / "secret.bin")


def _with_bin(rig_bytes: bytes) -> Callable[[Path], None]:
    def setup(folder: Path) -> None:
        (folder / "rig.bin").write_bytes(rig_bytes)
    return setup


def _external_ok(rig: Rig, folder: Path) -> bytes:
    (folder / "rig.bin").write_bytes(rig.padded())
    doc = copy.deepcopy(rig.doc)
    doc["buffers"][0]["uri"] = "rig.bin"
    return json.dumps(doc).encode("utf-8")


def _short_bin(rig: Rig, folder: Path) -> bytes:
    (folder / "rig.bin").write_bytes(rig.padded()[:100])
    doc = copy.deepcopy(rig.doc)
    doc["buffers"][0]["uri"] = "rig.bin"
    return json.dumps(doc).encode("utf-8")


def _add_channel(anim: int, channel: dict[str, Any]) -> Callable[[Rig], None]:
    return lambda rig: _anim(rig, anim)["channels"].append(channel)


def _rotations(values: list[list[float]]) -> Callable[[Rig], None]:
    return lambda rig: rig.write_values("wave_rot", values)


def _times(name: str, values: list[float], bounds: bool = True) -> Callable[[Rig], None]:
    def fn(rig: Rig) -> None:
        rig.write_values(name, values)
        if bounds:
            finite = [v for v in values if math.isfinite(v)]
            rig.accessor(name)["min"] = [float(np.float32(min(finite)))]
            rig.accessor(name)["max"] = [float(np.float32(max(finite)))]
    return fn


def _ibm_values(fn: Callable[[np.ndarray], None]) -> Callable[[Rig], None]:
    def edit(rig: Rig) -> None:
        m = _ibm([[0, 0, 0], [0, 1, 0], [0, 2, 0]]).reshape(3, 4, 4).transpose(0, 2, 1).copy()
        fn(m)  # row-major (J, 4, 4)
        rig.write_values("ibm", m.transpose(0, 2, 1).reshape(3, 16))
    return edit


def _sparse_bad(rig: Rig) -> None:
    iv = rig.add_view(np.array([7], dtype="<u1").tobytes())
    vv = rig.add_view(np.array([_rot_z(10)], dtype="<f4").tobytes())
    rig.accessor("wave_rot")["sparse"] = {
        "count": 1, "indices": {"bufferView": iv, "componentType": UNSIGNED_BYTE},
        "values": {"bufferView": vv}}


def _sparse_ok(rig: Rig) -> None:
    iv = rig.add_view(np.array([1], dtype="<u1").tobytes())
    vv = rig.add_view(np.array([_rot_z(10)], dtype="<f4").tobytes())
    rig.accessor("wave_rot")["sparse"] = {
        "count": 1, "indices": {"bufferView": iv, "componentType": UNSIGNED_BYTE},
        "values": {"bufferView": vv}}


def _quantized_rotations(ctype: int) -> Callable[[Rig], None]:
    def fn(rig: Rig) -> None:
        div = {SHORT: 32767, BYTE: 127}[ctype]
        q = np.round(np.array([_rot_z(0), _rot_z(30), _rot_z(60)]) * div)
        idx = rig.add("wave_rot_q", q, ctype, "VEC4", normalized=True)
        _anim(rig, 0)["samplers"][0]["output"] = idx
    return fn


def _misaligned(rig: Rig) -> None:
    view = rig.view_of("hop_scale")
    acc = rig.accessor("hop_scale")
    data = bytes(2) + rig.bin[view["byteOffset"]:view["byteOffset"] + view["byteLength"]]
    nv = rig.add_view(data)
    acc["bufferView"] = nv
    acc["byteOffset"] = 2


def _strided_times(rig: Rig) -> None:
    rig.view_of("wave_times")["byteStride"] = 4


def _strided_ibm(rig: Rig) -> None:
    rig.view_of("ibm")["byteStride"] = 64


def _one_key_clip(rig: Rig) -> None:
    t = rig.add("pose_times", [0.5], min_max=True)
    v = rig.add("pose_rot", [_rot_z(20)], FLOAT, "VEC4")
    rig.doc["animations"].append({"name": "Pose", "samplers": [{"input": t, "output": v}],
                                  "channels": [{"sampler": 0,
                                                "target": {"node": 1, "path": "rotation"}}]})


def _explode(rig: Rig) -> None:
    rig.write_values("swing_move", [[0, 0, 0], [0, 1, 0], [0, 0, 0],
                                    [0, 0, 0], [0, 80, 0], [0, 0, 0]])


def _two_joints(rig: Rig) -> None:
    rig.doc["skins"][0]["joints"] = [0, 1]
    rig.write_values("joints", [[0, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]])
    rig.write_values("weights", [[1, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]])


def _no_common_root(rig: Rig) -> None:
    rig.doc["nodes"][1]["children"] = []
    rig.doc["scenes"][0]["nodes"].append(2)


def _loop(rig: Rig) -> None:
    rig.doc["nodes"][2]["children"] = [0]


def _meshopt(corrupt: bool, name: str = "EXT_meshopt_compression",
             version: int = 0) -> Callable[[Rig], None]:
    """Move the Hop scale data into a meshopt view of extension ``name`` (fallback buffer 1),
    its stream in bitstream ``version``."""
    def fn(rig: Rig) -> None:
        meshopt = pytest.importorskip("meshopt")
        view = rig.view_of("hop_scale")
        start = view["byteOffset"]
        rows = np.frombuffer(bytes(rig.bin[start:start + 24]), dtype=np.uint8).reshape(2, 12)
        packed = bytes(meshopt.encode_gltf_buffer(np.ascontiguousarray(rows), "ATTRIBUTES",
                                                  version))
        if corrupt:
            packed = packed[:1] + b"\xff" * (len(packed) - 1)
        rig.bin += b"\0" * (-len(rig.bin) % 4)
        offset = len(rig.bin)
        rig.bin += packed
        rig.doc["buffers"][0]["byteLength"] = len(rig.bin) + (-len(rig.bin) % 4)
        rig.doc["buffers"].append({"byteLength": 24, "extensions": {name: {"fallback": True}}})
        view.update(buffer=1, byteOffset=0, byteLength=24)
        view["extensions"] = {name: {
            "buffer": 0, "byteOffset": offset, "byteLength": len(packed), "byteStride": 12,
            "count": 2, "mode": "ATTRIBUTES"}}
        rig.doc["extensionsUsed"] = [name]
        rig.doc["extensionsRequired"] = [name]
    return fn


def _matrix_hip(rig: Rig) -> None:
    node = rig.doc["nodes"][1]
    del node["translation"]
    node["matrix"] = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 1, 0, 1]


def _pointer_channel(rig: Rig) -> None:
    rig.doc["extensionsUsed"] = ["KHR_animation_pointer"]
    _anim(rig, 1)["channels"].append({"sampler": 0, "target": {
        "path": "pointer", "extensions": {"KHR_animation_pointer": {
            "pointer": "/nodes/2/scale"}}}})


def _unused_huge_accessor(rig: Rig) -> None:
    """An accessor of count 2^31 without bufferView (all zeros) that nothing uses: valid."""
    rig.doc["accessors"].append({"componentType": FLOAT, "type": "SCALAR", "count": 1 << 31})


def _float_indices(rig: Rig) -> None:
    """Indices and counts written 1.0: JSON Schema integers (draft 2020-12), like 1."""
    rig.doc["nodes"][0]["children"] = [float(c) for c in rig.doc["nodes"][0]["children"]]
    rig.doc["scenes"][0]["nodes"] = [float(n) for n in rig.doc["scenes"][0]["nodes"]]
    rig.doc["scene"] = 0.0
    channel = _anim(rig, 0)["channels"][0]
    channel["sampler"] = float(channel["sampler"])
    channel["target"]["node"] = float(channel["target"]["node"])
    sampler = _anim(rig, 0)["samplers"][0]
    sampler["input"] = float(sampler["input"])
    rig.doc["skins"][0]["joints"] = [float(j) for j in rig.doc["skins"][0]["joints"]]
    acc = rig.accessor("wave_times")
    acc["count"] = float(acc["count"])
    acc["componentType"] = float(acc["componentType"])
    rig.view_of("wave_times")["byteLength"] = float(rig.view_of("wave_times")["byteLength"])
    attrs = rig.doc["meshes"][0]["primitives"][0]["attributes"]
    attrs["POSITION"] = float(attrs["POSITION"])


def _json_deep(_rig: Rig) -> bytes:
    return (b'{"asset":{"version":"2.0"},"extras":' + b"[" * 100_000 + b"]" * 100_000 + b"}")


def _image(uri: str) -> Callable[[Rig], None]:
    def fn(rig: Rig) -> None:
        rig.doc["images"] = [{"uri": uri}]
    return fn


A = "/animations"
CASES: list[Case] = [
    # -- valid files: exit 0 (warnings and infos allowed)
    Case("clean_glb", "valid", None, _edit(lambda r: None), broken=False),
    Case("clean_gltf_embedded", "valid", None, _raw(lambda r: r.gltf_embedded()), broken=False,
         suffix=".gltf"),
    Case("clean_gltf_external_bin", "valid", None, _external_ok, broken=False, suffix=".gltf"),
    Case("quantized_short_rotations", "valid", None, _edit(_quantized_rotations(SHORT)),
         broken=False),
    Case("quantized_byte_rotations", "valid", None, _edit(_quantized_rotations(BYTE)),
         broken=False),
    Case("sparse_output", "valid", None, _edit(_sparse_ok), broken=False),
    Case("animation_pointer_channel", "valid", None, _edit(_pointer_channel), broken=False),
    Case("step_rotation_sign_change", "valid", None, _edit(lambda r: (
        _anim(r, 0)["samplers"][0].__setitem__("interpolation", "STEP"),
        r.write_values("wave_rot", [_rot_z(0), _rot_z(30), [-v for v in _rot_z(60)]]))),
        broken=False),
    Case("hemisphere_flip", "animation", "ANIMATION_ROTATION_HEMISPHERE_FLIP",
         _edit(_rotations([_rot_z(0), _rot_z(30), [-v for v in _rot_z(60)]])), broken=False),
    Case("zero_length_clip", "animation", "ANIMATION_ZERO_LENGTH", _edit(_one_key_clip),
         broken=False),
    Case("constant_track", "animation", "ANIMATION_TRACK_CONSTANT",
         _edit(lambda r: r.write_values("hop_scale", [[1, 2, 1], [1, 2, 1]])), broken=False),
    Case("unnamed_clip", "animation", "ANIMATION_UNNAMED", _edit(_delete(f"{A}/1/name")),
         broken=False),
    Case("pose_explodes", "animation", "ANIMATION_POSE_EXPLODES", _edit(_explode),
         broken=False),
    Case("channel_on_skinned_mesh_node", "animation", "ANIMATION_CHANNEL_TARGET_NODE_SKIN",
         _edit(_set(f"{A}/0/channels/1/target/node", 3)), broken=False),
    Case("channel_without_node", "animation", "ANIMATION_CHANNEL_NO_NODE",
         _edit(_delete(f"{A}/1/channels/0/target/node")), broken=False),
    Case("ibm_extra_matrices", "skins", "SKIN_IBM_EXTRA_MATRICES",
         _edit(_two_joints), broken=False),
    Case("image_missing", "buffers", "IMAGE_FILE_MISSING", _edit(_image("missing.png")),
         broken=False, suffix=".gltf",
         khronos_differs="Khronos reports a missing image as IO_ERROR (error); animtool only "
                         "warns, since the animation is unaffected"),
    Case("bind_pose_explodes", "skins", "SKIN_BIND_POSE_EXPLODES",
         _edit(_ibm_values(lambda m: m.__setitem__(slice(None), m @ np.diag([100, 100, 100, 1])))),
         broken=False),
    Case("meshopt_view", "valid", None, _edit(_meshopt(corrupt=False)), broken=False),
    Case("meshopt_khr_version_1", "valid", None,
         _edit(_meshopt(False, "KHR_meshopt_compression", 1)), broken=False),
    # -- issue 21 item 4: verdicts that follow the spec and the Khronos validator
    Case("accessor_unused_count_2_31", "valid", "UNUSED_OBJECT", _edit(_unused_huge_accessor),
         broken=False),
    Case("path_position", "animation", "ANIMATION_PATH_INVALID",
         _edit(_set(f"{A}/1/channels/0/target/path", "position")), broken=False),
    Case("indices_written_as_floats", "valid", None, _edit(_float_indices), broken=False),
    Case("data_uri_text_plain", "buffers", "BUFFER_DATA_URI_MIME_TYPE_INVALID",
         _raw(lambda r: r.gltf_embedded().replace(b"data:application/octet-stream;",
                                                  b"data:text/plain;")), suffix=".gltf"),
    # -- container
    Case("glb_truncated", "container", "GLB_INVALID", _raw(lambda r: r.glb()[:-40])),
    Case("glb_version_1", "container", "GLB_INVALID",
         _raw(lambda r: r.glb()[:4] + struct.pack("<I", 1) + r.glb()[8:])),
    Case("glb_header_only", "container", "GLB_INVALID", _raw(lambda r: r.glb()[:12])),
    Case("not_json", "container", "JSON_INVALID", _raw(lambda r: b"this is not glTF"),
         suffix=".gltf"),
    Case("json_top_array", "container", "JSON_INVALID", _raw(lambda r: b"[1, 2]"),
         suffix=".gltf"),
    Case("json_nan_literal", "container", "JSON_INVALID",
         _raw(lambda r: b'{"asset": {"version": "2.0"}, "extras": NaN}'), suffix=".gltf"),
    Case("json_too_deep", "container", "JSON_TOO_COMPLEX", _raw(_json_deep), suffix=".gltf",
         loader_crash="RecursionError from json.loads in io/container.py parse_json"),
    Case("json_huge_integer", "container", "JSON_INVALID",
         _raw(lambda r: b'{"asset": {"version": "2.0"}, "scene": ' + b"9" * 5000 + b"}"),
         suffix=".gltf",
         loader_crash="ValueError (int of over 4300 digits) from json.loads in parse_json"),
    Case("asset_version_1", "structure", "ASSET_VERSION", _edit(_set("/asset/version", "1.0"))),
    # -- structure and references
    Case("nodes_not_array", "structure", "TYPE_MISMATCH", _edit(_set("/nodes", {"a": 1}))),
    Case("accessor_bad_component_type", "structure", "ACCESSOR_INVALID",
         _edit(lambda r: r.accessor("wave_times").__setitem__("componentType", 5124))),
    Case("accessor_huge_count", "buffers", "ACCESSOR_TOO_LONG",
         _edit(lambda r: r.accessor("wave_rot").__setitem__("count", 1 << 27))),
    Case("accessor_bufferview_oob", "references", "UNRESOLVED_REFERENCE",
         _edit(lambda r: r.accessor("wave_move").__setitem__("bufferView", 999))),
    Case("accessor_misaligned", "buffers", "ACCESSOR_TOTAL_OFFSET_ALIGNMENT", _edit(_misaligned)),
    Case("sparse_index_out_of_range", "buffers", "ACCESSOR_SPARSE_INVALID", _edit(_sparse_bad)),
    Case("meshopt_corrupt", "buffers", "MESHOPT_DECODE_FAILED", _edit(_meshopt(corrupt=True)),
         khronos_differs="Khronos does not decode EXT_meshopt_compression streams"),
    Case("meshopt_ext_version_1", "buffers", "MESHOPT_BITSTREAM_VERSION",
         _edit(_meshopt(False, "EXT_meshopt_compression", 1)),
         khronos_differs="Khronos does not read EXT_meshopt_compression streams"),
    Case("bufferview_too_long", "buffers", "BUFFER_VIEW_TOO_LONG",
         _edit(lambda r: r.view_of("swing_move").__setitem__("byteLength", 1 << 20))),
    Case("bufferview_bad_stride", "buffers", "BUFFER_VIEW_INVALID_BYTE_STRIDE",
         _edit(lambda r: r.view_of("positions").__setitem__("byteStride", 3))),
    Case("node_child_oob", "references", "UNRESOLVED_REFERENCE",
         _edit(_set("/nodes/1/children", [2, 42]))),
    Case("node_two_parents", "structure", "NODE_PARENT_OVERRIDE",
         _edit(_set("/nodes/4/children", [2]))),
    Case("node_loop", "structure", "NODE_LOOP", _edit(_loop)),
    Case("node_translation_short", "structure", "NODE_TRANSFORM_INVALID",
         _edit(_set("/nodes/1/translation", [0, 1]))),
    Case("node_matrix_and_trs", "structure", "NODE_MATRIX_TRS",
         _edit(lambda r: r.doc["nodes"][4].update(
             matrix=[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1], translation=[1, 0, 0]))),
    Case("node_matrix_shear", "structure", "NODE_MATRIX_NON_TRS",
         _edit(_set("/nodes/4/matrix", [1, 0, 0, 0, 0.5, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]))),
    Case("node_rotation_non_unit", "structure", "ROTATION_NON_UNIT",
         _edit(_set("/nodes/2/rotation", [0, 0, 0, 2]))),
    Case("node_weights_count", "structure", "NODE_WEIGHTS_INVALID",
         _edit(_set("/nodes/4/weights", [0, 0, 0]))),
    Case("skin_on_unskinned_mesh", "skins", "NODE_SKIN_WITH_NON_SKINNED_MESH",
         _edit(_set("/nodes/4/skin", 0))),
    Case("scene_node_oob", "references", "UNRESOLVED_REFERENCE",
         _edit(_set("/scenes/0/nodes", [0, 3, 4, 9]))),
    Case("mesh_targets_not_array", "structure", "TYPE_MISMATCH",
         _edit(_set("/meshes/1/primitives/0/targets", 5)),
         loader_crash="TypeError in io/gltf.py _morph_info: len() of a non-list 'targets'"),
    Case("extensions_required_objects", "structure", "TYPE_MISMATCH",
         _edit(_set("/extensionsRequired", [{"a": 1}])),
         loader_crash="TypeError in io/gltf.py _build_asset: set() of unhashable items"),
    Case("accessor_type_list", "structure", "ACCESSOR_INVALID",
         _edit(lambda r: r.accessor("wave_times").__setitem__("type", ["SCALAR"])),
         loader_crash="TypeError in io/accessors.py header: 'type_ not in TYPE_SHAPES' with a "
                      "list"),
    Case("mesh_weights_strings", "structure", "TYPE_MISMATCH",
         _edit(_set("/meshes/1/weights", ["a", "b"])),
         loader_crash="ValueError in io/gltf.py _morph_info: float() of non-number weights"),
    # -- buffers and security
    Case("buffer_without_uri_in_gltf", "buffers", "BUFFER_MISSING_DATA",
         _raw(lambda r: json.dumps(r.doc).encode()), suffix=".gltf",
         khronos_differs="Khronos accepts a .gltf buffer with no uri (its bytes are simply "
                         "undefined); every accessor in it is unreadable, so animtool errors"),
    Case("joint_index_out_of_range", "skins", "ACCESSOR_JOINTS_INDEX_OOB",
         _edit(lambda r: r.write_values("joints", [[0, 0, 0, 0], [1, 2, 0, 0], [5, 0, 0, 0]]))),
    Case("buffer_file_missing", "buffers", "BUFFER_FILE_MISSING", _external("nothere.bin"),
         suffix=".gltf"),
    Case("buffer_file_short", "buffers", "BUFFER_BYTE_LENGTH_MISMATCH", _short_bin,
         suffix=".gltf"),
    Case("data_uri_not_base64", "buffers", "URI_INVALID",
         _external("data:application/octet-stream;base64,@@@@"), suffix=".gltf"),
    Case("uri_nul_byte", "security", "URI_INVALID", _external("rig.bin%00.png"),
         suffix=".gltf"),
    Case("uri_dotdot", "security", "URI_OUTSIDE_FOLDER", _external("../secret.bin",
                                                                    _outside_bin),
         suffix=".gltf"),
    Case("uri_encoded_dotdot", "security", "URI_OUTSIDE_FOLDER",
         _external("%2e%2e/secret.bin", _outside_bin), suffix=".gltf"),
    Case("uri_absolute", "security", "URI_OUTSIDE_FOLDER", _external("/etc/passwd"),
         suffix=".gltf"),
    Case("uri_file_scheme", "security", "URI_OUTSIDE_FOLDER", _external("file:///etc/passwd"),
         suffix=".gltf"),
    Case("uri_http", "security", "URI_REMOTE", _external("http://127.0.0.1:9/rig.bin"),
         suffix=".gltf"),
    Case("uri_network_path", "security", "URI_REMOTE", _external("//127.0.0.1/share/rig.bin"),
         suffix=".gltf"),
    Case("uri_symlink_out", "security", "URI_OUTSIDE_FOLDER", _external("link.bin",
                                                                         _symlink_out),
         suffix=".gltf"),
    Case("image_uri_remote", "security", "URI_REMOTE",
         _edit(_image("https://127.0.0.1:9/skin.png")), suffix=".gltf"),
    # -- animation structure
    Case("interpolation_unknown", "animation", "ANIMATION_INTERPOLATION_INVALID",
         _edit(_set(f"{A}/1/samplers/0/interpolation", "SMOOTH")),
         khronos_differs="Khronos only warns (VALUE_NOT_IN_LIST: enums may grow); no player "
                         "can sample an unknown interpolation, and the loader refuses it"),
    Case("path_unknown", "animation", "ANIMATION_PATH_INVALID",
         _edit(_set(f"{A}/1/channels/0/target/path", "color")), broken=False),
    Case("channel_sampler_oob", "references", "UNRESOLVED_REFERENCE",
         _edit(_set(f"{A}/1/channels/0/sampler", 3))),
    Case("channel_node_oob", "references", "UNRESOLVED_REFERENCE",
         _edit(_set(f"{A}/1/channels/0/target/node", 99))),
    Case("input_not_scalar", "animation", "ANIMATION_SAMPLER_INPUT_ACCESSOR_INVALID_FORMAT",
         _edit(lambda r: _anim(r, 1)["samplers"][0].__setitem__("input", r.acc["hop_scale"]))),
    Case("input_without_bounds", "animation", "ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS",
         _edit(lambda r: r.accessor("hop_times").pop("max"))),
    Case("input_bounds_wrong", "animation", "ANIMATION_SAMPLER_INPUT_BOUNDS_MISMATCH",
         _edit(lambda r: r.accessor("hop_times").__setitem__("max", [2.0]))),
    Case("translation_output_vec4", "animation",
         "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT",
         _edit(lambda r: _anim(r, 0)["samplers"][1].__setitem__("output", r.acc["wave_rot"]))),
    Case("linear_output_count", "animation", "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT",
         _edit(lambda r: _anim(r, 0)["samplers"][0].__setitem__("input", r.acc["hop_times"]))),
    Case("cubicspline_count", "animation", "ANIMATION_CUBICSPLINE_KEYS",
         _edit(lambda r: r.accessor("swing_move").__setitem__("count", 5))),
    Case("cubicspline_one_key", "animation", "ANIMATION_CUBICSPLINE_KEYS",
         _edit(lambda r: (r.accessor("swing_times").update(count=1, max=[0.0]),
                          r.accessor("swing_move").__setitem__("count", 3)))),
    Case("sampler_strided", "animation", "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE",
         _edit(_strided_times)),
    Case("duplicate_targets", "animation", "ANIMATION_DUPLICATE_TARGETS",
         _edit(_add_channel(0, {"sampler": 0, "target": {"node": 1, "path": "rotation"}}))),
    Case("channel_on_matrix_node", "animation", "ANIMATION_CHANNEL_TARGET_NODE_MATRIX",
         _edit(_matrix_hip)),
    Case("weights_without_morphs", "animation", "ANIMATION_CHANNEL_TARGET_NODE_WEIGHTS_NO_MORPHS",
         _edit(_set(f"{A}/2/channels/0/target/node", 1))),
    Case("weights_count", "animation", "ANIMATION_WEIGHTS_COUNT",
         _edit(lambda r: (r.doc["meshes"][1]["primitives"][0]["targets"].extend(
             [{"POSITION": r.acc["morph0"]}, {"POSITION": r.acc["morph1"]}]),
             r.doc["meshes"][1].pop("weights")))),
    Case("animation_empty", "animation", "ANIMATION_EMPTY", _edit(_set(f"{A}/1/channels", []))),
    # -- animation data
    Case("rotation_nan", "animation", "VALUE_NON_FINITE",
         _edit(_rotations([_rot_z(0), [0, 0, math.nan, 1], _rot_z(60)]))),
    Case("time_infinite", "animation", "VALUE_NON_FINITE",
         _edit(_times("hop_times", [0.0, math.inf]))),
    Case("time_negative", "animation", "ANIMATION_INPUT_NEGATIVE",
         _edit(_times("wave_times", [-0.5, 0.5, 1.0]))),
    Case("time_repeated", "animation", "ANIMATION_INPUT_NON_INCREASING",
         _edit(_times("wave_times", [0.0, 0.5, 0.5]))),
    Case("time_decreasing", "animation", "ANIMATION_INPUT_NON_INCREASING",
         _edit(_times("wave_times", [0.0, 1.0, 0.5]))),
    Case("rotation_zero", "animation", "ANIMATION_ROTATION_ZERO",
         _edit(_rotations([_rot_z(0), [0, 0, 0, 0], _rot_z(60)]))),
    Case("rotation_non_unit", "animation", "ANIMATION_ROTATION_NON_UNIT",
         _edit(_rotations([_rot_z(0), [0, 0, 0.3, 1.1], _rot_z(60)]))),
    # -- skins
    Case("skin_joints_empty", "skins", "SKIN_JOINTS_INVALID", _edit(_set("/skins/0/joints", []))),
    Case("skin_joints_duplicate", "skins", "DUPLICATE_ELEMENTS",
         _edit(_set("/skins/0/joints", [0, 1, 1]))),
    Case("skin_joint_oob", "references", "UNRESOLVED_REFERENCE",
         _edit(_set("/skins/0/joints", [0, 1, 77]))),
    Case("ibm_not_mat4", "skins", "SKIN_IBM_INVALID_FORMAT",
         _edit(lambda r: r.doc["skins"][0].__setitem__("inverseBindMatrices",
                                                        r.acc["wave_rot"]))),
    Case("ibm_too_few", "skins", "INVALID_IBM_ACCESSOR_COUNT",
         _edit(lambda r: r.accessor("ibm").__setitem__("count", 2))),
    Case("ibm_strided", "skins", "SKIN_IBM_ACCESSOR_WITH_BYTESTRIDE", _edit(_strided_ibm)),
    Case("ibm_nan", "skins", "VALUE_NON_FINITE",
         _edit(_ibm_values(lambda m: m.__setitem__((1, 0, 0), math.nan)))),
    Case("ibm_last_row", "skins", "SKIN_IBM_NOT_AFFINE",
         _edit(_ibm_values(lambda m: m.__setitem__((2, 3, 1), 0.5)))),
    Case("ibm_singular", "skins", "SKIN_IBM_NON_INVERTIBLE",
         _edit(_ibm_values(lambda m: m.__setitem__((1, slice(0, 3), slice(0, 3)), 0.0))),
         khronos_differs="Khronos does not check that inverse bind matrices are invertible"),
    Case("skin_no_common_root", "skins", "SKIN_NO_COMMON_ROOT", _edit(_no_common_root)),
    Case("skin_skeleton_not_root", "skins", "SKIN_SKELETON_INVALID",
         _edit(_set("/skins/0/skeleton", 2))),
]
CASE_BY_NAME = {c.name: c for c in CASES}
VALID_CASES = [c for c in CASES if not c.broken]
BROKEN_CASES = [c for c in CASES if c.broken]


def build_case(case: Case, folder: Path) -> Path:
    """Write ``case`` into ``folder`` (created) and return the file's path."""
    folder.mkdir(parents=True, exist_ok=True)
    rig = make_rig()
    data = case.build(rig, folder)
    if data is None:
        data = rig.gltf_embedded() if case.suffix == ".gltf" else rig.glb()
    path = folder / f"{case.name}{case.suffix}"
    path.write_bytes(data)
    return path


def codes(issues: list[Issue], max_severity: int = 3) -> set[str]:
    return {i.code for i in issues if i.severity <= max_severity}


def errors(issues: list[Issue]) -> list[Issue]:
    return [i for i in issues if i.severity == ERROR]


def show(issues: list[Issue]) -> str:
    return "\n".join(f"{i.severity_name} {i.code} {i.pointer}: {i.message}" for i in issues)

