"""``animtool diff``: exit 0 within bound, 1 over it (a CI gate), 2 for bad input; JSON; PNG.

The command is registered on the ``animtool`` group here when main.py does not register it yet.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from pictures import needs_matplotlib

import animtool
from animtool.core.clip import Track
from animtool.plot import PNG_SIGNATURE

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


@pytest.fixture(scope="module")
def compressed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    from animtool.passes import compress

    asset = animtool.load(SAMPLE)
    out, report = compress.run(asset)
    path = tmp_path_factory.mktemp("diff") / "compressed.glb"
    animtool.save(out, path)
    return path, report.as_dict()


@pytest.fixture(scope="module")
def perturbed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float]:
    """The sample with the LeftHand moved 5 cm on x at one key of Walk."""
    asset = animtool.load(SAMPLE)
    walk = asset.clip("Walk")
    bone = asset.scene.find("LeftHand")
    node = int(asset.scene.nodes[bone])
    tr = walk.track(node, "translation")
    if tr is None:
        times = walk.key_times()
        tr = Track(node, "translation", times,
                   np.repeat(asset.scene.rest_translation[bone][None], len(times), axis=0))
    values = np.array(tr.values)
    k = len(tr.times) // 2
    values[k, 0] += 0.05
    tracks = [t for t in walk.tracks if not (t.node == node and t.path == "translation")]
    tracks.append(Track(node, "translation", tr.times, values, tr.interpolation))
    path = tmp_path_factory.mktemp("diff") / "perturbed.glb"
    animtool.save(asset.replace_clip("Walk", walk.with_tracks(tracks)), path)
    return path, float(tr.times[k])


def test_identical_files_zero_error_exit_0(run) -> None:
    res = run("diff", SAMPLE, SAMPLE, "--max-error", "1e-9", "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert data["max"] == 0.0 and data["failed"] == []
    assert [c["name"] for c in data["clips"]] == ["Idle", "Walk", "Run", "TurnLeft"]
    assert all(c["max"] == 0.0 and c["bone"] is None and c["bones"] == [] for c in data["clips"])
    res = run("diff", SAMPLE, SAMPLE.with_suffix(".gltf"))
    assert res.code == 0, res.err
    assert "Walk: max 0" in res.out


def test_compressed_within_bound_and_same_max_as_compress(run, compressed) -> None:
    path, rep = compressed
    res = run("diff", SAMPLE, path, "--max-error", "0.01%", "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert data["max_error"] == pytest.approx(rep["max_error"])
    assert data["shell"] == pytest.approx(rep["shell"])
    for c, r in zip(data["clips"], rep["clips"], strict=True):
        assert c["name"] == r["name"]
        assert c["max"] == pytest.approx(r["max_error"], rel=0.01)
        assert 0 < c["max"] <= rep["max_error"]
        assert not c["over"]


def test_compressed_over_a_bound_below_its_error_exit_1(run, compressed) -> None:
    path, rep = compressed
    below = min(c["max_error"] for c in rep["clips"]) * 0.5
    res = run("diff", SAMPLE, path, "--max-error", f"{below:.9f}")
    assert res.code == 1
    assert "over --max-error" in _one_line(res.err)


def test_perturbed_clip_over_tight_bound_exit_1(run, perturbed) -> None:
    path, when = perturbed
    res = run("diff", SAMPLE, path, "--max-error", "1mm")
    assert res.code == 1
    line = _one_line(res.err)
    assert "1 clip(s) over --max-error 0.001: worst 'Walk'" in line
    assert "on bone 'LeftHand'" in line and f"at {when:.4g}s" in line
    walk = next(x for x in res.out.splitlines() if x.strip().startswith("Walk:"))
    assert "on LeftHand" in walk and "OVER" in walk
    assert "Run: max 0" in res.out
    res = run("diff", SAMPLE, path, "--max-error", "1mm", "--format", "json")
    assert res.code == 1
    data = json.loads(res.out)  # stdout stays JSON; the failure line is on stderr
    assert data["failed"] == ["Walk"]
    walk = next(c for c in data["clips"] if c["name"] == "Walk")
    assert walk["bone"] == "LeftHand" and walk["time"] == pytest.approx(when)
    assert walk["max"] == pytest.approx(0.05, rel=0.05)
    assert walk["bones"][0] == {"name": "LeftHand", "max": walk["max"],
                                "p99": pytest.approx(walk["bones"][0]["p99"]),
                                "time": pytest.approx(when)}
    # no bound: report only, exit 0
    assert run("diff", SAMPLE, path).code == 0
    assert run("diff", SAMPLE, path, "--max-error", "10cm").code == 0


def test_missing_clips_are_reported(run, tmp_path: Path) -> None:
    asset = animtool.load(SAMPLE)
    fewer = tmp_path / "fewer.glb"
    animtool.save(asset.remove_clip("Run"), fewer)
    res = run("diff", SAMPLE, fewer)
    assert res.code == 0, res.err
    assert "Run: only in A" in res.out
    res = run("diff", fewer, SAMPLE, "--format", "json")
    assert json.loads(res.out)["only_in_b"] == ["Run"]


def test_bad_input_exit_2(run, tmp_path: Path) -> None:
    res = run("diff", SAMPLE, tmp_path / "missing.glb")
    assert res.code == 2
    assert "does not exist" in _one_line(res.err)
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"not a gltf file")
    res = run("diff", junk, SAMPLE)
    assert res.code == 2
    _one_line(res.err)
    res = run("diff", SAMPLE, SAMPLE, "--max-error", "-3cm")
    assert res.code == 2
    assert "--max-error" in _one_line(res.err)
    res = run("diff", SAMPLE, SAMPLE, "-o", tmp_path / "plot.jpg")
    assert res.code == 2
    assert "expected a path ending in .png" in _one_line(res.err)


def test_without_matplotlib_o_says_how_to_install(run, tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import raises ImportError
    out = tmp_path / "d.png"
    res = run("diff", SAMPLE, SAMPLE, "-o", out)
    assert res.code == 2
    assert "pip install 'animtool[plot]'" in _one_line(res.err)
    assert not out.exists()
    assert run("diff", SAMPLE, SAMPLE).code == 0  # without -o matplotlib is not needed


@needs_matplotlib
def test_png_written(run, perturbed, tmp_path: Path) -> None:
    path, _ = perturbed
    out = tmp_path / "diff.png"
    res = run("diff", SAMPLE, path, "-o", out, "--max-error", "1mm", "--format", "json")
    assert res.code == 1
    assert json.loads(res.out)["plot"] == str(out)
    data = out.read_bytes()
    assert data[:8] == PNG_SIGNATURE and len(data) > 10_000
    res = run("diff", SAMPLE, path, "-o", tmp_path / "no" / "such" / "dir.png")
    assert res.code == 2
    assert "does not exist" in _one_line(res.err)


def test_help(run) -> None:
    res = run("diff", "--help")
    assert res.code == 0
    for opt in ("-o", "--max-error", "--shell", "--format"):
        assert opt in res.out
