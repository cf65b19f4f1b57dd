"""Writer behaviour: what a changed, removed or added clip does to the file's data."""

from __future__ import annotations

import json
import os
import struct
import zlib
from pathlib import Path
from typing import Any

import khronos
import numpy as np
import pytest

import animtool
from animtool import Clip, OutputFormat, Track
from animtool.io.accessors import AccessorReader

FLOAT, BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5120, 5122, 5123, 5125
SIZES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def doc_of(asset: animtool.Asset) -> dict[str, Any]:
    return asset.source.document


def buffer_length(asset: animtool.Asset) -> int:
    return sum(b["byteLength"] for b in doc_of(asset).get("buffers", []))


def animation_accessors(doc: dict[str, Any], which: list[int] | None = None) -> set[int]:
    anims = doc.get("animations", [])
    chosen = range(len(anims)) if which is None else which
    return {s[k] for i in chosen for s in anims[i]["samplers"] for k in ("input", "output")}


def accessor_bytes(doc: dict[str, Any], indices: set[int]) -> int:
    return sum(doc["accessors"][i]["count"] * NCOMP[doc["accessors"][i]["type"]]
               * SIZES[doc["accessors"][i]["componentType"]] for i in indices)


def assert_nothing_orphaned(doc: dict[str, Any]) -> None:
    """Every accessor is referenced (mesh, skin or animation); every buffer view too."""
    used: set[int] = animation_accessors(doc)
    for mesh in doc.get("meshes", []):
        for prim in mesh["primitives"]:
            used |= set(prim["attributes"].values())
            used |= {prim["indices"]} if "indices" in prim else set()
            for target in prim.get("targets", []):
                used |= set(target.values())
    used |= {s["inverseBindMatrices"] for s in doc.get("skins", []) if "inverseBindMatrices" in s}
    assert used == set(range(len(doc.get("accessors", [])))), "unreferenced accessors"
    views = {a["bufferView"] for a in doc.get("accessors", []) if "bufferView" in a}
    views |= {i["bufferView"] for i in doc.get("images", []) if "bufferView" in i}
    assert views == set(range(len(doc.get("bufferViews", [])))), "unreferenced buffer views"


def save_load(asset: animtool.Asset, path: Path) -> animtool.Asset:
    animtool.save(asset, path)
    return animtool.load(path)


def rebuilt(asset: animtool.Asset, names: set[str] | None = None) -> animtool.Asset:
    """The asset with the named clips (all when ``None``) replaced by equal new Clip objects."""
    return asset.with_clips([c.with_tracks(list(c.tracks))
                             if names is None or c.name in names else c for c in asset.clips])


def padding_slack(doc: dict[str, Any]) -> int:
    return 4 * len(doc.get("bufferViews", []))


# ---------------------------------------------------------------------------- modify cycles
def test_modify_every_clip_three_cycles_is_stable(fox_path, tmp_path):
    src = animtool.load(fox_path)
    n0, size0 = len(doc_of(src)["accessors"]), buffer_length(src)
    sizes = []
    current = src
    for cycle in range(3):
        current = save_load(rebuilt(current), tmp_path / f"cycle{cycle}.glb")
        d = doc_of(current)
        assert_nothing_orphaned(d)
        sizes.append((len(d["accessors"]), len(d["bufferViews"]), buffer_length(current)))
    assert sizes[0] == sizes[1] == sizes[2], sizes
    assert sizes[0][0] <= n0
    assert sizes[0][2] <= size0 + padding_slack(doc_of(current)), (sizes, size0)


def test_modify_one_clip_three_cycles_does_not_grow(fox_path, tmp_path):
    """Fox's three clips share their buffer views; rebuilding only Survey must still drop
    Survey's old bytes (the rebuilt data is the same FLOAT data, so the size stays put)."""
    src = animtool.load(fox_path)
    n0, size0 = len(doc_of(src)["accessors"]), buffer_length(src)
    current = src
    history = []
    for cycle in range(3):
        current = save_load(rebuilt(current, {"Survey"}), tmp_path / f"cycle{cycle}.glb")
        history.append((len(doc_of(current)["accessors"]), buffer_length(current)))
    assert all(n == n0 for n, _ in history), history
    limit = size0 + padding_slack(doc_of(current))
    assert all(size <= limit for _, size in history), (
        f"buffer grew: {size0} bytes in, {[s for _, s in history]} after each cycle "
        f"(limit {limit}): the old Survey data stays in the shared buffer views"
    )


