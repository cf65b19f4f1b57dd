"""Prove the Khronos glTF-Validator harness (tests/khronos.py) works."""

from __future__ import annotations

import json
from pathlib import Path

import khronos
import pytest

SHARED_ASSETS = Path(__file__).resolve().parents[1].parent / "shared" / "assets"
FOX = SHARED_ASSETS / "gltf" / "Fox.glb"


def _write_gltf(path: Path, doc: dict) -> Path:
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def _report(*messages: tuple[str, int, str]) -> dict:
    """A minimal report in the validator's shape, for testing the pure helpers."""
    return {
        "issues": {
            "messages": [
                {"code": code, "message": "", "severity": severity, "pointer": pointer}
                for code, severity, pointer in messages
            ]
        }
    }


@khronos.requires_validator
def test_fox_has_no_errors():
    if not FOX.is_file():
        pytest.skip(f"shared asset missing: {FOX}")
    report = khronos.validate(FOX)
    assert report["issues"]["numErrors"] == 0, khronos.format_issues(report)
    assert not khronos.issue_codes(report, severities=(khronos.ERROR,))
    assert report["issues"]["truncated"] is False
    assert report["info"]["hasSkins"] is True
    assert report["info"]["animationCount"] > 0


@khronos.requires_validator
def test_broken_accessor_reports_error(tmp_path):
    doc = {
        "asset": {"version": "2.0"},
        "accessors": [{"bufferView": 5, "componentType": 5126, "count": 3, "type": "VEC3"}],
    }
    report = khronos.validate(_write_gltf(tmp_path / "broken.gltf", doc))
    errors = khronos.issue_codes(report, severities=(khronos.ERROR,))
    assert errors["UNRESOLVED_REFERENCE"] == 1, khronos.format_issues(report)
    assert ("UNRESOLVED_REFERENCE", "/accessors/0/bufferView") in khronos.issue_codes(
        report, with_pointer=True
    )
    clean = khronos.validate(_write_gltf(tmp_path / "clean.gltf", {"asset": {"version": "2.0"}}))
    assert khronos.new_problems(clean, report) == ["UNRESOLVED_REFERENCE"]


@khronos.requires_validator
def test_buffer_inside_folder_is_read(tmp_path):
    (tmp_path / "data.bin").write_bytes(bytes(8))
    doc = {"asset": {"version": "2.0"}, "buffers": [{"byteLength": 8, "uri": "data.bin"}]}
    report = khronos.validate(_write_gltf(tmp_path / "ok.gltf", doc))
    assert "IO_ERROR" not in khronos.issue_codes(report), khronos.format_issues(report)
    (resource,) = report["info"]["resources"]
    assert resource["storage"] == "external"
    assert resource["byteLength"] == 8


@khronos.requires_validator
@pytest.mark.parametrize(
    "uri",
    ["../outside.bin", "%2E%2E/outside.bin", "sub/../../outside.bin", "ABSOLUTE", "file:ABSOLUTE"],
)
def test_external_resource_outside_folder_is_refused(tmp_path, uri):
    outside = tmp_path / "outside.bin"
    outside.write_bytes(bytes(8))
    asset_dir = tmp_path / "asset"
    (asset_dir / "sub").mkdir(parents=True)
    uri = uri.replace("ABSOLUTE", outside.as_posix())
    doc = {"asset": {"version": "2.0"}, "buffers": [{"byteLength": 8, "uri": uri}]}
    report = khronos.validate(_write_gltf(asset_dir / "escape.gltf", doc))
    io_errors = [
        m for m in report["issues"]["messages"] if m["code"] == "IO_ERROR" and m["severity"] == 0
    ]
    assert io_errors, khronos.format_issues(report)
    assert "refusing" in io_errors[0]["message"]
    # The file was not read: the validator never learned its length.
    (resource,) = report["info"]["resources"]
    assert "byteLength" not in resource


@khronos.requires_validator
def test_symlink_out_of_folder_is_refused(tmp_path):
    outside = tmp_path / "outside.bin"
    outside.write_bytes(bytes(8))
    asset_dir = tmp_path / "asset"
    asset_dir.mkdir()
    (asset_dir / "link.bin").symlink_to(outside)
    doc = {"asset": {"version": "2.0"}, "buffers": [{"byteLength": 8, "uri": "link.bin"}]}
    report = khronos.validate(_write_gltf(asset_dir / "link.gltf", doc))
    assert khronos.issue_codes(report, severities=(khronos.ERROR,))["IO_ERROR"] == 1


@khronos.requires_validator
def test_unreadable_input_raises(tmp_path):
    with pytest.raises(khronos.ValidatorError):
        khronos.validate(tmp_path / "does-not-exist.glb")
    empty = tmp_path / "empty.gltf"
    empty.write_bytes(b"")
    with pytest.raises(khronos.ValidatorError):
        khronos.validate(empty)


def test_issue_codes_counts_errors_and_warnings_only():
    report = _report(
        ("A", 0, "/nodes/0"),
        ("A", 0, "/nodes/1"),
        ("B", 1, "/nodes/0"),
        ("HINTY", 3, "/nodes/0"),
        ("INFO", 2, "/nodes/0"),
    )
    assert khronos.issue_codes(report) == {"A": 2, "B": 1}
    assert khronos.issue_codes(report, severities=(1,)) == {"B": 1}
    assert khronos.issue_codes(report, with_pointer=True) == {
        ("A", "/nodes/0"): 1,
        ("A", "/nodes/1"): 1,
        ("B", "/nodes/0"): 1,
    }


def test_new_problems_detects_added_warning_and_ignores_equal_ones():
    before = _report(("NODE_SKINNED_MESH_NON_ROOT", 1, "/nodes/2"), ("SOME_HINT", 3, "/nodes/0"))
    moved = _report(("NODE_SKINNED_MESH_NON_ROOT", 1, "/nodes/5"))
    assert khronos.new_problems(before, moved) == []

    added = _report(
        ("NODE_SKINNED_MESH_NON_ROOT", 1, "/nodes/5"),
        ("ACCESSOR_JOINTS_USED_ZERO_WEIGHT", 1, "/meshes/0"),
        ("MANY_HINTS", 3, "/nodes/1"),
    )
    assert khronos.new_problems(before, added) == ["ACCESSOR_JOINTS_USED_ZERO_WEIGHT"]

    more_of_same = _report(
        ("NODE_SKINNED_MESH_NON_ROOT", 1, "/nodes/2"),
        ("NODE_SKINNED_MESH_NON_ROOT", 1, "/nodes/3"),
    )
    assert khronos.new_problems(before, more_of_same) == ["NODE_SKINNED_MESH_NON_ROOT"]
    # Fewer problems than before is fine.
    assert khronos.new_problems(more_of_same, before) == []


def test_availability_reason_is_visible(monkeypatch, tmp_path):
    monkeypatch.setenv(khronos.ENV_VAR, str(tmp_path / "nowhere"))
    ok, why = khronos.validator_available()
    assert not ok
    assert khronos.ENV_VAR in why or "node" in why
