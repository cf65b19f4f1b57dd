"""The validate verdicts of issue 21 item 4, each on a file built here, against the glTF 2.0 spec
and the Khronos glTF-Validator (when installed), and the loader on the same files.

1. an unused accessor of count 2^31 without bufferView is valid (Khronos: UNUSED_OBJECT, info);
2. a buffer data URI of media type ``text/plain`` is invalid (BUFFER_DATA_URI_MIME_TYPE_INVALID);
3. a channel path ``"position"`` is valid JSON Schema (any string), Khronos warns
   (VALUE_NOT_IN_LIST) and players ignore the channel;
4. indices written ``1.0`` are integers in JSON Schema (draft 2020-12); Khronos accepts them.
"""

from __future__ import annotations

import logging
from pathlib import Path

import khronos
import numpy as np
import pytest
from validate.corpus import CASE_BY_NAME, build_case, make_rig

from animtool.errors import InputError
from animtool.io import load, load_bytes
from animtool.validate import (
    ERROR,
    INFO,
    WARNING,
    Issue,
    validate_asset,
    validate_bytes,
    validate_file,
)

# case -> (code, severity, pointer) animtool must report; None: no issue at all
VERDICTS = {
    "accessor_unused_count_2_31": ("UNUSED_OBJECT", INFO, "/accessors/17"),
    "data_uri_text_plain": ("BUFFER_DATA_URI_MIME_TYPE_INVALID", ERROR, "/buffers/0/uri"),
    "path_position": ("ANIMATION_PATH_INVALID", WARNING, "/animations/1/channels/0/target/path"),
    "indices_written_as_floats": None,
}


def _severities(issues: list[Issue]) -> tuple[int, int, int]:
    """(errors, warnings, infos): hints are Khronos' style advice, not verdicts."""
    return tuple(sum(i.severity == s for i in issues) for s in (ERROR, WARNING, INFO))


@pytest.mark.parametrize("name", VERDICTS)
def test_verdict(name: str, tmp_path: Path):
    issues = validate_file(build_case(CASE_BY_NAME[name], tmp_path))
    expected = VERDICTS[name]
    if expected is None:
        assert issues == []
    else:
        assert [(i.code, i.severity, i.pointer) for i in issues] == [expected]


@khronos.requires_validator
@pytest.mark.parametrize("name", VERDICTS)
def test_severities_match_khronos(name: str, tmp_path: Path):
    path = build_case(CASE_BY_NAME[name], tmp_path)
    report = khronos.validate(path)["issues"]
    theirs = (report["numErrors"], report["numWarnings"], report["numInfos"])
    assert _severities(validate_file(path)) == theirs, khronos.format_issues(
        report, severities=(0, 1, 2))


@pytest.mark.parametrize("name", VERDICTS)
def test_validate_asset_agrees_on_the_files_the_loader_reads(name: str, tmp_path: Path):
    path = build_case(CASE_BY_NAME[name], tmp_path)
    assert validate_asset(load(path)) == validate_file(path)


def test_a_used_accessor_beyond_the_read_limit_is_still_an_error():
    """Valid glTF, but more than animtool reads: the loader refuses it, so validate errors."""
    rig = make_rig()
    rig.doc["accessors"].append({"componentType": 5126, "type": "MAT4", "count": 1 << 31})
    rig.doc["skins"][0]["inverseBindMatrices"] = len(rig.doc["accessors"]) - 1
    issues = validate_bytes(rig.glb())
    assert ("ACCESSOR_INVALID", ERROR, "/accessors/17/count") in [
        (i.code, i.severity, i.pointer) for i in issues]
    with pytest.raises(InputError):
        load_bytes(rig.glb())


@pytest.mark.parametrize(("path", "pointer"), [
    (None, "/animations/1/channels/0/target"), (7, "/animations/1/channels/0/target/path")])
def test_a_missing_or_non_string_path_is_an_error(path: object, pointer: str):
    rig = make_rig()
    target = rig.doc["animations"][1]["channels"][0]["target"]
    if path is None:
        del target["path"]
    else:
        target["path"] = path
    issues = validate_bytes(rig.glb())
    assert [(i.code, i.severity, i.pointer) for i in issues] == [
        ("TYPE_MISMATCH", ERROR, pointer)]
    with pytest.raises(InputError, match=r"target\.path"):
        load_bytes(rig.glb())


# ---------------------------------------------------------------------------- the loader
@pytest.mark.parametrize("name", VERDICTS)
def test_the_loader_reads_every_file(name: str, tmp_path: Path):
    asset = load(build_case(CASE_BY_NAME[name], tmp_path))
    assert [c.name for c in asset.clips] == ["Wave", "Hop", "Blink", "Swing"]


def test_the_loader_ignores_an_unknown_path_with_a_warning(tmp_path: Path,
                                                         caplog: pytest.LogCaptureFixture):
    clean = load_bytes(make_rig().glb())
    with caplog.at_level(logging.WARNING, logger="animtool.io.gltf"):
        asset = load(build_case(CASE_BY_NAME["path_position"], tmp_path))
    (record,) = caplog.records
    assert "/animations/1/channels/0" in record.getMessage()
    assert "'position'" in record.getMessage()
    hop = {c.name: c for c in asset.clips}["Hop"]
    assert len(hop.tracks) == len({c.name: c for c in clean.clips}["Hop"].tracks) - 1


def test_the_loader_reads_float_indices_as_the_integers_they_are(tmp_path: Path):
    clean = load_bytes(make_rig().glb())
    asset = load(build_case(CASE_BY_NAME["indices_written_as_floats"], tmp_path))
    for sk, sk0 in zip(asset.skeletons, clean.skeletons, strict=True):
        assert np.array_equal(sk.parents, sk0.parents) and sk.names == sk0.names
    for clip, clip0 in zip(asset.clips, clean.clips, strict=True):
        for tr, tr0 in zip(clip.tracks, clip0.tracks, strict=True):
            assert (tr.node, tr.path) == (tr0.node, tr0.path)
            assert type(tr.node) is int
            assert np.array_equal(tr.times, tr0.times) and np.array_equal(tr.values, tr0.values)