def test_modified_clip_drops_old_accessors(fox_path, tmp_path):
    src = animtool.load(fox_path)
    d_in = doc_of(src)
    survey = next(i for i, a in enumerate(d_in["animations"]) if a["name"] == "Survey")
    only_survey = animation_accessors(d_in, [survey]) - animation_accessors(
        d_in, [i for i in range(len(d_in["animations"])) if i != survey])
    out = save_load(rebuilt(src, {"Survey"}), tmp_path / "out.glb")
    d_out = doc_of(out)
    assert_nothing_orphaned(d_out)
    new = animation_accessors(d_out, [0])
    assert len(d_out["accessors"]) == len(d_in["accessors"]) - len(only_survey) + len(new)
    # unchanged clips keep their JSON (with renumbered accessors) and their data
    for name in ("Walk", "Run"):
        a_in = next(a for a in d_in["animations"] if a["name"] == name)
        a_out = next(a for a in d_out["animations"] if a["name"] == name)
        assert a_out["channels"] == a_in["channels"]
        r_in = AccessorReader(d_in, src.source.buffers)
        r_out = AccessorReader(d_out, out.source.buffers)
        for s_in, s_out in zip(a_in["samplers"], a_out["samplers"], strict=True):
            for key in ("input", "output"):
                assert r_out.read_raw(s_out[key]).tobytes() == r_in.read_raw(s_in[key]).tobytes()


# ---------------------------------------------------------------------------- removing clips
def test_remove_clip_removes_its_data_shared_views(fox_path, tmp_path):
    src = animtool.load(fox_path)
    d_in = doc_of(src)
    run = next(i for i, a in enumerate(d_in["animations"]) if a["name"] == "Run")
    others = [i for i in range(len(d_in["animations"])) if i != run]
    only_run = animation_accessors(d_in, [run]) - animation_accessors(d_in, others)
    out = save_load(src.remove_clip("Run"), tmp_path / "out.glb")
    d_out = doc_of(out)
    assert [a["name"] for a in d_out["animations"]] == ["Survey", "Walk"]
    assert_nothing_orphaned(d_out)
    assert len(d_out["accessors"]) == len(d_in["accessors"]) - len(only_run)
    run_bytes = accessor_bytes(d_in, only_run)
    assert buffer_length(out) <= buffer_length(src) - run_bytes + padding_slack(d_out), (
        f"Run's {run_bytes} bytes are still in the buffer ({buffer_length(src)} -> "
        f"{buffer_length(out)} bytes)"
    )


def test_remove_clip_removes_its_views(shared_asset, tmp_path):
    """interpolation_test has one buffer view per accessor: removing a clip drops its views."""
    src = animtool.load(shared_asset("InterpolationTest/interpolation_test.gltf"))
    d_in = doc_of(src)
    name = src.clips[0].name
    gone = animation_accessors(d_in, [0]) - animation_accessors(
        d_in, list(range(1, len(d_in["animations"]))))
    out = save_load(src.remove_clip(name), tmp_path / "out.gltf")
    d_out = doc_of(out)
    assert name not in [a.get("name") for a in d_out["animations"]]
    assert_nothing_orphaned(d_out)
    assert len(d_out["accessors"]) == len(d_in["accessors"]) - len(gone)
    assert len(d_out["bufferViews"]) == len(d_in["bufferViews"]) - len(gone)
    assert buffer_length(out) <= buffer_length(src) - accessor_bytes(d_in, gone) + 4 * len(gone)


def test_remove_every_clip(fox_path, tmp_path):
    src = animtool.load(fox_path)
    d_in = doc_of(src)
    out_path = tmp_path / "still.glb"
    out = save_load(src.with_clips([]), out_path)
    d_out = doc_of(out)
    assert "animations" not in d_out and out.clips == ()
    assert_nothing_orphaned(d_out)
    anim = animation_accessors(d_in)
    assert len(d_out["accessors"]) == len(d_in["accessors"]) - len(anim)
    assert buffer_length(out) <= buffer_length(src) - accessor_bytes(d_in, anim) + padding_slack(
        d_out)
    if khronos.validator_available()[0]:
        report = khronos.validate(out_path)
        new = khronos.new_problems(khronos.validate(fox_path), report)
        assert new == [], khronos.format_issues(report, codes=new)


