"""``animtool.load`` reads every input kind the commands read (issue 21 item 7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import animtool
from animtool.io.anyformat import load_any

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"

BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.1
0 90 0 0 0 0 0 0 0
0 90 5 0 10 0 0 20 0
0 90 10 0 20 0 0 40 0
"""


def test_load_reads_bvh_like_the_cli(tmp_path: Path) -> None:
    path = tmp_path / "take.bvh"
    path.write_text(BVH)
    asset = animtool.load(path)
    assert isinstance(asset, animtool.Asset)
    reference = load_any(path)
    assert [c.name for c in asset.clips] == [c.name for c in reference.clips]
    clip = asset.clips[0]
    assert clip.end == pytest.approx(0.2)
    assert asset.skeletons[0].find("Chest") is not None


def test_load_sniffs_bvh_without_its_extension(tmp_path: Path) -> None:
    path = tmp_path / "take.txt"
    path.write_text(BVH)
    assert animtool.load(path).skeletons[0].find("Hips") is not None


def test_load_reads_glb_as_before() -> None:
    asset = animtool.load(SAMPLE)
    plain = animtool.io.gltf.load(SAMPLE)
    assert [c.name for c in asset.clips] == [c.name for c in plain.clips]
    np.testing.assert_array_equal(asset.skeletons[0].parents, plain.skeletons[0].parents)


def test_load_of_an_unknown_file_is_one_input_error(tmp_path: Path) -> None:
    path = tmp_path / "nonsense.dat"
    path.write_bytes(b"\x00\x01 not a model")
    with pytest.raises(animtool.InputError):
        animtool.load(path)
