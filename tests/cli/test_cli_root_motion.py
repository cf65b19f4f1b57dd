"""``animtool root-motion``: reports, outputs, and one-line errors with exit 1 or 2."""

from __future__ import annotations

import json
from pathlib import Path

import khronos
import numpy as np
import pytest

import animtool
from animtool.core import quat
from animtool.core.clip import Clip, Track
from animtool.core.skeleton import Skeleton
from animtool.io.build import new_asset
from animtool.passes.root_motion import EXTRAS_KEY
from animtool.synth import humanoid_asset

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"
SHARED_GLTF = Path(__file__).resolve().parents[3] / "shared" / "assets" / "gltf"


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


def test_json_report_on_the_sample(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("root-motion", SAMPLE, "-o", out, "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    clips = {c["name"]: c for c in data["clips"]}
    assert list(clips) == ["Idle", "Walk", "Run", "TurnLeft"]
    walk = clips["Walk"]
    assert walk["status"] == "extracted" and walk["root"] == "Armature" and walk["source"] == "Hips"
    assert walk["displacement"] == pytest.approx([0.0, 0.0, 2.8], abs=1e-6)
    assert walk["average_speed"] == pytest.approx(1.4, rel=0.01)
    assert walk["max_world_error"] <= 1e-6 * data["rig_height"]
    assert clips["Run"]["distance"] == pytest.approx(7.35, abs=1e-5)
    assert clips["TurnLeft"]["total_turn"] == pytest.approx(90.0, abs=0.5)
    assert data["options"] == {"clips": [], "source": None, "position": "xz", "rotation": "yaw",
                               "reference": "rest", "output": "node", "loop": False}
    assert data["input"] == str(SAMPLE) and data["output"] == str(out)
    loaded = animtool.load(out)
    sk = loaded.skeletons[0]
    armature = int(sk.nodes[sk.find("Armature")])
    assert loaded.clip("Walk").track(armature, "translation") is not None


def test_text_report_and_report_file(run, tmp_path: Path) -> None:
    out, report = tmp_path / "out.gltf", tmp_path / "report.json"
    res = run("root-motion", SAMPLE, "-o", out, "--clip", "Walk", "--clip", "TurnLeft",
              "--report", report)
    assert res.code == 0, res.err
    assert "moved translation xz, rotation yaw against the rest pose, output node" in res.out
    walk_line = next(line for line in res.out.splitlines() if line.strip().startswith("Walk"))
    assert "Armature <- Hips" in walk_line and "2.8" in walk_line
    assert "Run" not in res.out
    data = json.loads(report.read_text())
    assert [c["name"] for c in data["clips"]] == ["Walk", "TurnLeft"]
    assert out.is_file() and out.with_suffix(".bin").is_file()


def test_extras_output_writes_per_frame_motion(run, tmp_path: Path) -> None:
    out = tmp_path / "extras.glb"
    res = run("root-motion", SAMPLE, "-o", out, "--clip", "Walk", "--output", "extras",
              "--format", "json")
    assert res.code == 0, res.err
    doc = animtool.load(out).source.document
    walk = next(a for a in doc["animations"] if a["name"] == "Walk")
    motion = walk["extras"][EXTRAS_KEY]
    assert {"times", "translation", "yaw", "delta", "velocity", "yawRate"} <= set(motion)
    tr = np.asarray(motion["translation"])
    assert tr[-1] - tr[0] == pytest.approx([0.0, 0.0, 2.8], abs=1e-6)
    data = json.loads(res.out)
    assert data["clips"][0]["root"] is None and data["clips"][0]["has_extras"]


def test_loop_on_wizard(run, tmp_path: Path) -> None:
    src = SHARED_GLTF / "Wizard.glb"
    if not src.is_file():
        pytest.skip(f"shared asset not found: {src}")
    out = tmp_path / "wizard.glb"
    res = run("root-motion", src, "-o", out, "--clip", "PickUp", "--loop", "--format", "json")
    assert res.code == 0, res.err
    clip = json.loads(res.out)["clips"][0]
    assert clip["loop_error_after"] <= 1e-9 * json.loads(res.out)["rig_height"]
    assert clip["compensated"] == ["Root"] and clip["root"] == "CharacterArmature"


@khronos.requires_validator
def test_output_passes_the_validator(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("root-motion", SAMPLE, "-o", out)
    assert res.code == 0, res.err
    assert khronos.new_problems(khronos.validate(SAMPLE), khronos.validate(out)) == []


def test_unknown_clip_and_root_exit_2_listing_candidates(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("root-motion", SAMPLE, "-o", out, "--clip", "Jog")
    assert res.code == 2
    line = _one_line(res.err)
    assert "no clip named 'Jog'; the asset has 'Idle', 'Walk', 'Run', 'TurnLeft'" in line
    res = run("root-motion", SAMPLE, "-o", out, "--root", "Pelvis")
    assert res.code == 2
    assert "no bone named 'Pelvis'; candidates: Hips" in _one_line(res.err)
    assert not out.exists()


def test_bad_choice_exit_2(run, tmp_path: Path) -> None:
    res = run("root-motion", SAMPLE, "-o", tmp_path / "o.glb", "--position", "up")
    assert res.code == 2
    assert "--position" in _one_line(res.err)


def test_rig_without_hips_exit_1(run, tmp_path: Path) -> None:
    sk = Skeleton(names=("Armature", "Bone", "Bone.001"), parents=np.array([-1, 0, 1]),
                  nodes=np.arange(3),
                  rest_translation=np.array([[0, 0, 0], [0, 1, 0], [0, 1, 0]], dtype=float),
                  rest_rotation=np.tile(quat.IDENTITY, (3, 1)), rest_scale=np.ones((3, 3)))
    clip = Clip("Wave", (Track(1, "translation", [0.0, 1.0], [[0, 1, 0], [1, 1, 0]]),))
    src = tmp_path / "bones.glb"
    animtool.save(new_asset(sk, [clip], skin=False), src)
    out = tmp_path / "out.glb"
    res = run("root-motion", src, "-o", out)
    assert res.code == 1
    assert "no recognisable hips bone; candidates: Armature, Bone, Bone.001" in _one_line(res.err)
    assert not out.exists()
    res = run("root-motion", src, "-o", out, "--root", "Bone")
    assert res.code == 0, res.err


def test_clip_that_does_not_move_exit_1(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("root-motion", SAMPLE, "-o", out, "--clip", "TurnLeft", "--rotation", "none")
    assert res.code == 1
    assert "clip 'TurnLeft': the clip does not move the hips" in _one_line(res.err)
    assert not out.exists()


def test_top_joint_gets_a_new_root_node(run, tmp_path: Path) -> None:
    asset = humanoid_asset()
    sk = asset.skeletons[0]
    bones = list(range(1, sk.bone_count))  # without the Armature: the Hips are the top joint
    sub = Skeleton(names=tuple(sk.names[b] for b in bones),
                   parents=np.maximum(sk.parents[bones] - 1, -1), nodes=np.arange(len(bones)),
                   rest_translation=sk.rest_translation[bones],
                   rest_rotation=sk.rest_rotation[bones], rest_scale=sk.rest_scale[bones])
    walk = asset.clip("Walk")
    clip = Clip("Walk", tuple(Track(t.node - 1, t.path, t.times, t.values) for t in walk.tracks))
    src = tmp_path / "no_armature.glb"
    animtool.save(new_asset(sub, [clip]), src)
    out = tmp_path / "out.glb"
    res = run("root-motion", src, "-o", out)
    assert res.code == 0, res.err
    assert animtool.load(out).node_names[-1] == "Root"
    res = run("root-motion", src, "-o", out, "--output", "none")
    assert res.code == 0, res.err


def test_refuses_to_overwrite_the_input(run, tmp_path: Path) -> None:
    src = tmp_path / "in.glb"
    src.write_bytes(SAMPLE.read_bytes())
    res = run("root-motion", src, "-o", src)
    assert res.code == 2
    assert "refusing to overwrite the input" in _one_line(res.err)
    res = run("root-motion", src, "-o", src, "--in-place", "--clip", "Walk")
    assert res.code == 0, res.err


def test_help_lists_every_option(run) -> None:
    res = run("root-motion", "--help")
    assert res.code == 0
    for opt in ("--clip", "--root", "--position", "--rotation", "--reference", "--output",
                "--loop", "--report", "--format", "-o"):
        assert opt in res.out
    assert "[default: xz]" in res.out and "[default: node]" in res.out
