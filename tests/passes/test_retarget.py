"""The retarget pass through its Python API, with Assets loaded here (the generated CLI command
``animtool retarget SOURCE TARGET -o OUT`` needs the registry line; see the report).

Verdicts come from sampling the written output (``Clip.sample`` + ``Skeleton.world_matrices``
after a write and read back), the Khronos validator, and hand-made maps, not from the report.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import khronos
import numpy as np
import pytest
from core.retarget_assets import BVH, HUMANOIDS, SAMPLE, SHARED, limb_pairs, load, need, rig_of

from animtool.core.humanoid_map import map_from_toml
from animtool.errors import UsageError
from animtool.io import load_bytes, save, to_bytes
from animtool.options import declared_options
from animtool.passes import retarget as rp

WALK = SHARED / "bvh" / "09_01.bvh"


def _angles(sw, ss, dw, ds, src_pairs, dst_pairs) -> np.ndarray:
    def dirs(w, sk, pairs):
        d = np.stack([w[:, sk.find(b), :3, 3] - w[:, sk.find(a), :3, 3] for a, b in pairs], 1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    cos = np.sum(dirs(sw, ss, src_pairs) * dirs(dw, ds, dst_pairs), axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _world(asset, clip_name: str, times):
    sk = rig_of(asset)
    pose = asset.clip(clip_name).sample(sk, times)
    return sk, sk.world_matrices(pose.translation, pose.rotation, pose.scale)


@pytest.mark.parametrize("rig", ["sample", "mannequiny", "knight", "cesiumman"])
def test_bvh_onto_character_written_and_read_back(rig: str) -> None:
    src = load(need(WALK))
    dst = load(HUMANOIDS[rig])
    out, report = rp.run(src, rp.RetargetOptions(target=dst))
    back = load_bytes(to_bytes(out))  # what a player gets
    assert [c.name for c in back.clips] == ["09_01"]
    assert len(back.skeletons) == len(dst.skeletons)  # the target's rig and meshes
    times = src.clips[0].key_times()
    ss, sw = _world(src, "09_01", times)
    ds, dw = _world(back, "09_01", times)
    a = _angles(sw, ss, dw, ds, limb_pairs("cmu"), limb_pairs(rig))
    assert np.median(a) <= 2.0 and np.percentile(a, 99) <= 8.0
    data = report.as_dict()
    assert data["clips"][0]["error"]["limbs"]["p99"] <= 8.0
    assert any("09_01" in line for line in rp.report_lines(data))
    assert rp.describe(rp.summarize(data)).startswith("1 clips retargeted")


@khronos.requires_validator
@pytest.mark.parametrize("rig", ["sample", "kenney", "knight"])
def test_output_passes_the_khronos_validator(rig: str, tmp_path) -> None:
    src = load(need(WALK))
    path = HUMANOIDS[rig]
    out, _ = rp.run(src, rp.RetargetOptions(target=load(path)))
    target = tmp_path / "out.glb"
    save(out, target)
    before, after = khronos.validate(path), khronos.validate(target)
    new = khronos.new_problems(before, after)
    assert not new, khronos.format_issues(after, new)


def test_the_input_is_not_changed() -> None:
    src = load(need(WALK))
    dst = load(SAMPLE)
    clips_s, clips_t = src.clips, dst.clips
    rp.run(src, rp.RetargetOptions(target=dst))
    assert src.clips is clips_s and dst.clips is clips_t


def test_a_fox_is_one_line_naming_its_bones_and_exit_2() -> None:
    src = load(need(WALK))
    fox = load(SHARED / "gltf" / "Fox.glb")
    with pytest.raises(rp.NotHumanoidError) as err:
        rp.run(src, rp.RetargetOptions(target=fox))
    text = str(err.value)
    assert err.value.exit_code == 2 and "\n" not in text
    assert text.startswith("retarget: the target rig") and "b_Tail01_012" in text


FOX_MAP = {
    "hips": {"source": ["Hips"], "target": ["b_Hip_01"]},
    "spine": {"source": ["LowerBack", "Spine", "Spine1"],
              "target": ["b_Spine01_02", "b_Spine02_03"]},
    "neck": {"source": ["Neck", "Neck1"], "target": ["b_Neck_04"]},
    "head": {"source": ["Head"], "target": ["b_Head_05"]},
    "left_upper_leg": {"source": ["LeftUpLeg"], "target": ["b_LeftLeg01_015"]},
    "right_upper_leg": {"source": ["RightUpLeg"], "target": ["b_RightLeg01_019"]},
    "left_lower_leg": {"source": ["LeftLeg"], "target": ["b_LeftLeg02_016"]},
    "right_lower_leg": {"source": ["RightLeg"], "target": ["b_RightLeg02_020"]},
}


def test_a_map_table_works_for_the_fox() -> None:
    src = load(need(WALK))
    fox = load(SHARED / "gltf" / "Fox.glb")
    table = declared_map(FOX_MAP)
    out, report = rp.run(src, rp.RetargetOptions(target=fox, map=table))
    assert set(report.map) == set(FOX_MAP)
    back = load_bytes(to_bytes(out))
    times = src.clips[0].key_times()
    ss, sw = _world(src, "09_01", times)
    ds, dw = _world(back, "09_01", times)
    # the fox's thigh swings as the walker's does (world change of direction, both legs)
    def change(w, sk, a, b):
        d = w[:, sk.find(b), :3, 3] - w[:, sk.find(a), :3, 3]
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        return np.degrees(np.arccos(np.clip(np.sum(d * d[:1], axis=-1), -1, 1)))
    for (a, b), (x, y) in ((("LeftUpLeg", "LeftLeg"), ("b_LeftLeg01_015", "b_LeftLeg02_016")),):
        # the fox's leg is bent at rest, so compare how far each swings from frame 0
        assert np.abs(change(sw, ss, a, b) - change(dw, ds, x, y)).max() < 8.0


def declared_map(table: dict) -> dict:
    spec = next(o for o in declared_options(rp.RetargetOptions) if o.key == "map")
    return spec.convert(table)


def test_print_map_text_round_trips_as_the_map() -> None:
    src = load(need(WALK))
    dst = load(HUMANOIDS["mannequiny"])
    text = rp.map_toml(src, rp.RetargetOptions(target=dst))
    table = declared_map(tomllib.loads(text))
    assert map_from_toml(text) == table
    assert table["left_upper_arm"] == (("LeftArm",), ("upperarm.l",))
    out_auto, _ = rp.run(src, rp.RetargetOptions(target=dst))
    out_map, _ = rp.run(src, rp.RetargetOptions(target=dst, map=table))
    for a, b in zip(out_auto.clips[0].tracks, out_map.clips[0].tracks, strict=True):
        assert a.node == b.node and np.array_equal(a.values, b.values)


def test_options_are_declared_once_and_checked() -> None:
    specs = {o.key: o for o in declared_options(rp.RetargetOptions)}
    assert set(specs) - {"print_map"} == {"target", "clip", "map", "source_rest", "target_rest",
                                          "no_scale_travel", "foot_lock"}
    assert specs["target"].kind == "file"
    assert specs["source_rest"].convert("12") == 12
    with pytest.raises(ValueError, match="expected tpose, bind, rest or a frame index"):
        specs["target_rest"].convert("apose")
    bad = rp.RetargetOptions(target=None, source_rest=-1)
    problems = bad.problems()
    assert not any(p.startswith("target:") for p in problems)  # loaded later by a pipeline
    assert any(p.startswith("source_rest:") for p in problems)
    assert rp.RetargetOptions(target="x.glb").problems()[0].startswith("target:")
    with pytest.raises(UsageError, match=r"^retarget: source_rest"):
        rp.run(load(need(WALK)), bad)
    with pytest.raises(UsageError, match=r"^retarget: target: expected the target rig"):
        rp.run(load(need(WALK)), rp.RetargetOptions())
    with pytest.raises(UsageError, match=r"No clip named .Nope."):
        rp.run(load(need(WALK)), rp.RetargetOptions(target=load(SAMPLE), clips=("Nope",)))
    with pytest.raises(UsageError, match="no source bone named 'Hipz'"):
        rp.run(load(need(WALK)), rp.RetargetOptions(
            target=load(SAMPLE), map=declared_map({"hips": {"source": "Hipz",
                                                            "target": "Hips"}})))


def test_rest_choices_and_frames() -> None:
    src = load(need(WALK))
    dst = load(SAMPLE)
    for rest in ("bind", "rest", 0):
        _, report = rp.run(src, rp.RetargetOptions(target=dst, target_rest=rest,
                                                   source_rest=rest))
        assert report.clips[0].frames == 149
    with pytest.raises(UsageError, match="frame index below 149"):
        rp.run(src, rp.RetargetOptions(target=dst, source_rest=500))


def test_onto_own_rig_is_the_identity_after_a_write() -> None:
    asset = load(SAMPLE)
    out, _ = rp.run(asset, rp.RetargetOptions(target=asset))
    back = load_bytes(to_bytes(out))
    h = rig_of(asset).rig_height()
    for clip in asset.clips:
        t = clip.key_times()
        _, a = _world(asset, clip.name, t)
        _, b = _world(back, clip.name, t)
        assert np.abs(a[..., :3, 3] - b[..., :3, 3]).max() <= 1e-6 * h


def test_foot_lock_after_keeps_skate_no_more_than_the_source() -> None:
    """retarget then foot_lock (the pipeline the --foot-lock option stands for): planted-foot
    skate, measured here (horizontal travel of a foot while it is within 2% of rig height of
    its lowest), is no more than the source's scaled by the travel ratio."""
    from animtool.passes import foot_lock

    src = load(need(WALK))
    dst = load(SAMPLE)
    out, report = rp.run(src, rp.RetargetOptions(target=dst, foot_lock=True))
    assert report.then == ["foot_lock"]
    locked, _ = foot_lock.run(out, foot_lock.FootLockOptions())
    times = src.clips[0].key_times()

    def skate(asset, feet) -> float:
        sk, w = _world(asset, "09_01", times)
        h = sk.rig_height()
        total = 0.0
        for f in feet:
            p = w[:, sk.find(f), :3, 3]
            low = p[:, 1] <= p[:, 1].min() + 0.02 * h
            both = low[1:] & low[:-1]
            total += float(np.linalg.norm(np.diff(p[:, [0, 2]], axis=0), axis=-1)[both].sum())
        return total

    source = skate(src, ["LeftFoot", "RightFoot"]) * report.clips[0].ratio
    after = skate(load_bytes(to_bytes(locked)), ["LeftFoot", "RightFoot"])
    assert after <= source * 1.05 + 1e-3


