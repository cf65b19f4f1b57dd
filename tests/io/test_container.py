"""animtool.io.container: GLB chunks, JSON text, data URIs, local URIs and atomic writes."""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import pytest

from animtool import InputError, OutputError
from animtool.io import container

JSON_CHUNK, BIN_CHUNK = 0x4E4F534A, 0x004E4942


def glb(*chunks: tuple[int, bytes], version: int = 2) -> bytes:
    body = b"".join(struct.pack("<II", len(data), kind) + data for kind, data in chunks)
    return struct.pack("<4sII", b"glTF", version, 12 + len(body)) + body


DOC = {"asset": {"version": "2.0"}, "extras": {"name": "Füchsin"}}
DOC_TEXT = json.dumps(DOC).encode("utf-8")
DOC_TEXT += b" " * (-len(DOC_TEXT) % 4)


# ---------------------------------------------------------------------------- GLB
def test_parse_glb_json_only_and_with_bin():
    doc, binary = container.parse_glb(glb((JSON_CHUNK, DOC_TEXT)), "x.glb")
    assert doc == DOC and binary is None
    doc, binary = container.parse_glb(glb((JSON_CHUNK, DOC_TEXT), (BIN_CHUNK, b"\1\2\3\4")),
                                      "x.glb")
    assert doc == DOC and binary == b"\1\2\3\4"


def test_parse_glb_ignores_unknown_chunks():
    data = glb((JSON_CHUNK, DOC_TEXT), (BIN_CHUNK, bytes(8)), (0x12345678, b"abcd"))
    doc, binary = container.parse_glb(data, "x.glb")
    assert doc == DOC and binary == bytes(8)
    doc, binary = container.parse_glb(glb((JSON_CHUNK, DOC_TEXT), (0x12345678, b"abcd")), "x.glb")
    assert binary is None  # a second chunk that is not BIN is not the binary buffer


@pytest.mark.parametrize("cut", [0, 11, 12, 19, 20, 23])
def test_parse_glb_truncated(cut):
    data = glb((JSON_CHUNK, DOC_TEXT), (BIN_CHUNK, bytes(8)))
    with pytest.raises(InputError, match="truncated GLB") as info:
        container.parse_glb(data[:cut], "cut.glb")
    assert info.value.message.startswith("cut.glb: ")


def test_parse_glb_chunk_longer_than_file():
    data = bytearray(glb((JSON_CHUNK, DOC_TEXT), (BIN_CHUNK, bytes(8))))
    struct.pack_into("<I", data, 20 + len(DOC_TEXT), 64)  # BIN chunk claims 64 bytes
    with pytest.raises(InputError, match=r"chunk 1 declares 64 bytes"):
        container.parse_glb(bytes(data), "x.glb")


def test_parse_glb_header_only():
    with pytest.raises(InputError, match=r"(no JSON chunk|truncated)"):
        container.parse_glb(struct.pack("<4sII", b"glTF", 2, 12) + bytes(8), "x.glb")


def test_split_glb_gives_views_and_notes_faults_that_do_not_stop_reading():
    data = glb((JSON_CHUNK, DOC_TEXT), (BIN_CHUNK, bytes(8)))
    chunks = container.split_glb(data)
    assert bytes(chunks.json) == DOC_TEXT and bytes(chunks.bin) == bytes(8)
    assert chunks.notes == ()
    padded = container.split_glb(data + bytes(4))  # the length field no longer covers the file
    assert padded.notes and "declares" in padded.notes[0]
    late = container.split_glb(glb((JSON_CHUNK, DOC_TEXT), (0x12345678, b"abcd"),
                                   (BIN_CHUNK, bytes(4))))
    assert late.bin is None and "BIN chunk second" in late.notes[0]


def test_container_errors_carry_their_kind():
    with pytest.raises(container.ContainerError) as info:
        container.split_glb(b"glTF" + bytes(8))
    assert info.value.kind == "GLB_INVALID" and info.value.message.startswith("truncated GLB")
    with pytest.raises(container.ContainerError) as info:
        container.parse_glb(glb((JSON_CHUNK, b"[1]")), "x.glb")
    assert info.value.kind == "JSON_INVALID" and info.value.message.startswith("x.glb: ")
    with pytest.raises(container.ContainerError) as info:
        container.decode_json(b'{"a": [1, 2, 3, 4]}', max_values=2)
    assert info.value.kind == "JSON_TOO_COMPLEX"
    with pytest.raises(container.ContainerError) as info:
        container.decode_json(b"[" * 100_000 + b"]" * 100_000)
    assert info.value.kind == "JSON_TOO_COMPLEX"


