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

from animtool.core import quat, transform
from animtool.core.clip import Clip, Pose, Track, rest_channels, sample_tracks, uniform_times
from animtool.core.skeleton import Skeleton
from animtool.metrics import _distance_kernel

FloatArray = NDArray[np.float64]

DEFAULT_RATE = 120.0  # Hz, the dense grid the error is measured on besides the keys
DEFAULT_SHELL = 0.03  # scene units (3 cm on a metre-scale rig), ACL's default shell distance
BLOCK_TIMES = 2048  # times per block: bounds memory to ~B x 2048 x 300 bytes
CACHE_BYTES = 320 << 20  # reference vertices (float32) kept between measurements up to this
SAMPLE_CACHE_BYTES = 128 << 20  # candidate tracks' samples kept between trial measurements
INCREMENTAL_MAX_SHARE = 0.5  # bones changed above which a trial measurement runs the full FK
_TRS_SLOT = {"translation": 0, "rotation": 1, "scale": 2}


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


def load_kernels() -> None:
    """Compile (or load from numba's cache) the compiled measure's kernels now, when numba is
    installed: before forking workers that will measure with ``compiled=True``."""
    _distance_kernel.load()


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
    ref = ShellReference(skeleton, reference, shell, times, bones, default_weights, cache=False)
    return ref.error(candidate)


