"""Tests of ``animtool.validate``: every rule on a document broken in code (the corpus of
``corpus.py``), the clean shared assets, limits and hostile input, the config, and a property
that the validator and the loader agree (a file the loader refuses always has a validation
error).
"""

from __future__ import annotations

import copy
import os
import re
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from validate.corpus import (
    BROKEN_CASES,
    CASES,
    FLOAT,
    SAMPLES,
    SHARED_GLTF,
    A,
    Case,
    Rig,
    _add_channel,
    _anim,
    _explode,
    _ibm_values,
    _rot_z,
    _rotations,
    _set,
    build_case,
    codes,
    errors,
    make_rig,
    show,
)

from animtool.errors import AnimtoolError
from animtool.io import load, load_bytes
from animtool.validate import (
    DEFAULT_LIMITS,
    ERROR,
    RULES,
    WARNING,
    Issue,
    Limits,
    validate_asset,
    validate_bytes,
    validate_file,
)


# ---------------------------------------------------------------------------- corpus tests
def test_corpus_size_and_groups():
    groups = {c.group for c in BROKEN_CASES}
    assert len(BROKEN_CASES) >= 40
    assert {"container", "structure", "references", "buffers", "animation", "skins",
            "security"} <= groups


def test_clean_rig_has_no_issue_at_all():
    issues = validate_bytes(make_rig().glb())
    assert issues == [], show(issues)


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_case(case: Case, tmp_path: Path):
    path = build_case(case, tmp_path / "asset")
    issues = validate_file(path)
    assert "INTERNAL_ERROR" not in codes(issues), show(issues)
    if case.code is not None:
        found = [i for i in issues if i.code == case.code]
        assert found, f"expected {case.code}, got:\n{show(issues)}"
        assert all(i.severity == RULES[case.code].severity for i in found)
        assert all(i.message and "\n" not in i.message for i in found)
    if case.broken:
        assert errors(issues), show(issues)
    else:
        assert not errors(issues), show(issues)


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_loader_refusal_implies_validation_error(case: Case, tmp_path: Path):
    """A file the loader cannot load always has a validation error: validate passing means
    every animtool command can read the file."""
    path = build_case(case, tmp_path / "asset")
    issues = validate_file(path)
    try:
        load(path)
    except Exception:  # AnimtoolError, or a loader crash (see test_loader_raises_only_...)
        assert errors(issues), "the loader refused the file, validate found no error"


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_loader_raises_only_animtool_errors(case: Case, tmp_path: Path):
    path = build_case(case, tmp_path / "asset")
    try:
        load(path)
    except AnimtoolError:
        pass


def test_every_rule_has_a_test():
    covered = {c.code for c in CASES if c.code}
    covered |= set(TESTED_ELSEWHERE)
    assert set(RULES) - covered == set()


def test_every_container_error_kind_is_a_rule():
    """The validator reports io's container errors under their kind: each must be a rule."""
    from animtool.io import container

    used = set(re.findall(r'kind="([A-Z_]+)"', Path(container.__file__).read_text()))
    assert used <= set(container.ERROR_KINDS) <= set(RULES)


# rules tested by dedicated tests below (or in tests/cli/test_cli_validate.py)
TESTED_ELSEWHERE = {
    "IO_ERROR": "test_unreadable_paths",
    "FILE_TOO_LARGE": "test_file_too_large",
    "PATH_OUTSIDE": "tests/cli/test_cli_validate.py::test_directory_symlink_outside",
    "INTERNAL_ERROR": "test_internal_error_is_an_issue",
    "VALIDATION_LIMIT": "test_decode_budget",
    "CHECK_SKIPPED": "test_pose_check_skipped_on_budget",
    "JSON_TOO_COMPLEX": "test_json_value_limit",
}


# ---------------------------------------------------------------------------- specific rules
def _issues_of(build: Callable[[Rig], Any], limits: Limits = DEFAULT_LIMITS) -> list[Issue]:
    rig = make_rig()
    build(rig)
    return validate_bytes(rig.glb(), limits=limits)


def test_pointers_and_messages_name_the_problem():
    issues = _issues_of(_add_channel(0, {"sampler": 0, "target": {"node": 1,
                                                                   "path": "rotation"}}))
    (dup,) = [i for i in issues if i.code == "ANIMATION_DUPLICATE_TARGETS"]
    assert dup.pointer == "/animations/0/channels/2"
    assert "node 1 ('hip')" in dup.message and "channel 0" in dup.message
    assert dup.hint == RULES["ANIMATION_DUPLICATE_TARGETS"].hint


