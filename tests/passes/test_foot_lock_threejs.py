"""foot-lock's output as three.js plays it: the skate inside stance is cut there too.

The locked file is written with the CLI and played by three.js
(``../shared/tools/peers/threejs_sample.mjs``: GLTFLoader, an AnimationMixer, world positions of
every node at the times given). The stance cores come from the tests' own measure on the source
(``stance_measure.py``, hand-named feet); the skate is measured on three.js's positions of the
foot joints over those cores, before (the source file) and after (the locked file). Nothing
here reads the pass's report.

Needs Node and three.js (``$PEERS_PREFIX``, default ``/opt/peers``); skipped with the reason
otherwise (CI installs both, and fails on the skip).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import threejs
from passes import stance_measure as m

import animtool
from animtool.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "assets"
CUT = 0.9  # of the skate inside stance removed
FLOOR = 0.002  # x rig height: skate left that counts as none

pytestmark = threejs.needed

CASES = [
    (ROOT / "sample_assets" / "humanoid.glb", "Walk", "humanoid"),
    (SHARED / "gltf" / "Fox.glb", "Walk", "fox"),
    (SHARED / "multi" / "kaykit_animations" / "Med_MovementBasic.glb", "Rig_Medium|Walking_A",
     "kaykit"),
    (SHARED / "gltf" / "Wizard.glb", "Walk", "wizard"),
    (SHARED / "bvh" / "09_01.bvh", "09_01", "cmu"),
]


def _three(path: Path, clip: str, times: np.ndarray, out: Path) -> tuple[list[str], np.ndarray]:
    """Node names and ``(F, N, 3)`` world positions three.js gives ``clip`` of ``path``."""
    data = threejs.play(path, out, "--clip", clip, "--all-nodes",
                        "--times", ",".join(f"{t:.9g}" for t in times), timeout=300)
    (entry,) = data["clips"]
    return [n["name"] for n in data["nodes"]], np.asarray(entry["positions"], dtype=np.float64)


@pytest.mark.parametrize(("path", "clip", "key"), CASES, ids=[c[2] for c in CASES])
def test_three_js_plays_the_locked_clip_without_skate(path: Path, clip: str, key: str,
                                                      tmp_path: Path) -> None:
    if not path.is_file():
        pytest.skip(f"asset not found: {path}")
    source = tmp_path / "source.glb"
    if path.suffix == ".bvh":
        with pytest.raises(SystemExit) as done:
            main(["convert", str(path), "-o", str(source)])
        assert not done.value.code
    else:
        source = path
    locked = tmp_path / "locked.glb"
    with pytest.raises(SystemExit) as done:
        main(["foot-lock", str(source), "-o", str(locked), "--clip", clip])
    assert not done.value.code
    src = animtool.load(source)
    times = m.times_of(src.clip(clip))
    h = m.rig_height(src)
    travel = m.travels(src, src.clip(clip), times, h)
    names_b, before = _three(source, clip, times, tmp_path / "before.json")
    names_a, after = _three(locked, clip, times, tmp_path / "after.json")
    total_before = total_after = 0.0
    for foot in m.FEET[key]:
        joints = m.contact_names(foot)
        stance = m.stance(times, m.positions(src, src.clip(clip), joints, times), h, travel)
        for j, name in enumerate(joints):
            b = m.path_skate(times, before[:, names_b.index(name)], stance.down[j], travel)
            a = m.path_skate(times, after[:, names_a.index(name)], stance.down[j], travel)
            total_before, total_after = total_before + b, total_after + a
    assert total_before > 0, "the measure finds no skate to cut"
    assert total_after <= FLOOR * h or total_after <= (1 - CUT) * total_before, (
        total_before / h, total_after / h)