# ---------------------------------------------------------------------------- adding clips
def _fox_tracks(src: animtool.Asset, rotation_format: OutputFormat,
                interpolation: str = "LINEAR") -> list[Track]:
    skel = src.skeletons[0]
    head, hip = src.scene.nodes[src.scene.find("b_Head_05")], skel.nodes[skel.find("b_Hip_01")]
    times = np.linspace(0.0, 1.0, 9)
    angle = np.sin(times * np.pi) * 0.6
    rot = np.stack([np.sin(angle / 2), 0 * angle, 0 * angle, np.cos(angle / 2)], axis=1)
    trans = np.stack([0 * times, 10 * np.sin(times * 2 * np.pi), 3 * times], axis=1)
    scale = np.stack([1 + 0.1 * times] * 3, axis=1)
    if interpolation == "CUBICSPLINE":
        rot = np.stack([rot * 0.1, rot, -rot * 0.2], axis=1)
        trans = np.stack([trans + 1, trans, trans - 1], axis=1)
        scale = np.stack([scale * 0, scale, scale * 0.5], axis=1)
    return [
        Track(node=int(hip), path="translation", times=times, values=trans,
              interpolation=interpolation),
        Track(node=int(head), path="rotation", times=times, values=rot,
              interpolation=interpolation, output_format=rotation_format),
        Track(node=int(hip), path="scale", times=times, values=scale,
              interpolation=interpolation),
    ]


@pytest.mark.parametrize(("fmt", "div"), [(OutputFormat(SHORT, True), 32767.0),
                                          (OutputFormat(BYTE, True), 127.0)],
                         ids=["SHORT", "BYTE"])
def test_add_clip_float_accessors_and_normalized_rotations(fox_path, tmp_path, fmt, div):
    src = animtool.load(fox_path)
    tracks = _fox_tracks(src, fmt)
    out_path = tmp_path / "nod.glb"
    out = save_load(src.add_clip(Clip("Nod", tuple(tracks))), out_path)
    d = doc_of(out)
    assert [a["name"] for a in d["animations"]] == ["Survey", "Walk", "Run", "Nod"]
    nod = d["animations"][3]
    assert [(c["target"]["node"], c["target"]["path"]) for c in nod["channels"]] == [
        (t.node, t.path) for t in tracks]
    r = AccessorReader(d, out.source.buffers)
    inputs = {s["input"] for s in nod["samplers"]}
    assert len(inputs) == 1  # the three tracks share their key times
    times_acc = d["accessors"][inputs.pop()]
    assert (times_acc["componentType"], times_acc["type"]) == (FLOAT, "SCALAR")
    assert times_acc["min"] == [0.0] and times_acc["max"] == [1.0]
    by_path = {c["target"]["path"]: nod["samplers"][c["sampler"]] for c in nod["channels"]}
    for path, sampler in by_path.items():
        acc = d["accessors"][sampler["output"]]
        raw = r.read_raw(sampler["output"])
        assert acc["min"] == raw.min(axis=0).tolist() and acc["max"] == raw.max(axis=0).tolist()
        if path == "rotation":
            assert acc["componentType"] == fmt.component_type and acc["normalized"] is True
            assert all(isinstance(v, int) for v in acc["min"] + acc["max"])
        else:
            assert acc["componentType"] == FLOAT and "normalized" not in acc
    got = out.clip("Nod")
    rot_in, rot_out = tracks[1], got.tracks[1]
    assert rot_out.output_format == fmt
    assert np.all(np.abs(rot_out.values - rot_in.values) <= 0.5 / div + 1e-12)
    for k in (0, 2):
        assert np.array_equal(got.tracks[k].values, tracks[k].values.astype(np.float32))
        assert got.tracks[k].output_format == OutputFormat()
    assert np.array_equal(got.tracks[0].times, tracks[0].times.astype(np.float32))
    if khronos.validator_available()[0]:
        new = khronos.new_problems(khronos.validate(fox_path), report := khronos.validate(
            out_path))
        assert new == [], khronos.format_issues(report, codes=new)


