"""Round trips of every shared glTF asset through animtool.load / animtool.save.

Each asset is written four ways: unchanged and with every clip rebuilt
(``with_tracks(list(c.tracks))`` makes new Clip objects, so the writer rebuilds the animations),
each as ``.glb`` and as ``.gltf`` + ``.bin``.
"""

from __future__ import annotations

import copy
import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import khronos
import numpy as np
import pytest

import animtool
from animtool.io.accessors import AccessorReader

ASSETS = Path(__file__).resolve().parents[2].parent / "shared" / "assets"
GLTF_DIR = ASSETS / "gltf"
ASSET_FILES = sorted(p for p in GLTF_DIR.glob("**/*.gl*") if p.suffix in (".glb", ".gltf"))
ASSET_PARAMS = (
    [pytest.param(p, id=str(p.relative_to(GLTF_DIR))) for p in ASSET_FILES]
    or [pytest.param(None, id="no-assets",
                     marks=pytest.mark.skip(reason=f"no shared glTF assets under {GLTF_DIR}"))]
)
VARIANTS = ["same.glb", "same.gltf", "modified.glb", "modified.gltf"]
UNCHANGED = [v for v in VARIANTS if v.startswith("same")]
MODIFIED = [v for v in VARIANTS if v.startswith("modified")]
GLTF_VARIANTS = [v for v in VARIANTS if v.endswith(".gltf")]


@dataclass
class RoundTrip:
    src_path: Path
    out_dir: Path
    source: animtool.Asset
    written: dict[str, list[Path]]
    loaded: dict[str, animtool.Asset] = field(default_factory=dict)
    reports: dict[str, Any] = field(default_factory=dict)

    def out(self, variant: str) -> animtool.Asset:
        if variant not in self.loaded:
            self.loaded[variant] = animtool.load(self.out_dir / variant)
        return self.loaded[variant]

    def report(self, key: str) -> Any:
        if key not in self.reports:
            path = self.src_path if key == "input" else self.out_dir / key
            self.reports[key] = khronos.validate(path)
        return self.reports[key]


