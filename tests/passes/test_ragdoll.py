"""ragdoll pass: the physics checks of issue 18, measured from the baked clip alone.

Every figure below comes from sampling the new clip (``Clip.sample`` + forward kinematics) in
:mod:`ragdoll_helpers`; the report supplies only the capsule geometry, masses, ground height
and the limits to check against. Real assets: the sample humanoid, CesiumMan, Wizard and a CMU
BVH; plus a rig without recognisable names built here.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

import khronos
from passes.ragdoll_helpers import measure, skeleton_of, world

import animtool
from animtool.core import quat
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track
from animtool.core.ragdoll import SkinMesh
from animtool.core.ragdoll import skin_meshes as core_skin_meshes
from animtool.core.skeleton import Skeleton
from animtool.errors import UsageError
from animtool.io.bvh import load_bvh
from animtool.io.meshes import read_meshes
from animtool.io.writer import to_bytes
from animtool.options import declared_options
from animtool.passes import ragdoll as rd

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "assets"
HUMANOID = ROOT / "sample_assets" / "humanoid.glb"


def skin_meshes(asset: Asset) -> tuple[SkinMesh, ...]:
    """What the pipeline layer hands the pass: the skinned vertices of the asset's meshes."""
    return core_skin_meshes(read_meshes(asset))


def nonsense_rig() -> Asset:
    """A tree with meaningless names standing on y = 0: a body, two hanging chains, a column
    and a side branch; the clip sways every joint and moves the root forward."""
    names = ("zork", "blip", "blip2", "blip3", "quux", "quux2", "quux3", "frob", "frob2",
             "gax", "gax2")
    parents = np.array([-1, 0, 1, 2, 0, 4, 5, 0, 7, 7, 9])
    t = np.array([[0, 1.0, 0], [0.12, -0.05, 0], [0, -0.45, 0], [0, -0.45, 0.05],
                  [-0.12, -0.05, 0], [0, -0.45, 0], [0, -0.45, 0.05], [0, 0.3, 0],
                  [0, 0.35, 0], [0.2, 0.25, 0], [0.3, 0, 0]], dtype=float)
    b = len(names)
    r = np.tile([0.0, 0.0, 0.0, 1.0], (b, 1))
    sk = Skeleton(names, parents, np.arange(b), t, r, np.ones((b, 3)))
    times = np.arange(0, 61) / 30.0
    tracks = []
    for i in range(b):
        axis = np.array([1.0, 0.3 * ((i % 3) - 1), 0.2])
        angle = 0.25 * np.sin(2 * np.pi * (0.5 + 0.1 * i) * times + i)
        tracks.append(Track(i, "rotation", times, quat.from_axis_angle(
            np.broadcast_to(axis / np.linalg.norm(axis), (len(times), 3)), angle)))
    root = np.stack([0 * times, 1.0 + 0.02 * np.sin(4 * times), 0.8 * times], axis=1)
    tracks.append(Track(0, "translation", times, root))
    return Asset((sk,), (Clip("Sway", tuple(tracks)),), sk, names)


def _load(kind: str) -> Asset:
    if kind == "humanoid":
        return animtool.load(HUMANOID)
    if kind == "nonsense":
        return nonsense_rig()
    path = SHARED / kind
    if not path.is_file():
        pytest.skip(f"shared asset {path} not found")
    return load_bvh(path) if path.suffix == ".bvh" else animtool.load(path)


# asset, clip (None: the first), hand-off time: moments of motion away from a foot strike,
# where the clip's one-frame change of velocity is small (gravity alone is g / 2 / rate)
CASES = [
    ("humanoid", "Walk", 0.7),
    ("gltf/CesiumMan.glb", None, 0.54),
    ("gltf/Wizard.glb", "Run", 0.5),
    ("bvh/09_01.bvh", None, 0.5),
    ("nonsense", "Sway", 0.6),
]
_RUNS: dict[tuple[str, str | None, float], tuple[Asset, Asset, dict]] = {}


def _run(kind: str, clip: str | None, at: float, **options: object
         ) -> tuple[Asset, Asset, dict]:
    key = (kind, clip, at, *sorted(options.items()))
    if key not in _RUNS:
        asset = _load(kind)
        opts = rd.RagdollOptions(clip=clip, at=at, skin_meshes=skin_meshes(asset), **options)
        out, report = rd.run(asset, opts)
        _RUNS[key] = (asset, out, report.as_dict())
    return _RUNS[key]