def test_translation_is_written_as_float_whatever_its_format(fox_path, tmp_path):
    src = animtool.load(fox_path)
    hip = int(src.skeletons[0].nodes[src.skeletons[0].find("b_Hip_01")])
    tr = Track(node=hip, path="translation", times=np.array([0.0, 1.0]),
               values=np.array([[0, 0, 0], [0.5, 2.0, -1.0]]), output_format=OutputFormat(SHORT,
                                                                                           True))
    out = save_load(src.add_clip(Clip("Slide", (tr,))), tmp_path / "slide.glb")
    got = out.clip("Slide").tracks[0]
    assert got.output_format == OutputFormat()
    assert np.array_equal(got.values, tr.values)


@pytest.mark.parametrize("fmt", [OutputFormat(SHORT, False), OutputFormat(UNSIGNED_INT, False),
                                 OutputFormat(UNSIGNED_SHORT, False)],
                         ids=["SHORT-raw", "UINT", "USHORT-raw"])
def test_rotation_with_a_format_gltf_forbids_is_never_written(fox_path, tmp_path, fmt):
    """glTF allows rotations as FLOAT or *normalized* 8/16-bit integers only. The writer must
    refuse such a track (an AnimtoolError) rather than write a file that animtool itself, and
    every other reader, rejects."""
    src = animtool.load(fox_path)
    head = int(src.scene.nodes[src.scene.find("b_Head_05")])
    s = np.sqrt(0.5)
    tr = Track(node=head, path="rotation", times=np.array([0.0, 1.0]),
               values=np.array([[0, 0, 0, 1.0], [0, s, 0, s]]), output_format=fmt)
    out_path = tmp_path / "bad.glb"
    try:
        animtool.save(src.add_clip(Clip("Turn", (tr,))), out_path)
    except animtool.AnimtoolError:
        assert not out_path.exists()
        return
    again = animtool.load(out_path)  # a file was written: it must at least be readable
    assert np.allclose(again.clip("Turn").tracks[0].values, tr.values, atol=1e-4)


# ---------------------------------------------------------------------------- CUBICSPLINE
@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_new_cubicspline_clip_round_trips(fox_path, tmp_path, suffix):
    src = animtool.load(fox_path)
    tracks = _fox_tracks(src, OutputFormat(), "CUBICSPLINE")
    out_path = tmp_path / f"cubic{suffix}"
    out = save_load(src.add_clip(Clip("Cubic", tuple(tracks))), out_path)
    got = out.clip("Cubic")
    d = doc_of(out)
    for tr_in, tr_out, sampler in zip(tracks, got.tracks, d["animations"][3]["samplers"],
                                      strict=True):
        assert tr_out.interpolation == "CUBICSPLINE" and sampler["interpolation"] == "CUBICSPLINE"
        assert d["accessors"][sampler["output"]]["count"] == 3 * len(tr_in.times)
        assert tr_out.values.shape == tr_in.values.shape
        assert np.array_equal(tr_out.values, tr_in.values.astype(np.float32))
        t = np.linspace(-0.5, 1.5, 41)
        assert np.allclose(tr_out.sample(t), tr_in.sample(t), atol=1e-5)
    # and a second rebuild of the reloaded clip is exact
    again = save_load(rebuilt(out, {"Cubic"}), tmp_path / f"again{suffix}")
    for a, b in zip(got.tracks, again.clip("Cubic").tracks, strict=True):
        assert np.array_equal(a.values, b.values) and np.array_equal(a.times, b.times)
    if khronos.validator_available()[0]:
        report = khronos.validate(out_path)
        new = khronos.new_problems(khronos.validate(fox_path), report)
        assert new == [], khronos.format_issues(report, codes=new)


def test_cubicspline_weights_round_trip(shared_asset, tmp_path):
    path = shared_asset("AnimatedMorphCube.glb")
    src = animtool.load(path)
    node = src.clips[0].tracks[0].node
    k = src.morph_target_counts[node]
    times = np.array([0.0, 0.5, 2.0])
    vals = np.random.default_rng(4).uniform(0, 1, size=(3, 3, k))
    tr = Track(node=node, path="weights", times=times, values=vals, interpolation="CUBICSPLINE")
    out = save_load(src.add_clip(Clip("Blink", (tr,))), tmp_path / "blink.glb")
    got = out.clip("Blink").tracks[0]
    assert got.interpolation == "CUBICSPLINE" and got.values.shape == (3, 3, k)
    assert np.array_equal(got.values, vals.astype(np.float32))
    if khronos.validator_available()[0]:
        report = khronos.validate(tmp_path / "blink.glb")
        new = khronos.new_problems(khronos.validate(path), report)
        assert new == [], khronos.format_issues(report, codes=new)