@pytest.fixture(scope="module", params=ASSET_PARAMS)
def rt(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> RoundTrip:
    src_path: Path = request.param
    out_dir = tmp_path_factory.mktemp(src_path.stem.replace(" ", "_"))
    source = animtool.load(src_path)
    modified = source.with_clips([c.with_tracks(list(c.tracks)) for c in source.clips])
    written = {}
    for variant in VARIANTS:
        asset = source if variant.startswith("same") else modified
        written[variant] = animtool.save(asset, out_dir / variant)
    return RoundTrip(src_path, out_dir, source, written)


def doc_of(asset: animtool.Asset) -> dict[str, Any]:
    return asset.source.document


def reader_of(asset: animtool.Asset) -> AccessorReader:
    return AccessorReader(asset.source.document, asset.source.buffers)


def canon(obj: Any) -> str:
    """Canonical JSON text: tells 1 from 1.0 from true, unlike == on dicts."""
    return json.dumps(obj, sort_keys=True, ensure_ascii=False)


def animation_accessors(doc: dict[str, Any]) -> set[int]:
    return {s[k] for a in doc.get("animations", []) for s in a.get("samplers", [])
            for k in ("input", "output") if k in s}


def mesh_skin_refs(doc: dict[str, Any]) -> dict[tuple[Any, ...], int]:
    """Every accessor reference outside animations, keyed by where it sits in the JSON."""
    refs: dict[tuple[Any, ...], int] = {}
    for mi, mesh in enumerate(doc.get("meshes", [])):
        for pi, prim in enumerate(mesh.get("primitives", [])):
            for name, index in prim.get("attributes", {}).items():
                refs[("meshes", mi, pi, "attributes", name)] = index
            if "indices" in prim:
                refs[("meshes", mi, pi, "indices")] = prim["indices"]
            for ti, target in enumerate(prim.get("targets", [])):
                for name, index in target.items():
                    refs[("meshes", mi, pi, "targets", ti, name)] = index
    for si, skin in enumerate(doc.get("skins", [])):
        if "inverseBindMatrices" in skin:
            refs[("skins", si, "inverseBindMatrices")] = skin["inverseBindMatrices"]
    return refs


def sample_times(times: np.ndarray) -> np.ndarray:
    """Key times, midpoints between keys, and times before and after the range."""
    mids = (times[:-1] + times[1:]) / 2
    outside = [times[0] - 1.0, times[0] - 1e-3, times[-1] + 1e-3, times[-1] + 1.0]
    return np.concatenate([times, mids, outside])


# ---------------------------------------------------------------------------- (a) sampling
@pytest.mark.parametrize("variant", VARIANTS)
def test_tracks_sample_bit_identically(rt, variant):
    out = rt.out(variant)
    assert [c.name for c in out.clips] == [c.name for c in rt.source.clips]
    for c_in, c_out in zip(rt.source.clips, out.clips, strict=True):
        assert len(c_out.tracks) == len(c_in.tracks), c_in.name
        for k, (a, b) in enumerate(zip(c_in.tracks, c_out.tracks, strict=True)):
            where = f"{c_in.name} track {k} ({a.path} of node {a.node})"
            assert (b.node, b.path, b.interpolation) == (a.node, a.path, a.interpolation), where
            assert b.output_format == a.output_format, where
            assert np.array_equal(b.times, a.times), where
            assert np.array_equal(b.values, a.values), where
            t = sample_times(a.times)
            assert np.array_equal(b.sample(t), a.sample(t)), where
        t = sample_times(c_in.key_times()) if c_in.tracks else np.zeros(1)
        for skel_in, skel_out in [(rt.source.scene, out.scene),
                                  *zip(rt.source.skeletons, out.skeletons, strict=True)]:
            p_in, p_out = c_in.sample(skel_in, t), c_out.sample(skel_out, t)
            for name in ("translation", "rotation", "scale"):
                assert np.array_equal(getattr(p_out, name), getattr(p_in, name)), (c_in.name,
                                                                                    name)


# ---------------------------------------------------------------------------- (b) accessors
def _assert_same_accessor(src: animtool.Asset, out: animtool.Asset, i: int, j: int,
                          keys_may_differ: tuple[str, ...]) -> None:
    a, b = reader_of(src).read_raw(i), reader_of(out).read_raw(j)
    assert b.dtype == a.dtype and b.shape == a.shape, (i, j)
    assert b.tobytes() == a.tobytes(), f"accessor {i} -> {j} data differs"
    ja = {k: v for k, v in doc_of(src)["accessors"][i].items() if k not in keys_may_differ}
    jb = {k: v for k, v in doc_of(out)["accessors"][j].items() if k not in keys_may_differ}
    assert canon(jb) == canon(ja), f"accessor {i} -> {j} JSON differs"


@pytest.mark.parametrize("variant", UNCHANGED)
def test_non_animation_accessors_identical_unchanged(rt, variant):
    src, out = rt.source, rt.out(variant)
    d_in, d_out = doc_of(src), doc_of(out)
    assert len(d_out.get("accessors", [])) == len(d_in.get("accessors", []))
    assert animation_accessors(d_out) == animation_accessors(d_in)
    anim = animation_accessors(d_in)
    for i in range(len(d_in.get("accessors", []))):
        if i not in anim:
            _assert_same_accessor(src, out, i, i, ())
    assert mesh_skin_refs(d_out) == mesh_skin_refs(d_in)


@pytest.mark.parametrize("variant", MODIFIED)
def test_non_animation_accessors_identical_modified(rt, variant):
    src, out = rt.source, rt.out(variant)
    d_in, d_out = doc_of(src), doc_of(out)
    refs_in, refs_out = mesh_skin_refs(d_in), mesh_skin_refs(d_out)
    assert refs_out.keys() == refs_in.keys()
    for where, i in refs_in.items():
        _assert_same_accessor(src, out, i, refs_out[where], ("bufferView",))
    # the same sharing of accessors between meshes and skins
    pairs = {(refs_in[w], refs_out[w]) for w in refs_in}
    assert len({i for i, _ in pairs}) == len(pairs) == len({j for _, j in pairs})
    # and nothing else: every output accessor is a mesh/skin one or used by an animation
    anim_out = animation_accessors(d_out)
    everything = set(range(len(d_out.get("accessors", []))))
    assert everything == set(refs_out.values()) | anim_out
    assert not anim_out & set(refs_out.values())


@pytest.mark.parametrize("variant", VARIANTS)
def test_images_identical(rt, variant):
    src, out = rt.source, rt.out(variant)

    def image_bytes(asset: animtool.Asset, i: int) -> bytes | None:
        img = doc_of(asset)["images"][i]
        if "bufferView" in img:
            view = doc_of(asset)["bufferViews"][img["bufferView"]]
            data = asset.source.buffers[view.get("buffer", 0)]
            start = view.get("byteOffset", 0)
            return bytes(data[start:start + view["byteLength"]])
        path = asset.source.base_dir / img["uri"]
        return path.read_bytes() if path.is_file() else None

    images = doc_of(src).get("images", [])
    assert len(doc_of(out).get("images", [])) == len(images)
    for i, img in enumerate(images):
        assert image_bytes(out, i) == image_bytes(src, i), f"image {i}"
        if "mimeType" in img:
            assert doc_of(out)["images"][i]["mimeType"] == img["mimeType"]


# ---------------------------------------------------------------------------- (c) validator
@khronos.requires_validator
@pytest.mark.parametrize("variant", VARIANTS)
def test_validator_finds_nothing_new(rt, variant):
    before, after = rt.report("input"), rt.report(variant)
    new = khronos.new_problems(before, after)
    assert not new, khronos.format_issues(after, codes=new)
    assert after["issues"]["truncated"] is False


@khronos.requires_validator
def test_interpolation_test_missing_image_is_not_new(gltf_assets, tmp_path):
    """The input already reports l.jpg as an IO error; so does every output, once."""
    src_path = gltf_assets / "InterpolationTest" / "interpolation_test.gltf"
    if not src_path.is_file():
        pytest.skip(f"shared asset missing: {src_path}")
    before = khronos.validate(src_path)
    assert khronos.issue_codes(before, severities=(khronos.ERROR,))["IO_ERROR"] == 1
    asset = animtool.load(src_path)
    out = tmp_path / "interp.glb"
    animtool.save(asset.with_clips([c.with_tracks(list(c.tracks)) for c in asset.clips]), out)
    after = khronos.validate(out)
    assert khronos.new_problems(before, after) == []
    assert khronos.issue_codes(after, severities=(khronos.ERROR,))["IO_ERROR"] == 1


# ---------------------------------------------------------------------------- (d) JSON
REBUILT_TOP = ("buffers", "bufferViews", "accessors", "animations")
IMAGE_STORAGE = ("uri", "bufferView", "mimeType")


def comparable_json(doc: dict[str, Any], drop_accessor_refs: bool = False) -> dict[str, Any]:
    """``doc`` without the parts the writer rebuilds (and, when animation accessors were
    dropped, without the renumbered mesh/skin accessor indices)."""
    d = copy.deepcopy(doc)
    for key in REBUILT_TOP:
        d.pop(key, None)
    for img in d.get("images", []):
        for key in IMAGE_STORAGE:
            img.pop(key, None)
    if drop_accessor_refs:
        for where in mesh_skin_refs(d):
            _set_ref(d, where, None)
    return d


def _set_ref(doc: dict[str, Any], where: tuple[Any, ...], value: Any) -> None:
    if where[0] == "meshes":
        holder: Any = doc["meshes"][where[1]]["primitives"][where[2]]
        rest = where[3:]
    else:
        holder = doc["skins"][where[1]]
        rest = where[2:]
    for step in rest[:-1]:
        holder = holder[step]
    holder[rest[-1]] = value


def written_json(path: Path) -> dict[str, Any]:
    """The output JSON as written, parsed without animtool."""
    data = path.read_bytes()
    if data[:4] == b"glTF":
        length = int.from_bytes(data[12:16], "little")
        return json.loads(data[20:20 + length])
    return json.loads(data)


@pytest.mark.parametrize("variant", VARIANTS)
def test_json_preserved(rt, variant):
    d_in, d_out = doc_of(rt.source), written_json(rt.out_dir / variant)
    modified = variant.startswith("modified")
    assert canon(comparable_json(d_out, modified)) == canon(comparable_json(d_in, modified))
    assert d_out["asset"] == d_in["asset"]


def test_asset_block_and_fox_copyright_survive(rt):
    d_in = doc_of(rt.source)
    for variant in VARIANTS:
        d_out = written_json(rt.out_dir / variant)
        for key in ("copyright", "generator", "version", "minVersion", "extras", "extensions"):
            assert d_out["asset"].get(key) == d_in["asset"].get(key), (variant, key)
    if rt.src_path.name == "Fox.glb":
        assert "CC-BY 4.0" in d_in["asset"]["copyright"]


@pytest.mark.parametrize("variant", VARIANTS)
def test_buffer_views_of_kept_data_preserved(rt, variant):
    """Kept views keep their fields (byteStride, target, name, extras); only where they sit
    in the buffer may change."""
    d_in, d_out = doc_of(rt.source), doc_of(rt.out(variant))
    refs_in, refs_out = mesh_skin_refs(d_in), mesh_skin_refs(d_out)
    for where, i in refs_in.items():
        acc_in, acc_out = d_in["accessors"][i], d_out["accessors"][refs_out[where]]
        if "bufferView" not in acc_in:
            assert "bufferView" not in acc_out
            continue
        v_in = d_in["bufferViews"][acc_in["bufferView"]]
        v_out = d_out["bufferViews"][acc_out["bufferView"]]
        strip = ("buffer", "byteOffset")
        assert canon({k: v for k, v in v_out.items() if k not in strip}) == canon(
            {k: v for k, v in v_in.items() if k not in strip}), where
        # the accessor keeps the alignment its components need
        size = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}[acc_out["componentType"]]
        assert (v_out.get("byteOffset", 0) + acc_out.get("byteOffset", 0)) % size == 0


