"""``animtool validate`` end to end: exit codes, the three report formats, config and filters,
path expansion, and the broken corpus of ``tests/validate/corpus.py`` run through the CLI (one
clear line, no traceback, nothing read outside the asset's folder, no socket), with verdicts
compared to the Khronos glTF-Validator where it is installed."""

from __future__ import annotations

import builtins
import json
import os
import socket
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import khronos
import pytest
from validate.corpus import (
    BROKEN_CASES,
    CASE_BY_NAME,
    CASES,
    Case,
    build_case,
    make_rig,
)

from animtool.validate import RULES, validate_file


@pytest.fixture
def rig_file(tmp_path: Path) -> Path:
    path = tmp_path / "rig.glb"
    path.write_bytes(make_rig().glb())
    return path


def _case_file(name: str, folder: Path) -> Path:
    return build_case(CASE_BY_NAME[name], folder)


def _json(out: str) -> dict[str, Any]:
    return json.loads(out)


def _one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("animtool: error: "), err
    assert "Traceback" not in err
    return lines[0]


# ---------------------------------------------------------------------------- exit codes
def test_clean_file_exits_0(run, rig_file: Path):
    r = run("validate", rig_file)
    assert r.code == 0, r.err
    assert r.err == ""
    assert f"{rig_file}: ok (0 errors, 0 warnings)" in r.out
    assert r.out.strip().endswith("0 failed (fail-on error); 0 errors, 0 warnings")


def test_broken_file_exits_1_with_one_line(run, tmp_path: Path):
    path = _case_file("duplicate_targets", tmp_path / "a")
    r = run("validate", path)
    assert r.code == 1
    assert "validation failed: 1 of 1 file" in _one_line_error(r.err)
    (line,) = [ln for ln in r.out.splitlines() if "ANIMATION_DUPLICATE_TARGETS" in ln]
    assert f"{path} /animations/0/channels/2: error ANIMATION_DUPLICATE_TARGETS:" in line
    assert "(fix: " in line


def test_warnings_pass_by_default_and_fail_with_fail_on_warning(run, tmp_path: Path):
    path = _case_file("hemisphere_flip", tmp_path / "a")
    assert run("validate", path).code == 0
    r = run("validate", path, "--fail-on", "warning")
    assert r.code == 1
    _one_line_error(r.err)