def test_hemisphere_flip_counts_every_flip_and_names_the_node():
    issues = _issues_of(_rotations([_rot_z(0), [-v for v in _rot_z(30)], _rot_z(60)]))
    (flip,) = [i for i in issues if i.code == "ANIMATION_ROTATION_HEMISPHERE_FLIP"]
    assert "keys 0 and 1" in flip.message and "2 flips" in flip.message
    assert "'hip'" in flip.message
    assert flip.pointer == "/animations/0/samplers/0/output"


def test_hemisphere_flip_not_reported_for_cubicspline_or_step():
    def cubic(rig: Rig) -> None:
        q = [_rot_z(0), _rot_z(0), [0, 0, 0, 0], [0, 0, 0, 0], [-v for v in _rot_z(40)],
             [0, 0, 0, 0]]
        idx = rig.add("cubic_rot", [q[2], q[0], q[3], q[5], q[4], q[5]], FLOAT, "VEC4")
        _anim(rig, 3)["samplers"].append({"input": rig.acc["swing_times"], "output": idx,
                                          "interpolation": "CUBICSPLINE"})
        _anim(rig, 3)["channels"].append({"sampler": 1, "target": {"node": 1,
                                                                    "path": "rotation"}})
    issues = _issues_of(cubic)
    assert "ANIMATION_ROTATION_HEMISPHERE_FLIP" not in codes(issues), show(issues)
    assert not errors(issues), show(issues)


def test_rotation_tolerance_matches_khronos_threshold():
    slightly = [0, 0, 0, 1.005]  # |len - 1| = 0.005 < 0.00769: accepted, like Khronos
    assert "ANIMATION_ROTATION_NON_UNIT" not in codes(
        _issues_of(_rotations([_rot_z(0), slightly, _rot_z(60)])))
    clearly = [0, 0, 0, 1.01]
    assert "ANIMATION_ROTATION_NON_UNIT" in codes(
        _issues_of(_rotations([_rot_z(0), clearly, _rot_z(60)])))


def test_constant_track_says_whether_it_equals_rest():
    def rest_scale(rig: Rig) -> None:
        rig.write_values("hop_scale", [[1, 1, 1], [1, 1, 1]])

    (same,) = [i for i in _issues_of(rest_scale) if i.code == "ANIMATION_TRACK_CONSTANT"]
    assert "equals the rest pose" in same.message
    (other,) = [i for i in _issues_of(lambda r: r.write_values("hop_scale", [[1, 2, 1]] * 2))
                if i.code == "ANIMATION_TRACK_CONSTANT"]
    assert "differs from the rest pose" in other.message


def test_constant_rotation_is_double_cover_aware():
    issues = _issues_of(_rotations([_rot_z(30), [-v for v in _rot_z(30)], _rot_z(30)]))
    assert "ANIMATION_TRACK_CONSTANT" in codes(issues)


def test_bind_pose_and_clip_explosion_give_factors():
    (bind,) = [i for i in _issues_of(_ibm_values(
        lambda m: m.__setitem__(slice(None), m @ np.diag([0.01, 0.01, 0.01, 1]))))
        if i.code == "SKIN_BIND_POSE_EXPLODES"]
    assert "scales the mesh" in bind.message and bind.pointer == "/skins/0"
    (clip,) = [i for i in _issues_of(_explode) if i.code == "ANIMATION_POSE_EXPLODES"]
    assert clip.pointer == "/animations/3" and "x)" in clip.message


def test_root_motion_is_not_an_explosion():
    def travel(rig: Rig) -> None:
        rig.write_values("wave_move", [[0, 0, 0], [0, 0, 50], [0, 0, 100]])
    assert "ANIMATION_POSE_EXPLODES" not in codes(_issues_of(travel))


def test_min_max_compared_at_float32_precision():
    def verbose_bounds(rig: Rig) -> None:
        rig.accessor("wave_times")["max"] = [1.0000000001]
        rig.write_values("hop_times", [0.0, 1 / 3])
        rig.accessor("hop_times")["max"] = [0.3333333432674408]  # float32(1/3) printed long
    issues = _issues_of(verbose_bounds)
    assert "ANIMATION_SAMPLER_INPUT_BOUNDS_MISMATCH" not in codes(issues), show(issues)