# ---------------------------------------------------------------------------- (e) animations
@pytest.mark.parametrize("variant", UNCHANGED)
def test_unchanged_animation_json_identical(rt, variant):
    d_in, d_out = doc_of(rt.source), written_json(rt.out_dir / variant)
    assert canon(d_out.get("animations")) == canon(d_in.get("animations"))
    for i in animation_accessors(d_in):
        assert canon(d_out["accessors"][i]) == canon(d_in["accessors"][i]), i
        a = reader_of(rt.source).read_raw(i)
        b = reader_of(rt.out(variant)).read_raw(i)
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), i


# ---------------------------------------------------------------------------- (f) .gltf + .bin
@pytest.mark.parametrize("variant", GLTF_VARIANTS)
def test_gltf_output_has_bin_beside_it(rt, variant, tmp_path):
    path = rt.out_dir / variant
    d_out = written_json(path)
    buffers = d_out.get("buffers", [])
    if not buffers:
        assert rt.written[variant] == [path]
        return
    assert len(buffers) == 1
    bin_path = path.with_suffix(".bin")
    assert buffers[0]["uri"] == bin_path.name
    assert bin_path.is_file() and bin_path.parent == path.parent
    assert set(rt.written[variant]) == {path, bin_path}
    assert bin_path.stat().st_size >= buffers[0]["byteLength"]
    assert bin_path.stat().st_size - buffers[0]["byteLength"] < 4
    # the pair is self-contained: moved elsewhere, it still loads
    moved = tmp_path / "moved"
    moved.mkdir()
    shutil.copy(path, moved / path.name)
    shutil.copy(bin_path, moved / bin_path.name)
    again = animtool.load(moved / path.name)
    assert [c.name for c in again.clips] == [c.name for c in rt.source.clips]
    assert len(again.source.buffer_files) == 1


