"""Error measures for animation, in world space where the error is seen.

The main measure follows ACL's rigid-shell metric: three virtual vertices per bone, one along
each of the bone's local axes at the shell distance, carried to world space by the bone's world
matrix (so a parent's error reaching the hand counts), and compared between a reference and a
candidate clip. The local offsets are chosen per frame from the *reference* pose so that every
reference vertex sits exactly ``shell`` scene units from its bone in world space, whatever the
armature scale (a Mixamo rig with a 0.01 armature scale is measured in true world units).

Times: every key of either clip plus a uniform grid (120 Hz by default) over the reference
clip's range, so errors between keys count too. Rotations are used as sampled, not normalised,
the way players build bone matrices from quantized quaternions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from animtool.core.clip import Clip, uniform_times
from animtool.core.skeleton import Skeleton

FloatArray = NDArray[np.float64]

DEFAULT_RATE = 120.0  # Hz, the dense grid the error is measured on besides the keys
DEFAULT_SHELL = 0.03  # scene units (3 cm on a metre-scale rig), ACL's default shell distance


@dataclass(frozen=True)
class ClipError:
    """Error of a candidate clip against a reference.

    Attributes:
        times: ``(T,)`` seconds where it was measured.
        vertex: ``(T, B)`` world-space error per bone, scene units (max over the 3 vertices).
        weights: ``(T,)`` max absolute morph-weight error over all weight tracks (0 if none).
    """

    times: FloatArray
    vertex: FloatArray
    weights: FloatArray

    @property
    def max(self) -> float:
        return float(self.vertex.max(initial=0.0))

    def percentile(self, q: float) -> float:
        return float(np.percentile(self.vertex, q)) if self.vertex.size else 0.0

    @property
    def max_weights(self) -> float:
        return float(self.weights.max(initial=0.0))

    def worst(self) -> tuple[float, int]:
        """``(time in seconds, bone index)`` of the largest vertex error."""
        if not self.vertex.size:
            return 0.0, -1
        t, b = np.unravel_index(int(np.argmax(self.vertex)), self.vertex.shape)
        return float(self.times[t]), int(b)


def measure_times(reference: Clip, candidate: Clip | None = None,
                  rate: float = DEFAULT_RATE) -> FloatArray:
    """``(T,)`` sorted times: all keys of both clips and a ``rate`` Hz grid over the reference."""
    parts = [reference.key_times(), uniform_times(reference.start, reference.end, rate)]
    if candidate is not None:
        parts.append(candidate.key_times())
    return np.unique(np.concatenate(parts))


def shell_points(world: FloatArray, shell: float) -> tuple[FloatArray, FloatArray]:
    """Virtual vertices of reference world matrices ``(T, B, 4, 4)``.

    Returns ``(points (T, B, 3, 3), local (T, B, 3, 3))``: ``points[..., k, :]`` is the world
    position of the vertex on local axis ``k``, ``shell`` units from the bone; ``local`` holds the
    local offsets that put it there (reused to place the candidate's vertices).
    """
    basis = world[..., :3, :3]  # columns are the world images of the local axes
    lengths = np.linalg.norm(basis, axis=-2)  # (T, B, 3)
    scale = np.where(lengths > 1e-12, shell / np.where(lengths > 1e-12, lengths, 1.0), shell)
    # vertex k = origin + column k * scale_k
    points = world[..., None, :3, 3] + np.swapaxes(basis, -1, -2) * scale[..., None]
    return points, scale


def transform_points(world: FloatArray, scale: FloatArray) -> FloatArray:
    """Vertices ``(T, B, 3, 3)`` of candidate matrices with the reference's local offsets."""
    return world[..., None, :3, 3] + np.swapaxes(world[..., :3, :3], -1, -2) * scale[..., None]


def clip_error(
    skeleton: Skeleton,
    reference: Clip,
    candidate: Clip,
    shell: float = DEFAULT_SHELL,
    times: FloatArray | None = None,
    rate: float = DEFAULT_RATE,
    bones: NDArray[np.int64] | None = None,
    default_weights: Sequence[Sequence[float] | None] = (),
) -> ClipError:
    """World-space shell error of ``candidate`` against ``reference`` on ``skeleton``.

    Args:
        skeleton: the bones both clips animate (tracks on nodes outside it are ignored for the
            vertex error; weight tracks are compared on every node).
        shell: virtual vertex distance, scene units.
        times: where to measure; default :func:`measure_times` at ``rate`` Hz.
        bones: restrict the reported bones (all by default); FK still runs over all of them.
        default_weights: per node, the morph weights shown when a clip has no weight track.
    """
    if times is None:
        times = measure_times(reference, candidate, rate)
    ref_pose = reference.sample(skeleton, times)
    cand_pose = candidate.sample(skeleton, times)
    ref_world = skeleton.world_matrices(ref_pose.translation, ref_pose.rotation, ref_pose.scale)
    cand_world = skeleton.world_matrices(cand_pose.translation, cand_pose.rotation,
                                         cand_pose.scale)
    ref_pts, scale = shell_points(ref_world, shell)
    cand_pts = transform_points(cand_world, scale)
    vertex = np.linalg.norm(cand_pts - ref_pts, axis=-1).max(axis=-1)  # (T, B)
    if bones is not None:
        vertex = vertex[:, bones]
    return ClipError(times, vertex, weights_error(reference, candidate, times, default_weights))


def weights_error(
    reference: Clip,
    candidate: Clip,
    times: FloatArray,
    default_weights: Sequence[Sequence[float] | None] = (),
) -> FloatArray:
    """``(T,)`` max absolute difference of morph weights over every weight track.

    A weight track missing from ``candidate`` is compared with the node's default weights
    (``default_weights[node]``, zeros when not given), which is what a player shows.
    """
    err = np.zeros(len(times))
    for tr in reference.tracks:
        if tr.path != "weights":
            continue
        other = candidate.track(tr.node, "weights")
        ref = tr.sample(times)
        if other is not None:
            cand = other.sample(times)
        else:
            default = default_weights[tr.node] if tr.node < len(default_weights) else None
            cand = np.zeros(tr.width) if default is None else np.asarray(default, float)
        err = np.maximum(err, np.abs(cand - ref).max(axis=-1))
    return err
