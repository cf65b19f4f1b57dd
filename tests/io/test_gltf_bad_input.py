"""Unreadable or invalid input gives animtool.InputError (message and JSON pointer); a failed
save gives OutputError and leaves nothing behind."""

from __future__ import annotations

import copy
import json
import os
import shutil
import socket
import struct
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import khronos
import numpy as np
import pytest

import animtool
from animtool import InputError, OutputError

REPO = Path(__file__).resolve().parents[2]
FLOAT, UNSIGNED_INT, SHORT = 5126, 5125, 5122


def write(tools: Any, path: Path, doc: dict[str, Any], binary: bytes,
          bin_name: str | None = None) -> Path:
    return tools.write_gltf(path, doc, binary, bin_name=bin_name)


def expect(path_or_bytes: Path | bytes, match: str, pointer: str | None = None) -> InputError:
    with pytest.raises(InputError, match=match) as info:
        if isinstance(path_or_bytes, bytes):
            animtool.load_bytes(path_or_bytes)
        else:
            animtool.load(path_or_bytes)
    if pointer is not None:
        assert info.value.pointer == pointer, str(info.value)
    return info.value


def with_accessor(doc: dict[str, Any], builder: Any, values: Any, component_type: int,
                  type_: str, **kw: Any) -> tuple[dict[str, Any], bytes, int]:
    """``doc`` with one more accessor (the builder's buffer, accessors and views)."""
    index = builder.add_accessor(values, component_type, type_, **kw)
    doc = copy.deepcopy(doc)
    doc["accessors"] = copy.deepcopy(builder.accessors)
    doc["bufferViews"] = copy.deepcopy(builder.buffer_views)
    doc["buffers"][0]["byteLength"] = len(builder.buffer())
    return doc, builder.buffer(), index


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# ---------------------------------------------------------------------------- the base is fine
def test_base_rig_loads(tools, rig, tmp_path):
    doc, binary, _ = rig
    asset = animtool.load(write(tools, tmp_path / "rig.gltf", doc, binary))
    assert [c.name for c in asset.clips] == ["Wave", "Hop"]
    assert asset.node_names == ("root", "hip", "leg", "body")


@khronos.requires_validator
def test_base_rig_is_valid_gltf(tools, rig, tmp_path):
    doc, binary, _ = rig
    report = khronos.validate(write(tools, tmp_path / "rig.gltf", doc, binary))
    assert not khronos.issue_codes(report), khronos.format_issues(report)


# ---------------------------------------------------------------------------- files
def test_missing_bin(rig, tmp_path):
    doc, _, _ = rig
    doc["buffers"][0]["uri"] = "rig.bin"
    path = tmp_path / "rig.gltf"
    path.write_text(json.dumps(doc))
    err = expect(path, r"Missing buffer file 'rig\.bin'", "/buffers/0/uri")
    assert str(path) in err.message  # says which file


