"""Motion matching: pose features of a clip and the best-matching pair of frames of two clips.

A frame's feature vector holds every joint's position and velocity in the character frame
(:mod:`animtool.core.locomotion`; world space when the rig has no hips), divided by the rig
height, the velocities times ``tau`` (s), so the cost of a pair, the mean over joints of
``(|dp|^2 + tau^2 |dv|^2) / h^2``, is dimensionless.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from animtool.core.clip import Clip
from animtool.core.locomotion import frame_matrices, trajectory
from animtool.core.rig import Rig
from animtool.core.transform import invert_rigid

FloatArray = NDArray[np.float64]

SEARCH_ROWS = 512  # A frames per block of the cost matrix (bounds memory to rows x B x 8 bytes)


def pose_features(rig: Rig, clip: Clip, times: FloatArray, dt: float, tau: float
                  ) -> FloatArray:
    """Features ``(F, J * 6)`` of ``clip`` at ``times`` ``(F,)`` s: joint positions and
    velocities (central differences over ``dt`` s, one-sided at the clip's ends) in the
    character frame when ``rig.frame_features`` (else world), divided by the rig height, the
    velocities times ``tau`` s."""
    f = len(times)
    tp = np.maximum(times - dt, clip.start)  # one-sided at the clip's ends, not clamped
    tn = np.minimum(times + dt, clip.end)
    span = np.where(tn > tp, tn - tp, 1.0)[:, None, None]
    ext = np.concatenate([tp, times, tn])
    pose = clip.sample(rig.skeleton, ext)
    world = rig.skeleton.world_matrices(pose.translation, pose.rotation, pose.scale)
    p = world[..., :3, 3][:, rig.joints]
    c, yaw = trajectory(rig, world[f:2 * f])
    if rig.frame_features:
        inv = invert_rigid(frame_matrices(c, yaw))
    else:
        inv = np.tile(np.eye(4), (f, 1, 1))
    rot = inv[:, :3, :3]
    pos = np.einsum("fij,fkj->fki", rot, p[f:2 * f]) + inv[:, None, :3, 3]
    vel = np.einsum("fij,fkj->fki", rot, (p[2 * f:] - p[:f]) / span)
    feats = np.concatenate([pos, tau * vel], axis=-1) / rig.height
    return feats.reshape(f, -1)


def pair_cost(fa: FloatArray, fb: FloatArray, joints: int) -> FloatArray:
    """Cost of feature rows ``fa`` against ``fb`` (broadcasting ``(..., D)``): squared distance
    over ``joints``."""
    return np.sum((fa - fb) ** 2, axis=-1) / joints


def best_pair(fa: FloatArray, fb: FloatArray, joints: int) -> tuple[int, int, float]:
    """``(i, j, cost)``: the argmin of the cost matrix between features ``fa`` ``(N, D)`` and
    ``fb`` ``(M, D)``, computed in blocks of :data:`SEARCH_ROWS` rows."""
    nb = np.sum(fb * fb, axis=1)
    best = (0, 0, math.inf)
    for start in range(0, len(fa), SEARCH_ROWS):
        block = fa[start:start + SEARCH_ROWS]
        d = np.sum(block * block, axis=1)[:, None] + nb[None, :] - 2.0 * (block @ fb.T)
        k = int(np.argmin(d))
        i, j = divmod(k, d.shape[1])
        if d[i, j] < best[2]:
            best = (start + i, j, float(d[i, j]))
    return best[0], best[1], max(best[2], 0.0) / joints


__all__ = ["SEARCH_ROWS", "best_pair", "pair_cost", "pose_features"]