def test_structural_failure_stops_semantics_but_not_other_checks():
    """A broken input accessor hides its sampler's data checks, not the rest of the file."""
    def both(rig: Rig) -> None:
        rig.accessor("wave_times")["count"] = 1 << 20
        rig.write_values("hop_scale", [[1, 2, 1], [1, 2, 1]])
        rig.doc["skins"][0]["skeleton"] = 2
    found = codes(_issues_of(both))
    assert {"ACCESSOR_TOO_LONG", "ANIMATION_TRACK_CONSTANT", "SKIN_SKELETON_INVALID"} <= found
    assert "ANIMATION_ROTATION_HEMISPHERE_FLIP" not in found


def test_many_problems_are_all_reported():
    def many(rig: Rig) -> None:
        _set("/nodes/1/translation", [0, 1])(rig)
        _set(f"{A}/1/samplers/0/interpolation", "SMOOTH")(rig)
        _set("/skins/0/joints", [0, 1, 1])(rig)
        _rotations([_rot_z(0), [0, 0, 0, 0], _rot_z(60)])(rig)
    found = codes(_issues_of(many))
    assert {"NODE_TRANSFORM_INVALID", "ANIMATION_INTERPOLATION_INVALID", "DUPLICATE_ELEMENTS",
            "ANIMATION_ROTATION_ZERO"} <= found


def test_validate_asset_matches_validate_file():
    rig = make_rig()
    _rotations([_rot_z(0), _rot_z(30), [-v for v in _rot_z(60)]])(rig)
    asset = load_bytes(rig.glb())
    assert codes(validate_asset(asset)) == codes(validate_bytes(rig.glb())) == {
        "ANIMATION_ROTATION_HEMISPHERE_FLIP"}


# ---------------------------------------------------------------------------- files, limits
def test_unreadable_paths(tmp_path: Path):
    assert codes(validate_file(tmp_path / "missing.glb")) == {"IO_ERROR"}
    assert codes(validate_file(tmp_path)) == {"IO_ERROR"}
    fifo = tmp_path / "pipe.glb"
    os.mkfifo(fifo)
    (issue,) = validate_file(fifo)  # must not block on the FIFO
    assert issue.code == "IO_ERROR" and "special file" in issue.message


def test_file_too_large(tmp_path: Path):
    path = tmp_path / "rig.glb"
    path.write_bytes(make_rig().glb())
    (issue,) = validate_file(path, limits=Limits(max_file_bytes=100))
    assert issue.code == "FILE_TOO_LARGE"


def test_json_value_limit():
    (issue,) = validate_bytes(make_rig().glb(), limits=Limits(max_json_values=50))
    assert issue.code == "JSON_TOO_COMPLEX"


def test_decode_budget():
    issues = validate_bytes(make_rig().glb(), limits=Limits(decode_budget=200, decode_factor=0))
    assert [i.code for i in issues].count("VALIDATION_LIMIT") == 1


def test_pose_check_skipped_on_budget():
    issues = validate_bytes(make_rig().glb(), limits=Limits(max_pose_samples=4))
    assert "CHECK_SKIPPED" in codes(issues)
    assert not errors(issues)


def test_internal_error_is_an_issue(monkeypatch: pytest.MonkeyPatch):
    from animtool.validate import skins, stages

    def boom(_state: Any) -> None:
        raise ZeroDivisionError("injected")

    monkeypatch.setattr(stages, "STAGES",
                        tuple(boom if s is skins.check else s for s in stages.STAGES))
    issues = validate_bytes(make_rig().glb())
    assert [i.code for i in issues] == ["INTERNAL_ERROR"]
    assert "ZeroDivisionError: injected" in issues[0].message


def test_aliased_accessors_cannot_blow_the_memory_budget():
    """10,000 accessors over one bufferView, all used: decoding stops at the budget."""
    rig = make_rig()
    n = 10_000
    big = rig.add("big", np.linspace(0, 1, 50_000), FLOAT, "SCALAR", min_max=True)
    rig.doc["accessors"].extend([copy.deepcopy(rig.doc["accessors"][big]) for _ in range(n)])
    rig.doc["animations"].append({"name": "Alias", "samplers": [
        {"input": big + 1 + k, "output": rig.acc["blink_weights"]} for k in range(n)],
        "channels": []})
    tracemalloc.start()
    issues = validate_bytes(rig.glb())
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert "VALIDATION_LIMIT" in codes(issues)
    assert peak < 200 << 20, f"peak {peak / 2**20:.0f} MiB"


