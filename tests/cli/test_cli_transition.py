"""``animtool transition`` and ``animtool blend``: reports, written files, validator, and
one-line errors with exit 2 (nothing written).
"""

from __future__ import annotations

import json
from pathlib import Path

import khronos
import numpy as np
import pytest

import animtool

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


def _world(asset: animtool.Asset, clip: animtool.Clip, times: np.ndarray) -> np.ndarray:
    sk = asset.skeletons[0]
    pose = clip.sample(sk, times)
    return sk.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]


def test_transition_json_report_and_written_clip(run, tmp_path: Path) -> None:
    out = tmp_path / "walk_to_run.glb"
    res = run("transition", SAMPLE, "-o", out, "--from", "Walk", "--to", "Run", "--at", "auto",
              "--method", "inertialize", "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert data["name"] == "Walk_to_Run" and data["at_auto"] and data["target_start_auto"]
    assert data["input"] == str(SAMPLE) and data["output"] == str(out)
    q = data["quality"]
    assert q["reduction"] >= 0.9 and q["cut_jump"] > 8.0
    assert q["max_deviation_before"] <= 1e-6 * data["rig_height"]
    assert data["carrier"] == "Hips" and data["rate"] == 30.0
    loaded = animtool.load(out)
    assert [c.name for c in loaded.clips] == ["Idle", "Walk", "Run", "TurnLeft", "Walk_to_Run"]
    new, walk = loaded.clip("Walk_to_Run"), loaded.clip("Walk")
    assert new.end == pytest.approx(data["end"], abs=1e-6)
    # after the float32 round trip it still samples as Walk before the window
    t = np.linspace(0.0, data["at"], 30)
    h = data["rig_height"]
    assert np.abs(_world(loaded, new, t) - _world(loaded, walk, t)).max() <= 1e-6 * h
    assert loaded.source.document["animations"][4]["extras"]["animtool_transition"]["to"] == "Run"


def test_transition_text_report_and_report_file(run, tmp_path: Path) -> None:
    out, report = tmp_path / "t.gltf", tmp_path / "t.json"
    res = run("transition", SAMPLE, "-o", out, "--from", "Walk", "--to", "Run", "--at", "0.5",
              "--sync", "phase", "--duration", "0.4", "--curve", "ease-in-out", "--name", "W2R",
              "--report", report)
    assert res.code == 0, res.err
    assert "W2R: Walk -> Run, crossfade ease-in-out, 0.4 s at 30 Hz" in res.out
    assert "hard cut" in res.out and "% less" in res.out and "foot skate" in res.out
    data = json.loads(report.read_text())
    assert data["at"] == 0.5 and data["sync"] == "phase"
    assert data["phase_to"] == pytest.approx(data["phase_from"], abs=1e-6)
    assert out.is_file() and out.with_suffix(".bin").is_file()


@khronos.requires_validator
def test_outputs_pass_the_khronos_validator(run, tmp_path: Path) -> None:
    before = khronos.validate(SAMPLE)
    outputs = []
    for method in ("crossfade", "inertialize", "dead-blend"):
        out = tmp_path / f"{method}.glb"
        res = run("transition", SAMPLE, "-o", out, "--from", "Walk", "--to", "Run", "--at",
                  "auto", "--method", method)
        assert res.code == 0, res.err
        outputs.append(out)
    out = tmp_path / "blend.glb"
    res = run("blend", SAMPLE, "-o", out, "--clips", "Walk,Idle", "--weights", "0.5,0.5",
              "--mask", "Spine")
    assert res.code == 0, res.err
    outputs.append(out)
    for path in outputs:
        after = khronos.validate(path)
        new = khronos.new_problems(before, after)
        assert not new, khronos.format_issues(after, new)


def test_blend_json_and_text(run, tmp_path: Path) -> None:
    out = tmp_path / "mix.glb"
    res = run("blend", SAMPLE, "-o", out, "--clips", "Walk,Run", "--weights", "0.7,0.3",
              "--sync", "phase", "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert data["name"] == "Walk_Run_blend" and data["weights"] == pytest.approx([0.7, 0.3])
    assert data["leader"] == "Walk" and data["duration"] == pytest.approx(2.0)
    assert "Walk_Run_blend" in [c.name for c in animtool.load(out).clips]
    res = run("blend", SAMPLE, "-o", tmp_path / "upper.glb", "--clips", "Walk,Idle",
              "--weights", "1,3", "--mask", "Spine,LeftShoulder", "--name", "Upper")
    assert res.code == 0, res.err
    assert "Upper: Walk 0.25, Idle 0.75 (leader Idle" in res.out
    assert "mask: Spine, LeftShoulder (14 bones)" in res.out


@pytest.mark.parametrize("args,message", [
    (["--from", "Walk", "--to", "Sprint"], "to: no clip named 'Sprint'"),
    (["--from", "Walk", "--to", "Run", "--duration", "3"], "longer than clip 'Run'"),
    (["--from", "Walk", "--to", "Run", "--at", "-0.5"], "--at"),
    (["--from", "Walk", "--to", "Run", "--at", "soon"], "expected a time >= 0 s or 'auto'"),
    (["--from", "Walk", "--to", "Run", "--duration", "-1"], "expected a number > 0"),
    (["--from", "Walk", "--to", "Run", "--target-start", "2.0"], "target_start: expected 0-1.8"),
    (["--from", "Walk", "--to", "Run", "--half-life", "0"], "expected a number > 0"),
    (["--from", "Walk", "--to", "Run", "--name", "Run"], "already has a clip named 'Run'"),
    (["--from", "Walk", "--to", "Run", "--rate", "0"], "--rate"),
    (["--from", "Walk", "--to", "Run", "--hips", "Pelvis"], "hips: no bone named 'Pelvis'"),
])
def test_transition_bad_input_exits_2_and_writes_nothing(run, tmp_path: Path, args,
                                                         message) -> None:
    out = tmp_path / "out.glb"
    res = run("transition", SAMPLE, "-o", out, *args)
    assert res.code == 2, res.err
    line = _one_line(res.err)
    assert line.startswith("animtool: error:") and message in line, line
    assert not out.exists() and res.out == ""


@pytest.mark.parametrize("args,message", [
    (["--clips", "Walk,Nope", "--weights", "1,1"], "no clip named 'Nope'"),
    (["--clips", "Walk,Run", "--weights", "1"], "expected 2 weights"),
    (["--clips", "Walk,Run", "--weights", "1,-2"], "weights >= 0"),
    (["--clips", "Walk,Run", "--weights", "a,b"], "expected comma-separated numbers"),
    (["--clips", "Walk,Run", "--weights", "1,1", "--mask", "Chest"], "no bone named 'Chest'"),
    (["--clips", "Walk", "--weights", "1"], "at least 2 clips"),
])
def test_blend_bad_input_exits_2_and_writes_nothing(run, tmp_path: Path, args, message) -> None:
    out = tmp_path / "out.glb"
    res = run("blend", SAMPLE, "-o", out, *args)
    assert res.code == 2, res.err
    line = _one_line(res.err)
    assert line.startswith("animtool: error:") and message in line, line
    assert not out.exists()


def test_refuses_to_overwrite_the_input(run, tmp_path: Path) -> None:
    copy = tmp_path / "in.glb"
    copy.write_bytes(SAMPLE.read_bytes())
    res = run("transition", copy, "-o", copy, "--from", "Walk", "--to", "Run")
    assert res.code == 2 and "refusing to overwrite the input" in _one_line(res.err)


def test_help_states_defaults_and_units(run) -> None:
    res = run("transition", "--help")
    assert res.code == 0
    for text in ("SECONDS|auto", "[default: 0.3]", "crossfade|inertialize|dead-blend",
                 "linear|smoothstep|ease-in-out", "none|phase", "Hz"):
        assert text in res.out, text
    res = run("blend", "--help")
    assert res.code == 0 and "--weights" in res.out and "--mask" in res.out