@pytest.mark.parametrize(("kind", "clip", "at"), CASES, ids=[c[0] for c in CASES])
def test_physics_from_the_baked_clip(kind: str, clip: str | None, at: float) -> None:
    before, after, report = _run(kind, clip, at)
    m = measure(before, after, report)
    print(kind, m.row())
    assert m.handoff_error <= 1e-6
    assert m.velocity_mismatch <= 0.10
    assert m.lowest >= -0.01
    assert m.worst_limit <= 2.0
    assert m.length_error <= 1e-6
    assert m.final_kinetic < 0.01 * m.peak_kinetic
    assert report["rested"] and report["rest_time"] is not None
    assert m.com_drop > 0.2  # it falls


@pytest.mark.parametrize(("kind", "clip"), [("humanoid", "Idle"), ("nonsense", "Sway")])
def test_standing_start_without_impulse_falls(kind: str, clip: str) -> None:
    before, after, report = _run(kind, clip, 0.0)
    m = measure(before, after, report)
    assert m.com_drop > 0.2, m.row()
    assert m.lowest >= -0.01 and m.worst_limit <= 2.0 and m.length_error <= 1e-6


def test_a_sliding_bone_under_a_simulated_one_is_a_free_body_baked_in_its_frame() -> None:
    """A bone whose local translation the clip moves (an IK target, a prop) cannot hang from a
    joint: it falls as a free body, and its local translation is baked against its simulated
    parent, so in world space it lands on the ground like the rest."""
    rig = nonsense_rig()
    clip = rig.clips[0]
    times = clip.tracks[0].times
    slide = np.stack([0.3 + 0.1 * np.sin(3 * times), 0 * times, 0 * times], axis=1)
    sliding = Clip("Slide", (*clip.tracks, Track(10, "translation", times, slide)))
    asset = rig.with_clips([sliding])
    out, report = rd.run(asset, rd.RagdollOptions(clip="Slide", at=0.6))
    data = report.as_dict()
    joints = {b["bone"]: b["joint"] for b in data["bodies"]}
    assert joints["gax2"] == "free" and joints["gax"] == "ball"
    m = measure(asset, out, data)
    assert m.lowest >= -0.01 and m.worst_limit <= 2.0 and m.length_error <= 1e-6, m.row()
    assert m.final_kinetic < 0.01 * m.peak_kinetic


def test_every_bone_of_a_rig_without_names_gets_a_capsule_and_default_limits() -> None:
    _, _, report = _run("nonsense", "Sway", 0.6)
    bodies = {b["bone"]: b for b in report["bodies"]}
    assert len(bodies) == 11 and report["non_physical"] == []
    assert all(b["radius"] > 0 and b["mass"] > 0 for b in bodies.values())
    assert {b["limit_source"] for b in bodies.values() if b["joint"] != "free"} <= {
        "clips", "default"}
    assert math.isclose(sum(b["mass"] for b in bodies.values()), report["total_mass"])


@pytest.mark.parametrize("kind", ["humanoid", "gltf/CesiumMan.glb", "gltf/Wizard.glb"])
def test_radii_come_from_the_skinned_vertices(kind: str) -> None:
    at = {"humanoid": 0.7, "gltf/CesiumMan.glb": 0.54, "gltf/Wizard.glb": 0.5}[kind]
    clip = {"humanoid": "Walk", "gltf/CesiumMan.glb": None, "gltf/Wizard.glb": "Run"}[kind]
    _, _, report = _run(kind, clip, at)
    skin = [b for b in report["bodies"] if b["radius_source"] == "skin"]
    assert len(skin) >= 0.6 * len(report["bodies"]), [b["bone"] for b in skin]