def test_hostile_counts_allocate_nothing_big():
    def hostile(rig: Rig) -> None:
        for name in ("wave_rot", "wave_times", "ibm"):
            rig.accessor(name)["count"] = (1 << 28) - 1
        rig.doc["accessors"].append({"componentType": FLOAT, "type": "MAT4",
                                     "count": (1 << 28) - 1})  # no bufferView: zeros
        rig.doc["skins"][0]["inverseBindMatrices"] = len(rig.doc["accessors"]) - 1
    tracemalloc.start()
    issues = _issues_of(hostile)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert errors(issues)
    assert peak < 64 << 20, f"peak {peak / 2**20:.0f} MiB"


def test_wide_node_tree_and_long_chain_are_fast():
    """Linear-time checks: 20,000 nodes in one chain, all joints of one skin."""
    import time

    n = 20_000
    rig = make_rig()
    start = len(rig.doc["nodes"])
    nodes = [{"name": f"j{i}", "translation": [0, 0.01, 0],
              **({"children": [start + i + 1]} if i < n - 1 else {})} for i in range(n)]
    rig.doc["nodes"].extend(nodes)
    rig.doc["scenes"][0]["nodes"].append(start)
    rig.doc["skins"].append({"joints": list(range(start, start + n)), "skeleton": start})
    t = time.perf_counter()
    issues = validate_bytes(rig.glb())
    assert time.perf_counter() - t < 10
    assert not errors(issues), show(issues)


# ---------------------------------------------------------------------------- shared assets
def _shared_files() -> list[Path]:
    if not SHARED_GLTF.is_dir():
        return []
    return sorted(p for p in SHARED_GLTF.rglob("*") if p.suffix.lower() in (".glb", ".gltf"))


# warnings the valid shared assets do have, and why
EXPECTED_WARNINGS = {
    "Wizard.glb": {"ANIMATION_ROTATION_HEMISPHERE_FLIP"},  # real sign flips in the leg/arm keys
    "interpolation_test.gltf": {"IMAGE_FILE_MISSING"},  # the copy ships without l.jpg
}


@pytest.mark.parametrize("path", _shared_files() or [pytest.param(
    None, marks=pytest.mark.skip(reason=f"shared assets not found at {SHARED_GLTF}"))],
    ids=lambda p: p.name if p else "missing")
def test_shared_assets_have_no_errors(path: Path):
    issues = validate_file(path)
    assert not errors(issues), show(issues)
    warnings = codes(issues, WARNING) - codes(issues, ERROR)
    assert warnings == EXPECTED_WARNINGS.get(path.name, set()), show(issues)


@pytest.mark.parametrize("name", ["humanoid.glb", "humanoid.gltf"])
def test_sample_assets_have_no_errors_or_warnings(name: str):
    issues = validate_file(SAMPLES / name)
    assert not codes(issues, WARNING), show(issues)


def test_wizard_flips_are_real():
    """The hemisphere warnings on Wizard.glb point at keys whose dot really is negative."""
    path = SHARED_GLTF / "Wizard.glb"
    if not path.is_file():
        pytest.skip(f"shared asset missing: {path}")
    from animtool.io import load

    asset = load(path)
    flips = [i for i in validate_file(path) if i.code == "ANIMATION_ROTATION_HEMISPHERE_FLIP"]
    assert flips
    doc = asset.source.document
    for issue in flips:
        _, _, ai, _, si, _ = issue.pointer.split("/")
        sampler = doc["animations"][int(ai)]["samplers"][int(si)]
        clip = asset.clips[int(ai)]
        tracks = [tr for tr, ch in zip(clip.tracks, doc["animations"][int(ai)]["channels"],
                                       strict=False)
                  if ch["sampler"] == int(si)]
        assert sampler.get("interpolation", "LINEAR") == "LINEAR"
        q = tracks[0].values
        assert (np.einsum("ij,ij->i", q[:-1], q[1:]) < 0).any()
