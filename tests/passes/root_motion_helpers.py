"""Independent measurements for the root_motion tests (no pass internals).

Everything here evaluates clips the way a player does (``Clip.sample`` + forward kinematics)
and measures world-space change, the hips relative to the root, and the root's travel and yaw.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from animtool.core.asset import Asset
from animtool.core.clip import Clip, uniform_times
from animtool.core.skeleton import Skeleton

FloatArray = NDArray[np.float64]

REPO = Path(__file__).resolve().parents[2]
SHARED_GLTF = REPO.parent / "shared" / "assets" / "gltf"
SAMPLES = REPO / "sample_assets"
AXES = {"xz": np.array([1.0, 0.0, 1.0]), "xyz": np.ones(3), "y": np.array([0.0, 1.0, 0.0]),
        "none": np.zeros(3)}


def shared(name: str) -> Path:
    """Path of a shared asset; the caller skips when it is missing."""
    return SHARED_GLTF / name


def check_times(original: Clip, result: Clip, rate: float = 120.0) -> FloatArray:
    """Every key of both clips and a ``rate`` Hz grid over the original clip."""
    return np.unique(np.concatenate([original.key_times(), result.key_times(),
                                     uniform_times(original.start, original.end, rate)]))


def world(sk: Skeleton, clip: Clip, times: FloatArray) -> FloatArray:
    """``(F, B, 4, 4)`` world matrices of every bone."""
    pose = clip.sample(sk, times)
    return sk.world_matrices(pose.translation, pose.rotation, pose.scale)


def joint_world_error(sk: Skeleton, original: Clip, result: Clip, times: FloatArray,
                      skip: tuple[int, ...] = ()) -> float:
    """Largest change of any joint's world position between two clips (scene units)."""
    joints = np.array([b for b in sk.joint_bones() if b not in skip])
    out = 0.0
    for i in range(0, len(times), 2048):
        block = times[i:i + 2048]
        a = world(sk, original, block)[:, joints, :3, 3]
        b = world(sk, result, block)[:, joints, :3, 3]
        out = max(out, float(np.linalg.norm(a - b, axis=-1).max()))
    return out


def top_of(sk: Skeleton, bone: int) -> int:
    return int(sk.chain(bone)[-1])


def motion(sk: Skeleton, result: Clip, times: FloatArray, top: int) -> FloatArray:
    """``(F, 4, 4)`` the root motion in ``result``: the top node's world times its rest inverse."""
    w = world(sk, result, times)[:, top]
    return w @ np.linalg.inv(sk.rest_world_matrices()[top])


def hips_in_root(sk: Skeleton, result: Clip, times: FloatArray, hips: int,
                 moved_root: bool = True) -> FloatArray:
    """``(F, 4, 4)`` hips world matrices with the root motion taken out (root back at rest)."""
    w = world(sk, result, times)[:, hips]
    if not moved_root:
        return w
    return np.linalg.inv(motion(sk, result, times, top_of(sk, hips))) @ w


def heading(rotation_matrices: FloatArray) -> FloatArray:
    """Unwrapped heading (rad) of +Z turned by ``(F, 3, 3)`` rotations, about +Y."""
    fwd = rotation_matrices[..., :, 2]
    return np.unwrap(np.arctan2(fwd[..., 0], fwd[..., 2]))


def path_length(points: FloatArray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=-1).sum()) if len(points) > 1 \
        else 0.0


def asset_clip(asset: Asset, name: str) -> Clip:
    return asset.clip(name)
