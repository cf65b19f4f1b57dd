"""Shared helpers for the clip-library pass tests (clip, loop, merge, split).

The measurements here use only core sampling (``Clip.sample``), forward kinematics
(``Skeleton.world_matrices``) and skinning (``core.skinning``), never a pass's own report.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import animtool
from animtool.core.asset import Asset
from animtool.core.clip import Clip
from animtool.core.skeleton import Skeleton

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "assets"
GLTF = SHARED / "gltf"
MULTI = SHARED / "multi"
BVH = SHARED / "bvh"
HUMANOID = REPO / "sample_assets" / "humanoid.glb"


def need(path: Path) -> Path:
    if not path.is_file():
        pytest.skip(f"asset missing: {path}")
    return path


def load(path: Path) -> Asset:
    return animtool.load(need(path))


def joint_positions(skeleton: Skeleton, clip: Clip, times: np.ndarray) -> np.ndarray:
    """``(F, B, 3)`` world positions of every bone of ``skeleton`` playing ``clip``."""
    pose = clip.sample(skeleton, times)
    return skeleton.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]


def world(skeleton: Skeleton, clip: Clip, times: np.ndarray) -> np.ndarray:
    pose = clip.sample(skeleton, times)
    return skeleton.world_matrices(pose.translation, pose.rotation, pose.scale)


def dense_times(clip: Clip, rate: float = 120.0) -> np.ndarray:
    """Every key time and a grid at ``rate`` Hz over the clip."""
    grid = np.linspace(clip.start, clip.end, max(2, int(clip.duration * rate) + 1))
    return np.unique(np.concatenate([clip.key_times(), grid]))
