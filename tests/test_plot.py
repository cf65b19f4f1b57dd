"""animtool.plot and ``animtool plot``: clip curves drawn to PNG (skipped without matplotlib)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from pictures import needs_matplotlib, png_size, run_cli

from animtool.errors import UsageError
from animtool.plot import PNG_SIGNATURE, curves_png
from animtool.synth import humanoid_asset

SAMPLE = Path(__file__).resolve().parents[1] / "sample_assets" / "humanoid.glb"
@needs_matplotlib
def test_curves_png_library() -> None:
    asset = humanoid_asset()
    png = curves_png(asset, "Walk", ["LeftUpLeg", "Hips"], ["rotation", "translation"])
    assert png[:8] == PNG_SIGNATURE
    w, h = png_size(png)
    assert w == 1000 and h > 300  # one row per animated (bone, path)
    with pytest.raises(UsageError, match="no bone named 'Pelvis'"):
        curves_png(asset, "Walk", ["Pelvis"])
    with pytest.raises(UsageError):
        curves_png(asset, "Jog")


@needs_matplotlib
def test_plot_command_writes_png(capsys, tmp_path: Path) -> None:
    out = tmp_path / "walk.png"
    code, stdout, err = run_cli(capsys, "plot", SAMPLE, "-o", out, "--clip", "Walk",
                             "--bones", "Hips,LeftFoot", "--paths", "rotation,translation")
    assert code == 0, err
    assert out.read_bytes()[:8] == PNG_SIGNATURE and f"wrote {out}" in stdout
    code, _, err = run_cli(capsys, "plot", SAMPLE, "-o", tmp_path / "all.png", "--clip", "Run")
    assert code == 0, err


@needs_matplotlib
def test_plot_command_errors_exit_2(capsys, tmp_path: Path) -> None:
    out = tmp_path / "x.png"
    for args, text in (
        (("--clip", "Jog"), "Jog"),
        (("--clip", "Walk", "--bones", "Pelvis"), "no bone named 'Pelvis'"),
        (("--clip", "Walk", "--paths", "weights"), "--paths"),
    ):
        code, _, err = run_cli(capsys, "plot", SAMPLE, "-o", out, *args)
        assert code == 2 and text in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_plot_without_matplotlib(capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    code, _, err = run_cli(capsys, "plot", SAMPLE, "-o", tmp_path / "x.png", "--clip", "Walk")
    assert code == 2 and "pip install 'animtool[plot]'" in err


@needs_matplotlib
def test_plot_unwritable_output_exit_2(capsys, tmp_path: Path) -> None:
    for out, text in ((tmp_path / "nope" / "x.png", "does not exist"), (tmp_path, "directory")):
        code, _, err = run_cli(capsys, "plot", SAMPLE, "-o", out, "--clip", "Walk")
        assert code == 2 and text in err and len(err.strip().splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []


@needs_matplotlib
@pytest.mark.parametrize("name, clip, bones", [
    ("CesiumMan.glb", None, "Skeleton_torso_joint_1,leg_joint_L_2"),
    ("Fox.glb", "Run", "b_Hip_01,b_LeftLeg01_015"),
])
def test_plot_shared_asset(capsys, tmp_path: Path, name: str, clip: str | None,
                           bones: str) -> None:
    from pictures import pixels, shared_gltf

    from animtool.io.anyformat import load_any

    path = shared_gltf(name)
    clip = clip or load_any(path).clips[0].name
    out = tmp_path / "curves.png"
    code, _, err = run_cli(capsys, "plot", path, "-o", out, "--clip", clip, "--bones", bones,
                           "--paths", "rotation,translation")
    assert code == 0, err
    png = out.read_bytes()
    w, h = png_size(png)
    assert w == 1000 and h >= 2 * 220  # at least two (bone, path) rows of 2.2 in at 100 dpi
    img = pixels(png)[..., :3]
    assert img.std() > 0.05  # not blank
    # the curves are drawn in colour (Euler axes red/green/blue), not only axes and text
    assert ((img[..., 0] - img[..., 2] > 0.3) | (img[..., 2] - img[..., 0] > 0.3)).sum() > 500
    code, _, err = run_cli(capsys, "plot", path, "-o", out, "--clip", clip, "--bones", "Tail")
    assert code == 2 and "no bone named 'Tail'" in err and len(err.strip().splitlines()) == 1