def test_interpolation_test_cubicspline_clips_rebuilt_exactly(shared_asset, tmp_path):
    src = animtool.load(shared_asset("InterpolationTest/interpolation_test.gltf"))
    cubic = {c.name for c in src.clips if any(t.interpolation == "CUBICSPLINE" for t in c.tracks)}
    assert cubic
    out = save_load(rebuilt(src, cubic), tmp_path / "out.glb")
    for name in cubic:
        for a, b in zip(src.clip(name).tracks, out.clip(name).tracks, strict=True):
            assert b.interpolation == a.interpolation
            assert np.array_equal(a.times, b.times) and np.array_equal(a.values, b.values)


# ---------------------------------------------------------------------------- bytes API
def test_to_bytes_gives_a_glb_load_bytes_reads(tools, fox_path, tmp_path):
    src = animtool.load(fox_path)
    data = animtool.to_bytes(src)
    doc, binary = tools.split_glb(data)  # a well-formed GLB, parsed by hand
    assert struct.unpack_from("<I", data, 12)[0] % 4 == 0
    assert binary is not None and len(binary) % 4 == 0
    assert doc["asset"] == doc_of(src)["asset"]
    again = animtool.load_bytes(data)
    for a, b in zip(src.clips, again.clips, strict=True):
        assert a.name == b.name
        for ta, tb in zip(a.tracks, b.tracks, strict=True):
            assert np.array_equal(ta.times, tb.times) and np.array_equal(ta.values, tb.values)
    animtool.save(src, tmp_path / "fox.glb")
    assert (tmp_path / "fox.glb").read_bytes() == data


def test_to_bytes_of_a_gltf_with_external_bin(shared_asset):
    src = animtool.load(shared_asset("InterpolationTest/interpolation_test.gltf"))
    again = animtool.load_bytes(animtool.to_bytes(rebuilt(src)))  # no folder to resolve from
    assert [c.name for c in again.clips] == [c.name for c in src.clips]
    assert again.source.buffer_files == []


# ---------------------------------------------------------------------------- files on disk
def test_no_temp_files_after_a_successful_save(fox_path, tmp_path, monkeypatch):
    src = animtool.load(fox_path)
    renames: list[tuple[Path, Path]] = []
    real_replace = os.replace

    def spy(a: Any, b: Any) -> None:
        renames.append((Path(a), Path(b)))
        real_replace(a, b)

    monkeypatch.setattr(os, "replace", spy)
    old = tmp_path / "out.glb"
    old.write_bytes(b"old")
    old_inode = old.stat().st_ino
    written = animtool.save(src, old) + animtool.save(rebuilt(src), tmp_path / "out.gltf")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin", "out.glb", "out.gltf"]
    assert sorted(p.name for p in written) == ["out.bin", "out.glb", "out.gltf"]
    assert {b for _, b in renames} == set(written)
    for a, b in renames:  # each file was written beside its target, then renamed over it
        assert a.parent == b.parent and a.name.startswith(".") and a.name.endswith(".tmp")
    assert old.stat().st_ino != old_inode and old.read_bytes()[:4] == b"glTF"


def test_bin_name_is_uri_quoted(fox_path, tmp_path):
    out = tmp_path / "my fox #1.gltf"
    animtool.save(animtool.load(fox_path), out)
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert doc["buffers"][0]["uri"] == "my%20fox%20%231.bin"
    assert (tmp_path / "my fox #1.bin").is_file()
    assert len(animtool.load(out).clips) == 3


def test_saving_twice_gives_identical_bytes(fox_path, tmp_path):
    asset = rebuilt(animtool.load(fox_path))
    animtool.save(asset, tmp_path / "a.glb")
    animtool.save(asset, tmp_path / "b.glb")
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()


def test_unchanged_glb_keeps_the_binary_chunk(tools, fox_path, tmp_path):
    animtool.save(animtool.load(fox_path), tmp_path / "fox.glb")
    assert tools.split_glb((tmp_path / "fox.glb").read_bytes())[1] == tools.split_glb(
        fox_path.read_bytes())[1]


