"""The --html page in headless Chromium: loads cleanly, draws, lists clips, works offline,
and three.js's pose agrees with animtool's own sampling (clip.sample + world_matrices)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from animtool.io.anyformat import load_any
from animtool.passes.compress import rig_height
from animtool.viewer import open_file, write_html

POSE_TOLERANCE = 1e-5  # x rig height
POSE_TIMES = 10  # per clip
ASSETS = ["humanoid.glb", "Fox.glb", "CesiumMan.glb",
          "InterpolationTest/interpolation_test.gltf"]  # STEP and CUBICSPLINE; its image missing


@pytest.fixture
def html(tmp_path: Path, asset_path):
    def _html(*names: str, clip: str | None = None) -> str:
        out = tmp_path / "view.html"
        write_html([open_file(asset_path(n)) for n in names], out, clip)
        return out.as_uri()

    return _html


def test_page_loads_draws_and_lists_clips(html, asset_path, open_page) -> None:
    page = open_page(html("humanoid.glb"))
    names = [c.name for c in load_any(asset_path("humanoid.glb")).clips]
    options = page.js("[...document.querySelectorAll('#clip option')].map(o => o.value)")
    assert options == names
    assert page.js("window.animtool.clips") == names
    png = page.page.locator("#canvas").screenshot()
    from PIL import Image

    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).reshape(-1, 3)
    background = np.array([0x2B, 0x2F, 0x36])
    # the model and the skeleton cover a real part of the view, in more than a few colours
    off_background = np.abs(pixels.astype(int) - background).sum(axis=1) > 30
    assert off_background.mean() > 0.02, f"canvas nearly blank ({off_background.mean():.4f})"
    assert len(np.unique(pixels, axis=0)) > 50
    assert page.errors == []


def test_controls_move_the_pose(html, open_page) -> None:
    page = open_page(html("humanoid.glb", clip="Walk"))
    assert page.js("window.animtool.state().clip") == "Walk"
    page.page.fill("#time", "0.5")
    page.page.locator("#time").dispatch_event("input")
    assert page.js("window.animtool.state().time") == pytest.approx(0.5)
    page.page.click("#play")
    page.page.wait_for_timeout(300)
    assert page.js("window.animtool.state().playing") is True
    page.page.click("#play")
    assert page.js("window.animtool.state().playing") is False
    for cam in ("front", "side", "top"):
        page.page.click(f"[data-cam={cam}]")
    page.page.select_option("#clip", "Run")
    assert page.js("window.animtool.state().clip") == "Run"
    ticks = page.js("document.getElementById('keys').width")
    assert ticks > 0
    assert page.errors == []


def test_html_works_offline(html, open_page) -> None:
    page = open_page(html("humanoid.glb"), offline=True)
    assert page.js("window.animtool.clips")
    page.js("window.animtool.pose('Walk', 0.3)")
    outside = [u for u in page.requests if not u.startswith(("file:", "blob:", "data:"))]
    assert outside == []
    assert page.errors == []


@pytest.mark.parametrize("name", ASSETS)
def test_pose_matches_animtool_sampling(name: str, html, asset_path, open_page) -> None:
    """Bones' world positions (the hook's pose) within 1e-5 x rig height of animtool's
    clip.sample + world_matrices at 10 times per clip; the matrices' 3x3 parts (rotation and
    scale, dimensionless) within 1e-5 too."""
    path = asset_path(name)
    asset = load_any(path)
    height = rig_height(asset)
    page = open_page(html(name))
    scene = asset.scene
    worst = worst_basis = 0.0
    for clip in asset.clips:
        times = np.linspace(clip.start, clip.end, POSE_TIMES)
        pose = clip.sample(scene, times)
        world = scene.world_matrices(pose.translation, pose.rotation, pose.scale)
        for ti, t in enumerate(times):
            got = page.js("([c, t]) => window.animtool.pose(c, t)", [clip.name, float(t)])
            nodes = [b for b in range(scene.bone_count) if str(int(scene.nodes[b])) in got]
            assert len(nodes) >= max((len(sk.joint_bones()) for sk in asset.skeletons),
                                     default=1)
            theirs = np.array([got[str(int(scene.nodes[b]))] for b in nodes])
            worst = max(worst, float(np.abs(world[ti, nodes, :3, 3] - theirs).max()))
            mats = page.js("([c, t]) => window.animtool.matrices(c, t)", [clip.name, float(t)])
            basis = np.array([np.reshape(mats[str(int(scene.nodes[b]))], (4, 4)).T[:3, :3]
                              for b in nodes])
            worst_basis = max(worst_basis, float(np.abs(world[ti, nodes, :3, :3] - basis).max()))
    print(f"{name}: max |three.js - animtool| = {worst:.3g} = {worst / height:.3g} x rig height;"
          f" 3x3 parts {worst_basis:.3g}")
    assert worst <= POSE_TOLERANCE * height
    assert worst_basis <= POSE_TOLERANCE
    assert page.errors == []
    # nothing fetched but the page itself (a missing external image is replaced, not fetched)
    assert [u for u in page.requests if not u.startswith(("blob:", "data:"))] == [
        page.page.url]


def test_curves_are_the_bone_local_channels(html, asset_path, open_page) -> None:
    """The curve view plots the selected bone's local rotation (XYZ Euler angles) and
    translation; checked against animtool's sampling (scipy for the angles)."""
    from scipy.spatial.transform import Rotation

    asset = load_any(asset_path("humanoid.glb"))
    page = open_page(html("humanoid.glb", clip="Walk"))
    clip = asset.clip("Walk")
    scene = asset.scene
    for name in ("Hips", "LeftUpLeg", "RightForeArm"):
        b = scene.find(name)
        got = page.js("(n) => window.animtool.curves(n)", int(scene.nodes[b]))
        times = np.array(got["times"])
        assert times[0] == pytest.approx(clip.start) and times[-1] == pytest.approx(clip.end)
        pose = clip.sample(scene, times)
        series = got["series"][0]
        assert np.allclose(np.array(series["pos"]).T, pose.translation[:, b], atol=1e-6)
        euler = Rotation.from_quat(pose.rotation[:, b]).as_euler("XYZ", degrees=True)
        delta = (np.array(series["rot"]).T - euler + 180.0) % 360.0 - 180.0
        assert np.abs(delta).max() < 1e-3, name
    assert page.errors == []