class ShellReference:
    """A reference clip's virtual vertices, for measuring many candidates against it.

    Works in blocks of :data:`BLOCK_TIMES` times so memory stays bounded. With ``cache``, the
    reference's vertices are kept between calls as float32 when they fit in
    :data:`CACHE_BYTES`: fast for trial measurements, good to ~1e-7 of the scene's extent.
    ``error(candidate, exact=True)`` always recomputes them in float64. ``compiled`` chooses
    the FK kernel of every measurement as in
    :func:`animtool.core.transform.forward_kinematics_trs` (None: per call).
    """

    def __init__(
        self,
        skeleton: Skeleton,
        reference: Clip,
        shell: float,
        times: FloatArray,
        bones: NDArray[np.int64] | None = None,
        default_weights: Sequence[Sequence[float] | None] = (),
        cache: bool = True,
        compiled: bool | None = None,
    ) -> None:
        self.skeleton = skeleton
        self.compiled = compiled  # FK kernel choice (None: per call)
        self.reference = reference
        self.shell = shell
        self.times = np.asarray(times, dtype=np.float64)
        self.bones = bones
        self.default_weights = default_weights
        nb = skeleton.bone_count if bones is None else len(bones)
        self._cache: dict[int, tuple[NDArray[np.float32], NDArray[np.float32]]] | None = (
            {} if cache and len(self.times) * nb * 12 * 4 <= CACHE_BYTES else None
        )
        # with ``cache``, trial measurements keep each candidate track's samples (per block;
        # tracks are immutable, so identity is the key): candidates of one search share most
        # of their tracks, and only the changed ones are sampled again
        self._samples: dict[tuple[Track, int], NDArray[np.float64]] | None = (
            {} if cache else None)
        self._sample_bytes = 0
        # per block: the last trial's tracks per bone (T, R, S), world matrices and errors
        self._last: dict[int, tuple[list[list[Track | None]], FloatArray, FloatArray]] = {}

    def _world(self, clip: Clip, block: FloatArray) -> FloatArray:
        pose = clip.sample(self.skeleton, block)
        world = self.skeleton.world_matrices(pose.translation, pose.rotation, pose.scale,
                                             compiled=self.compiled)
        return world if self.bones is None else world[:, self.bones]

    def _trial_block(self, candidate: Clip, block: FloatArray, start: int,
                     ref_pts: FloatArray, scale: FloatArray) -> FloatArray:
        """``(T, B)`` per-bone error of a trial candidate on one block of times.

        Incremental: the world matrices and errors of the block's last trial are kept with the
        tracks that made them; bones whose tracks (or an ancestor's) are the same objects keep
        them, and only the others are carried down the hierarchy again (a search's trials
        mostly change one node's tracks)."""
        sk = self.skeleton
        slots: list[list[Track | None]] = [[None, None, None] for _ in range(sk.bone_count)]
        for tr in candidate.tracks:
            bone = sk.bone_of_node(tr.node) if tr.path != "weights" else None
            if bone is not None:
                slots[bone][_TRS_SLOT[tr.path]] = tr
        pose = self._cached_pose(candidate, block, start)
        last = self._last.get(start)
        dirty = None
        if last is not None:
            changed = np.array([any(a is not b for a, b in zip(now, before, strict=True))
                                for now, before in zip(slots, last[0], strict=True)])
            dirty = changed
            for level in sk.levels[1:]:
                dirty[level] |= dirty[sk.parents[level]]
            if dirty.mean() > INCREMENTAL_MAX_SHARE:
                dirty = None
        if dirty is None or last is None:
            world = sk.world_matrices(pose.translation, pose.rotation, pose.scale,
                                      compiled=self.compiled)
            err = self._distance(world, scale, ref_pts)
        else:
            world, err = last[1].copy(), last[2].copy()
            moved = np.flatnonzero(dirty)
            if len(moved) and self.compiled:  # as the compiled FK and distance compute them
                transform.recompute_world_compiled(sk.parents, pose.translation,
                                                   pose.rotation, pose.scale, dirty, world)
                _distance_kernel.largest_distance(world, scale, ref_pts, moved, out=err)
            elif len(moved):
                _carry_down(sk, pose, world, dirty)
                cand = transform_points(world[:, moved], scale[:, moved])
                err[:, moved] = np.linalg.norm(cand - ref_pts[:, moved], axis=-1).max(axis=-1)
        self._last[start] = (slots, world, err)
        return err

    def _distance(self, world: FloatArray, scale: FloatArray, ref_pts: FloatArray) -> FloatArray:
        """``(T, B)`` largest vertex distance of candidate matrices ``world`` from the
        reference vertices: compiled when the measurements run the compiled FK, else numpy
        (the same values either way)."""
        if self.compiled:
            return _distance_kernel.largest_distance(world, scale, ref_pts)
        return np.linalg.norm(transform_points(world, scale) - ref_pts, axis=-1).max(axis=-1)

    def _cached_pose(self, clip: Clip, block: FloatArray, start: int) -> Pose:
        """:meth:`Clip.sample` with each track's samples of this block memoised."""
        assert self._samples is not None
        out = rest_channels(self.skeleton, len(block))
        on = clip.bone_tracks(self.skeleton)
        missing = [tr for tr, _ in on if (tr, start) not in self._samples]
        fresh = dict(zip(missing, sample_tracks(missing, block), strict=True))
        for tr, bone in on:
            values = self._samples.get((tr, start))
            if values is None:
                values = fresh[tr]
                if self._sample_bytes + values.nbytes <= SAMPLE_CACHE_BYTES:
                    self._samples[(tr, start)] = values
                    self._sample_bytes += values.nbytes
            out[tr.path][:, bone] = values
        return Pose(out["translation"], out["rotation"], out["scale"])

    def _reference_block(self, start: int, block: FloatArray,
                         exact: bool) -> tuple[FloatArray, FloatArray]:
        if not exact and self._cache is not None and start in self._cache:
            return self._cache[start]  # float32: arithmetic with float64 converts it exactly
        out = shell_points(self._world(self.reference, block), self.shell)
        if self._cache is not None and start not in self._cache:
            self._cache[start] = (out[0].astype(np.float32), out[1].astype(np.float32))
        return out

    def error(self, candidate: Clip, exact: bool = True) -> ClipError:
        """World-space vertex error (and morph weight error) of ``candidate``.

        ``exact=False`` may use the float32 cache of the reference (trial measurements).
        """
        times = self.times
        nb = self.skeleton.bone_count if self.bones is None else len(self.bones)
        vertex = np.zeros((len(times), nb))
        for start in range(0, len(times), BLOCK_TIMES):
            block = times[start:start + BLOCK_TIMES]
            ref_pts, scale = self._reference_block(start, block, exact)
            if not exact and self._samples is not None and self.bones is None:
                vertex[start:start + len(block)] = self._trial_block(candidate, block, start,
                                                                     ref_pts, scale)
                continue
            vertex[start:start + len(block)] = self._distance(self._world(candidate, block),
                                                              scale, ref_pts)
        weights = weights_error(self.reference, candidate, times, self.default_weights)
        return ClipError(times, vertex, weights)


