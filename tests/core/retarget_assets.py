"""Shared humanoid rigs and BVH clips for the retarget tests (paths into ../shared/assets)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "assets"
SAMPLE = REPO / "sample_assets" / "humanoid.glb"

HUMANOIDS = {
    "sample": SAMPLE,
    "cesiumman": SHARED / "gltf" / "CesiumMan.glb",
    "wizard": SHARED / "gltf" / "Wizard.glb",
    "greenman": SHARED / "gltf" / "greenman.glb",
    "mannequiny": SHARED / "rigs" / "mannequiny" / "mannequiny-0.3.0.glb",
    "kenney": SHARED / "rigs" / "kenney_character" / "character.glb",
    "knight": SHARED / "multi" / "kaykit_adventurers" / "Knight.glb",
    "kaykit_manny": SHARED / "multi" / "kaykit_animations" / "manny_med_mod.gltf",
}
# the retarget targets of the acceptance figures (issue 17)
TARGETS = ("sample", "cesiumman", "mannequiny", "kenney", "knight")
BVH = sorted((SHARED / "bvh").glob("*.bvh"))


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"{path} not available")
    return path


@cache
def load(path: Path):
    from animtool.io.anyformat import load_any

    return load_any(need(path))


def rig_of(asset):
    """The skeleton a retarget uses: the largest skin's, or the scene for node-animated rigs."""
    return max(asset.skeletons, key=lambda s: s.bone_count) if asset.skeletons else asset.scene
