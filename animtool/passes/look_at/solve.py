"""look_at.solve: the gaze solve of the look-at pass: math helpers and the per-clip solve.

Vectorised over frames; angles in radians, lengths in scene units, quaternions xyzw.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from animtool.core import quat, transform
from animtool.core.aim import EPS as _EPS
from animtool.core.aim import aim_rotation
from animtool.core.aim import angle_between as _angle_between
from animtool.core.aim import unit as _unit
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track, sample_bones, uniform_times
from animtool.core.curves import window_weights as blend_weights
from animtool.passes.look_at.report import ClipReport

if TYPE_CHECKING:
    from animtool.passes.look_at import LookAtOptions, _Gaze

FloatArray = NDArray[np.float64]

FADE_FROM = (math.radians(120.0), math.radians(150.0))  # rad: behind the character the goal
# fades to straight ahead from the chain's reach (kept within these bounds) to 180 degrees,
# where the turn direction is undefined; 120 keeps a joint's step within the target's step
# for default weights, 150 leaves the last 30 degrees to fade over
LIMIT_MARGIN = 1e-6  # rad (0.00006 deg): limits are applied this much inside the given angle,
# so float32 storage and LINEAR interpolation between keys never cross them
SHARE_ITERATIONS = 8  # secant steps at most for the turn that makes the shares exact
SHARE_TOLERANCE = 1e-10  # rad: the tip's turn within this of its share ends the iteration
SHARE_MIN_TURN = math.radians(0.01)  # rad: frames turning less are left out of share_error
GRID_GAP = 0.25  # of a grid step: grid points closer than this to a clip key are dropped
MIN_GAP = 1e-4  # s: added bake times closer than this to a key or to each other are dropped



# ---------------------------------------------------------------------------- math helpers
def reach(weights: ArrayLike, limits: ArrayLike) -> float:
    """The largest turn (rad) the chain makes without the tip's limit binding.

    ``weights`` and ``limits`` (rad) tip first. Scalar model of the spread (one axis, no
    parallax): joint ``k`` from the root takes ``w_k / (w_k + ... + w_tip)`` of what is left,
    clamped to its limit; the tip takes the rest. ``pi`` when nothing binds before a half turn.
    """
    w = np.asarray(weights, dtype=np.float64)[::-1]
    lim = np.asarray(limits, dtype=np.float64)[::-1]
    suffix = np.cumsum(w[::-1])[::-1]

    def tip_needs(theta: float) -> float:
        r = theta
        for k in range(len(w) - 1):
            r -= min(r * w[k] / suffix[k], lim[k])
        return r

    if tip_needs(math.pi) <= lim[-1]:
        return math.pi
    lo, hi = 0.0, math.pi
    for _ in range(60):  # bisection to ~3e-18 rad
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if tip_needs(mid) <= lim[-1] else (lo, mid)
    return lo


def fade_angle(theta: ArrayLike, start: float) -> FloatArray:
    """The goal's turn for a needed turn ``theta`` (rad): ``theta`` up to ``start``, then falling
    linearly to 0 at ``pi`` (straight behind), so the goal is continuous all round."""
    theta = np.asarray(theta, dtype=np.float64)
    if start >= math.pi:
        return theta.copy()
    return np.where(theta <= start, theta, start * (math.pi - theta) / (math.pi - start))


def _path_world(t: FloatArray, r: FloatArray, s: FloatArray) -> FloatArray:
    """World matrices ``(F, P, 4, 4)`` of a path of bones, root first, each the parent of the
    next (numpy FK: a path is a few bones, no kernel compilation needed)."""
    parents = np.arange(t.shape[1], dtype=np.int64) - 1
    return transform.forward_kinematics_trs(parents, t, r, s, compiled=False)


def _distance_to(keys: FloatArray, times: FloatArray) -> FloatArray:
    """``(T,)`` distance (s) from each of ``times`` to the nearest of the sorted ``keys``."""
    if not len(keys):
        return np.full(len(times), np.inf)
    i = np.clip(np.searchsorted(keys, times), 1, max(len(keys) - 1, 1))
    lo = keys[np.minimum(i - 1, len(keys) - 1)]
    hi = keys[np.minimum(i, len(keys) - 1)]
    return np.minimum(np.abs(times - lo), np.abs(times - hi))


def _turn(rotation: FloatArray, radians: FloatArray) -> FloatArray:
    """Rotations ``(F, 4)`` by ``radians`` ``(F,)`` about the axes of ``rotation`` (identity
    where its axis is undefined)."""
    axis, length = _unit(rotation[:, :3] * np.where(rotation[:, 3:] < 0, -1.0, 1.0))
    half = 0.5 * np.where(length > _EPS, radians, 0.0)
    return np.concatenate([axis * np.sin(half)[:, None], np.cos(half)[:, None]], axis=-1)


def _steps(q: FloatArray) -> FloatArray:
    """``(n,)`` largest angle (rad) between consecutive rotations ``(F, n, 4)``."""
    if q.shape[0] < 2:
        return np.zeros(q.shape[1])
    return quat.angle(q[1:], q[:-1]).max(axis=0)


# ---------------------------------------------------------------------------- the solve
class _Solve:
    def __init__(self, asset: Asset, clip: Clip, rig: _Gaze, options: LookAtOptions,
                 start: float, end: float) -> None:
        self.asset = asset
        self.clip = clip
        self.rig = rig
        self.options = options
        self.start = start
        self.end = end
        sk = rig.skeleton
        self.path = sk.chain(int(rig.chain[0]))[::-1].copy()  # scene root .. head
        where = {int(b): i for i, b in enumerate(self.path)}
        self.slots_tip_first = np.asarray([where[int(b)] for b in rig.chain], dtype=np.int64)
        self.slots = self.slots_tip_first[::-1].copy()  # root first
        self.w_root_first = rig.weights[::-1].copy()
        self.shares_root_first = self.w_root_first / self.w_root_first.sum()
        self.lim_root_first = np.maximum(rig.limits[::-1] - LIMIT_MARGIN, 0.0)
        self.reach = reach(rig.weights, rig.limits)
        self.fade_start = min(max(self.reach, FADE_FROM[0]), FADE_FROM[1])

    # -------------------------------------------------------------- inputs per frame
    def times(self) -> FloatArray:
        """Solve and bake times: every clip key, the grid, the window and blend boundaries and
        the target track's times, within the clip's range. Added times are float32 values (as
        stored) at least :data:`MIN_GAP` from a key and from each other, so the written times
        stay strictly increasing."""
        clip, o = self.clip, self.options
        keys = clip.key_times()
        if not len(keys):
            keys = np.array([clip.start])
        grid = uniform_times(clip.start, clip.end, o.rate)
        grid = grid[_distance_to(keys, grid) > GRID_GAP / o.rate]
        extra = [grid, np.array([self.start, self.end, self.start + o.blend_in,
                                 self.end - o.blend_out])]
        if o.target_track is not None:
            extra.append(o.target_track.times)
        add = np.unique(np.concatenate(extra).astype(np.float32).astype(np.float64))
        add = add[(add > clip.start) & (add < clip.end) & (_distance_to(keys, add) > MIN_GAP)]
        if len(add) > 1:
            add = add[np.concatenate([[True], np.diff(add) > MIN_GAP])]
        return np.unique(np.concatenate([keys, add]))

    def target(self, times: FloatArray) -> FloatArray:
        o = self.options
        if o.target is not None:
            return np.broadcast_to(np.asarray(o.target, dtype=np.float64), (len(times), 3))
        if o.target_track is not None:
            return o.target_track.sample(times)
        scene = self.asset.scene
        bone = self.rig.target_bone if self.rig.target_bone is not None else 0
        path = scene.chain(bone)[::-1]
        t, r, s = sample_bones(scene, self.clip, path.tolist(), times)
        return _path_world(t, r, s)[:, -1, :3, 3]

    def head_frame(self, world: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Eye ``(F, 3)`` and unit forward ``(F, 3)`` from path world matrices."""
        head = world[:, -1]
        eye = head[:, :3, 3] + head[:, :3, :3] @ np.asarray(self.options.eye_offset, float)
        fwd, _ = _unit(head[:, :3, :3] @ self.rig.forward)
        return eye, fwd

    # -------------------------------------------------------------- solving
    def solve(self, times: FloatArray, weight: FloatArray, target: FloatArray,
              t: FloatArray, r: FloatArray, s: FloatArray) -> dict[str, Any]:
        """New local rotations of the chain joints, root first ``(F, n, 4)``, and statistics."""
        world = _path_world(t, r, s)
        eye, fwd = self.head_frame(world)
        to_target, dist = _unit(target - eye)
        theta = _angle_between(fwd, to_target)
        phi = weight * fade_angle(theta, self.fade_start)
        perp = to_target - np.sum(to_target * fwd, axis=-1, keepdims=True) * fwd
        perp_n, perp_l = _unit(perp)
        perp_n = np.where((perp_l > _EPS)[:, None], perp_n, 0.0)
        goal_dir = np.cos(phi)[:, None] * fwd + np.sin(phi)[:, None] * perp_n
        goal = eye + np.where(dist > _EPS, dist, 1.0)[:, None] * goal_dir

        n = len(self.slots)
        frames = len(times)
        pos = world[:, self.slots][:, :, :3, 3].copy()  # (F, n, 3)
        par = np.zeros((frames, n, 4))  # parents' world rotations
        par[..., 3] = 1.0
        for k, slot in enumerate(self.slots):
            if slot > 0:
                par[:, k] = transform.matrix_to_trs(world[:, slot - 1])[1]
        state = (pos, par, eye, fwd, goal)
        # the turn alpha, shared exactly: ancestors turn share_k * alpha, the tip what is left,
        # and alpha is where the tip's turn equals its share (secant, vectorised over frames)
        a0 = phi.copy()
        f0 = self._spread(a0, state)[0]
        a1 = np.clip(a0 + f0, 0.0, 2.0 * math.pi)
        f1 = self._spread(a1, state)[0]
        for _ in range(SHARE_ITERATIONS):
            if np.abs(f1).max(initial=0.0) <= SHARE_TOLERANCE:
                break
            den = f1 - f0
            safe = np.abs(den) > 1e-15
            a2 = np.where(safe, a1 - f1 * (a1 - a0) / np.where(safe, den, 1.0), a1 + f1)
            a0, f0 = a1, f1
            a1 = np.clip(a2, 0.0, 2.0 * math.pi)
            f1 = self._spread(a1, state)[0]
        out = self._spread(a1, state, r[:, self.slots])[1]
        out.update({"theta": theta, "faded": theta > self.fade_start + 1e-12, "goal": goal})
        return out

    def _spread(self, alpha: FloatArray, state: tuple[FloatArray, ...],
                local: FloatArray | None = None) -> tuple[FloatArray, dict[str, Any]]:
        """One pass over the chain, root first, for the turn ``alpha`` ``(F,)`` (rad).

        Ancestor ``k`` turns by ``share_k * alpha`` toward the goal (about the axis of its own
        exact aim), clamped to its limit by the seed's rule; the tip takes its exact aim,
        clamped. Returns the tip's unclamped turn minus ``share_tip * alpha`` (0 when the shares
        are exact) and, when ``local`` (the chain's sampled local rotations, root first) is
        given, the new local rotations and the statistics.
        """
        pos0, par0, eye, fwd, goal = state
        pos, par = pos0.copy(), par0.copy()
        n = len(self.slots)
        frames = len(alpha)
        record = local is not None
        new_local = np.zeros((frames, n, 4))
        added = np.zeros((frames, n))
        bound = np.zeros((frames, n), dtype=bool)
        reachable = np.ones(frames, dtype=bool)
        tip_gap = np.zeros(frames)
        for k in range(n):
            p = pos[:, k]
            full, ok = aim_rotation(p, eye, fwd, goal)
            if k < n - 1:
                want = np.minimum(self.shares_root_first[k] * alpha, math.pi)
                share = _turn(full, want)
            else:
                share = full
                want = quat.angle(full)
                tip_gap = want - self.shares_root_first[k] * alpha
                reachable = ok
                if not record:
                    break
            delta = quat.clamp_angle(share, self.lim_root_first[k])
            if record:
                bound[:, k] = want > self.lim_root_first[k]
                added[:, k] = quat.angle(delta)
                pk = par[:, k]
                d_local = quat.mul(quat.conj(pk), quat.mul(delta, pk))
                new_local[:, k] = quat.mul(d_local, local[:, k])
            for j in range(k + 1, n):  # carry the joints above along
                pos[:, j] = p + quat.rotate(delta, pos[:, j] - p)
                par[:, j] = quat.mul(delta, par[:, j])
            eye = p + quat.rotate(delta, eye - p)
            fwd, _ = _unit(quat.rotate(delta, fwd))
        stats: dict[str, Any] = {}
        if record:
            stats = {"local": new_local, "added": added, "bound": bound,
                     "reachable": reachable, "tip_gap": tip_gap}
        return tip_gap, stats

    def residual(self, t: FloatArray, r: FloatArray, s: FloatArray, target: FloatArray
                 ) -> FloatArray:
        """``(F,)`` angle (rad) between the head's forward axis and the eye-to-target line."""
        eye, fwd = self.head_frame(_path_world(t, r, s))
        return _angle_between(fwd, target - eye)

    # -------------------------------------------------------------- the whole clip
    def run(self) -> tuple[Clip, ClipReport]:
        """Solve every frame, bake the chain's rotations and measure the baked clip."""
        o, clip = self.options, self.clip
        sk = self.rig.skeleton
        times = self.times()
        weight = blend_weights(times, self.start, self.end, o.blend_in, o.blend_out, o.weight)
        target = self.target(times)
        t, r, s = sample_bones(sk, clip, self.path.tolist(), times)
        began = time.perf_counter()
        out = self.solve(times, weight, target, t, r, s)
        solve_seconds = time.perf_counter() - began
        new_clip = self._bake(times, out["local"])
        report = self._measure(new_clip, times, weight, target, out)
        nr = sample_bones(sk, new_clip, self.path.tolist(), times)[1]
        self._joint_figures(report, out, weight > 0, nr[:, self.slots], r[:, self.slots])
        report.solve_seconds = solve_seconds
        report.solve_fps = len(times) / max(solve_seconds, 1e-9)
        return new_clip, report

    def _bake(self, times: FloatArray, local: FloatArray) -> Clip:
        """The clip with LINEAR rotation tracks of the chain joints (``local`` ``(F, n, 4)``,
        root first) at the solve times, named ``new_name`` when given."""
        sk, clip, o = self.rig.skeleton, self.clip, self.options
        new_tracks: dict[int, Track] = {}
        for k, slot in enumerate(self.slots):
            node = int(sk.nodes[self.path[slot]])
            values = quat.make_continuous(local[:, k])
            new_tracks[node] = Track(node, "rotation", times, values, "LINEAR")
        tracks = [new_tracks.pop(tr.node) if tr.path == "rotation" and tr.node in new_tracks
                  else tr for tr in clip.tracks]
        tracks += list(new_tracks.values())
        name = o.new_name if o.new_name is not None else clip.name
        return clip.with_tracks(tracks, name=name)

    def _measure(self, new_clip: Clip, times: FloatArray, weight: FloatArray,
                 target: FloatArray, out: dict[str, Any]) -> ClipReport:
        """The report, with the residuals measured on the baked clip: at its keys, and at
        midpoints between keys at full weight."""
        rig, o, clip = self.rig, self.options, self.clip
        sk = rig.skeleton
        path = self.path.tolist()
        nt, nr, ns = sample_bones(sk, new_clip, path, times)
        res = self.residual(nt, nr, ns, target)
        goal_res = self.residual(nt, nr, ns, out["goal"])
        full = weight >= o.weight - 1e-12
        full &= (times >= self.start - 1e-12) & (times <= self.end + 1e-12)
        if o.weight <= 0:
            full[:] = False
        mids = 0.5 * (times[1:] + times[:-1])
        mid_full = full[1:] & full[:-1]
        between = np.zeros(0)
        if mid_full.any():
            mt = mids[mid_full]
            at, ar, as_ = sample_bones(sk, new_clip, path, mt)
            between = self.residual(at, ar, as_, self.target(mt))
        names = [sk.names[self.path[slot]] for slot in self.slots]  # root first
        shares = rig.weights / rig.weights.sum()
        report = ClipReport(
            name=clip.name, output_name=new_clip.name, skeleton_root=sk.names[0],
            chain=names[::-1], weights=[float(w) for w in rig.weights],
            shares=[float(v) for v in shares],
            limits=list(rig.limits_deg),
            forward=[float(v) for v in rig.forward], forward_label=rig.forward_label,
            eye_offset=[float(v) for v in o.eye_offset], target=self._target_label(),
            window=[self.start, self.end], blend_in=o.blend_in, blend_out=o.blend_out,
            reach=math.degrees(self.reach),
            frames=len(times), full_weight_frames=int(full.sum()),
            keys_before=sum(tr.key_count for tr in clip.tracks),
            keys_after=sum(tr.key_count for tr in new_clip.tracks),
        )
        if full.any():
            rf = np.degrees(res[full])
            report.residual_max = float(rf.max())
            report.residual_mean = float(rf.mean())
            report.worst_time = float(times[full][int(np.argmax(rf))])
        if len(between):
            report.residual_between_max = float(np.degrees(between).max())
        active = weight > 0
        if active.any():
            report.goal_residual_max = float(np.degrees(goal_res[active]).max())
        return report

    def _joint_figures(self, report: ClipReport, out: dict[str, Any],
                       active: NDArray[np.bool_], new_q: FloatArray, src_q: FloatArray) -> None:
        """Per chain joint (tip first): limits bound, added rotation, share error, and the
        largest step between keys of the baked (``new_q``) and source (``src_q``) rotations
        ``(F, n, 4)``, root first."""
        sk = self.rig.skeleton
        names = [sk.names[self.path[slot]] for slot in self.slots]  # root first
        added = np.degrees(out["added"])
        bound = out["bound"]
        total = out["added"].sum(axis=1)
        free = active & ~bound.any(axis=1) & (total > SHARE_MIN_TURN)
        if free.any():
            frac = out["added"][free] / total[free, None]
            report.share_error = float(np.abs(frac - self.shares_root_first).max())
        report.faded_frames = int((out["faded"] & active).sum())
        report.unreachable_frames = int((~out["reachable"] & active).sum())
        report.limit_bound = {n: int(bound[active, i].sum()) for i, n in enumerate(names)}
        count = max(int(active.sum()), 1)
        report.limit_bound = dict(reversed(list(report.limit_bound.items())))
        report.limit_bound_fraction = {n: v / count for n, v in report.limit_bound.items()}
        report.frames_limited = int(bound[active].any(axis=1).sum())
        tip_first = list(reversed(list(enumerate(names))))
        report.max_added = {n: float(added[:, i].max(initial=0.0)) for i, n in tip_first}
        report.mean_added = {n: float(added[active, i].mean()) if active.any() else 0.0
                             for i, n in tip_first}
        step_new = np.degrees(_steps(new_q))
        step_src = np.degrees(_steps(src_q))
        report.max_step = {n: float(step_new[i]) for i, n in tip_first}
        report.source_max_step = {n: float(step_src[i]) for i, n in tip_first}

    def _target_label(self) -> str:
        o = self.options
        if o.target is not None:
            return "point (" + ", ".join(f"{v:g}" for v in o.target) + ")"
        if o.target_node is not None:
            return f"node {o.target_node!r}"
        count = 0 if o.target_track is None else len(o.target_track.times)
        return f"track of {count} points"