# ---------------------------------------------------------------------------- (g) min/max
@pytest.mark.parametrize("variant", MODIFIED)
def test_rebuilt_animation_accessors_have_min_max(rt, variant):
    d_out = doc_of(rt.out(variant))
    r = reader_of(rt.out(variant))
    for ai, anim in enumerate(d_out.get("animations", [])):
        for si, sampler in enumerate(anim["samplers"]):
            for key in ("input", "output"):
                acc = d_out["accessors"][sampler[key]]
                assert "min" in acc and "max" in acc, (ai, si, key)
                raw = r.read_raw(sampler[key])
                assert acc["min"] == raw.min(axis=0).tolist(), (ai, si, key)
                assert acc["max"] == raw.max(axis=0).tolist(), (ai, si, key)
            assert d_out["accessors"][sampler["input"]]["componentType"] == 5126


# ---------------------------------------------------------------------------- extras, in code
def _decorate(doc: dict[str, Any]) -> dict[str, Any]:
    """Extras, empty objects and non-ASCII text in every corner a lossless writer must keep."""
    doc = copy.deepcopy(doc)
    doc["asset"].update(copyright="© 2024 Zoë Ångström, CC-BY 4.0", generator="hand-made",
                        extras={})
    doc["extras"] = {"pipeline": {"steps": [1, 2.5, True, None, {}, []], "empty": {}}}
    doc["extensions"] = {}
    doc["scenes"][0].update(name="Szene", extras={"ünï": "cödé"})
    for node in doc["nodes"]:
        node["extras"] = {}
    doc["nodes"][1]["extras"] = {"ik": {"chain": [1, 2], "weight": 1.0}}
    doc["meshes"][0]["extras"] = {"lod": 0}
    doc["meshes"][0]["primitives"][0]["extras"] = {}
    doc["materials"] = [{}]
    doc["meshes"][0]["primitives"][0]["material"] = 0
    doc["samplers"] = [{}]
    doc["skins"][0].update(name="Armature", extras={"rig": "v2"})
    doc["accessors"][0].update(name="positions", extras={"quantized": False})
    doc["bufferViews"][0].update(name="vertex data", extras={})
    doc["buffers"][0].update(name="main", extras={"packed": True})
    doc["animations"][0]["extras"] = {"fps": 30, "loop": True, "markers": {}}
    doc["animations"][1]["extras"] = {}
    return doc


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
@pytest.mark.parametrize("modify", [False, True], ids=["unchanged", "modified"])
def test_extras_and_empty_objects_survive(tools, tmp_path, suffix, modify):
    doc, binary, _ = tools.make_rig()
    src_dir = tmp_path / "src"
    src_dir.mkdir()
    src = tools.write_gltf(src_dir / "rig.gltf", _decorate(doc), binary, bin_name="rig.bin")
    source = animtool.load(src)
    asset = source.with_clips([c.with_tracks(list(c.tracks)) for c in source.clips]) if modify \
        else source
    out = tmp_path / f"out{suffix}"
    animtool.save(asset, out)
    d_in, d_out = json.loads(src.read_text(encoding="utf-8")), written_json(out)
    assert canon(comparable_json(d_out, modify)) == canon(comparable_json(d_in, modify))
    assert d_out["asset"]["copyright"] == "© 2024 Zoë Ångström, CC-BY 4.0"
    assert d_out["extras"]["pipeline"]["empty"] == {} and d_out["extensions"] == {}
    assert d_out["materials"] == [{}] and d_out["samplers"] == [{}]
    assert {k: d_out["buffers"][0].get(k) for k in ("name", "extras")} == {
        "name": "main", "extras": {"packed": True}}
    assert [a.get("extras") for a in d_out["animations"]] == [
        {"fps": 30, "loop": True, "markers": {}}, {}]
    assert [a["name"] for a in d_out["animations"]] == ["Wave", "Hop"]
    if not modify:
        assert canon(d_out["animations"]) == canon(d_in["animations"])
    again = animtool.load(out)
    assert again.node_names == source.node_names
