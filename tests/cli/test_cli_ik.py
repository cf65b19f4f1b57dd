"""``animtool ik`` and ``animtool foot-lock``: reports, target kinds, validator-clean output,
and one-line errors (exit 2, nothing written)."""

from __future__ import annotations

import json
from pathlib import Path

import khronos
import numpy as np
import pytest

import animtool
from animtool.core import quat
from animtool.core.clip import Clip, Track, uniform_times
from animtool.core.skeleton import Skeleton
from animtool.io.build import new_asset

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


def _foot_track(points_offset, clip="Walk") -> tuple[np.ndarray, np.ndarray]:
    asset = animtool.load(SAMPLE)
    c = asset.clip(clip)
    times = uniform_times(c.start, c.end, 30.0)
    sk = asset.scene
    pose = c.sample(sk, times)
    w = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    return times, w[:, sk.find("LeftFoot"), :3, 3] + np.asarray(points_offset)


def test_json_report_on_the_sample(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("ik", SAMPLE, "-o", out, "--clip", "Idle", "--effector", "LeftHand",
              "--target", "0.45,1.2,0.3", "--start", "0.5", "--end", "1.5", "--blend", "0.25",
              "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert data["chain"] == ["LeftArm", "LeftForeArm"] and data["solver"] == "two-bone"
    assert data["reached"] == data["frames"] and data["unreachable"] == 0
    assert data["residual_max_relative"] <= 1e-4
    assert data["window"] == [0.5, 1.5] and data["blend"] == 0.25
    assert data["input"] == str(SAMPLE) and data["output"] == str(out)
    loaded = animtool.load(out)
    sk = loaded.scene
    pose = loaded.clip("Idle").sample(sk, np.array([1.0]))
    w = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    np.testing.assert_allclose(w[0, sk.find("LeftHand"), :3, 3], [0.45, 1.2, 0.3], atol=1e-5)


def test_text_report_and_report_file(run, tmp_path: Path) -> None:
    out, report = tmp_path / "out.gltf", tmp_path / "report.json"
    res = run("ik", SAMPLE, "-o", out, "--clip", "Walk", "--effector", "LeftHand",
              "--chain-length", "3", "--target", "0.4,1.3,1.0", "--max-angle", "60",
              "--report", report)
    assert res.code == 0, res.err
    assert "LeftHand reaches point [0.4, 1.3, 1.0] with ccd on LeftShoulder > LeftArm > " \
           "LeftForeArm" in res.out
    assert "frames/s" in res.out
    data = json.loads(report.read_text())
    assert data["solver"] == "ccd" and data["iterations_max"] <= 16
    assert out.is_file() and out.with_suffix(".bin").is_file()


@pytest.mark.parametrize("kind", ["json", "csv"])
def test_target_track_files(run, tmp_path: Path, kind: str) -> None:
    times, points = _foot_track([0.0, 0.06, 0.02])
    path = tmp_path / f"track.{kind}"
    if kind == "json":
        path.write_text(json.dumps({"times": times.tolist(), "points": points.tolist()}))
    else:
        rows = ["t,x,y,z"] + [",".join(repr(float(v)) for v in (t, *p))
                              for t, p in zip(times, points, strict=True)]
        path.write_text("\n".join(rows) + "\n")
    out = tmp_path / "out.glb"
    res = run("ik", SAMPLE, "-o", out, "--clip", "Walk", "--effector", "LeftFoot",
              "--target-track", path, "--effector-rotation", "world", "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert data["reached"] == data["frames"]
    assert data["changed"] == ["LeftUpLeg", "LeftLeg", "LeftFoot"]
    assert data["target"] == f"track of {len(times)} points"


def test_target_node_and_root(run, tmp_path: Path) -> None:
    """The right hand reaches for the head node, the chain named by its root bone."""
    out = tmp_path / "out.glb"
    res = run("ik", SAMPLE, "-o", out, "--clip", "Idle", "--effector", "RightHand",
              "--root", "RightShoulder", "--target-node", "Head", "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert data["chain"] == ["RightShoulder", "RightArm", "RightForeArm"]
    assert data["solver"] == "ccd" and data["reached"] == data["frames"]


def test_soften_and_pole_on_a_two_bone_leg(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("ik", SAMPLE, "-o", out, "--clip", "Idle", "--effector", "LeftFoot",
              "--target", "0.09,0.2,0.25", "--pole", "0,0,1", "--soften", "0.97",
              "--format", "json")
    assert res.code == 0, res.err
    assert json.loads(res.out)["reached"] == json.loads(res.out)["frames"]


@khronos.requires_validator
def test_output_passes_the_validator(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("ik", SAMPLE, "-o", out, "--clip", "Run", "--effector", "RightHand",
              "--target", "-0.3,1.2,2.0", "--start", "0.5", "--end", "1.5", "--blend", "0.2")
    assert res.code == 0, res.err
    assert khronos.new_problems(khronos.validate(SAMPLE), khronos.validate(out)) == []


def test_wizard_arm(run, shared_gltf: Path, tmp_path: Path) -> None:
    src = shared_gltf / "Wizard.glb"
    out = tmp_path / "wizard.glb"
    res = run("ik", src, "-o", out, "--clip", "Idle", "--effector", "Fist.L",
              "--target-node", "Head", "--format", "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert data["chain"] == ["UpperArm.L", "LowerArm.L"]
    assert data["reached"] + data["unreachable"] >= data["frames"] - 1


@pytest.mark.parametrize(("args", "message"), [
    (["--clip", "Jog", "--effector", "LeftHand", "--target", "0,1,0"],
     "ik: no clip named 'Jog'; the asset has 'Idle', 'Walk', 'Run', 'TurnLeft'"),
    (["--clip", "Walk", "--effector", "LeftPaw", "--target", "0,1,0"],
     "ik: no bone named 'LeftPaw'"),
    (["--clip", "Walk", "--effector", "LeftHand", "--root", "RightArm", "--target", "0,1,0"],
     "is not below root 'RightArm': the chain must be a parent line"),
    (["--clip", "Walk", "--effector", "LeftHand", "--root", "LeftHand", "--target", "0,1,0"],
     "root 'LeftHand' is the effector itself"),
    (["--clip", "Walk", "--effector", "LeftHand", "--chain-length", "20", "--target", "0,1,0"],
     "chain_length 20: effector 'LeftHand' has only"),
    (["--clip", "Walk", "--effector", "LeftHand", "--chain-length", "2", "--root", "LeftArm",
      "--target", "0,1,0"], "expected one of --chain-length and --root, got both"),
    (["--clip", "Walk", "--effector", "LeftHand"],
     "expected exactly one of --target X,Y,Z, --target-node NODE, --target-track FILE, got "
     "none"),
    (["--clip", "Walk", "--effector", "LeftHand", "--target", "0,1,0", "--target-node", "Head"],
     "got --target, --target-node"),
    (["--clip", "Walk", "--effector", "LeftHand", "--target", "0,1"],
     "expected 3 comma-separated numbers"),
    (["--clip", "Walk", "--effector", "LeftHand", "--target-node", "LeftForeArm"],
     "target node 'LeftForeArm' moves with the chain"),
    (["--clip", "Walk", "--effector", "LeftHand", "--target", "0,1,0", "--solver", "two-bone",
      "--chain-length", "3"], "solver two-bone: expected a chain of 2 bones"),
    (["--clip", "Walk", "--effector", "LeftHand", "--target", "0,1,0", "--max-angle", "30",
      "--solver", "two-bone"], "--max-angle: joint limits need the ccd solver"),
    (["--clip", "Walk", "--effector", "LeftHand", "--target", "0,1,0", "--max-angle", "200"],
     "--max-angle"),
    (["--clip", "Walk", "--effector", "LeftHand", "--target", "0,1,0", "--weight", "2"],
     "--weight"),
    (["--clip", "Walk", "--effector", "LeftHand", "--target", "0,1,0", "--start", "1.5",
      "--end", "0.5"], "start (1.5 s) is after end (0.5 s)"),
    (["--clip", "Walk", "--effector", "LeftHand", "--target", "0,1,0", "--end", "9"],
     "end 9 s is outside the clip 'Walk' [0, 2] s"),
    (["--clip", "Walk", "--effector", "LeftHand", "--target", "0,1,0", "--solver", "ccd",
      "--pole", "0,0,1"], "pole: a pole vector needs the two-bone solver"),
    (["--clip", "Walk", "--effector", "LeftHand", "--target", "0,1,0", "--solver", "jacobian"],
     "--solver"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(run, tmp_path: Path, args, message):
    out = tmp_path / "out.glb"
    res = run("ik", SAMPLE, "-o", out, *args)
    assert res.code == 2, res.err
    assert message in _one_line(res.err)
    assert not out.exists()


@pytest.mark.parametrize(("content", "suffix", "message"), [
    ("not json", ".json", "not JSON"),
    ('{"times": [0, 1]}', ".json", "missing 'points'"),
    ('{"times": [0, 1], "points": [[0, 1, 0]]}', ".json",
     "expected as many points as times"),
    ('{"times": [1, 0], "points": [[0, 1, 0], [0, 1, 1]]}', ".json",
     "expected non-decreasing times"),
    ('{"times": [0], "points": [[0, 1]]}', ".json", "point 0 is [0, 1]"),
    ("t,x,y,z\n0,0,1,0\n1,0,1\n", ".csv", "line 3: expected 4 finite numbers"),
    ("0,0,1,0\nzero,0,1,0\n", ".csv", "line 2: expected t,x,y,z numbers"),
])
def test_bad_target_track_is_one_line_exit_2(run, tmp_path: Path, content, suffix, message):
    track = tmp_path / f"track{suffix}"
    track.write_text(content)
    out = tmp_path / "out.glb"
    res = run("ik", SAMPLE, "-o", out, "--clip", "Walk", "--effector", "LeftFoot",
              "--target-track", track)
    assert res.code == 2, res.err
    line = _one_line(res.err)
    assert "--target-track" in line and message in line
    assert not out.exists()


def test_non_uniform_scale_on_the_chain_exit_1(run, tmp_path: Path) -> None:
    sk = Skeleton(names=("root", "upper", "fore", "hand"), parents=np.array([-1, 0, 1, 2]),
                  nodes=np.arange(4),
                  rest_translation=np.array([[0, 1, 0], [0.3, 0, 0], [0.3, 0, 0], [0.3, 0, 0]],
                                            dtype=float),
                  rest_rotation=np.tile(quat.IDENTITY, (4, 1)),
                  rest_scale=np.array([[1, 1, 1], [1, 3, 1], [1, 1, 1], [1, 1, 1]], dtype=float))
    clip = Clip("Wave", (Track(2, "rotation", [0.0, 1.0], np.tile(quat.IDENTITY, (2, 1))),))
    src = tmp_path / "arm.glb"
    animtool.save(new_asset(sk, [clip]), src)
    out = tmp_path / "out.glb"
    res = run("ik", src, "-o", out, "--clip", "Wave", "--effector", "hand", "--target",
              "0.3,1.3,0")
    assert res.code == 1
    assert "bone 'upper' has a non-uniform scale" in _one_line(res.err)
    assert not out.exists()


def test_refuses_to_overwrite_the_input(run, tmp_path: Path) -> None:
    src = tmp_path / "in.glb"
    src.write_bytes(SAMPLE.read_bytes())
    res = run("ik", src, "-o", src, "--clip", "Idle", "--effector", "LeftHand", "--target",
              "0.4,1.2,0.3")
    assert res.code == 2
    assert "refusing to overwrite the input" in _one_line(res.err)


def test_help_lists_every_option_with_defaults(run) -> None:
    res = run("ik", "--help")
    assert res.code == 0
    for opt in ("--clip", "--effector", "--target", "--target-node", "--target-track",
                "--chain-length", "--root", "--solver", "--max-angle", "--weight", "--start",
                "--end", "--blend", "--pole", "--soften", "--effector-rotation", "--iterations",
                "--tolerance", "--rate", "--report", "--format", "-o"):
        assert opt in res.out
    text = " ".join(res.out.split())
    assert "[default: auto]" in text and "[default: 0.001%]" in text


# ---------------------------------------------------------------------------- foot-lock
def test_foot_lock_json_report(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("foot-lock", SAMPLE, "-o", out, "--clip", "Walk", "--clip", "Run", "--format",
              "json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert [c["name"] for c in data["clips"]] == ["Walk", "Run"]
    for c in data["clips"]:
        assert c["status"] == "locked" and c["mode"] == "travel"
        assert c["skate_cut"] >= 0.9 and c["contacts"]
        assert {"foot", "start_frame", "end_frame", "start", "end"} <= set(c["contacts"][0])
    assert [f["foot"] for f in data["feet"]] == ["LeftFoot", "RightFoot"]


def test_foot_lock_text_and_options(run, tmp_path: Path) -> None:
    out, report = tmp_path / "out.glb", tmp_path / "r.json"
    res = run("foot-lock", SAMPLE, "-o", out, "--feet", "LeftFoot,RightFoot", "--height",
              "2cm", "--slow", "40cm/s", "--blend", "0.05", "--mode", "travel", "--report",
              report)
    assert res.code == 0, res.err
    assert "feet: LeftFoot on LeftUpLeg > LeftLeg; RightFoot on RightUpLeg > RightLeg" in res.out
    assert "Walk" in res.out and "travel" in res.out
    data = json.loads(report.read_text())
    assert data["height"] == pytest.approx(0.02) and data["slow"] == pytest.approx(0.4)


@khronos.requires_validator
def test_foot_lock_output_passes_the_validator(run, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("foot-lock", SAMPLE, "-o", out)
    assert res.code == 0, res.err
    assert khronos.new_problems(khronos.validate(SAMPLE), khronos.validate(out)) == []


@pytest.mark.parametrize(("args", "message"), [
    (["--clip", "Jog"], "foot_lock: no clip named 'Jog'"),
    (["--feet", "LeftPaw"], "foot_lock: no bone named 'LeftPaw'"),
    (["--feet", "LeftFoot,,"], "expected 'auto' or bone names"),
    (["--speed", "fast"], "'--speed'"),
    (["--height", "-2cm"], "'--height'"),
    (["--mode", "travel", "--speed", "1.4"], "speed: a ground speed applies to in-place clips"),
    (["--soften", "0"], "'--soften'"),
    (["--leg", "LeftUpLeg,LeftLeg"], "expected three bone names THIGH,SHIN,FOOT, got "
                                     "'LeftUpLeg,LeftLeg'"),
    (["--leg", "LeftUpLeg,LeftLeg,LeftPaw"], "animtool: error: foot_lock: leg "
     "'LeftUpLeg,LeftLeg,LeftPaw': no bone named 'LeftPaw'; children of 'LeftLeg': LeftFoot"),
    (["--leg", "LeftUpLeg,LeftFoot,LeftToeBase"], "'LeftFoot' is not a child of 'LeftUpLeg'"),
    (["--leg", "LeftUpLeg,LeftLeg,LeftFoot", "--feet", "LeftFoot"],
     "expected one of --feet and --leg, got both"),
])
def test_foot_lock_bad_input_exit_2(run, tmp_path: Path, args, message) -> None:
    out = tmp_path / "out.glb"
    res = run("foot-lock", SAMPLE, "-o", out, *args)
    assert res.code == 2, res.err
    assert message in _one_line(res.err)
    assert not out.exists()


def test_foot_lock_without_feet_exit_1(run, tmp_path: Path) -> None:
    from animtool.synth import chain_rig

    sk, clip = chain_rig(5, 8)
    src = tmp_path / "chain.glb"
    animtool.save(new_asset(sk, [clip]), src)
    out = tmp_path / "out.glb"
    res = run("foot-lock", src, "-o", out)
    assert res.code == 1
    assert "no feet found" in _one_line(res.err)
    assert not out.exists()


def test_foot_lock_named_legs_on_a_rig_whose_leg_names_mean_nothing(run, tmp_path: Path) -> None:
    """The legs are found by structure (was: by name only, exit 1); a rig with no leg at all
    fails in one line (exit 1), nothing written; --leg gives the original's result."""
    from passes.foot_lock_helpers import LEFT_LEG, RIGHT_LEG, renamed_humanoid

    import animtool
    from animtool.io.build import new_asset
    from animtool.synth import chain_rig

    src, out = renamed_humanoid(tmp_path / "renamed.glb"), tmp_path / "out.glb"
    res = run("foot-lock", src, "-o", out, "--clip", "Walk", "--format", "json")
    assert res.code == 0, res.err
    assert [f["foot"] for f in json.loads(res.out)["feet"]] == ["Widget", "Whatsit"]
    out.unlink()
    chain = tmp_path / "chain.glb"
    animtool.save(new_asset(*(lambda sk, clip: (sk, [clip]))(*chain_rig(6, 10))), chain)
    res = run("foot-lock", chain, "-o", out)
    assert res.code == 1
    assert _one_line(res.err) == ("animtool: error: foot_lock: no feet found (no humanoid hips "
                                  "and feet by name or shape, no leg ending at the lowest "
                                  "joints of the rig); name them with --feet, or the legs with "
                                  "--leg THIGH,SHIN,FOOT")
    assert not out.exists()
    res = run("foot-lock", src, "-o", out, "--clip", "Walk", "--leg", ",".join(LEFT_LEG),
              "--leg", ",".join(RIGHT_LEG), "--format", "json")
    assert res.code == 0, res.err
    named = json.loads(res.out)
    res = run("foot-lock", SAMPLE, "-o", tmp_path / "original.glb", "--clip", "Walk",
              "--format", "json")
    original = json.loads(res.out)
    assert [f["foot"] for f in named["feet"]] == [LEFT_LEG[2], RIGHT_LEG[2]]
    (walk,), (walk_original,) = named["clips"], original["clips"]
    assert walk["skate_before"] == walk_original["skate_before"] > 0.01
    # the hold gives way a little where the legs cannot reach (was < 1e-9 when contacts were
    # shorter)
    assert walk["skate_after"] == walk_original["skate_after"] < 0.05 * walk["skate_before"]
    assert len(walk["contacts"]) == len(walk_original["contacts"]) == 5  # 2 + 3 (toe-off at 0)


# ---------------------------------------------------------------------------- contacts
def test_foot_lock_print_contacts_and_give_them_back(run, tmp_path: Path) -> None:
    """--print-contacts writes the stances as TOML; fed back with --contacts (one stance
    removed by hand) the pass holds exactly those; 'auto' is the detector's."""
    import tomllib

    printed, out = tmp_path / "contacts.toml", tmp_path / "out.glb"
    res = run("foot-lock", SAMPLE, "-o", out, "--clip", "Walk", "--print-contacts", printed,
              "--format", "json")
    assert res.code == 0, res.err
    table = tomllib.loads(printed.read_text(encoding="utf-8"))["contacts"]["Walk"]
    detected = json.loads(res.out)["clips"][0]["contacts"]
    assert sorted(table) == ["LeftFoot", "RightFoot"]
    assert sum(len(v) for v in table.values()) == len(detected) == 5
    first = next(c for c in detected if c["foot"] == "LeftFoot")
    assert table["LeftFoot"][0] == pytest.approx([first["start"], first["end"]], abs=1e-4)
    table["LeftFoot"] = table["LeftFoot"][1:]  # edit: drop the first left stance
    edited = tmp_path / "edited.toml"
    edited.write_text("[contacts.Walk]\n" + "".join(
        f"{foot} = {json.dumps(spans)}\n" for foot, spans in table.items()), encoding="utf-8")
    res = run("foot-lock", SAMPLE, "-o", out, "--clip", "Walk", "--contacts", edited,
              "--format", "json")
    assert res.code == 0, res.err
    given = json.loads(res.out)["clips"][0]["contacts"]
    assert len(given) == 4 and [c["foot"] for c in given].count("LeftFoot") == 1
    res = run("foot-lock", SAMPLE, "-o", out, "--clip", "Walk", "--contacts", "auto",
              "--format", "json")
    assert res.code == 0 and len(json.loads(res.out)["clips"][0]["contacts"]) == 5


@pytest.mark.parametrize(("content", "message"), [
    ("[contacts.Walk]\nLeftFoot = [[0.5, 0.2]]\n",
     "bad.toml': at /contacts/Walk/LeftFoot/0: expected [start, end] seconds with 0 <= start "
     "<= end, got [0.5, 0.2]"),
    ("[contacts.Walk]\nLeftFoot = 3\n",
     "bad.toml': at /contacts/Walk/LeftFoot: expected an array of [start, end] seconds, got 3"),
    ("x = [", "bad.toml': not TOML"),
    ("[contacts.Walk]\nLeftFot = [[0.1, 0.2]]\n",
     "foot_lock: contacts: clip 'Walk': no leg ends at 'LeftFot' (the feet are 'LeftFoot', "
     "'RightFoot')"),
    ("[contacts.Jog]\nLeftFoot = [[0.1, 0.2]]\n",
     "foot_lock: contacts: clip 'Jog' is not one of the clips processed ('Walk')"),
])
def test_foot_lock_a_bad_contacts_file_is_one_error_line(run, tmp_path: Path, content: str,
                                                         message: str) -> None:
    bad, out = tmp_path / "bad.toml", tmp_path / "out.glb"
    bad.write_text(content, encoding="utf-8")
    res = run("foot-lock", SAMPLE, "-o", out, "--clip", "Walk", "--contacts", bad)
    assert res.code == 2
    assert message in _one_line(res.err)
    assert not out.exists()


def test_foot_lock_adjust_hips_lowers_only_where_a_hold_is_out_of_reach(run, tmp_path: Path
                                                                        ) -> None:
    out = tmp_path / "out.glb"
    res = run("foot-lock", SAMPLE, "-o", out, "--clip", "Walk", "--adjust-hips", "--format",
              "json")
    assert res.code == 0, res.err
    c = json.loads(res.out)["clips"][0]
    assert 0.0 <= c["hips_lowered"] < 0.03  # m: slightly, on the sample's own walk
