"""Linear blend skinning, vectorised over frames and vertices.

glTF's rule: a joint's skinning matrix is its world matrix times its inverse bind matrix, and a
vertex is the weighted sum of its position moved by the matrices of its joints. The world
transform of the node holding the skinned mesh is ignored.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def joint_matrices(world: FloatArray, inverse_bind: FloatArray) -> FloatArray:
    """``(F, J, 4, 4)`` skinning matrices: joint world matrices ``(F, J, 4, 4)`` times the
    skin's inverse bind matrices ``(J, 4, 4)``."""
    return np.asarray(world, dtype=np.float64) @ np.asarray(inverse_bind, dtype=np.float64)


def linear_blend_skinning(positions: FloatArray, joints: IntArray, weights: FloatArray,
                          matrices: FloatArray) -> FloatArray:
    """Skinned vertex positions, ``(F, V, 3)`` scene units.

    Args:
        positions: ``(V, 3)`` bind-pose positions.
        joints: ``(V, K)`` indices into ``matrices``' joint axis.
        weights: ``(V, K)`` weights (rows summing to 1 for a rigid result).
        matrices: ``(F, J, 4, 4)`` skinning matrices (:func:`joint_matrices`).

    The blended matrix ``sum_k w_k M[j_k]`` is built per vertex (only its top three rows) and
    applied once; the Python loop runs over the ``K`` influences.
    """
    m = np.asarray(matrices, dtype=np.float64)[..., :3, :]  # (F, J, 3, 4)
    w = np.asarray(weights, dtype=np.float64)
    j = np.asarray(joints, dtype=np.int64)
    blended = np.zeros((m.shape[0], len(w), 3, 4))
    for k in range(w.shape[1]):
        blended += w[None, :, k, None, None] * m[:, j[:, k]]
    p = np.asarray(positions, dtype=np.float64)
    return np.einsum("fvij,vj->fvi", blended[..., :3], p) + blended[..., 3]


def rigid_transform(positions: FloatArray, matrices: FloatArray) -> FloatArray:
    """``(F, V, 3)``: ``(V, 3)`` local positions moved by one node's ``(F, 4, 4)`` matrices."""
    m = np.asarray(matrices, dtype=np.float64)
    return np.einsum("fij,vj->fvi", m[:, :3, :3], positions) + m[:, None, :3, 3]