def _carry_down(sk: Skeleton, pose: Pose, world: FloatArray, dirty: NDArray[np.bool_]) -> None:
    """World matrices ``world`` ``(T, B, 4, 4)`` of the ``dirty`` bones recomputed in place
    from ``pose`` (the others, their parents included, are taken as they are), level by
    level as the FK does: rotations as given, scale applied before rotation."""
    for depth, level in enumerate(sk.levels):
        bones = level[dirty[level]]
        if not len(bones):
            continue
        local = np.zeros((len(pose.translation), len(bones), 4, 4))
        local[..., :3, :3] = quat.to_matrix(pose.rotation[:, bones]) * pose.scale[:, bones,
                                                                                   None, :]
        local[..., :3, 3] = pose.translation[:, bones]
        local[..., 3, 3] = 1.0
        world[:, bones] = local if depth == 0 else world[:, sk.parents[bones]] @ local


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


# ---------------------------------------------------------------------------- motion quality
def velocity_changes(positions: FloatArray, times: FloatArray) -> FloatArray:
    """Per frame, the change of velocity ``(F, J, 3)`` of points ``(F, J, 3)`` sampled at
    ``times`` ``(F,)``: ``v_k - v_{k-1}`` with ``v_k`` the velocity over ``[t_k, t_k+1]``;
    zero at the first and last frames. Scene units/s."""
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    out = np.zeros(p.shape)
    if len(t) < 3:
        return out
    dt = np.diff(t)
    v = np.diff(p, axis=0) / np.where(dt > 0, dt, 1.0)[:, None, None]
    out[1:-1] = np.diff(v, axis=0)
    return out


def velocity_jumps(positions: FloatArray, times: FloatArray) -> FloatArray:
    """``|velocity_changes|`` ``(F, J)``, scene units/s."""
    return np.linalg.norm(velocity_changes(positions, times), axis=-1)


def segment_distance(points: FloatArray, start: FloatArray, end: FloatArray) -> FloatArray:
    """Distance ``(...)`` of points ``(..., C)`` from the segments ``[start, end]``
    ``(..., C)`` (broadcast; a zero-length segment is its point). Units of the inputs."""
    p = np.asarray(points, dtype=np.float64)
    a = np.asarray(start, dtype=np.float64)
    seg = np.asarray(end, dtype=np.float64) - a
    den = np.sum(seg * seg, axis=-1)
    u = np.sum((p - a) * seg, axis=-1) / np.where(den > 0, den, 1.0)
    u = np.clip(np.where(den > 0, u, 0.0), 0.0, 1.0)
    return np.linalg.norm(p - a - u[..., None] * seg, axis=-1)


def seam_jump(change: FloatArray, natural_a: FloatArray, natural_b: FloatArray) -> FloatArray:
    """The pop at a seam, per joint ``(J,)``: how far the new clip's change of world velocity
    there ``change`` ``(J, 3)`` (from the frame interval before the seam to the one after,
    :func:`velocity_changes`, scene units/s) is from every mix of the two sources' own changes
    at that frame ``natural_a``, ``natural_b`` ``(J, 3)``. Natural accelerations cost nothing,
    a cut costs its full jump."""
    return segment_distance(change, natural_a, natural_b)


def peak_acceleration(positions: FloatArray, times: FloatArray, lo: int, hi: int) -> float:
    """Largest joint acceleration (scene units/s^2) of points ``(F, J, 3)`` at ``times``
    ``(F,)`` over the frames ``lo..hi`` (inclusive, inner frames of the sampling): the change
    of velocity there over the mean of the two frame intervals."""
    dv = velocity_changes(positions, times)
    t = np.asarray(times, dtype=np.float64)
    lo, hi = max(lo, 1), min(hi, len(t) - 2)
    if hi < lo:
        return 0.0
    span = 0.5 * (t[lo + 1:hi + 2] - t[lo - 1:hi])
    acc = np.linalg.norm(dv[lo:hi + 1], axis=-1) / np.where(span > 0, span, 1.0)[:, None]
    return float(acc.max(initial=0.0))