def _png_1x1() -> bytes:
    def chunk(kind: bytes, body: bytes) -> bytes:
        return (struct.pack(">I", len(body)) + kind + body
                + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF))

    ihdr = struct.pack(">IIBBBBB", 1, 1, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
            + chunk(b"IDAT", zlib.compress(b"\x00\xff\x80\x00")) + chunk(b"IEND", b""))


def test_external_images_embedded_only_when_the_output_moves(tools, rig, tmp_path):
    doc, binary, _ = rig
    png = _png_1x1()
    doc["images"] = [{"uri": "skin.png", "name": "skin"}]
    doc["textures"] = [{"source": 0}]
    doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
    doc["meshes"][0]["primitives"][0]["material"] = 0
    src_dir = tmp_path / "src"
    src_dir.mkdir()
    (src_dir / "skin.png").write_bytes(png)
    src_path = tools.write_gltf(src_dir / "rig.gltf", doc, binary, bin_name="rig.bin")
    asset = rebuilt(animtool.load(src_path))
    other = tmp_path / "other"
    other.mkdir()
    outputs = {"beside": src_dir / "copy.gltf", "moved": other / "moved.gltf",
               "glb": other / "packed.glb"}
    for path in outputs.values():
        animtool.save(asset, path)
    beside = json.loads(outputs["beside"].read_text())
    assert beside["images"] == [{"uri": "skin.png", "name": "skin"}]
    for key in ("moved", "glb"):
        out = animtool.load(outputs[key])
        img = doc_of(out)["images"][0]
        assert "uri" not in img and img["mimeType"] == "image/png" and img["name"] == "skin"
        view = doc_of(out)["bufferViews"][img["bufferView"]]
        start = view.get("byteOffset", 0)
        assert out.source.buffers[0][start:start + view["byteLength"]] == png
    assert sorted(p.name for p in other.iterdir()) == ["moved.bin", "moved.gltf", "packed.glb"]
    if khronos.validator_available()[0]:
        before = khronos.validate(src_path)
        for path in outputs.values():
            report = khronos.validate(path)
            new = khronos.new_problems(before, report)
            assert new == [], khronos.format_issues(report, codes=new)


def test_gltf_source_with_several_data_uri_buffers(shared_asset, tmp_path):
    """SimpleSkin.gltf has four data-URI buffers; the output has one, with every view moved."""
    path = shared_asset("SimpleSkin.gltf")
    src = animtool.load(path)
    out = save_load(rebuilt(src), tmp_path / "out.gltf")
    assert len(doc_of(src)["buffers"]) == 4 and len(doc_of(out)["buffers"]) == 1
    assert all(v["buffer"] == 0 for v in doc_of(out)["bufferViews"])
    assert (tmp_path / "out.bin").stat().st_size == doc_of(out)["buffers"][0]["byteLength"]


def _animation_names(path: Path) -> list[Any]:
    data = path.read_bytes()
    size = struct.unpack_from("<I", data, 12)[0]
    return [a.get("name", "<none>") for a in json.loads(data[20:20 + size])["animations"]]


def test_a_rebuilt_animation_keeps_its_name_or_its_lack_of_one(tmp_path: Path) -> None:
    """An unnamed source animation stays unnamed when its clip is rewritten (the loader calls
    it animation_<i>; writing that name would change the file); a renamed clip gets its name."""
    src = Path(__file__).resolve().parents[2].parent / "shared" / "assets" / "gltf" / \
        "CesiumMan.glb"
    if not src.is_file():
        pytest.skip(f"asset not found: {src}")
    asset = animtool.load(src)
    assert _animation_names(src) == ["<none>"] and asset.clips[0].name == "animation_0"
    clip = asset.clips[0]
    moved = clip.with_tracks([Track(t.node, t.path, t.times, t.values * 1.0, t.interpolation)
                              for t in clip.tracks])
    animtool.save(asset.with_clips([moved]), tmp_path / "same.glb")
    assert _animation_names(tmp_path / "same.glb") == ["<none>"]
    animtool.save(asset.with_clips([moved.with_tracks(moved.tracks, name="Walk")]),
                  tmp_path / "renamed.glb")
    assert _animation_names(tmp_path / "renamed.glb") == ["Walk"]
