"""compress on rotation keys that are not unit length (issue 21 item 3): renormalised, with
one warning line on stderr naming the animation's JSON pointer; never silently."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

import animtool

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"


def _stretched(tmp_path: Path) -> Path:
    """The sample with Walk's Hips rotation keys 5% too long (Khronos ROTATION_NON_UNIT)."""
    asset = animtool.load(SAMPLE)
    walk = asset.clip("Walk")
    hips = asset.skeletons[0].nodes[asset.skeletons[0].find("Hips")]
    tracks = [dataclasses.replace(t, values=t.values * 1.05)
              if t.node == hips and t.path == "rotation" else t for t in walk.tracks]
    out = tmp_path / "stretched.glb"
    animtool.save(asset.replace_clip("Walk", walk.with_tracks(tracks)), out)
    return out


def test_non_unit_rotations_are_renormalised_with_one_warning(run, tmp_path: Path) -> None:
    source = _stretched(tmp_path)
    out = tmp_path / "out.glb"
    r = run("compress", source, "-o", out)
    assert r.code == 0, r.err
    warnings = [line for line in r.err.splitlines() if line.startswith("animtool: warning:")]
    assert len(warnings) == 1, r.err
    assert "/animations/1" in warnings[0] and "'Hips'" in warnings[0]
    assert "renormalised" in warnings[0]
    written = animtool.load(out)
    hips = written.skeletons[0].nodes[written.skeletons[0].find("Hips")]
    rot = next(t for t in written.clip("Walk").tracks if t.node == hips and t.path == "rotation")
    assert np.abs(np.linalg.norm(rot.values, axis=-1) - 1.0).max() < 1e-3


def test_unit_rotations_give_no_warning(run, tmp_path: Path) -> None:
    r = run("compress", SAMPLE, "-o", tmp_path / "out.glb")
    assert r.code == 0 and "warning" not in r.err