def offset_overshoot(offsets: FloatArray, x0: FloatArray, v0: FloatArray) -> FloatArray:
    """How far an inertialized offset goes past B's pose, per frame and channel ``(F, ...)``.

    ``offsets`` ``(F, ..., C)``: the result's offset from the target B at each window time
    (result - B for translations and scales, the rotation vector of ``result B^-1`` for
    rotations); ``x0``, ``v0`` ``(..., C)``: the offset at the window's start and its rate.
    Each component should keep the sign it starts with (that of ``x0``, or of ``v0`` where
    ``x0`` is zero; a component with neither should stay zero): the part of it on the other
    side of zero has passed B's pose. Returns that overshoot's length over the components
    (0: none), in the channel's units (scene units, radians).
    """
    off = np.asarray(offsets, dtype=np.float64)
    x0 = np.asarray(x0, dtype=np.float64)
    ref = np.where(x0 != 0.0, np.sign(x0), np.sign(np.asarray(v0, dtype=np.float64)))
    past = np.where(ref == 0.0, np.abs(off), np.maximum(-ref * off, 0.0))
    return np.linalg.norm(past, axis=-1)


def box_overshoot(points: FloatArray, envelope: FloatArray) -> FloatArray:
    """Distance ``(F, J)`` of points ``(F, J, 3)`` outside, per joint, the axis-aligned box of
    the envelope points ``(G, J, 3)`` (0 inside). Scene units."""
    env = np.asarray(envelope, dtype=np.float64)
    lo, hi = env.min(axis=0), env.max(axis=0)
    p = np.asarray(points, dtype=np.float64)
    return np.linalg.norm(np.maximum(lo - p, 0.0) + np.maximum(p - hi, 0.0), axis=-1)


def retarget_direction_error(
    src_world: FloatArray, src_axes: FloatArray, dst_world: FloatArray, dst_axes: FloatArray,
    pairs: Sequence[tuple[str, str, tuple[int, int], tuple[int, int]]],
) -> dict[str, dict[str, float]]:
    """Angle between each mapped bone's direction in a source pose and in its retargeted pose.

    ``src_world (F, Bs, 4, 4)`` and ``dst_world (F, Bt, 4, 4)`` are world matrices over the
    same ``F`` frames; ``src_axes`` / ``dst_axes (3, 3)`` each rig's ``[left, up, forward]``
    columns in its world (its rest-aligned frame). ``pairs`` holds ``(group, role, (source
    bone, source tip), (target bone, target tip))``: a direction is tip minus bone position,
    expressed in its rig's axes. Returns per group (and ``all``) the median, 99th percentile
    and maximum over every frame and pair, in **degrees**, and the count of samples.
    """
    groups: dict[str, list[FloatArray]] = {}
    for group, _role, (sb, st), (tb, tt) in pairs:
        ds = (src_world[:, st, :3, 3] - src_world[:, sb, :3, 3]) @ src_axes
        dt = (dst_world[:, tt, :3, 3] - dst_world[:, tb, :3, 3]) @ dst_axes
        ns = np.linalg.norm(ds, axis=-1)
        nt = np.linalg.norm(dt, axis=-1)
        ok = (ns > 0) & (nt > 0)
        cos = np.sum(ds[ok] * dt[ok], axis=-1) / (ns[ok] * nt[ok])
        ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        groups.setdefault(group, []).append(ang)
        groups.setdefault("all", []).append(ang)
    out: dict[str, dict[str, float]] = {}
    for group, parts in groups.items():
        a = np.concatenate(parts) if parts else np.zeros(0)
        if not len(a):
            continue
        out[group] = {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
                      "max": float(a.max()), "count": float(len(a))}
    return out