def test_fingers_and_end_sites_follow_their_parent() -> None:
    _before, after, report = _run("bvh/09_01.bvh", None, 0.5)
    assert {"LThumb", "LeftHandIndex1", "Head_End"} <= set(report["non_physical"])
    sk = skeleton_of(after, after.clip(report["name"]))
    clip = after.clip(report["name"])
    t = np.array([report["at"], report["end"]])
    pose = clip.sample(sk, t)
    for name in ("LThumb", "LeftHandIndex1"):
        i = sk.find(name)
        assert np.allclose(pose.rotation[0, i], pose.rotation[1, i])  # local pose kept
    w = world(sk, clip, t)
    hand, thumb = sk.find("LeftHand"), sk.find("LThumb")
    rel = [np.linalg.inv(w[k, hand]) @ w[k, thumb] for k in range(2)]
    assert np.allclose(rel[0], rel[1], atol=1e-9)  # rigidly with the hand


def test_the_source_is_kept_before_the_hand_off() -> None:
    before, after, report = _run("humanoid", "Walk", 0.7)
    src, new = before.clip("Walk"), after.clip(report["name"])
    sk = before.skeletons[0]
    t = np.linspace(0.0, 0.7, 43)
    a, b = world(sk, src, t), world(sk, new, t)
    assert np.abs(a - b).max() < 1e-6 * sk.rig_height()
    assert before.clip("Walk") is after.clip("Walk")  # the source clip stays as it came
    assert report["name"] == "Walk_ragdoll"


def test_impulse_changes_the_momentum_by_the_impulse() -> None:
    """The centre of mass (capsule centres, report masses) gains impulse / mass in the first
    frame, besides gravity: checked from the baked clip with and without the impulse."""
    push = (0.0, 0.0, 40.0)  # N s along +Z
    plain = _run("nonsense", "Sway", 0.6)
    hit = _run("nonsense", "Sway", 0.6, impulse=rd.Impulse("frob2", push))
    vel = []
    for _before, after, report in (plain, hit):
        clip = after.clip(report["name"])
        sk = after.skeletons[0]
        bodies = report["bodies"]
        bones = [sk.find(b["bone"]) for b in bodies]
        mass = np.array([b["mass"] for b in bodies])
        t = report["at"] + np.array([0.0, 1.0]) / report["rate"]
        w = world(sk, clip, t)[:, bones]
        seg = np.array([b["segment"] for b in bodies]).mean(axis=1)
        centre = np.einsum("fnij,nj->fni", w[..., :3, :3] / np.linalg.norm(
            w[..., :3, :3], axis=-2, keepdims=True), seg) + w[..., :3, 3]
        com = (centre * mass[None, :, None]).sum(1) / mass.sum()
        vel.append((com[1] - com[0]) * report["rate"])
    gained = (vel[1] - vel[0]) * plain[2]["total_mass"]
    assert np.allclose(gained, push, atol=0.15 * np.linalg.norm(push)), gained
    assert hit[2]["impulse"]["body"] == "frob2"


def test_blend_back_ends_in_the_get_up_clip() -> None:
    before, after, report = _run("humanoid", "Walk", 0.7, blend_back="Idle")
    new, idle = after.clip(report["name"]), before.clip("Idle")
    sk = before.skeletons[0]
    b = report["blend_back"]
    assert b["clip"] == "Idle" and math.isclose(b["end"] - b["start"], idle.duration)
    end_new = new.sample(sk, [new.end]).rotation
    end_idle = idle.sample(sk, [idle.end]).rotation
    assert np.degrees(quat.angle(end_new, end_idle)).max() < 1e-4
    t = b["start"] + np.array([-1.0, 0.0, 1.0]) / report["rate"]
    p = world(sk, new, t)[:, sk.joint_bones()][..., :3, 3]
    assert np.linalg.norm(p[2] - p[1], axis=-1).max() < 0.05 * sk.rig_height()  # no jump


def test_deterministic_bytes() -> None:
    asset = _load("humanoid")
    opts = rd.RagdollOptions(clip="Walk", at=0.7, impulse=rd.Impulse("Head", (0, 0, -20)))
    first = to_bytes(rd.run(asset, opts)[0])
    second = to_bytes(rd.run(_load("humanoid"), opts)[0])
    assert first == second
    seeded = rd.RagdollOptions(clip="Walk", at=0.7, seed=3)
    assert to_bytes(rd.run(asset, seeded)[0]) == to_bytes(rd.run(asset, seeded)[0])
    assert to_bytes(rd.run(asset, seeded)[0]) != first


