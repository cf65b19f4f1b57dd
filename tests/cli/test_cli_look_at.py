"""``animtool look-at``: reports, outputs, target sources, and one-line errors with exit 1 or 2
(nothing written).
"""

from __future__ import annotations

import json
from pathlib import Path

import khronos
import numpy as np
import pytest

import animtool
from animtool.core import quat, transform
from animtool.core.clip import Clip, Track
from animtool.core.skeleton import Skeleton
from animtool.io.build import new_asset

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"
SHARED_GLTF = Path(__file__).resolve().parents[3] / "shared" / "assets" / "gltf"
CHAIN = ["Head", "Neck", "Spine2", "Spine1"]


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


def _head_residual(path: Path, clip: str, target, head: str = "Head", forward=(0, 0, 1)):
    """Degrees between the head's forward axis and the target at every key of ``clip``."""
    asset = animtool.load(path)
    sk = asset.skeletons[0]
    c = asset.clip(clip)
    times = c.key_times()
    pose = c.sample(sk, times)
    w = transform.forward_kinematics_trs(sk.parents, pose.translation, pose.rotation,
                                         pose.scale, compiled=False)[:, sk.find(head)]
    fwd = w[:, :3, :3] @ np.asarray(forward, float)
    to = np.asarray(target, float) - w[:, :3, 3]
    cos = np.sum(fwd * to, -1) / np.linalg.norm(fwd, axis=-1) / np.linalg.norm(to, axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_json_report_on_the_sample(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("look-at", SAMPLE, "-o", out, "--clip", "Idle", "--target", "0.8,1.7,2",
              "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert data["input"] == str(SAMPLE) and data["output"] == str(out)
    assert data["options"]["chain"] == "auto" and data["options"]["target"] == [0.8, 1.7, 2.0]
    (clip,) = data["clips"]
    assert clip["name"] == clip["output_name"] == "Idle"
    assert clip["chain"] == CHAIN and clip["forward_label"] == "+z"
    assert clip["weights"] == [1.0, 0.6, 0.3, 0.15]
    assert clip["residual_max"] < 1e-4 and clip["residual_mean"] <= clip["residual_max"]
    assert clip["limit_bound"] == dict.fromkeys(CHAIN, 0)
    added = [clip["max_added"][n] for n in CHAIN]
    assert added == sorted(added, reverse=True) and added[-1] > 0
    assert _head_residual(out, "Idle", (0.8, 1.7, 2.0)).max() < 0.5
    assert [c.name for c in animtool.load(out).clips] == ["Idle", "Walk", "Run", "TurnLeft"]


def test_text_report_report_file_and_new_clip(run, tmp_path: Path) -> None:
    out, report = tmp_path / "out.gltf", tmp_path / "report.json"
    res = run("look-at", SAMPLE, "-o", out, "--clip", "Walk", "--target", "2,1.2,1",
              "--max-angle", "10", "--blend-in", "0.25", "--blend-out", "0.25",
              "--as", "WalkLook", "--report", report)
    assert res.code == 0, res.err
    assert "clip 'Walk' (new clip 'WalkLook'): look at point (2, 1.2, 1), forward +z" in res.out
    assert "chain Head > Neck > Spine2 > Spine1, weights 1,0.6,0.3,0.15 (shares " \
           "49/29/15/7%)" in res.out
    head_line = next(line for line in res.out.splitlines() if line.strip().startswith("Head"))
    assert "10.0" in head_line
    data = json.loads(report.read_text())
    clip = data["clips"][0]
    assert clip["limit_bound"]["Head"] > 0 and max(clip["max_added"].values()) <= 10.0
    loaded = animtool.load(out)
    assert [c.name for c in loaded.clips] == ["Idle", "Walk", "Run", "TurnLeft", "WalkLook"]
    src = animtool.load(SAMPLE)
    sk = loaded.skeletons[0]
    times = loaded.clip("WalkLook").key_times()
    a = src.clip("Walk").sample(sk, times).rotation
    b = loaded.clip("WalkLook").sample(sk, times).rotation
    for n in CHAIN:
        assert np.degrees(quat.angle(b[:, sk.find(n)], a[:, sk.find(n)])).max() <= 10.0
    assert np.array_equal(loaded.clip("Walk").sample(sk, times).rotation, a)


def test_target_track_file_and_limits_file(run, tmp_path: Path) -> None:
    track, limits = tmp_path / "track.json", tmp_path / "limits.json"
    track.write_text(json.dumps({"times": [0, 1, 2],
                                 "points": [[-1, 1.7, 2], [1, 1.4, 2], [0, 1.6, 3]]}))
    limits.write_text(json.dumps({"Head": 45, "Neck": 30}))
    out = tmp_path / "out.glb"
    res = run("look-at", SAMPLE, "-o", out, "--clip", "Idle", "--target-track", track,
              "--limits", limits, "--format", "json")
    assert res.code == 0, res.err
    clip = json.loads(res.out)["clips"][0]
    assert clip["limits"] == [45.0, 30.0, 60.0, 60.0]
    assert clip["target"] == "track of 3 points" and clip["residual_max"] < 1e-4


def test_target_track_from_csv_is_the_json_track(run, tmp_path: Path) -> None:
    """The same t,x,y,z rows as a .csv and as JSON give the same output bytes (as ik reads)."""
    rows = [[0.0, -1, 1.7, 2], [1.0, 1, 1.4, 2], [2.0, 0, 1.6, 3]]
    csv, js = tmp_path / "track.csv", tmp_path / "track.json"
    csv.write_text("t,x,y,z\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    js.write_text(json.dumps({"times": [r[0] for r in rows], "points": [r[1:] for r in rows]}))
    outs = []
    for track in (csv, js):
        out = tmp_path / f"out_{track.suffix[1:]}.glb"
        res = run("look-at", SAMPLE, "-o", out, "--clip", "Idle", "--target-track", track)
        assert res.code == 0, res.err
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]


def test_target_node_and_explicit_chain(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("look-at", SAMPLE, "-o", out, "--clip", "Walk", "--target-node", "LeftToeBase",
              "--chain", "Head,Neck", "--weights", "1,1", "--max-angle", "90",
              "--format", "json")
    assert res.code == 0, res.err
    clip = json.loads(res.out)["clips"][0]
    assert clip["chain"] == ["Head", "Neck"] and clip["target"] == "node 'LeftToeBase'"
    assert clip["shares"] == [0.5, 0.5]
    assert clip["residual_max"] < 0.5 and sum(clip["limit_bound"].values()) == 0


def test_fox_with_auto_chain(run, tmp_path: Path) -> None:
    src = SHARED_GLTF / "Fox.glb"
    if not src.is_file():
        pytest.skip(f"shared asset not found: {src}")
    out = tmp_path / "fox.glb"
    res = run("look-at", src, "-o", out, "--clip", "Walk", "--target", "60,70,200",
              "--format", "json")
    assert res.code == 0, res.err
    clip = json.loads(res.out)["clips"][0]
    assert clip["chain"] == ["b_Head_05", "b_Neck_04", "b_Spine02_03", "b_Spine01_02"]
    assert clip["residual_max"] < 0.5 and sum(clip["limit_bound"].values()) == 0
    assert _head_residual(out, "Walk", (60, 70, 200), "b_Head_05",
                          clip["forward"]).max() < 0.5
    if khronos.validator_available()[0]:
        assert khronos.new_problems(khronos.validate(src), khronos.validate(out)) == []


@khronos.requires_validator
def test_output_passes_the_validator(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("look-at", SAMPLE, "-o", out, "--clip", "Run", "--target", "1,1.6,3",
              "--start", "0.2", "--blend-in", "0.2", "--as", "RunLook")
    assert res.code == 0, res.err
    assert khronos.new_problems(khronos.validate(SAMPLE), khronos.validate(out)) == []


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(("args", "message"), [
    (["--target", "1,2"], "Invalid value for '--target': expected 3 comma-separated numbers"),
    (["--target", "a,b,c"], "Invalid value for '--target': expected comma-separated numbers"),
    (["--target", "1,2,inf"], "expected finite numbers"),
    (["--target", "1,2,3", "--weight", "2"], "'--weight': expected a number <= 1"),
    (["--target", "1,2,3", "--weight", "nan"], "'--weight': expected a finite number"),
    (["--target", "1,2,3", "--max-angle", "0"], "'--max-angle': expected a number > 0"),
    (["--target", "1,2,3", "--blend-in", "-1"], "'--blend-in': expected a number >= 0"),
    (["--target", "1,2,3", "--weights", "1,x"], "'--weights': expected comma-separated"),
    (["--target", "1,2,3", "--weights", "1,0,1,1"], "weights: expected positive numbers"),
    (["--target", "1,2,3", "--forward", "up"], "'--forward': expected auto, +x"),
    (["--target", "1,2,3", "--start", "5"], "start: expected seconds within the clip's range"),
    (["--target", "1,2,3", "--as", "Walk"], "the asset already has a clip named 'Walk'"),
    (["--target", "1,2,3", "--target-node", "Head"], "expected exactly one of --target"),
    ([], "expected exactly one of --target X,Y,Z, --target-node NODE, --target-track FILE, "
         "got none"),
    (["--target-node", "Nope"], "look_at: target node: no node named 'Nope'"),
    (["--target-node", "LeftHand"], "'LeftHand' moves with the chain"),
    (["--target", "1,2,3", "--chain", "Head,Nek"],
     "look_at: chain: no bone named 'Nek'; candidates: Spine, Spine1, Spine2, Neck, Head"),
    (["--target", "1,2,3", "--chain", "Spine1,Head"], "'Head' is not an ancestor of 'Spine1'"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(run, tmp_path: Path, args,
                                                      message: str) -> None:
    out = tmp_path / "out.glb"
    res = run("look-at", SAMPLE, "-o", out, "--clip", "Idle", *args)
    assert res.code == 2, (res.code, res.err)
    assert message in _one_line(res.err), res.err
    assert not out.exists()


def test_unknown_clip_lists_the_clips(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("look-at", SAMPLE, "-o", out, "--clip", "Jog", "--target", "1,2,3")
    assert res.code == 2
    assert "no clip named 'Jog'; the asset has 'Idle', 'Walk', 'Run', 'TurnLeft'" in \
        _one_line(res.err)
    assert not out.exists()


@pytest.mark.parametrize(("content", "message"), [
    ("{not json", "--target-track"),
    ('{"times": [0, 1]}', "missing 'points'"),
    ('{"times": [0, 1], "points": [[0, 1, 2]]}', "expected as many points as times"),
    ('{"times": [0, 1], "points": [[0, 1, 2], [0, "x", 2]]}', "(point 1 is [0, 'x', 2])"),
    ('{"times": [1, 0], "points": [[0, 1, 2], [0, 1, 2]]}', "non-decreasing times"),
    ('{"times": [0, NaN], "points": [[0, 1, 2], [0, 1, 2]]}', "finite times and points"),
    ("[]", "expected an object with 'times' and 'points', got list"),
])
def test_bad_target_track_files(run, tmp_path: Path, content: str, message: str) -> None:
    track = tmp_path / "track.json"
    track.write_text(content)
    out, report = tmp_path / "out.glb", tmp_path / "report.json"
    res = run("look-at", SAMPLE, "-o", out, "--clip", "Idle", "--target-track", track,
              "--report", report)
    assert res.code == 2
    line = _one_line(res.err)
    assert message in line, line
    assert not out.exists() and not report.exists()


def test_bad_limits_files(run, tmp_path: Path) -> None:
    limits = tmp_path / "limits.json"
    out = tmp_path / "out.glb"
    for content, message in (('{"Head": 0}', "expected degrees in (0, 180], got Head: 0"),
                             ("[45]", "expected a table of bone name to degrees"),
                             ('{"LeftHand": 10}', "limits: 'LeftHand' not in the chain")):
        limits.write_text(content)
        res = run("look-at", SAMPLE, "-o", out, "--clip", "Idle", "--target", "1,2,3",
                  "--limits", limits)
        assert res.code == 2 and message in _one_line(res.err), res.err
    assert not out.exists()
    res = run("look-at", SAMPLE, "-o", out, "--clip", "Idle", "--target", "1,2,3",
              "--limits", tmp_path / "missing.json")
    assert res.code == 2 and "'--limits'" in _one_line(res.err)


def test_rig_without_a_head_chain_exits_1(run, tmp_path: Path) -> None:
    sk = Skeleton(names=("Armature", "Bone", "Bone.001"), parents=np.array([-1, 0, 1]),
                  nodes=np.arange(3),
                  rest_translation=np.array([[0, 0, 0], [0, 1, 0], [0, 1, 0]], dtype=float),
                  rest_rotation=np.tile(quat.IDENTITY, (3, 1)), rest_scale=np.ones((3, 3)))
    clip = Clip("Wave", (Track(1, "translation", [0.0, 1.0], [[0, 1, 0], [1, 1, 0]]),))
    src = tmp_path / "bones.glb"
    animtool.save(new_asset(sk, [clip], skin=False), src)
    out = tmp_path / "out.glb"
    res = run("look-at", src, "-o", out, "--clip", "Wave", "--target", "0,1,2")
    assert res.code == 1
    assert "no head chain found (no head or neck bone); candidates: Armature, Bone, " \
           "Bone.001 (name one with --chain)" in _one_line(res.err)
    assert not out.exists()


def test_refuses_to_overwrite_the_input(run, tmp_path: Path) -> None:
    src = tmp_path / "in.glb"
    src.write_bytes(SAMPLE.read_bytes())
    res = run("look-at", src, "-o", src, "--clip", "Idle", "--target", "1,2,3")
    assert res.code == 2 and "refusing to overwrite the input" in _one_line(res.err)
    assert src.read_bytes() == SAMPLE.read_bytes()


def test_help_states_defaults_and_units(run) -> None:
    res = run("look-at", "--help")
    assert res.code == 0
    text = " ".join(res.out.split())
    for part in ("--target X,Y,Z", "--target-node NODE", "--target-track FILE", "--chain",
                 "--weights", "[default: 60.0]", "degrees", "--eye-offset", "--blend-in S",
                 "--blend-out S", "--start S", "--end S", "--as NEW_CLIP_NAME", "--report",
                 "--format", "Range: 0-1"):
        assert part in text, part
