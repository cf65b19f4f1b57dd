"""``--plot OUT.png`` on compress, root-motion, look-at, transition and foot-lock: a before/after
picture written only when the pass succeeded; a bad path exits 2 and writes nothing. The
quantities the pictures draw (animtool.before_after) are checked numerically."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pictures import SHARED_GLTF, needs_matplotlib, pixels, png_size, run_cli

from animtool.before_after import facing, ground_speed, world
from animtool.core.transform import trs_to_matrix
from animtool.io.anyformat import load_any
from animtool.passes import look_at as la

SAMPLE = Path(__file__).resolve().parents[1] / "sample_assets" / "humanoid.glb"

# command, its arguments, and the picture's expected width in pixels (figure width x 100 dpi)
COMMANDS = {
    "compress": ((), 1000),
    "root-motion": (("--clip", "Walk"), 1100),
    "look-at": (("--clip", "Idle", "--target", "0.8,1.7,2"), 1500),
    "transition": (("--from", "Walk", "--to", "Run"), 1000),
    "foot-lock": (("--clip", "Walk"), 1300),
}


@needs_matplotlib
@pytest.mark.parametrize("command", list(COMMANDS))
def test_plot_written_after_the_pass(capsys, tmp_path: Path, command: str) -> None:
    args, width = COMMANDS[command]
    out, pic = tmp_path / "out.glb", tmp_path / "pic.png"
    code, stdout, err = run_cli(capsys, command, SAMPLE, "-o", out, *args, "--plot", pic)
    assert code == 0, err
    assert out.is_file() and f"wrote plot {pic}" in stdout
    png = pic.read_bytes()
    w, h = png_size(png)
    assert w == width and h >= 250
    img = pixels(png)[..., :3]
    assert img.std() > 0.05  # not blank
    coloured = (img.max(axis=-1) - img.min(axis=-1)) > 0.3
    assert coloured.sum() > 300  # curves are drawn, not only axes and text
    # JSON keeps stdout machine-readable and names the picture
    pic2 = tmp_path / "pic2.png"
    code, stdout, err = run_cli(capsys, command, SAMPLE, "-o", tmp_path / "out2.glb", *args,
                                "--plot", pic2, "--format", "json")
    assert code == 0, err
    assert json.loads(stdout)["plot"] == str(pic2) and pic2.is_file()


@needs_matplotlib
@pytest.mark.parametrize("command", list(COMMANDS))
def test_bad_plot_path_or_failed_pass_writes_nothing(capsys, tmp_path: Path,
                                                    command: str) -> None:
    args, _ = COMMANDS[command]
    out = tmp_path / "out.glb"
    (tmp_path / "folder.png").mkdir()
    for plot, text in ((tmp_path / "pic.jpg", ".png"),
                       (tmp_path / "missing" / "pic.png", "does not exist"),
                       (tmp_path / "folder.png", "directory")):
        code, _, err = run_cli(capsys, command, SAMPLE, "-o", out, *args, "--plot", plot)
        assert code == 2, (plot, err)
        assert "--plot" in err and text in err and len(err.strip().splitlines()) == 1, err
    # the pass itself fails (an unknown clip, an unknown bone): no output, no picture
    bad_clip = {"compress": ("--max-error", "-1mm"),
                "transition": ("--from", "Jog", "--to", "Run"),
                "look-at": ("--clip", "Jog", "--target", "0,1,2")}.get(command, ("--clip", "Jog"))
    bad_bone = {"root-motion": ("--root", "Pelvis"),
                "foot-lock": ("--clip", "Walk", "--feet", "Pelvis,RightFoot"),
                "look-at": ("--clip", "Idle", "--target", "0,1,2", "--chain", "Pelvis"),
                "transition": ("--from", "Walk", "--to", "Run", "--hips", "Pelvis")}.get(command)
    for bad, text in ((bad_clip, "Jog" if command != "compress" else "--max-error"),
                      (bad_bone, "no bone named 'Pelvis'")):
        if bad is None:
            continue
        code, _, err = run_cli(capsys, command, SAMPLE, "-o", out, *bad, "--plot",
                               tmp_path / "pic.png")
        assert code == 2 and text in err and len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.png"]


# the same pictures of shared assets: (command, file under ../shared/assets, arguments)
SHARED_CASES = [
    ("compress", "gltf/Fox.glb", ()),
    ("root-motion", "bvh/131_01.bvh", ()),  # CMU motion capture that travels 2.6 m
    ("look-at", "gltf/Wizard.glb", ("--clip", "Idle", "--target", "0.8,1.7,2")),
    ("transition", "gltf/Fox.glb", ("--from", "Walk", "--to", "Run")),
    ("foot-lock", "gltf/Wizard.glb", ("--clip", "Walk")),
]


@needs_matplotlib
@pytest.mark.parametrize("command,name,args", SHARED_CASES)
def test_plot_of_a_shared_asset(capsys, tmp_path: Path, command: str, name: str,
                                args: tuple[str, ...]) -> None:
    path = SHARED_GLTF.parent / name
    if not path.is_file():
        pytest.skip(f"shared asset missing: {path}")
    pic = tmp_path / "pic.png"
    code, stdout, err = run_cli(capsys, command, path, "-o", tmp_path / "out.glb", *args,
                                "--plot", pic)
    assert code == 0, err
    assert f"wrote plot {pic}" in stdout
    w, h = png_size(pic.read_bytes())
    assert w == COMMANDS[command][1] and h >= 250
    img = pixels(pic.read_bytes())[..., :3]
    assert img.std() > 0.05
    assert ((img.max(axis=-1) - img.min(axis=-1)) > 0.3).sum() > 300


def test_plot_option_is_listed_in_help(capsys) -> None:
    for command in COMMANDS:
        code, stdout, _ = run_cli(capsys, command, "--help")
        assert code == 0 and "--plot OUT.png" in stdout, command


def test_facing_and_ground_speed() -> None:
    forward = np.array([0.0, 0.0, 1.0])
    turns = np.array([0.0, 0.5, 1.0, 2.5, 3.0])  # rad about +Y, past pi/2: yaw unwraps
    quats = np.stack([np.zeros_like(turns), np.sin(turns / 2), np.zeros_like(turns),
                      np.cos(turns / 2)], axis=1)
    m = trs_to_matrix(np.zeros((5, 3)), quats, np.ones((5, 3)))
    yaw, pitch = facing(m, forward)
    assert yaw == pytest.approx(np.degrees(turns)) and pitch == pytest.approx(0.0, abs=1e-9)
    tilt = trs_to_matrix([0, 0, 0], [-math.sin(0.2), 0, 0, math.cos(0.2)], [1, 1, 1])[None]
    assert facing(tilt, forward)[1] == pytest.approx([np.degrees(0.4)])  # looking up 0.4 rad
    t = np.linspace(0.0, 1.0, 11)
    pts = np.stack([3 * t, 5 * t, -4 * t], axis=1)[:, None]  # 5 units/s over the ground
    assert ground_speed(pts, t) == pytest.approx(np.full((11, 1), 5.0))


def test_look_at_picture_quantities_point_at_the_target() -> None:
    asset = load_any(SAMPLE)
    target = np.array([0.8, 1.7, 2.0])
    result, report = la.run(asset, la.LookAtOptions(clip="Idle", target=tuple(target)))
    c = report.clips[0]
    clip = result.clip(c.output_name)
    t = np.linspace(clip.start, clip.end, 9)
    head = world(result, clip, t, [c.chain[0]])[:, 0]
    yaw, pitch = facing(head, np.asarray(c.forward))
    to = target - head[:, :3, 3]
    assert yaw == pytest.approx(np.degrees(np.arctan2(to[:, 0], to[:, 2])), abs=1.0)
    assert pitch == pytest.approx(np.degrees(np.arcsin(to[:, 1] / np.linalg.norm(to, axis=1))),
                                  abs=1.0)
    before = facing(world(asset, asset.clip("Idle"), t, [c.chain[0]])[:, 0],
                    np.asarray(c.forward))[0]
    assert np.abs(before - yaw).min() > 10.0  # the picture shows a real change
