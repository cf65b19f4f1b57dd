"""Two files: the page's worst joint error (three.js sampling, measured in the page) matches
``animtool diff`` on a file and its ``animtool compress`` output."""

from __future__ import annotations

from pathlib import Path

import pytest

from animtool.cli.main import main
from animtool.diff import diff
from animtool.io.anyformat import load_any
from animtool.viewer import open_file, write_html

DIFF_TOLERANCE = 1e-5  # x rig height
MAX_ERROR = "0.5%"  # coarse, so the error is large against the tolerance
MAX_FRACTION = "0.005"  # the same, as a fraction of rig height


def _compress(src: Path, out: Path, *options: str) -> None:
    if options and options[0] == "api":  # options the CLI does not offer (float rotations)
        from animtool.io import save
        from animtool.passes.compress import CompressOptions, run
        from animtool.units import Length

        save(run(load_any(src), CompressOptions(max_error=Length(float(options[1]), relative=True),
                                                rotation_bits=int(options[2])))[0], out)
        return
    with pytest.raises(SystemExit) as exc:
        main(["compress", str(src), "-o", str(out), *options])
    assert exc.value.code == 0


def _check(name: str, tmp_path: Path, asset_path, open_page, *options: str,
           minimum: float = 10 * DIFF_TOLERANCE) -> None:
    src = asset_path(name)
    out = tmp_path / f"compressed_{name}"
    _compress(src, out, *options)
    report = diff(load_any(src), load_any(out))
    html = tmp_path / "pair.html"
    write_html([open_file(src), open_file(out)], html)
    page = open_page(html.as_uri())
    height = report.rig_height
    for clip in report.clips:
        got = page.js("(c) => window.animtool.diff(c)", clip.name)
        print(f"{name} {clip.name}: page {got['max']:.6g} on {got['bone']} at {got['time']:.4g}s,"
              f" diff {clip.max:.6g} on {clip.bone} at {clip.time:.4g}s,"
              f" |difference| = {abs(got['max'] - clip.max) / height:.3g} x rig height")
        assert clip.max > minimum * height  # a real difference to measure
        assert abs(got["max"] - clip.max) <= DIFF_TOLERANCE * height
        assert got["rigHeight"] == pytest.approx(height)
        if got["bone"] != clip.bone:  # a near tie: the diff's worst bone is as bad on the page
            page_bone = next(b for b in got["bones"] if b["name"] == clip.bone)
            assert abs(page_bone["max"] - clip.max) <= DIFF_TOLERANCE * height
    shown = page.js("document.getElementById('worst').textContent")
    first = page.js("(c) => window.animtool.diff(c)", report.clips[0].name)
    assert first["bone"] in shown and f"{first['time']:.3f}" in shown
    assert page.errors == []


@pytest.mark.parametrize("name", ["humanoid.glb", "Fox.glb", "CesiumMan.glb"])
def test_worst_joint_matches_animtool_diff(name: str, tmp_path: Path, asset_path,
                                           open_page) -> None:
    """Key reduction at a coarse bound, float rotations: a large error, measured alike."""
    _check(name, tmp_path, asset_path, open_page, "api", MAX_FRACTION, "32")


@pytest.mark.parametrize("name", ["humanoid.glb", "Fox.glb"])
def test_default_compress_matches_animtool_diff(name: str, tmp_path: Path, asset_path,
                                                open_page) -> None:
    """compress's defaults (0.01% of rig height, 8 or 16 bit rotations)."""
    _check(name, tmp_path, asset_path, open_page, minimum=0.0)


def test_meshopt_output_loads(tmp_path: Path, asset_path, open_page) -> None:
    """EXT_meshopt_compression output: the shipped decoder reads it, errors match."""
    _check("humanoid.glb", tmp_path, asset_path, open_page, "--meshopt", "--rotation-bits",
           "16", minimum=0.0)


@pytest.mark.xfail(strict=True, reason=(
    "known gap (reported): for non-unit (BYTE-quantized, |q| off 1 by up to ~1/127) rotations "
    "the samplers differ: animtool.core.quat.slerp returns keys as stored and normalises "
    "between them; three.js 0.187 slerpFlat normalises only on small-angle intervals "
    "(dot >= 0.9995, the key itself included) and not on larger ones; ~1e-3 x rig height here"))
def test_byte_rotations_match_animtool_diff(tmp_path: Path, asset_path, open_page) -> None:
    _check("humanoid.glb", tmp_path, asset_path, open_page, "--max-error", MAX_ERROR,
           "--rotation-bits", "8")