@pytest.mark.parametrize("args, message", [
    (["nothere.glb"], "no such file or directory"),
    (["nomatch-*.glb"], "no files match"),
    (["{rig}", "--ignore", "NOT_A_CODE"], "unknown issue code"),
    (["{rig}", "--only", "ANIMATION_UNNAMED,BOGUS"], "unknown issue code"),
    (["{rig}", "--max-issues", "-1"], "-1"),
    (["{rig}", "--format", "xml"], "xml"),
    (["{rig}", "--fail-on", "info"], "info"),
    (["{rig}", "--config", "missing.toml"], "no such config file"),
    ([], "expected at least one PATH"),
])
def test_usage_errors_exit_2(run, rig_file: Path, args: list[str], message: str,
                             monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(rig_file.parent)
    r = run("validate", *[a.format(rig=rig_file) for a in args])
    assert r.code == 2, (r.out, r.err)
    assert message in _one_line_error(r.err)
    assert r.out == ""


def test_empty_directory_is_a_usage_error(run, tmp_path: Path):
    (tmp_path / "empty").mkdir()
    r = run("validate", tmp_path / "empty")
    assert r.code == 2 and "no .glb or .gltf files" in _one_line_error(r.err)


def test_list_rules(run):
    r = run("validate", "--list-rules")
    assert r.code == 0
    for code in RULES:
        assert code in r.out


def test_help_mentions_every_option(run):
    r = run("validate", "--help")
    for option in ("--format", "--output", "--config", "--ignore", "--only", "--max-issues",
                   "--fail-on"):
        assert option in r.out


# ---------------------------------------------------------------------------- formats
def _mixed_folder(folder: Path) -> list[Path]:
    """Three files: clean, a warning, errors."""
    return [_case_file("clean_glb", folder), _case_file("hemisphere_flip", folder),
            _case_file("node_loop", folder)]


def test_json_report_has_khronos_shape_and_every_issue(run, tmp_path: Path):
    files = _mixed_folder(tmp_path / "a")
    r = run("validate", tmp_path / "a", "--format", "json")
    assert r.code == 1
    doc = _json(r.out)
    reports = {Path(rep["uri"]).name: rep for rep in doc["reports"]}
    assert set(reports) == {f.name for f in files}
    for f in files:
        rep = reports[f.name]
        issues = rep["issues"]
        assert set(issues) >= {"numErrors", "numWarnings", "numInfos", "numHints", "messages",
                               "truncated"}
        expected = validate_file(f)
        assert len(issues["messages"]) == len(expected)
        assert sorted((m["code"], m["pointer"]) for m in issues["messages"]) == sorted(
            (i.code, i.pointer) for i in expected)
        for m in issues["messages"]:
            assert set(m) >= {"code", "message", "severity", "pointer"}
            assert m["severity"] in (0, 1, 2, 3)
        assert issues["numErrors"] == sum(m["severity"] == 0 for m in issues["messages"])
        assert rep["mimeType"] == "model/gltf-binary"
    assert doc["summary"]["files"] == 3 and doc["summary"]["failed"] == 1


def test_junit_report_is_well_formed_with_one_case_per_file(run, tmp_path: Path):
    files = _mixed_folder(tmp_path / "a")
    r = run("validate", tmp_path / "a", "--format", "junit", "--fail-on", "warning")
    assert r.code == 1
    root = ET.fromstring(r.out)
    assert root.tag == "testsuites" and root.get("tests") == "3" and root.get("failures") == "2"
    cases = root.findall("./testsuite/testcase")
    assert {Path(c.get("name")).name for c in cases} == {f.name for f in files}
    by_name = {Path(c.get("name")).name: c for c in cases}
    assert by_name["clean_glb.glb"].find("failure") is None
    flip = by_name["hemisphere_flip.glb"].find("failure")
    assert flip is not None and flip.get("type") == "ANIMATION_ROTATION_HEMISPHERE_FLIP"
    for f in files:  # every issue is somewhere in its test case
        text = ET.tostring(by_name[f.name], encoding="unicode")
        for issue in validate_file(f):
            assert issue.code in text


def test_reports_survive_hostile_names_and_messages(run, tmp_path: Path):
    """Control characters in file names and in strings inside the file cannot break a line,
    the JSON or the XML."""
    folder = tmp_path / "a"
    folder.mkdir()
    rig = make_rig()
    rig.doc["nodes"][1]["name"] = "hip\n\x1b[31mred\x00\x07"
    rig.doc["animations"][0]["channels"].append(
        {"sampler": 0, "target": {"node": 1, "path": "rotation"}})
    rig.doc["meshes"][0]["primitives"][0]["attributes"]["A\x01/~B"] = 999
    path = folder / "bad\x01name\n.glb"
    path.write_bytes(rig.glb())
    text = run("validate", folder)
    assert text.code == 1
    for line in text.out.splitlines():
        assert "\x1b" not in line and "\x00" not in line and "\x07" not in line
    assert sum("ANIMATION_DUPLICATE_TARGETS" in ln for ln in text.out.splitlines()) == 1
    junit = run("validate", folder, "--format", "junit")
    ET.fromstring(junit.out)
    doc = _json(run("validate", folder, "--format", "json").out)
    pointers = {m["pointer"] for m in doc["reports"][0]["issues"]["messages"]}
    assert "/meshes/0/primitives/0/attributes/A?~1~0B" in pointers


def test_output_file(run, tmp_path: Path, rig_file: Path):
    out = tmp_path / "report.xml"
    r = run("validate", rig_file, "--format", "junit", "-o", out)
    assert r.code == 0 and r.out == ""
    assert "validate: ok: 1 file" in r.err
    ET.parse(out)
    bad = _case_file("node_loop", tmp_path / "b")
    r = run("validate", bad, "--format", "json", "--output", out)
    assert r.code == 1
    assert _json(out.read_text())["reports"][0]["issues"]["numErrors"] >= 1


def test_output_never_overwrites_an_input(run, rig_file: Path):
    before = rig_file.read_bytes()
    r = run("validate", rig_file, "-o", rig_file)
    assert r.code == 2 and "over an input" in _one_line_error(r.err)
    assert rig_file.read_bytes() == before


# ---------------------------------------------------------------------------- filters
def _many_issues(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    rig = make_rig()
    rig.doc["nodes"][1]["translation"] = [0, 1]  # error
    rig.write_values("wave_rot", [[0, 0, 0, 1], [0, 0, -0.2588, -0.9659], [0, 0, 0.5, 0.866]])
    del rig.doc["animations"][1]["name"]  # info
    rig.write_values("hop_scale", [[1, 2, 1], [1, 2, 1]])  # info
    rig.doc["animations"][0]["channels"][1]["target"]["node"] = 3  # warning: skinned mesh node
    path = folder / "many.glb"
    path.write_bytes(rig.glb())
    return path


def test_max_issues_keeps_errors_first_and_full_counts(run, tmp_path: Path):
    path = _many_issues(tmp_path / "a")
    full = _json(run("validate", path, "--format", "json").out)["reports"][0]["issues"]
    assert full["numErrors"] == 1 and full["numWarnings"] == 2 and full["numInfos"] == 2
    r = run("validate", path, "--format", "json", "--max-issues", "2")
    assert r.code == 1
    capped = _json(r.out)["reports"][0]["issues"]
    assert capped["truncated"] is True
    assert [m["severity"] for m in capped["messages"]] == [0, 1]
    assert {k: capped[k] for k in ("numErrors", "numWarnings", "numInfos")} == {
        "numErrors": 1, "numWarnings": 2, "numInfos": 2}
    zero = run("validate", path, "--max-issues", "0", "--format", "junit")
    assert zero.code == 1
    assert ET.fromstring(zero.out).find(".//failure").get("type") == "NODE_TRANSFORM_INVALID"


def test_ignore_and_only(run, tmp_path: Path):
    path = _many_issues(tmp_path / "a")
    r = run("validate", path, "--ignore", "NODE_TRANSFORM_INVALID", "--format", "json")
    assert r.code == 0
    codes = {m["code"] for m in _json(r.out)["reports"][0]["issues"]["messages"]}
    assert "NODE_TRANSFORM_INVALID" not in codes and "ANIMATION_UNNAMED" in codes
    r = run("validate", path, "--only", "ANIMATION_UNNAMED,ANIMATION_TRACK_CONSTANT",
            "--format", "json")
    assert r.code == 0
    assert {m["code"] for m in _json(r.out)["reports"][0]["issues"]["messages"]} == {
        "ANIMATION_UNNAMED", "ANIMATION_TRACK_CONSTANT"}


def test_only_never_hides_an_unreadable_file(run, tmp_path: Path):
    path = _case_file("glb_truncated", tmp_path / "a")
    r = run("validate", path, "--only", "ANIMATION_UNNAMED")
    assert r.code == 1 and "GLB_INVALID" in r.out


def test_config_file(run, tmp_path: Path):
    path = _many_issues(tmp_path / "a")
    cfg = tmp_path / "validate.toml"
    cfg.write_text('ignore = ["NODE_TRANSFORM_INVALID"]\nfail_on = "warning"\n'
                   '[severity]\nANIMATION_UNNAMED = "error"\n')
    r = run("validate", path, "--config", cfg, "--format", "json")
    assert r.code == 1
    issues = _json(r.out)["reports"][0]["issues"]
    by_code = {m["code"]: m["severity"] for m in issues["messages"]}
    assert "NODE_TRANSFORM_INVALID" not in by_code and by_code["ANIMATION_UNNAMED"] == 0
    # the command line wins over the config
    r = run("validate", path, "--config", cfg, "--fail-on", "error", "--ignore",
            "ANIMATION_UNNAMED")
    assert r.code == 0, r.out


def test_bad_config_exits_2(run, tmp_path: Path, rig_file: Path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[severity]\nNO_SUCH_RULE = \"error\"\n")
    r = run("validate", rig_file, "--config", cfg)
    assert r.code == 2 and "NO_SUCH_RULE" in _one_line_error(r.err)


# ---------------------------------------------------------------------------- paths
def test_directories_recursive_and_globs(run, tmp_path: Path):
    root = tmp_path / "assets"
    _case_file("clean_glb", root / "chars")
    _case_file("clean_gltf_embedded", root / "chars" / "deep")
    (root / "notes.txt").parent.mkdir(parents=True, exist_ok=True)
    (root / "notes.txt").write_text("not an asset")
    r = run("validate", root, "--format", "json")
    assert r.code == 0
    names = sorted(Path(rep["uri"]).name for rep in _json(r.out)["reports"])
    assert names == ["clean_glb.glb", "clean_gltf_embedded.gltf"]
    r = run("validate", str(root / "**" / "*.glb"), "--format", "json")
    assert [Path(rep["uri"]).name for rep in _json(r.out)["reports"]] == ["clean_glb.glb"]
    # the same file named twice is validated once
    r = run("validate", root, str(root / "chars" / "clean_glb.glb"), "--format", "json")
    assert len(_json(r.out)["reports"]) == 2


def test_directory_symlink_outside(run, tmp_path: Path):
    outside = tmp_path / "outside"
    secret = _case_file("clean_glb", outside)
    root = tmp_path / "assets"
    _case_file("clean_glb", root)
    (root / "escape.glb").symlink_to(secret)
    (root / "linked_dir").symlink_to(outside, target_is_directory=True)
    opened = _record_opens()
    try:
        r = run("validate", root, "--format", "json")
    finally:
        opened.stop()
    assert r.code == 1
    reports = {Path(rep["uri"]).name: rep for rep in _json(r.out)["reports"]}
    assert set(reports) == {"clean_glb.glb", "escape.glb"}  # linked_dir is not followed
    (msg,) = reports["escape.glb"]["issues"]["messages"]
    assert msg["code"] == "PATH_OUTSIDE"
    assert not any(Path(p).resolve() == secret.resolve() for p in opened.paths)


def test_named_special_files_are_issues_not_hangs(run, tmp_path: Path):
    fifo = tmp_path / "pipe.glb"
    os.mkfifo(fifo)
    r = run("validate", fifo)
    assert r.code == 1 and "IO_ERROR" in r.out


# ---------------------------------------------------------------------------- the corpus
class _Opens:
    def __init__(self) -> None:
        self.paths: list[str] = []
        self._open = builtins.open
        self._os_open = os.open

        def rec_open(file: Any, *a: Any, **k: Any) -> Any:
            if isinstance(file, str | bytes | os.PathLike):
                self.paths.append(os.fsdecode(file))
            return self._open(file, *a, **k)

        def rec_os_open(path: Any, *a: Any, **k: Any) -> Any:
            self.paths.append(os.fsdecode(path))
            return self._os_open(path, *a, **k)

        builtins.open = rec_open
        os.open = rec_os_open

    def stop(self) -> None:
        builtins.open = self._open
        os.open = self._os_open


def _record_opens() -> _Opens:
    return _Opens()


@pytest.fixture
def no_network(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    attempts: list[Any] = []

    def refuse(*args: Any, **kwargs: Any) -> None:
        attempts.append(args)
        raise OSError("network access attempted during validation")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setattr(socket, "getaddrinfo", refuse)
    return attempts


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_corpus_case_through_cli(run, tmp_path: Path, case: Case, no_network: list[Any]):
    folder = tmp_path / "asset"
    path = build_case(case, folder)
    opened = _record_opens()
    start = time.perf_counter()
    try:
        r = run("validate", path, "--format", "json")
    finally:
        opened.stop()
    elapsed = time.perf_counter() - start
    assert elapsed < 10, f"{elapsed:.1f} s"
    assert not no_network
    outside = [p for p in opened.paths if Path(p).resolve().is_relative_to(tmp_path)
               and not Path(p).resolve().is_relative_to(folder.resolve())]
    assert outside == [], outside
    assert "/etc/passwd" not in opened.paths
    assert "Traceback" not in r.err
    report = _json(r.out)["reports"][0]["issues"]
    found = {m["code"] for m in report["messages"]}
    assert "INTERNAL_ERROR" not in found
    if case.code:
        assert case.code in found
    if case.broken:
        assert r.code == 1, r.out
        _one_line_error(r.err)
    else:
        assert r.code == 0, r.out
        assert r.err == ""


@khronos.requires_validator
@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_corpus_verdicts_match_khronos(case: Case, tmp_path: Path):
    """Both say "has errors" or both do not, except the disagreements each case explains."""
    path = build_case(case, tmp_path / "asset")
    ours = any(i.severity == 0 for i in validate_file(path))
    try:
        theirs = khronos.validate(path)["issues"]["numErrors"] > 0
    except khronos.ValidatorError:
        theirs = True  # the validator could not read the file at all
    if case.khronos_differs:
        assert ours != theirs, f"now agrees; drop khronos_differs: {case.khronos_differs}"
    else:
        assert ours == theirs, f"animtool {'errors' if ours else 'passes'}, Khronos " \
                               f"{'errors' if theirs else 'passes'}"


def test_corpus_lists_its_khronos_disagreements():
    """The note the issue asks for: each disagreement with the reason (printed with -s)."""
    differ = [c for c in CASES if c.khronos_differs]
    for c in differ:
        print(f"{c.name}: {c.khronos_differs}")
    assert all(len(c.khronos_differs) > 20 for c in differ)
    assert len(BROKEN_CASES) >= 40


# ---------------------------------------------------------------------------- shared assets
def test_shared_assets_exit_0(run, shared_gltf: Path):
    r = run("validate", shared_gltf, "--format", "json")
    assert r.code == 0, r.out
    doc = _json(r.out)
    assert doc["summary"]["numErrors"] == 0
    assert doc["summary"]["files"] >= 9


@khronos.requires_validator
def test_shared_assets_agree_with_khronos(shared_gltf: Path):
    """No errors where Khronos has none; the one Khronos error (a missing texture) is a
    warning here."""
    for path in sorted(p for p in shared_gltf.rglob("*") if p.suffix in (".glb", ".gltf")):
        theirs = khronos.issue_codes(khronos.validate(path), severities=(khronos.ERROR,))
        ours = [i for i in validate_file(path) if i.severity == 0]
        assert ours == [], path
        if path.name == "interpolation_test.gltf":
            assert set(theirs) == {"IO_ERROR"}  # images/0: l.jpg is not in the copy
        else:
            assert not theirs, (path, theirs)