@pytest.mark.parametrize("text", [b'{"a": NaN}', b'{"a": -Infinity}'])
def test_decode_json_is_standard_json(text):
    with pytest.raises(container.ContainerError, match="not a glTF file") as info:
        container.decode_json(text)
    assert info.value.kind == "JSON_INVALID"


def test_glb_bytes_layout_and_round_trip():
    data = container.glb_bytes(DOC, b"\1\2\3\4\5")
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    jlen, jtype = struct.unpack_from("<II", data, 12)
    assert jtype == JSON_CHUNK and jlen % 4 == 0
    text = data[20:20 + jlen]
    assert json.loads(text) == DOC and b"\0" not in text  # padded with spaces, not NULs
    assert "Füchsin".encode() in text  # UTF-8, not \u escapes
    blen, btype = struct.unpack_from("<II", data, 20 + jlen)
    assert btype == BIN_CHUNK and blen == 8
    assert data[28 + jlen:] == b"\1\2\3\4\5\0\0\0"
    assert container.parse_glb(data, "x.glb") == (DOC, b"\1\2\3\4\5\0\0\0")
    assert container.parse_glb(container.glb_bytes(DOC, None), "x.glb") == (DOC, None)


def test_gltf_json_bytes():
    text = container.gltf_json_bytes(DOC)
    assert text.endswith(b"\n") and "Füchsin".encode() in text
    assert json.loads(text) == DOC


# ---------------------------------------------------------------------------- JSON
@pytest.mark.parametrize("text", [b"", b"[]", b"nul", b"\xff\xfe{}", b'"glTF"', b"42"])
def test_parse_json_rejects(text):
    with pytest.raises(InputError, match="not a glTF file"):
        container.parse_json(text, "x.gltf")


def test_decode_json_reads_integer_valued_floats_as_integers():
    """JSON Schema (draft 2020-12) counts 1.0 as an integer; glTF's integer properties get
    ints, numbers elsewhere and extras stay as written."""
    text = (b'{"asset": {"version": "2.0"}, "scene": 0.0, "nodes": [{"children": [1.0, 2], '
            b'"mesh": 0.0, "translation": [1.0, 0.0, 0.0], "extras": {"count": 1.0}}], '
            b'"meshes": [{"primitives": [{"attributes": {"POSITION": 3.0}, '
            b'"targets": [{"POSITION": 4.0}]}]}], '
            b'"accessors": [{"count": 3.0, "min": [1.0], "byteOffset": 1e300}], '
            b'"animations": [{"channels": [{"sampler": 0.0, "target": {"node": 1.0, '
            b'"path": "rotation"}}]}]}')
    doc = container.decode_json(text)
    node = doc["nodes"][0]
    assert doc["scene"] == 0 and type(doc["scene"]) is int
    assert [type(c) for c in node["children"]] == [int, int] and type(node["mesh"]) is int
    assert [type(v) for v in node["translation"]] == [float] * 3
    assert type(node["extras"]["count"]) is float
    prim = doc["meshes"][0]["primitives"][0]
    assert type(prim["attributes"]["POSITION"]) is int
    assert type(prim["targets"][0]["POSITION"]) is int
    acc = doc["accessors"][0]
    assert type(acc["count"]) is int and type(acc["min"][0]) is float
    assert type(acc["byteOffset"]) is float  # beyond 2^53: no exact integer, left alone
    channel = doc["animations"][0]["channels"][0]
    assert type(channel["sampler"]) is int and type(channel["target"]["node"]) is int
    deep = b'{"extensions": {"x": ' + b'{"a": ' * 900 + b"1.0" + b"}" * 900 + b"}}"
    assert container.decode_json(deep)["extensions"]["x"]["a"]  # no recursion on the walk


def test_parse_json_tolerates_a_bom():
    assert container.parse_json(b"\xef\xbb\xbf" + DOC_TEXT, "x.gltf") == DOC


# ---------------------------------------------------------------------------- data URIs
def test_decode_data_uri():
    payload = bytes(range(256))
    uri = "data:application/gltf-buffer;base64," + base64.b64encode(payload).decode()
    assert container.decode_data_uri(uri, "/buffers/0/uri") == payload


@pytest.mark.parametrize("uri", ["data:application/octet-stream,AAAA",
                                 "data:application/octet-stream;base64",
                                 "data:application/octet-stream;base64,AA$A",
                                 "data:application/octet-stream;base64,AAA"])
def test_decode_data_uri_rejects(uri):
    with pytest.raises(InputError, match=r"(data URI|base64)") as info:
        container.decode_data_uri(uri, "/buffers/2/uri")
    assert info.value.pointer == "/buffers/2/uri"


