"""``animtool compress``: options, reports, one-line errors with exit 2, and the written file.

Most tests run on the repo's own ``sample_assets/humanoid.glb`` (four clips, 1.75 m), so they
need no shared assets; a few use the shared ones through the ``shared_gltf`` fixture.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import animtool
from animtool.metrics import clip_error

REPO = Path(__file__).resolve().parents[2]
HUMANOID = REPO / "sample_assets" / "humanoid.glb"
HUMANOID_GLTF = REPO / "sample_assets" / "humanoid.gltf"
CLIP_KEYS = {"name", "keys_before", "keys_after", "bytes_before", "bytes_after", "max_error",
             "p99_error", "stages", "kept_original"}


@pytest.fixture
def humanoid() -> Path:
    if not HUMANOID.is_file():
        pytest.skip(f"sample asset missing: {HUMANOID}")
    return HUMANOID


def _assert_one_line_exit_2(res, *needles: str) -> None:
    assert res.code == 2, (res.code, res.out, res.err)
    assert res.out == ""
    lines = res.err.strip().splitlines()
    assert len(lines) == 1, res.err
    assert lines[0].startswith("animtool: error: "), lines[0]
    assert "Traceback" not in res.err
    for needle in needles:
        assert needle in lines[0], lines[0]


def _nothing_written(folder: Path, before: set[Path]) -> None:
    assert set(folder.iterdir()) == before, sorted(set(folder.iterdir()) - before)


# ---------------------------------------------------------------------------- bad options
@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("--max-error", "fast"), "'fast'"),
        (("--max-error", "-1mm"), "-1mm"),
        (("--max-error", "0"), "positive"),
        (("--max-error", "1 parsec"), "parsec"),
        (("--max-error", "nan"), "nan"),
        (("--rotation-bits", "12"), "12"),
        (("--rotation-bits", "0"), "0"),
        (("--rotation-bits", "eight"), "eight"),
        (("--shell", "0"), "positive"),
        (("--weights-tolerance", "0"), "0"),
        (("--weights-tolerance", "-1"), "-1"),
        (("--format", "yaml"), "yaml"),
    ],
)
def test_bad_options_exit_2_and_write_nothing(run, humanoid: Path, tmp_path: Path, args,
                                              needle: str) -> None:
    out = tmp_path / "out.glb"
    before = set(tmp_path.iterdir())
    res = run("compress", humanoid, "-o", out, *args)
    _assert_one_line_exit_2(res, needle)
    assert not out.exists()
    _nothing_written(tmp_path, before)


def test_rotation_bits_message(run, humanoid: Path, tmp_path: Path) -> None:
    res = run("compress", humanoid, "-o", tmp_path / "out.glb", "--rotation-bits", "12")
    _assert_one_line_exit_2(res, "--rotation-bits", "expected 8, 16 or 32", "got 12")


def test_max_error_message(run, humanoid: Path, tmp_path: Path) -> None:
    res = run("compress", humanoid, "-o", tmp_path / "out.glb", "--max-error", "fast")
    _assert_one_line_exit_2(res, "--max-error", "0.1mm")


def test_output_suffix_and_overwrite_guard(run, humanoid: Path, tmp_path: Path) -> None:
    _assert_one_line_exit_2(run("compress", humanoid, "-o", tmp_path / "out.fbx"), ".glb")
    copy = tmp_path / "h.glb"
    shutil.copy(humanoid, copy)
    before = copy.read_bytes()
    _assert_one_line_exit_2(run("compress", copy, "-o", copy), "overwrite")
    assert copy.read_bytes() == before


# ---------------------------------------------------------------------------- bad input
def test_truncated_glb_exit_2(run, humanoid: Path, tmp_path: Path) -> None:
    data = humanoid.read_bytes()
    bad = tmp_path / "cut.glb"
    bad.write_bytes(data[: len(data) // 2])
    before = set(tmp_path.iterdir())
    res = run("compress", bad, "-o", tmp_path / "out.glb")
    _assert_one_line_exit_2(res, "truncated")
    _nothing_written(tmp_path, before)


def test_accessor_out_of_range_exit_2(run, tmp_path: Path) -> None:
    if not HUMANOID_GLTF.is_file():
        pytest.skip(f"sample asset missing: {HUMANOID_GLTF}")
    doc = json.loads(HUMANOID_GLTF.read_text())
    shutil.copy(HUMANOID_GLTF.with_suffix(".bin"), tmp_path / "humanoid.bin")
    doc["animations"][0]["samplers"][0]["output"] = len(doc["accessors"]) + 5
    bad = tmp_path / "bad.gltf"
    bad.write_text(json.dumps(doc))
    before = set(tmp_path.iterdir())
    res = run("compress", bad, "-o", tmp_path / "out.glb")
    _assert_one_line_exit_2(res, "/animations/0/samplers/0/output")
    _nothing_written(tmp_path, before)


def test_not_gltf_and_missing_input(run, tmp_path: Path) -> None:
    bad = tmp_path / "notes.glb"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n not a model")
    _assert_one_line_exit_2(run("compress", bad, "-o", tmp_path / "out.glb"))
    _assert_one_line_exit_2(run("compress", tmp_path / "nope.glb", "-o", tmp_path / "o.glb"),
                            "does not exist")
    assert not (tmp_path / "out.glb").exists() and not (tmp_path / "o.glb").exists()


# ---------------------------------------------------------------------------- reports
def test_json_report_and_file(run, humanoid: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    report = tmp_path / "report.json"
    res = run("compress", humanoid, "-o", out, "--format", "json", "--report", report)
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert json.loads(report.read_text()) == data
    assert data["input"] == str(humanoid) and data["output"] == str(out)
    names = [c.name for c in animtool.load(humanoid).clips]
    assert [c["name"] for c in data["clips"]] == names == ["Idle", "Walk", "Run", "TurnLeft"]
    assert data["max_error"] == pytest.approx(1e-4 * data["rig_height"], rel=1e-12)
    for c in data["clips"]:
        assert CLIP_KEYS <= set(c), set(c) ^ CLIP_KEYS
        assert isinstance(c["stages"], list)
        assert 0 <= c["p99_error"] <= c["max_error"] <= data["max_error"]
        assert 0 < c["keys_after"] <= c["keys_before"]
        assert 0 < c["bytes_after"] <= c["bytes_before"]
    assert data["bytes_before"] == sum(c["bytes_before"] for c in data["clips"])
    assert data["bytes_after"] == sum(c["bytes_after"] for c in data["clips"])
    assert data["bytes_after"] < data["bytes_before"]


def test_text_output_mentions_each_clip(run, humanoid: Path, tmp_path: Path) -> None:
    report = tmp_path / "r.json"
    res = run("compress", humanoid, "-o", tmp_path / "out.glb", "--report", report)
    assert res.code == 0, res.err
    for name in ("Idle", "Walk", "Run", "TurnLeft"):
        assert name in res.out
    assert "animation bytes" in res.out
    data = json.loads(report.read_text())  # the report file is JSON whatever --format says
    assert [c["name"] for c in data["clips"]] == ["Idle", "Walk", "Run", "TurnLeft"]


def test_written_file_within_bound(run, humanoid: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("compress", humanoid, "-o", out, "--format", "json", "--max-error", "0.5mm",
              "--rotation-bits", "16")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert data["max_error"] == pytest.approx(5e-4)
    original = animtool.load(humanoid)
    loaded = animtool.load(out)
    for oc, lc in zip(original.clips, loaded.clips, strict=True):
        err = clip_error(original.scene, oc, lc, shell=data["shell"],
                         default_weights=original.default_weights)
        assert err.max <= 5e-4 * (1 + 1e-9), (oc.name, err.max)
        assert (lc.start, lc.end) == (oc.start, oc.end)
        for tr in lc.tracks:
            if tr.path == "rotation":
                assert tr.output_format.component_type in (5122, 5126)  # no BYTE with 16


def test_gltf_output_with_bin(run, humanoid: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.gltf"
    res = run("compress", humanoid, "-o", out, "--keep-constant", "--format", "json")
    assert res.code == 0, res.err
    assert (tmp_path / "out.bin").is_file()
    loaded = animtool.load(out)
    original = animtool.load(humanoid)
    for oc, lc in zip(original.clips, loaded.clips, strict=True):
        # --keep-constant keeps every animated channel
        assert {(t.node, t.path) for t in lc.tracks} == {(t.node, t.path) for t in oc.tracks}


def test_in_place(run, humanoid: Path, tmp_path: Path) -> None:
    copy = tmp_path / "h.glb"
    shutil.copy(humanoid, copy)
    res = run("compress", copy, "-o", copy, "--in-place", "--format", "json")
    assert res.code == 0, res.err
    assert copy.stat().st_size < humanoid.stat().st_size
    assert [c.name for c in animtool.load(copy).clips] == ["Idle", "Walk", "Run", "TurnLeft"]


def test_help_states_defaults_units_and_ranges(run) -> None:
    res = run("compress", "--help")
    assert res.code == 0
    text = " ".join(res.out.split())
    assert "0.01%" in text and "rig height" in text
    assert "--rotation-bits" in text and "8, 16 or 32" in text
    assert "--weights-tolerance" in text and "0.001" in text
    assert text.count("Range") >= 3


def test_shared_asset_json(run, shared_gltf: Path, tmp_path: Path) -> None:
    src = shared_gltf / "Fox.glb"
    res = run("compress", src, "-o", tmp_path / "fox.glb", "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert [c["name"] for c in data["clips"]] == ["Survey", "Walk", "Run"]
    assert data["rig_height"] > 10  # Fox is authored about 100 units tall: the bound scales
    assert data["max_error"] == pytest.approx(1e-4 * data["rig_height"])


def test_rotation_bits_32_keeps_float_rotations_as_the_library_does(run, humanoid: Path,
                                                                    tmp_path: Path) -> None:
    """The library, the pipeline and the command take the same values (issue 15's drift):
    --rotation-bits 32 writes every rotation output as FLOAT (read from the GLB's JSON)."""
    import struct

    from animtool import pipeline as pl

    out = tmp_path / "out.glb"
    res = run("compress", humanoid, "-o", out, "--rotation-bits", "32")
    assert res.code == 0, res.err
    assert pl.from_passes([("compress", {"rotation_bits": 32})]).steps[0].options.rotation_bits \
        == 32
    data = out.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    types = {doc["accessors"][a["samplers"][c["sampler"]]["output"]]["componentType"]
             for a in doc["animations"] for c in a["channels"] if c["target"]["path"] == "rotation"}
    assert types == {5126}, types