@khronos.requires_validator
@pytest.mark.parametrize("kind", ["humanoid", "gltf/CesiumMan.glb"])
def test_output_passes_the_khronos_validator(kind: str, tmp_path: Path) -> None:
    src = HUMANOID if kind == "humanoid" else SHARED / kind
    if not src.is_file():
        pytest.skip(f"{src} not found")
    asset = animtool.load(src)
    # 0.7 s is a key of the humanoid's clips stored as float32 (0.69999999): no duplicate key
    out, _ = rd.run(asset, rd.RagdollOptions(at=0.7))
    dst = tmp_path / "out.glb"
    animtool.save(out, dst)
    assert khronos.new_problems(khronos.validate(src), khronos.validate(dst)) == []


@pytest.mark.parametrize(("options", "words"), [
    ({"at": 99.0}, "at: expected a time within the clip"),
    ({"at": -1.0}, "at: expected >= 0 s"),
    ({"impulse": rd.Impulse("Tail", (1.0, 0.0, 0.0))}, "impulse: no bone named 'Tail'"),
    ({"mass": -3.0}, "mass: expected > 0 kg"),
    ({"clip": "Nope"}, "clip: no clip named 'Nope'"),
    ({"blend_back": "Nope"}, "blend_back: no clip named 'Nope'"),
    ({"new_name": "Idle"}, "already exists"),
    ({"duration": 9.0}, "duration: expected <= 5 s"),
])
def test_bad_options_one_line_usage_error(options: dict, words: str) -> None:
    asset = _load("humanoid")
    opts = rd.RagdollOptions(**{"clip": "Walk", "at": 0.5, **options})
    with pytest.raises(UsageError) as exc:
        rd.run(asset, opts)
    text = str(exc.value)
    assert words in text and "\n" not in text and text.startswith("ragdoll: ")
    assert exc.value.exit_code == 2


def test_parse_impulse() -> None:
    assert rd.parse_impulse("mixamorig:Head:1,2.5,-3") == rd.Impulse("mixamorig:Head",
                                                                     (1.0, 2.5, -3.0))
    for bad in ("Head", "Head:1,2", "Head:a,b,c", ":1,2,3", "Head:1,2,inf", 3):
        with pytest.raises(ValueError, match="BONE:x,y,z"):
            rd.parse_impulse(bad)


def test_without_mujoco_one_line_naming_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco -> ImportError
    with pytest.raises(rd.PhysicsUnavailable) as exc:
        rd.run(_load("humanoid"), rd.RagdollOptions(clip="Walk", at=0.5))
    assert str(exc.value) == "install the physics extra: pip install 'animtool[physics]'"
    assert isinstance(exc.value, UsageError) and exc.value.exit_code == 2
    # a pipeline says so while it is checked, before any file is read
    assert rd.RagdollOptions().problems() == [rd.INSTALL_HINT]


def test_duration_ends_the_fall() -> None:
    _, after, report = _run("humanoid", "Walk", 0.7, duration=0.5)
    assert math.isclose(report["end"], 1.2) and not report["rested"]
    assert math.isclose(after.clip(report["name"]).end, 1.2)


def test_declared_options_and_hooks() -> None:
    specs = {s.key: s for s in declared_options(rd.RagdollOptions)}
    assert list(specs) == ["clip", "at", "duration", "as", "impulse", "mass", "blend_back",
                           "seed", "rate", "write_model"]
    assert specs["as"].field == "new_name" and specs["rate"].default == 60.0
    assert specs["impulse"].convert("Head:0,0,5") == rd.Impulse("Head", (0.0, 0.0, 5.0))
    assert specs["mass"].unit == "kg" and specs["at"].unit == "s"
    assert specs["write_model"].kind == "output"
    assert specs["write_model"].from_report == "model_xml"
    assert "skin_meshes" in {f.name for f in dataclasses.fields(rd.RagdollOptions)}
    assert "skin_meshes" not in {s.field for s in specs.values()}  # internal: no user option
    assert rd.PLOT == "animtool.before_after:ragdoll_png" and rd.COMMAND_HELP
    _, _, report = _run("humanoid", "Walk", 0.7)
    json.dumps(report)
    lines = rd.report_lines(report)
    assert lines[0].startswith("ragdoll: Walk -> Walk_ragdoll") and len(lines) > 5
    assert report["model_xml"].startswith("<mujoco")
    assert rd.describe(rd.summarize(report)).startswith("Walk_ragdoll: ")