@pytest.mark.parametrize(
    ("name", "data", "match"),
    [
        ("random.glb", np.random.default_rng(0).bytes(512), "not a glTF file"),
        ("random.gltf", np.random.default_rng(1).bytes(64), "not a glTF file"),
        ("array.gltf", b"[1, 2, 3]", "expected a JSON object"),
        ("png.glb", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR" + bytes(17), "not a glTF file"),
        ("empty.gltf", b"", "not a glTF file"),
        ("text.gltf", b"hello, world", "not a glTF file"),
        ("object.gltf", b"{}", "asset.version"),
        ("v1.gltf", b'{"asset": {"version": "1.0"}}', r"asset.version '2.x', got '1.0'"),
    ],
)
def test_not_gltf(tmp_path, name, data, match):
    assert data[:4] != b"glTF"
    path = tmp_path / name
    path.write_bytes(data)
    err = expect(path, match)
    assert str(path) in str(err)


def test_no_such_file_and_directory(tmp_path):
    expect(tmp_path / "nope.glb", "no such file")
    (tmp_path / "dir.glb").mkdir()
    expect(tmp_path / "dir.glb", "is a directory")


def test_load_bytes_without_folder_refuses_external_uri(tools, rig):
    doc, _, _ = rig
    doc["buffers"][0]["uri"] = "rig.bin"
    expect(json.dumps(doc).encode(), "Cannot resolve external URI", "/buffers/0/uri")


# ---------------------------------------------------------------------------- GLB container
@pytest.mark.parametrize("cut", ["half", 10, 19, 20, 100])
def test_truncated_glb(fox_path, tmp_path, cut):
    data = fox_path.read_bytes()
    n = len(data) // 2 if cut == "half" else cut
    path = tmp_path / "cut.glb"
    path.write_bytes(data[:n])
    expect(path, "truncated GLB")


def test_truncated_glb_with_consistent_header(fox_path, tmp_path):
    """The header length is patched to the cut size, so only the chunk length betrays it."""
    data = bytearray(fox_path.read_bytes()[: len(fox_path.read_bytes()) // 2])
    struct.pack_into("<I", data, 8, len(data))
    path = tmp_path / "cut.glb"
    path.write_bytes(bytes(data))
    expect(path, r"truncated GLB: chunk 1")


@pytest.mark.parametrize("version", [0, 1, 3])
def test_glb_wrong_version(fox_path, tmp_path, version):
    data = bytearray(fox_path.read_bytes())
    struct.pack_into("<I", data, 4, version)
    path = tmp_path / "v.glb"
    path.write_bytes(bytes(data))
    expect(path, f"expected GLB version 2, got {version}")


def test_glb_first_chunk_not_json(tools, rig):
    doc, binary, _ = rig
    data = bytearray(tools.glb_bytes(doc, binary))
    struct.pack_into("<I", data, 16, 0x004E4942)
    expect(bytes(data), "first GLB chunk to be JSON")


def test_glb_json_chunk_garbage(tools, rig):
    doc, binary, _ = rig
    data = bytearray(tools.glb_bytes(doc, binary))
    data[20:24] = b"\xff\xfe\x00{"
    expect(bytes(data), "not a glTF file")


def test_glb_without_bin_chunk(tools, rig):
    doc, _, _ = rig
    expect(tools.glb_bytes(doc, None), "BIN chunk", "/buffers/0")


# ---------------------------------------------------------------------------- buffers
def test_buffer_byte_length_larger_than_data_uri(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["buffers"][0]["byteLength"] = len(binary) + 100
    err = expect(write(tools, tmp_path / "rig.gltf", doc, binary), "byteLength", "/buffers/0")
    assert str(len(binary) + 100) in err.message and str(len(binary)) in err.message


def test_buffer_byte_length_larger_than_bin_file(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["buffers"][0]["byteLength"] = len(binary) + 4
    expect(write(tools, tmp_path / "rig.gltf", doc, binary, bin_name="rig.bin"), "byteLength",
           "/buffers/0")


def test_buffer_byte_length_larger_than_glb_chunk(tools, rig):
    doc, binary, _ = rig
    doc["buffers"][0]["byteLength"] = len(binary) + 64
    expect(tools.glb_bytes(doc, binary), "byteLength", "/buffers/0")


@pytest.mark.parametrize("uri", ["../x.bin", "sub/../../x.bin", "%2E%2E/x.bin", "..%2Fx.bin"])
def test_uri_escaping_the_folder(tools, rig, tmp_path, uri):
    doc, binary, _ = rig
    (tmp_path / "x.bin").write_bytes(binary)  # it exists: refused for where it is
    (tmp_path / "asset" / "sub").mkdir(parents=True)
    doc["buffers"][0]["uri"] = uri
    path = tmp_path / "asset" / "rig.gltf"
    path.write_text(json.dumps(doc))
    expect(path, "outside the asset's folder", "/buffers/0/uri")


def test_absolute_path_uri(tools, rig, tmp_path):
    doc, binary, _ = rig
    target = tmp_path / "x.bin"
    target.write_bytes(binary)
    for uri in (str(target), target.as_uri()):
        doc["buffers"][0]["uri"] = uri
        path = tmp_path / "rig.gltf"
        path.write_text(json.dumps(doc))
        expect(path, "only relative paths", "/buffers/0/uri")


@pytest.mark.parametrize("uri", ["http://example.com/x.bin", "https://127.0.0.1:9/x.bin",
                                 "HTTP://localhost/x.bin", "ftp://example.com/x.bin"])
def test_network_uri_is_refused_and_never_fetched(tools, rig, tmp_path, monkeypatch, uri):
    attempts: list[Any] = []

    def no_network(*args: Any, **kwargs: Any) -> Any:
        attempts.append(args)
        raise OSError("network disabled in this test")

    monkeypatch.setattr(socket.socket, "connect", no_network)
    monkeypatch.setattr(socket.socket, "connect_ex", no_network)
    monkeypatch.setattr(socket, "getaddrinfo", no_network)
    doc, _, _ = rig
    doc["buffers"][0]["uri"] = uri
    path = tmp_path / "rig.gltf"
    path.write_text(json.dumps(doc))
    expect(path, "only relative paths", "/buffers/0/uri")
    assert attempts == []


def test_uri_with_nul_byte(tools, rig, tmp_path):
    """A percent-encoded NUL must be an InputError, not a ValueError from the OS layer."""
    doc, binary, _ = rig
    (tmp_path / "x.bin").write_bytes(binary)
    doc["buffers"][0]["uri"] = "x%00.bin"
    path = tmp_path / "rig.gltf"
    path.write_text(json.dumps(doc))
    expect(path, "x%00.bin", "/buffers/0/uri")


# ---------------------------------------------------------------------------- node tree, skins
def test_node_cycle(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["nodes"][2]["children"] = [1]  # hip -> leg -> hip, detached from root
    doc["nodes"][0]["children"] = []
    err = expect(write(tools, tmp_path / "rig.gltf", doc, binary), "cycle")
    assert err.pointer.startswith("/nodes/")


def test_node_self_child(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["nodes"][3]["children"] = [3]
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "own child", "/nodes/3/children/0")


def test_node_with_two_parents(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["nodes"][3]["children"] = [2]  # leg is already hip's child
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "more than one parent",
           "/nodes/3/children/0")


def test_child_index_out_of_range(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["nodes"][2]["children"] = [4]
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), r"node index in 0\.\.3, got 4",
           "/nodes/2/children/0")


def test_skin_joint_out_of_range(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["skins"][0]["joints"] = [0, 17, 2]
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), r"node index in 0\.\.3, got 17",
           "/skins/0/joints/1")


def test_skin_inverse_bind_matrices_wrong_accessor(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["skins"][0]["inverseBindMatrices"] = 0  # VEC3 positions
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "MAT4",
           "/skins/0/inverseBindMatrices")
    doc["skins"][0]["inverseBindMatrices"] = 40
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "accessor index",
           "/skins/0/inverseBindMatrices")


# ---------------------------------------------------------------------------- animations
@pytest.mark.parametrize(("key", "value"), [("input", 99), ("output", 99), ("input", -1),
                                            ("output", "6")])
def test_sampler_accessor_index_out_of_range(tools, rig, tmp_path, key, value):
    doc, binary, _ = rig
    doc["animations"][0]["samplers"][0][key] = value
    err = expect(write(tools, tmp_path / "rig.gltf", doc, binary), "accessor index in 0..9",
                 f"/animations/0/samplers/0/{key}")
    assert repr(value) in err.message


def test_channel_target_node_out_of_range(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["animations"][1]["channels"][0]["target"]["node"] = 4
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "node index",
           "/animations/1/channels/0/target/node")


def test_channel_sampler_out_of_range(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["animations"][0]["channels"][1]["sampler"] = 2
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "sampler index",
           "/animations/0/channels/1/sampler")


@pytest.mark.parametrize("times", [[0.0, 1.0, 0.5], [1.0, 0.5, 0.0]], ids=["dip", "reversed"])
def test_decreasing_key_times(tools, rig, tmp_path, times):
    doc, _, b = rig
    doc, binary, ti = with_accessor(doc, b, np.array(times), FLOAT, "SCALAR", min_max=True)
    doc["animations"][0]["samplers"][0]["input"] = ti
    err = expect(write(tools, tmp_path / "rig.gltf", doc, binary), "key times")
    assert err.pointer in (f"/accessors/{ti}", "/animations/0/samplers/0/input")


def test_repeated_key_time_loads_as_a_jump(tools, rig, tmp_path):
    """glTF asks for strictly increasing times (the Khronos validator reports
    ACCESSOR_ANIMATION_INPUT_NON_INCREASING), but players accept a repeated time as a jump, and
    refusing the file would stop `info` and `convert` on real exports. animtool loads it and
    samples the later key from the repeated time on; only decreasing times are refused."""
    doc, _, b = rig
    doc, binary, ti = with_accessor(doc, b, np.array([0.0, 0.5, 0.5]), FLOAT, "SCALAR",
                                    min_max=True)
    doc["animations"][0]["samplers"][0]["input"] = ti
    path = write(tools, tmp_path / "rig.gltf", doc, binary)
    track = animtool.load(path).clips[0].tracks[0]
    assert np.array_equal(track.times, [0.0, 0.5, 0.5])
    values = track.sample([0.5, 0.75])
    assert np.array_equal(values[0], track.key_values[2])
    assert np.array_equal(values[1], track.key_values[2])
    assert np.all(np.isfinite(track.sample(np.linspace(0, 1, 11))))


def test_non_finite_key_time(tools, rig, tmp_path):
    doc, _, b = rig
    doc, binary, ti = with_accessor(doc, b, np.array([0.0, np.nan, 1.0]), FLOAT, "SCALAR")
    doc["animations"][0]["samplers"][0]["input"] = ti
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "finite", f"/accessors/{ti}")


def test_input_not_float_scalar(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["animations"][0]["samplers"][0]["input"] = 3  # UNSIGNED_SHORT indices
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "FLOAT SCALAR", "/accessors/3")


def test_rotation_output_unsigned_int(tools, rig, tmp_path):
    doc, _, b = rig
    doc, binary, oi = with_accessor(doc, b, np.zeros((3, 4)), UNSIGNED_INT, "VEC4")
    doc["animations"][0]["samplers"][0]["output"] = oi
    err = expect(write(tools, tmp_path / "rig.gltf", doc, binary), "rotation output",
                 "/animations/0/samplers/0/output")
    assert "5125" in err.message


def test_translation_output_normalized_short(tools, rig, tmp_path):
    doc, _, b = rig
    doc, binary, oi = with_accessor(doc, b, np.zeros((3, 3)), SHORT, "VEC3", normalized=True)
    doc["animations"][0]["samplers"][1]["output"] = oi
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "translation output",
           "/animations/0/samplers/1/output")


def test_rotation_output_wrong_type(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["animations"][0]["samplers"][0]["output"] = 7  # VEC3 translations
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "VEC4",
           "/animations/0/samplers/0/output")


def test_cubicspline_output_count_mismatch(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["animations"][0]["samplers"][0]["interpolation"] = "CUBICSPLINE"  # 3 keys, 3 values
    err = expect(write(tools, tmp_path / "rig.gltf", doc, binary), "output elements",
                 "/animations/0/samplers/0/output")
    assert "9" in err.message and "CUBICSPLINE" in err.message and "got 3" in err.message


def test_linear_output_count_mismatch(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["animations"][0]["samplers"][1]["output"] = 9  # Hop's 2 scales for Wave's 3 keys
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "3 output elements",
           "/animations/0/samplers/1/output")


def test_unknown_interpolation(tools, rig, tmp_path):
    doc, binary, _ = rig
    doc["animations"][1]["samplers"][0]["interpolation"] = "SMOOTH"
    expect(write(tools, tmp_path / "rig.gltf", doc, binary), "SMOOTH",
           "/animations/1/samplers/0/interpolation")


def test_huge_accessor_without_buffer_view_is_rejected_before_allocating(tmp_path):
    """Reading is bounded (DESIGN.md section 6): a 400-byte file must not make the loader
    allocate gigabytes. Run in a child process under a 3 GiB address-space limit so a failure
    is a MemoryError there, not an out-of-memory machine here."""
    doc = {
        "asset": {"version": "2.0"},
        "nodes": [{}],
        "accessors": [{"componentType": FLOAT, "type": "SCALAR", "count": 1 << 28},
                      {"componentType": FLOAT, "type": "VEC4", "count": 1 << 28}],
        "animations": [{"samplers": [{"input": 0, "output": 1}],
                        "channels": [{"sampler": 0, "target": {"node": 0, "path": "rotation"}}]}],
    }
    path = tmp_path / "huge.gltf"
    path.write_text(json.dumps(doc))
    script = textwrap.dedent(f"""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
        sys.path.insert(0, {str(REPO)!r})
        import animtool
        try:
            animtool.load({str(path)!r})
        except animtool.InputError as exc:
            print("InputError:", exc)
        except MemoryError:
            print("MemoryError")
        else:
            print("loaded")
    """)
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120, env=env, check=False)
    assert proc.stdout.startswith("InputError:"), proc.stdout + proc.stderr


# ---------------------------------------------------------------------------- saving
@pytest.fixture
def fox_copy(fox_path, tmp_path) -> Path:
    folder = tmp_path / "in"
    folder.mkdir()
    return Path(shutil.copy(fox_path, folder / "Fox.glb"))


def test_save_refuses_to_overwrite_the_input(fox_copy):
    before = fox_copy.read_bytes()
    asset = animtool.load(fox_copy)
    for target in (fox_copy, fox_copy.parent / "." / "Fox.glb"):
        with pytest.raises(OutputError, match="Refusing to overwrite the input"):
            animtool.save(asset, target)
    link = fox_copy.parent / "link.glb"
    link.symlink_to(fox_copy)
    with pytest.raises(OutputError, match="Refusing to overwrite"):
        animtool.save(animtool.load(link), fox_copy)
    assert fox_copy.read_bytes() == before
    assert listing(fox_copy.parent) == ["Fox.glb", "link.glb"]


def test_save_refuses_to_overwrite_the_input_bin(tools, rig, tmp_path):
    doc, binary, _ = rig
    src = write(tools, tmp_path / "rig.gltf", doc, binary, bin_name="data.bin")
    asset = animtool.load(src)
    for target in (src, tmp_path / "data.gltf"):  # data.gltf would write data.bin
        with pytest.raises(OutputError, match="Refusing to overwrite"):
            animtool.save(asset, target)
    assert (tmp_path / "data.bin").read_bytes() == binary
    assert listing(tmp_path) == ["data.bin", "rig.gltf"]


def test_save_overwrite_input_when_asked(fox_copy):
    asset = animtool.load(fox_copy)
    animtool.save(asset, fox_copy, overwrite_input=True)
    assert [c.name for c in animtool.load(fox_copy).clips] == [c.name for c in asset.clips]
    assert listing(fox_copy.parent) == ["Fox.glb"]


@pytest.mark.parametrize("name", ["out.glb", "out.gltf"])
def test_save_into_missing_folder(fox_path, tmp_path, name):
    asset = animtool.load(fox_path)
    with pytest.raises(OutputError, match="does not exist"):
        animtool.save(asset, tmp_path / "missing" / name)
    assert listing(tmp_path) == []


@pytest.mark.parametrize("name", ["out.glb", "out.gltf"])
def test_save_onto_a_directory_leaves_nothing(fox_path, tmp_path, name):
    """The output name is taken by a folder: the write fails and nothing else appears (for
    .gltf, not even the .bin that would have gone beside it)."""
    asset = animtool.load(fox_path)
    (tmp_path / name).mkdir()
    with pytest.raises(OutputError):
        animtool.save(asset, tmp_path / name)
    assert listing(tmp_path) == [name]


@pytest.mark.parametrize("name", ["out.txt", "out", "out.glb.bak", "out.bin"])
def test_save_rejects_other_extensions(fox_path, tmp_path, name):
    asset = animtool.load(fox_path)
    with pytest.raises(OutputError, match=r"\.glb or \.gltf"):
        animtool.save(asset, tmp_path / name)
    assert listing(tmp_path) == []


@pytest.mark.parametrize("name", ["out.glb", "out.gltf"])
def test_failed_rename_leaves_no_temp_files_and_keeps_old_output(fox_path, tmp_path,
                                                                 monkeypatch, name):
    asset = animtool.load(fox_path)
    out = tmp_path / name
    out.write_bytes(b"previous output")

    def failing_replace(src: Any, dst: Any) -> None:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OutputError, match="Permission denied"):
        animtool.save(asset, out)
    monkeypatch.undo()
    assert out.read_bytes() == b"previous output"
    assert listing(tmp_path) == [name]
