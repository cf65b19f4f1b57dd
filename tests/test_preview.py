"""animtool.preview and ``animtool preview``: pose contact sheets drawn to PNG.

Drawing tests are skipped (visibly) without matplotlib. The command is registered on the
``animtool`` group here when main.py does not register it yet.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np
import pytest
from pictures import needs_matplotlib, png_size, run_cli

from animtool.errors import UsageError
from animtool.io.anyformat import load_any
from animtool.preview import build_sheet, parse_size, preview_png, project

SAMPLE = Path(__file__).resolve().parents[1] / "sample_assets" / "humanoid.glb"
def _pixels(png: bytes) -> np.ndarray:
    import matplotlib.image

    return matplotlib.image.imread(io.BytesIO(png), format="png")


@pytest.fixture(scope="module")
def asset():
    return load_any(SAMPLE)


def test_sheet_poses_stand_up_in_front_view(asset) -> None:
    sheet = build_sheet(asset, "Walk", frames=5, trail=["LeftFoot", "RightFoot"])
    assert sheet.times.tolist() == pytest.approx([0.0, 0.5, 1.0, 1.5, 2.0])
    names = sheet.bone_names
    front = project(sheet.joints, "front")
    head, feet = names.index("Head"), [names.index("LeftFoot"), names.index("RightFoot")]
    assert np.all(front[:, head, 1] > front[:, feet, 1].max(axis=1) + 1.0)
    # side and top views: the walk goes forward (+Z) to the right / upwards
    root = sheet.root
    assert project(sheet.joints[-1, root], "side")[0] > project(sheet.joints[0, root], "side")[0]
    assert project(sheet.joints[-1, root], "top")[1] > project(sheet.joints[0, root], "top")[1]
    # the left foot (+X) is on the right from the front and on the left from above
    assert front[0, feet[0], 0] > front[0, feet[1], 0]
    top = project(sheet.joints, "top")
    assert top[0, feet[0], 0] < top[0, feet[1], 0]
    assert set(sheet.trails) == {"LeftFoot", "RightFoot"}


def test_sheet_errors(asset) -> None:
    with pytest.raises(UsageError, match="Jog"):
        build_sheet(asset, "Jog")
    with pytest.raises(UsageError, match="no bone named 'Pelvis'"):
        build_sheet(asset, "Walk", trail=["Pelvis"])
    with pytest.raises(UsageError, match="--frames"):
        build_sheet(asset, "Walk", frames=0)
    with pytest.raises(UsageError, match="outside clip"):
        build_sheet(asset, "Walk", times=[0.5, 9.0])
    assert parse_size("640x480") == (640, 480)
    for bad in ("640", "axb", "10x10", "640x480x2", "-640x480"):
        with pytest.raises(UsageError, match="--size"):
            parse_size(bad)


@needs_matplotlib
def test_preview_png_library(asset) -> None:
    png = preview_png(asset, "Walk", frames=4, view="front", size=(800, 400))
    assert png_size(png) == (800, 400)
    pixels = _pixels(png)
    assert pixels[..., :3].std() > 0.05  # not blank
    # the skeleton lines are dark; the first pose panel holds some
    assert (pixels[..., :3].max(axis=-1) < 0.3).sum() > 200


@needs_matplotlib
def test_preview_command_writes_png(capsys, tmp_path: Path) -> None:
    out = tmp_path / "walk.png"
    code, stdout, err = run_cli(capsys, "preview", SAMPLE, "-o", out, "--clip", "Walk",
                             "--view", "all", "--trail", "LeftFoot,RightFoot")
    assert code == 0, err
    assert f"wrote {out}" in stdout
    png = out.read_bytes()
    w, h = png_size(png)
    assert w > 1200 and h > 800  # 8 poses a row, three views
    assert _pixels(png)[..., :3].std() > 0.05
    sized = tmp_path / "sized.png"
    code, _, err = run_cli(capsys, "preview", SAMPLE, "-o", sized, "--times", "0,0.5,1.25",
                        "--view", "side", "--size", "900x300")
    assert code == 0, err
    assert png_size(sized.read_bytes()) == (900, 300)
    code, _, err = run_cli(capsys, "preview", SAMPLE, "-o", tmp_path / "first.png")
    assert code == 0, err  # the first clip, 8 frames, front view


@needs_matplotlib
def test_preview_command_errors_exit_2(capsys, tmp_path: Path) -> None:
    out = tmp_path / "x.png"
    for args, text in (
        (("--clip", "Jog"), "Jog"),
        (("--clip", "Walk", "--trail", "LeftFoot,Pelvis"), "no bone named 'Pelvis'"),
        (("--frames", "0"), "--frames"),
        (("--frames", "3", "--times", "0,1"), "--times"),
        (("--times", "0,x"), "--times"),
        (("--times", "0,99"), "outside clip"),
        (("--size", "big"), "--size"),
        (("--size", "10x10"), "--size"),
        (("--view", "back"), "--view"),
    ):
        code, _, err = run_cli(capsys, "preview", SAMPLE, "-o", out, *args)
        assert code == 2 and text in err and len(err.strip().splitlines()) == 1, (args, err)
    code, _, err = run_cli(capsys, "preview", SAMPLE, "-o", tmp_path / "x.jpg")
    assert code == 2 and ".png" in err and len(err.strip().splitlines()) == 1, err
    code, _, err = run_cli(capsys, "preview", SAMPLE, "-o", tmp_path / "nope" / "x.png")
    assert code == 2 and "does not exist" in err and len(err.strip().splitlines()) == 1, err
    (tmp_path / "dir.png").mkdir()
    code, _, err = run_cli(capsys, "preview", SAMPLE, "-o", tmp_path / "dir.png")
    assert code == 2 and "directory" in err and len(err.strip().splitlines()) == 1, err
    (tmp_path / "dir.png").rmdir()
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_preview_without_matplotlib(capsys, tmp_path: Path,
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    out = tmp_path / "x.png"
    code, _, err = run_cli(capsys, "preview", SAMPLE, "-o", out, "--clip", "Walk")
    assert code == 2 and "pip install 'animtool[plot]'" in err
    assert not out.exists()


@needs_matplotlib
@pytest.mark.parametrize("name, clip", [("Fox.glb", "Walk"), ("Wizard.glb", "Idle")])
def test_shared_asset_sheet_head_dot_above_feet(name: str, clip: str) -> None:
    from pictures import figure_pixels, pixel_of, shared_gltf

    from animtool.core.humanoid import find_humanoid
    from animtool.plot import require_matplotlib
    from animtool.preview import render_sheet

    shared = load_any(shared_gltf(name))
    png = preview_png(shared, clip, frames=4, view="all", size=(1200, 900))
    assert png_size(png) == (1200, 900)
    assert _pixels(png)[..., :3].std() > 0.05  # not blank
    sheet = build_sheet(shared, clip, frames=2)
    sk = max(shared.skeletons, key=lambda s: s.bone_count)
    rig = find_humanoid(sk)
    head, feet = rig.head, [rig.left_foot, rig.right_foot]
    assert head is not None and None not in feet
    plt = require_matplotlib()
    fig, panels = render_sheet(sheet, "front", (900, 500))
    try:
        img = figure_pixels(fig)
        for panel in panels:
            rc = pixel_of(fig, panel.ax, project(sheet.joints[panel.frame, [head, *feet]],
                                                 "front"))
            # a joint dot (blue, not the white background) is drawn at each of them ...
            colour = img[rc[:, 0], rc[:, 1]]
            assert np.all(colour[:, 2] - colour[:, 0] > 0.2), (name, colour)
            # ... and the head's is above both feet's (image rows grow downwards)
            assert rc[0, 0] < rc[1:, 0].min() - 20, (name, rc)
    finally:
        plt.close(fig)
