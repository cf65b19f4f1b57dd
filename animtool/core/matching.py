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
from animtool.core.locomotion import clip_phase, frame_matrices, trajectory
from animtool.core.rig import Rig
from animtool.core.transform import invert_rigid
from animtool.errors import UsageError

FloatArray = NDArray[np.float64]

SEARCH_ROWS = 512  # A frames per block of the cost matrix (bounds memory to rows x B x 8 bytes)
REFINE_STEPS = 10  # sub-steps per frame when refining the grid's best pair
SLACK = 1e-9  # s: slack on the time ranges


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


class WindowSearch:
    """The best start of a window from clip A into clip B by motion matching.

    Candidates are A's times in ``a_range`` and B's in ``b_range`` (s) on a grid at ``rate``
    Hz; with ``phase``, B's time follows A's locomotion phase instead of being searched
    (:func:`animtool.core.locomotion.clip_phase`). ``duration`` (s) and ``name`` (the pass)
    only word the errors (UsageError when no B time with A's phase leaves room for the
    window).
    """

    def __init__(self, rig: Rig, a: Clip, b: Clip, rate: float, tau: float,
                 a_range: tuple[float, float], b_range: tuple[float, float], phase: bool,
                 duration: float, name: str) -> None:
        self.rig, self.a, self.b, self.rate, self.tau = rig, a, b, rate, tau
        self.dt = 1.0 / rate
        (self.a_lo, self.a_hi), (self.b_lo, self.b_hi) = a_range, b_range
        self.phase, self.duration, self.name = phase, duration, name
        self.phase_a = self.phase_b = None
        if phase:
            self.phase_a, self.phase_b = clip_phase(rig, a, rate), clip_phase(rig, b, rate)

    def features(self, clip: Clip, times: FloatArray) -> FloatArray:
        return pose_features(self.rig, clip, times, self.dt, self.tau)

    def cost(self, ta: FloatArray, tb: FloatArray) -> FloatArray:
        """The cost of A at ``ta`` against B at ``tb`` (broadcasting)."""
        return pair_cost(self.features(self.a, ta), self.features(self.b, tb),
                         len(self.rig.joints))

    def best(self, ta: FloatArray, tb: FloatArray) -> tuple[float, float]:
        """The best pair of ``ta`` x ``tb``."""
        i, j, _ = best_pair(self.features(self.a, ta), self.features(self.b, tb),
                            len(self.rig.joints))
        return float(ta[i]), float(tb[j])

    def phase_ts(self, times: FloatArray) -> FloatArray:
        """B's first times (from its range's start) with A's phase at ``times``."""
        assert self.phase_a is not None and self.phase_b is not None
        want = self.phase_a.at(times)
        return self.b_lo + np.mod(want - self.phase_b.at(self.b_lo), 1.0) * self.phase_b.period

    def grid(self, lo: float, hi: float) -> FloatArray:
        n = math.floor((hi - lo) * self.rate + 1e-9)
        return lo + np.arange(n + 1) / self.rate

    def phase_best(self, ta: FloatArray) -> tuple[float, float]:
        """The best of ``ta`` with B at A's phase (infinite cost where no window fits)."""
        tb = self.phase_ts(ta)
        ok = tb <= self.b_hi + SLACK
        if not ok.any():
            raise UsageError(f"{self.name}: sync phase: no time in clip {self.b.name!r} with "
                             f"A's phase leaves room for a {self.duration:g} s window")
        cost = np.where(ok, self.cost(ta, tb), np.inf)
        k = int(np.argmin(cost))
        return float(ta[k]), float(tb[k])

    def search(self, at: float | None, ts: float | None, at_auto: bool,
               ts_auto: bool) -> tuple[float, float]:
        """``(at, ts)`` on the grid: searched where automatic, by phase with ``phase``;
        given times are kept."""
        if at_auto:
            cand_a = self.grid(self.a_lo, self.a_hi)
            if self.phase:
                return self.phase_best(cand_a)
            if ts_auto:
                return self.best(cand_a, self.grid(self.b_lo, self.b_hi))
            assert ts is not None
            return float(cand_a[int(np.argmin(self.cost(cand_a, np.array([ts]))))]), ts
        assert at is not None
        if ts_auto:
            cand_b = self.grid(self.b_lo, self.b_hi)
            return at, float(cand_b[int(np.argmin(self.cost(np.array([at]), cand_b)))])
        if self.phase:
            ts = float(self.phase_ts(np.array([at]))[0])
            if ts > self.b_hi + SLACK:
                raise UsageError(
                    f"{self.name}: sync phase: B's time with A's phase at {at:g} s is {ts:g} "
                    f"s, which leaves no room for a {self.duration:g} s window in clip "
                    f"{self.b.name!r} (ends {self.b.end:g} s)")
        assert ts is not None
        return at, ts

    def refine(self, at: float, ts: float, at_auto: bool, ts_auto: bool
               ) -> tuple[float, float]:
        """The grid's best pair refined to a tenth of a frame around it."""
        steps = np.linspace(-self.dt, self.dt, 2 * REFINE_STEPS + 1)
        ca = np.clip(at + steps, self.a_lo, self.a_hi) if at_auto else np.array([at])
        if self.phase:
            cb = self.phase_ts(ca)
            cost = np.where(cb <= self.b_hi + SLACK, self.cost(ca, cb), np.inf)
            k = int(np.argmin(cost))
            return float(ca[k]), float(cb[k])
        cb = np.clip(ts + steps, self.b_lo, self.b_hi) if ts_auto else np.array([ts])
        return self.best(ca, cb)


__all__ = ["SEARCH_ROWS", "WindowSearch", "best_pair", "pair_cost", "pose_features"]