def test_split_data_uri_gives_the_media_type():
    assert container.split_data_uri("data:Text/Plain;charset=x;base64,AAEC", "/p") == (
        "text/plain", b"\0\1\2")
    assert container.split_data_uri("data:;base64,AAEC", "/p")[0] == ""
    assert "application/octet-stream" in container.BUFFER_MEDIA_TYPES
    with pytest.raises(container.ContainerError) as info:
        container.split_data_uri("data:application/octet-stream,AAAA", "/p")
    assert info.value.kind == "URI_INVALID"


# ---------------------------------------------------------------------------- local URIs
def test_resolve_local_uri_inside(tmp_path):
    (tmp_path / "sub dir").mkdir()
    assert container.resolve_local_uri("x.bin", tmp_path, "/p") == (tmp_path / "x.bin").resolve()
    assert container.resolve_local_uri("sub%20dir/x.bin", tmp_path, "/p") == (
        tmp_path / "sub dir" / "x.bin").resolve()
    assert container.resolve_local_uri("sub%20dir/../x.bin", tmp_path, "/p") == (
        tmp_path / "x.bin").resolve()


@pytest.mark.parametrize(("uri", "match"), [
    ("../x.bin", "outside"), ("a/../../x.bin", "outside"), ("%2e%2e/x.bin", "outside"),
    ("/etc/passwd", "only relative"), ("\\\\server\\share\\x.bin", "only relative"),
    ("//server/x.bin", "only relative"), ("file:///etc/passwd", "only relative"),
    ("http://example.com/x.bin", "only relative"), ("s3://bucket/x.bin", "only relative"),
])
def test_resolve_local_uri_refuses(tmp_path, uri, match):
    with pytest.raises(InputError, match=match) as info:
        container.resolve_local_uri(uri, tmp_path, "/images/0/uri")
    assert info.value.pointer == "/images/0/uri"


@pytest.mark.parametrize(("uri", "kind"), [
    ("../x.bin", "URI_OUTSIDE_FOLDER"), ("/etc/passwd", "URI_OUTSIDE_FOLDER"),
    ("file:///etc/passwd", "URI_OUTSIDE_FOLDER"), ("FILE:x.bin", "URI_OUTSIDE_FOLDER"),
    ("http://example.com/x.bin", "URI_REMOTE"), ("//server/x.bin", "URI_REMOTE"),
    ("\\\\server\\x.bin", "URI_REMOTE"), ("x.bin%00.png", "URI_INVALID"),
])
def test_resolve_local_uri_says_why(tmp_path, uri, kind):
    with pytest.raises(container.ContainerError) as info:
        container.resolve_local_uri(uri, tmp_path, "/buffers/0/uri")
    assert info.value.kind == kind


def test_resolve_local_uri_refuses_a_symlink_out(tmp_path):
    outside = tmp_path / "outside.bin"
    outside.write_bytes(b"1234")
    folder = tmp_path / "asset"
    folder.mkdir()
    (folder / "link.bin").symlink_to(outside)
    with pytest.raises(InputError, match="outside"):
        container.resolve_local_uri("link.bin", folder, "/buffers/0/uri")


def test_resolve_local_uri_needs_a_folder():
    with pytest.raises(InputError, match="in-memory"):
        container.resolve_local_uri("x.bin", None, "/buffers/0/uri")


# ---------------------------------------------------------------------------- files
def test_read_file_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        container.read_file(tmp_path / "missing.glb")
    with pytest.raises(InputError, match="is a directory"):
        container.read_file(tmp_path)


def test_atomic_write_writes_all_files(tmp_path):
    files = {tmp_path / "a.gltf": b"{}", tmp_path / "a.bin": b"\0" * 8}
    container.atomic_write(files)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin", "a.gltf"]
    assert (tmp_path / "a.bin").read_bytes() == b"\0" * 8


def test_atomic_write_missing_folder_writes_nothing(tmp_path):
    files = {tmp_path / "a.bin": b"1", tmp_path / "missing" / "a.gltf": b"{}"}
    with pytest.raises(OutputError, match="does not exist"):
        container.atomic_write(files)
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_failure_in_second_rename_leaves_nothing(tmp_path):
    """The second target is a folder, so its rename fails after the first one succeeded."""
    (tmp_path / "a.gltf").mkdir()
    with pytest.raises(OutputError):
        container.atomic_write({tmp_path / "a.bin": b"12", tmp_path / "a.gltf": b"{}"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gltf"]
    assert Path(tmp_path / "a.gltf").is_dir()