def test_timeline_marks_every_key(html, asset_path, open_page) -> None:
    """The strip under the scrubber has one tick per key of the clip (humanoid keys are far
    enough apart that no two ticks share a pixel column)."""
    keys = load_any(asset_path("humanoid.glb")).clip("Run").key_times()
    page = open_page(html("humanoid.glb", clip="Run"))
    columns = page.js("""() => {
        const c = document.getElementById('keys');
        const d = c.getContext('2d').getImageData(0, 0, c.width, 1).data;
        const out = [];
        for (let x = 0; x < c.width; x++) out.push(d[4 * x + 3] > 0 ? 1 : 0);
        return out;
    }""")
    ticks = int(np.sum(np.diff(np.concatenate([[0], columns])) == 1))
    assert ticks == len(keys)


def test_gltf_with_external_buffer_is_handed_over_as_glb(html, asset_path, open_page) -> None:
    """A .gltf whose .bin three.js would have to fetch is embedded as the GLB io writes; the
    page shows it as it shows the .glb."""
    path = asset_path("humanoid.gltf")
    assert open_file(path).model[:4] == b"glTF"
    asset = load_any(path)
    page = open_page(html("humanoid.gltf"))
    clip = asset.clip("Walk")
    pose = clip.sample(asset.scene, [0.55])
    world = asset.scene.world_matrices(pose.translation, pose.rotation, pose.scale)[0, :, :3, 3]
    got = page.js("() => window.animtool.pose('Walk', 0.55)")
    theirs = np.array([got[str(int(n))] for n in asset.scene.nodes])
    assert np.abs(theirs - world).max() <= POSE_TOLERANCE * rig_height(asset)
    assert page.errors == []


def test_playback_speed_and_loop(html, open_page) -> None:
    page = open_page(html("humanoid.glb", clip="Walk"))  # Walk: 0 to 2 s
    p = page.page
    p.select_option("#speed", "2")
    p.uncheck("#loop")
    page.js("window.animtool.setTime(1.5)")
    p.click("#play")
    p.wait_for_function("!window.animtool.state().playing", timeout=10_000)
    state = page.js("window.animtool.state()")
    assert state["time"] == pytest.approx(2.0) and state["speed"] == 2
    p.check("#loop")
    page.js("window.animtool.setTime(1.8)")
    p.click("#play")
    p.wait_for_function("window.animtool.state().time < 1.5", timeout=10_000)  # wrapped
    assert page.js("window.animtool.state().playing") is True
    assert page.errors == []