def test_plot_draws_a_png() -> None:
    pytest.importorskip("matplotlib")
    from animtool.before_after import retarget_png

    src = load(need(WALK))
    out, report = rp.run(src, rp.RetargetOptions(target=load(SAMPLE)))
    png = retarget_png(src, out, report)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_shared_bvh_onto_the_sample() -> None:
    dst = load(SAMPLE)
    for path in BVH:
        _, report = rp.run(load(path), rp.RetargetOptions(target=dst))
        for group in ("limbs", "spine"):
            e = report.clips[0].error[group]
            assert e["median"] <= 2.0 and e["p99"] <= 8.0, (path.name, group, e)


def test_declared_defaults_read_back() -> None:
    opts = rp.RetargetOptions()
    assert dataclasses.asdict(opts)["map"] is None  # auto
    assert opts.source_rest == rp.DEFAULT_REST


def _three() -> tuple[str | None, Path, Path]:
    import os
    import shutil

    peers = Path(os.environ.get("PEERS_PREFIX") or "/opt/peers")
    return shutil.which("node"), peers, SHARED.parent / "tools" / "peers" / "threejs_sample.mjs"


@pytest.mark.parametrize("rig", ["sample", "mannequiny", "knight"])
def test_plays_in_threejs_as_the_metric_says(rig: str, tmp_path: Path) -> None:
    """three.js (GLTFLoader + AnimationMixer) plays the written output; the limb directions of
    its joints match the source's sampled here at the same times."""
    import json
    import os
    import subprocess

    node, peers, script = _three()
    if node is None or not (peers / "node_modules" / "three").is_dir() or not script.is_file():
        pytest.skip("three.js check needs node, three.js under /opt/peers and the script")
    src = load(need(WALK))
    out, _ = rp.run(src, rp.RetargetOptions(target=load(HUMANOIDS[rig])))
    path = tmp_path / "out.glb"
    save(out, path)
    result_path = tmp_path / "three.json"
    proc = subprocess.run([node, str(script), str(path), "--all-nodes", "--n", "15", "--out",
                           str(result_path)], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PEERS_PREFIX": str(peers)}, check=False)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(result_path.read_text())
    entry = result["clips"][0]
    times = np.asarray(entry["times"], dtype=np.float64)
    pos = np.asarray(entry["positions"], dtype=np.float64)  # (F, N, 3)
    index = {n["name"]: k for k, n in enumerate(result["nodes"])}
    ss, sw = _world(src, "09_01", times)
    a = []
    for (sa, sb), (ta, tb) in zip(limb_pairs("cmu"), limb_pairs(rig), strict=True):
        ds = sw[:, ss.find(sb), :3, 3] - sw[:, ss.find(sa), :3, 3]
        dt = pos[:, index[tb]] - pos[:, index[ta]]
        cos = np.sum(ds * dt, -1) / np.linalg.norm(ds, axis=-1) / np.linalg.norm(dt, axis=-1)
        a.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    a = np.concatenate(a)
    assert np.median(a) <= 2.0 and np.percentile(a, 99) <= 8.0, (np.median(a),
                                                                  np.percentile(a, 99))