def test_written_model_is_the_simulated_one() -> None:
    import mujoco

    _, _, report = _run("humanoid", "Walk", 0.7)
    model = mujoco.MjModel.from_xml_string(report["model_xml"])
    assert model.nbody == len(report["bodies"]) + 1  # and the world
    assert math.isclose(float(model.body_mass[1:].sum()), report["total_mass"], rel_tol=1e-6)
    assert math.isclose(float(model.opt.timestep), report["timestep"], rel_tol=1e-9)


def test_through_the_pipeline() -> None:
    from animtool import pipeline as pl

    reg = pl.registry()
    pipe = pl.from_passes([("ragdoll", {"clip": "Walk", "at": 0.7, "as": "Fall",
                                        "impulse": "Head:0,0,-10", "mass": 80.0})], reg)
    step = pipe.steps[0]
    assert step.options.new_name == "Fall" and step.options.mass == 80.0
    assert step.options.impulse == rd.Impulse("Head", (0.0, 0.0, -10.0))
    out, _reports = pl.run_pipeline(_load("humanoid"), pipe)
    assert "Fall" in [c.name for c in out.clips]
    with pytest.raises(pl.PipelineError) as exc:
        pl.from_passes([("ragdoll", {"mass": -1.0, "impulse": "Head"})], reg)
    text = str(exc.value)
    assert "pass[0].mass" in text and "pass[0].impulse" in text


def test_plot_draws_the_fall() -> None:
    pytest.importorskip("matplotlib")
    import importlib

    module, _, name = rd.PLOT.partition(":")
    draw = getattr(importlib.import_module(module), name)
    before, after, report = _run("humanoid", "Walk", 0.7)
    png = draw(before, after, report)
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000
    from animtool.before_after import side_axis

    assert np.allclose(side_axis(np.array([[0.0, 1.0, 0.0], [3.0, 0.0, 4.0]])), [0.6, 0, 0.8])
    assert np.allclose(side_axis(np.zeros((2, 3))), [0, 0, 1])


def test_threejs_plays_the_fall(tmp_path: Path) -> None:
    """three.js (GLTFLoader + AnimationMixer) plays the written fall as animtool samples it."""
    import os
    import shutil
    import subprocess

    peers = Path(os.environ.get("PEERS_PREFIX") or "/opt/peers")
    script = SHARED.parent / "tools" / "peers" / "threejs_sample.mjs"
    node = shutil.which("node")
    if node is None or not (peers / "node_modules" / "three").is_dir() or not script.is_file():
        pytest.skip("three.js check needs node, three.js under PEERS_PREFIX and the script")
    _, after, report = _run("humanoid", "Walk", 0.7)
    path = tmp_path / "fall.glb"
    animtool.save(after, path)
    out = tmp_path / "three.json"
    proc = subprocess.run([node, str(script), str(path), "--clip", report["name"], "--all-nodes",
                           "--n", "25", "--out", str(out)], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "PEERS_PREFIX": str(peers)},
                          check=False)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    loaded = animtool.load(path)
    scene = loaded.scene
    entry = result["clips"][0]
    clip = loaded.clip(report["name"])
    assert entry["duration"] == pytest.approx(clip.end, abs=1e-6)
    times = np.asarray(entry["times"], dtype=np.float64)
    bones = [scene.bone_of_node(e["node"]) for e in result["nodes"]]
    pose = clip.sample(scene, times)
    ours = scene.world_matrices(pose.translation, pose.rotation, pose.scale)[:, bones][..., :3, 3]
    theirs = np.asarray(entry["positions"], dtype=np.float64)
    assert np.abs(ours - theirs).max() <= 1e-4 * scene.rig_height()


def test_every_reason_at_once() -> None:
    opts = rd.RagdollOptions(clip="Walk", at=99.0, impulse=rd.Impulse("Tail", (0, 0, 1)),
                             new_name="Idle")
    with pytest.raises(UsageError) as exc:
        rd.run(_load("humanoid"), opts)
    text = str(exc.value)
    assert text.count("ragdoll: ") == 1
    for words in ("as: a clip named 'Idle'", "at: expected a time", "impulse: no bone"):
        assert words in text
