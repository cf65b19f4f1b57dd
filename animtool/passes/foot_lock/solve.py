"""foot_lock's solver: one clip's stances held with two-bone IK on its legs, and the bake
of the changed channels."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import ik, quat
from animtool.core.asset import Asset
from animtool.core.chain import chain_frames, keep_world_rotation, scale_problem
from animtool.core.clip import (
    Clip,
    Pose,
    Track,
    distinct_mask,
    distinct_times,
    replace_tracks,
    uniform_times,
)
from animtool.core.foot_hold import (
    REACH,
    keep_heading,
    reach_limit,
    reachable_shift,
    running,
    stance_hold,
    within_reach,
)
from animtool.core.humanoid import find_humanoid
from animtool.core.legs import Leg, controller_frames, lowest_heights, toe_of
from animtool.core.skeleton import Skeleton
from animtool.core.transform import rotation_of, trs_to_matrix
from animtool.metrics.stance import (
    Stance,
    detect_stances,
    stance_skate,
    stances_from_intervals,
)
from animtool.passes.foot_lock.report import ClipReport, Contact

if TYPE_CHECKING:
    from animtool.passes.foot_lock import FootLockOptions

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

LEAVE_RATIO = 1.5  # a foot is up again above this many times ``height`` (hysteresis)
CORE = 0.6  # the middle of each stance the report's skate is measured over (issue 20)
RELEASE = 1.0  # rig heights per second: the fastest a hold's correction eases in or out
HIPS_REACH = REACH  # adjust_hips: the hips come down until the hold is within this
CORRECTIONS = 4  # solves on a chain with non-uniform scales (each aims by the last error)
RESUME_RATIO = 0.75  # a sliding foot is planted again below this fraction of ``slow``
TRAVEL = 0.25  # of rig height: hips moving further than this over the ground travel
UP = np.array([0.0, 1.0, 0.0])  # glTF +Y up


class _Lock:
    def __init__(self, asset: Asset, clip: Clip, legs: list[Leg], options: FootLockOptions,
                 height: float, low: float, slow: float,
                 given: list[list[tuple[float, float]]] | None = None) -> None:
        self.asset, self.clip, self.legs, self.options = asset, clip, legs, options
        self.height, self.low, self.slow = height, low, slow
        self.given = given
        self.sk = asset.scene
        self.blends: list[list[tuple[float, float]]] = []  # per leg held, per stance
        self.toe_bones: dict[int, int] = {}  # foot bone -> its toe, found on the source

    def run(self) -> tuple[Clip | None, ClipReport]:
        clip, sk, opt = self.clip, self.sk, self.options
        if clip.duration <= 0:
            return None, ClipReport(clip.name, "skipped", "the clip has a single pose")
        times = distinct_times(np.concatenate([clip.key_times(),
                                               uniform_times(clip.start, clip.end, opt.rate)]))
        pose = clip.sample(sk, times)
        world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
        feet = np.stack([world[:, leg.foot, :3, 3] for leg in self.legs], axis=1)  # (F, K, 3)
        toes = self._toes(world)
        mode = opt.mode if opt.mode != "auto" else self._mode(world)
        stances = self._stances(times, feet, toes, mode)
        speeds = [float(np.linalg.norm(s.velocity)) for foot in stances for s in foot]
        ground = (np.mean([s.velocity for foot in stances for s in foot], axis=0)
                  if speeds else np.zeros(3))
        report = ClipReport(clip.name, "locked", mode=mode, frames=len(times),
                            ground_speed=float(np.median(speeds)) if speeds else 0.0,
                            ground_direction=(ground / max(np.linalg.norm(ground), 1e-300)
                                              ).tolist() if np.linalg.norm(ground) > 0
                            else [0.0, 0.0, 0.0])
        for k, leg in enumerate(self.legs):
            for st in stances[k]:
                report.contacts.append(Contact(sk.names[leg.foot], st.start, st.end, st.t0,
                                               st.t1, (st.velocity).tolist()))
        if not any(len(c) for c in stances):
            report.status, report.reason = "skipped", "no foot contact found"
            return None, report
        tracks: list[Track] = []
        residuals: list[FloatArray] = []
        holds = {k: self._holds(times, feet[:, k], toes[:, k], stances[k],
                                self._reach(self.legs[k], world))
                 for k in range(len(self.legs)) if len(stances[k])}
        eased = iter([b for per_leg in self.blends for b in per_leg])
        for c in report.contacts:  # in leg and stance order, as the holds were made
            c.blend_in, c.blend_out = next(eased)
        forced = np.zeros(len(times), dtype=bool)
        if opt.adjust_hips:
            hips_track, drop = self._lower_hips(times, pose, world, holds)
            if hips_track is not None:
                tracks.append(hips_track)
                report.changed.append(sk.names[self._hips()])
                report.hips_lowered = float(drop.max())
                pose = replace_tracks(clip, [hips_track]).sample(sk, times)
                world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
                forced = drop > 0
        for k, (weight, target, turn) in holds.items():
            leg = self.legs[k]
            if forced.any():  # the hips moved: every leg is solved where they did
                target = feet[:, k] + weight[:, None] * (target - feet[:, k])
                turn = turn * weight[:, None]
                weight = np.where(forced, 1.0, weight)
            new_tracks, res, names, resampled = self._solve_leg(leg, times, pose, world,
                                                                weight, target, turn)
            tracks += new_tracks
            residuals.append(res)
            report.changed += names
            report.resampled += resampled
        new_clip = replace_tracks(clip, tracks)
        after_pose = new_clip.sample(sk, times)
        after_world = sk.world_matrices(after_pose.translation, after_pose.rotation,
                                        after_pose.scale)
        after = np.stack([after_world[:, leg.foot, :3, 3] for leg in self.legs], axis=1)
        before_k = stance_skate(times, feet, stances, toes, core=CORE)
        after_k = stance_skate(times, after, stances, self._toes(after_world), core=CORE)
        report.feet_skate = [{"foot": sk.names[leg.foot], "stances": len(stances[k]),
                              "before": float(before_k[k]), "after": float(after_k[k])}
                             for k, leg in enumerate(self.legs)]
        report.skate_before = float(before_k.sum())
        report.skate_after = float(after_k.sum())
        report.skate_cut = (1.0 - report.skate_after / report.skate_before
                            if report.skate_before > 1e-9 * self.height else 0.0)
        res_all = np.concatenate(residuals) if residuals else np.zeros(1)
        report.residual_max = float(res_all.max(initial=0.0))
        report.residual_mean = float(res_all.mean()) if res_all.size else 0.0
        report.keys_before = sum(t.key_count for t in clip.tracks)
        report.keys_after = sum(t.key_count for t in new_clip.tracks)
        return new_clip, report

    # ------------------------------------------------------------------ detection
    def _mode(self, world: FloatArray) -> str:
        try:
            hips: int | None = find_humanoid(self.sk).hips
        except LookupError:
            hips = None
        if hips is None:  # fall back on the legs' common ancestor
            hips = int(self.sk.parents[self.legs[0].chain.joints[0]])
        p = world[:, hips, :3, 3]
        flat = p - np.outer(p @ UP, UP)
        return "travel" if np.linalg.norm(flat[-1] - flat[0]) > TRAVEL * self.height \
            else "in-place"

    def _hips(self) -> int:
        """The bone the legs hang from: the humanoid's hips, else the legs' deepest common
        ancestor."""
        try:
            hips = find_humanoid(self.sk).hips
        except LookupError:
            hips = None
        if hips is not None and all(hips in self.sk.chain(int(leg.chain.joints[0]))[1:]
                                    for leg in self.legs):
            return int(hips)
        lines = [[int(b) for b in self.sk.chain(int(leg.chain.joints[0]))[1:]]
                 for leg in self.legs]
        common = [b for b in lines[0] if all(b in line for line in lines[1:])]
        return common[0] if common else lines[0][-1]

    def _lower_hips(self, times: FloatArray, pose: Any, world: FloatArray,
                    holds: dict[int, tuple[FloatArray, FloatArray, FloatArray]]
                    ) -> tuple[Track | None, FloatArray]:
        """The hips' translation track lowered where a held foot would be out of its leg's
        reach, and the drop per frame ``(F,)`` (scene units, >= 0).

        Per leg and frame the drop that brings the hold within :data:`HIPS_REACH` of the
        leg's length (or of the animation's own reach, when its leg is straighter), times the
        hold's weight; the largest over the legs, spread over ``blend`` before and after
        (a running maximum) and smoothed by a running mean over the same span, so the hips
        ease down and up again."""
        sk = self.sk
        drop = np.zeros(len(times))
        for k, (weight, target, _) in holds.items():
            leg = self.legs[k]
            top, mid = (int(j) for j in leg.chain.joints)
            p = world[:, top, :3, 3]
            knee = world[:, mid, :3, 3]
            if leg.tip is not None:
                end = np.einsum("fij,j->fi", world[:, mid], np.append(leg.tip, 1.0))[:, :3]
                goal = target + (end - world[:, leg.foot, :3, 3])
            else:
                end = world[:, leg.foot, :3, 3]
                goal = target
            length = np.linalg.norm(knee - p, axis=-1) + np.linalg.norm(end - knee, axis=-1)
            own = np.linalg.norm(end - p, axis=-1)
            reach = np.maximum(HIPS_REACH * length, np.minimum(own, length))
            v = goal - p
            vy = v @ UP
            flat2 = np.sum(v * v, axis=-1) - vy * vy
            need = np.where(np.linalg.norm(v, axis=-1) > reach,
                            -vy - np.sqrt(np.maximum(reach * reach - flat2, 0.0)), 0.0)
            drop = np.maximum(drop, np.maximum(need, 0.0) * weight)
        if not drop.max(initial=0.0) > 1e-9 * self.height:
            return None, np.zeros(len(times))
        span = max(round(self.options.blend * self.options.rate), 1)
        drop = running(drop, span, np.max)
        drop = running(drop, span, np.mean)
        drop = np.where(drop > 1e-9 * self.height, drop, 0.0)
        hips = self._hips()
        par = int(sk.parents[hips])
        pw = world[:, par] if par >= 0 else np.broadcast_to(np.eye(4), (len(times), 4, 4))
        move = np.linalg.solve(pw[:, :3, :3], (-drop[:, None] * UP)[..., None])[..., 0]
        values = pose.translation[:, hips] + move
        track, _ = _bake(self.clip, sk, hips, "translation", times, values, drop > 0,
                         self.options.rate)
        return track, drop

    def _toe_bone(self, leg: Leg) -> int | None:
        """The toe of a leg that is not a controller (the foot's lowest child over the clip)."""
        return None if leg.controller else self.toe_bones.get(leg.foot)

    def _toes(self, world: FloatArray) -> FloatArray:
        """``(F, K, 3)`` each foot's end joint (NaN for feet without one, and controllers)."""
        low = lowest_heights(world)
        out = np.full((len(world), len(self.legs), 3), np.nan)
        for k, leg in enumerate(self.legs):
            toe = self.toe_bones.get(leg.foot) if leg.foot in self.toe_bones else (
                None if leg.controller else toe_of(self.sk, leg.foot, low))
            if toe is not None:
                self.toe_bones[leg.foot] = toe
                out[:, k] = world[:, toe, :3, 3]
        return out

    def _stances(self, times: FloatArray, feet: FloatArray, toes: FloatArray,
                 mode: str) -> list[list[Stance]]:
        opt, h = self.options, self.height
        common: dict[str, Any] = {"toes": toes, "travel": mode == "travel",
                                  "enter": self.low / h, "leave": LEAVE_RATIO * self.low / h,
                                  "slow": self.slow / h}
        if self.given is not None:
            stances = stances_from_intervals(times, feet, h, self.given, **common)
        else:
            stances = detect_stances(times, feet, h, resume=RESUME_RATIO * self.slow / h,
                                     min_duration=opt.min_contact, **common)
        if opt.speed is not None and mode != "travel":  # the ground speed given
            speed = opt.speed.resolve(h)
            for foot in stances:
                for i, st in enumerate(foot):
                    n = float(np.linalg.norm(st.velocity))
                    d = st.velocity / n if n > 0 else np.array([0.0, 0.0, -1.0])
                    foot[i] = replace(st, velocity=d * speed)
        return stances

    def _reach(self, leg: Leg, world: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The leg's top ``(F, 3)``, the offset from the foot to the chain's effector (zero,
        or to the shin's tip on controller rigs) ``(F, 3)`` and the furthest the effector may
        be from the top ``(F,)`` (:data:`REACH` of the leg's length, or the clip's own reach
        where its leg is straighter), world units."""
        top, mid = (int(j) for j in leg.chain.joints)
        p, knee = world[:, top, :3, 3], world[:, mid, :3, 3]
        foot = world[:, leg.foot, :3, 3]
        if leg.tip is not None:
            end = np.einsum("fij,j->fi", world[:, mid], np.append(leg.tip, 1.0))[:, :3]
        else:
            end = foot
        return p, end - foot, reach_limit(p, knee, end)

    def _holds(self, times: FloatArray, foot: FloatArray, toe: FloatArray,
               stances: list[Stance], reach: tuple[FloatArray, FloatArray, FloatArray]
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per frame the weight ``(F,)``, the foot's goal ``(F, 3)`` and the correction of
        its world rotation ``(F, 3)`` (a rotation vector, radians, world axes).

        The foot is a rigid body from its joint (the heel) to its toe. Through each stance
        it is held on the ground, moving at the stance's ground velocity (still when the
        clip travels): while only the heel is down the heel is held and the foot turns as
        animated (heel-strike); while heel and toe are down both are held (the foot stays as
        it came down, flat when the clip's foot is flat); while only the toe is down the toe
        is held and the foot turns about it as animated (toe-off). Each phase starts where
        the last left the foot, so the corrections are continuous; they keep their end values
        outside the stance while the weight eases in and out over ``blend``. The heel keeps
        its animated height: only horizontal corrections are applied."""
        n = len(times)
        toe = np.where(np.isfinite(toe), toe, foot)
        blends: list[tuple[float, float]] = []
        total = np.zeros(n)
        acc = np.zeros((n, 3))
        acc_rot = np.zeros((n, 3))
        blend = self.options.blend
        for st in stances:
            corr, rot = stance_hold(times, foot, toe, st)
            corr = corr + reachable_shift(foot[st.start:st.end + 1] + corr,
                                           *(r[st.start:st.end + 1] for r in reach))
            full = np.zeros((n, 3))
            full[:st.start] = corr[0]
            full[st.start:st.end + 1] = corr
            full[st.end + 1:] = corr[-1]
            full_rot = np.zeros((n, 3))
            full_rot[:st.start] = rot[0]
            full_rot[st.start:st.end + 1] = rot
            full_rot[st.end + 1:] = rot[-1]
            # a large correction eases in and out over longer: at most RELEASE x height/s
            b_in = max(blend, float(np.linalg.norm(corr[0])) / (RELEASE * self.height))
            b_out = max(blend, float(np.linalg.norm(corr[-1])) / (RELEASE * self.height))
            blends.append((b_in, b_out))
            before, after = st.t0 - times, times - st.t1
            if blend > 0:
                x = np.clip(np.minimum(1.0 - before / b_in, 1.0 - after / b_out), 0.0, 1.0)
                w = x * x * (3.0 - 2.0 * x)
            else:
                w = ((before <= 0) & (after <= 0)).astype(np.float64)
            total += w
            acc += w[:, None] * full
            acc_rot += w[:, None] * full_rot
        weight = np.minimum(total, 1.0)
        div = np.maximum(total, 1e-300)[:, None]
        self.blends.append(blends)
        return weight, foot + acc / div, acc_rot / div

    # ------------------------------------------------------------------ solving
    def _solve_leg(self, leg: Leg, times: FloatArray, pose: Any, world: FloatArray,
                   weight: FloatArray, target: FloatArray, turn: FloatArray
                   ) -> tuple[list[Track], FloatArray, list[str], list[str]]:
        sk = self.sk
        on = weight > 0
        idx = np.flatnonzero(on)
        sub_pose = _take(pose, idx)
        frames = chain_frames(leg.chain, sub_pose, world[idx])
        hold = target[idx]
        if leg.tip is not None:
            scale = np.prod(sub_pose.scale[:, leg.chain.joints].mean(axis=-1), axis=1)
            frames = controller_frames(leg.tip, frames, scale)
            tip = frames.effector_world(frames.rotations)
            # the shin's tip keeps its offset from the controller: it goes where the foot goes
            goal = hold + (tip - world[idx, leg.foot, :3, 3])
        else:
            goal = hold
        goal = within_reach(frames, goal)
        scale = np.cbrt(np.abs(np.linalg.det(frames.parent_inverse[:, :3, :3])))
        axes = frames.bend_axes()
        aim = goal
        exact = scale_problem(leg.chain, sub_pose) is not None  # stretchy bones (mannequiny)
        for _ in range(CORRECTIONS if exact else 1):
            result = ik.two_bone(frames.rotations, frames.offsets, frames.root,
                                 frames.to_local(aim), mid_axis=axes,
                                 soften=float(self.options.soften),
                                 tolerance=1e-5 * self.height * scale)
            if not exact:
                reached = frames.effector_world(result.rotations)
                break
            # a non-uniform scale on the chain: the solve treats it as uniform; aim again by
            # the error of the exact forward kinematics
            reached = _effector_fk(leg, sub_pose, world[idx], result.rotations)
            aim = aim + (goal - reached)
        w = weight[idx]
        rotations = ik.blend(frames.rotations, result.rotations, w)
        full = w >= 1.0
        residual = np.linalg.norm(reached - goal, axis=-1)[full]
        tracks: list[Track] = []
        names: list[str] = []
        resampled: list[str] = []
        for j, bone in enumerate(leg.chain.joints):
            values = pose.rotation[:, bone].copy()
            values[idx] = rotations[:, j]
            tr, res = _bake(self.clip, sk, int(bone), "rotation", times, values, on,
                            self.options.rate)
            tracks.append(tr)
            names.append(sk.names[bone])
            if res:
                resampled.append(sk.names[bone])
        if leg.controller:  # the controller's translation: blend toward the hold point
            par = int(sk.parents[leg.foot])
            pw = world[idx, par] if par >= 0 else np.broadcast_to(np.eye(4), (len(idx), 4, 4))
            cur = world[idx, leg.foot, :3, 3]
            moved = cur + w[:, None] * (hold - cur)
            inv = np.linalg.inv(pw)
            local_t = np.einsum("fij,fj->fi", inv[:, :3, :3], moved) + inv[:, :3, 3]
            values = pose.translation[:, leg.foot].copy()
            values[idx] = local_t
            tr, res = _bake(self.clip, sk, leg.foot, "translation", times, values, on,
                            self.options.rate)
        else:  # the foot keeps its animated world rotation, turned by the hold's correction
            kept = keep_world_rotation(frames, rotations)
            c = quat.rotation_exp(turn[idx] * w[:, None])  # world axes
            toe = self._toe_bone(leg)
            if toe is not None:  # never turn the toe lower under the heel than the clip does
                d = world[idx, toe, :3, 3] - world[idx, leg.foot, :3, 3]
                c = quat.mul(keep_heading(quat.rotate(c, d), None, floor=d @ UP), c)
            p = rotation_of(frames.parent_world)
            before = ik.forward(rotations, frames.offsets, frames.root)[1][:, -1]
            # chain-space correction P^-1 C P applied to the foot's chain-space rotation
            c_chain = quat.mul(quat.conj(p), quat.mul(c, p))
            kept = quat.normalize(quat.mul(quat.conj(before), quat.mul(
                c_chain, quat.mul(before, kept))))
            values = pose.rotation[:, leg.foot].copy()
            values[idx] = kept
            tr, res = _bake(self.clip, sk, leg.foot, "rotation", times, values, on,
                            self.options.rate)
        tracks.append(tr)
        names.append(sk.names[leg.foot])
        if res:
            resampled.append(sk.names[leg.foot])
        return tracks, residual, names, resampled


def _effector_fk(leg: Leg, pose: Any, world: FloatArray, rotations: FloatArray) -> FloatArray:
    """``(F, 3)`` world position of the leg's effector (the foot, or the shin's tip on
    controller rigs) with the chain's local rotations ``(F, 2, 4)``, scales as they are."""
    joints = leg.chain.joints
    par = int(leg.chain.parent)
    m = world[:, par] if par >= 0 else np.broadcast_to(np.eye(4), (len(rotations), 4, 4))
    for j, bone in enumerate(joints):
        m = m @ trs_to_matrix(pose.translation[:, bone], rotations[:, j], pose.scale[:, bone])
    point = np.append(leg.tip, 1.0) if leg.tip is not None else \
        np.concatenate([pose.translation[:, leg.foot], np.ones((len(m), 1))], axis=1)
    return np.einsum("fij,fj->fi", m, np.broadcast_to(point, (len(m), 4)))[:, :3]


def _take(pose: Any, idx: IntArray) -> Any:
    return Pose(pose.translation[idx], pose.rotation[idx], pose.scale[idx])


def _bake(clip: Clip, sk: Skeleton, bone: int, path: str, times: FloatArray,
          values: FloatArray, changed: NDArray[np.bool_], rate: float) -> tuple[Track, bool]:
    """A track of ``path`` on ``bone`` with ``values`` at ``times`` where ``changed`` (and its
    neighbours), the input's own keys elsewhere. Returns ``(track, resampled)``."""
    node = int(sk.nodes[bone])
    old = clip.track(node, path)
    near = changed | np.roll(changed, 1) | np.roll(changed, -1)
    near[0] |= changed[0]
    near[-1] |= changed[-1]
    if old is not None and old.interpolation == "CUBICSPLINE":
        keep = np.ones(len(times), dtype=bool)  # resampled on the whole grid
        resampled = True
    else:
        keys = old.times if old is not None else np.array([clip.start, clip.end])
        keep = near | np.isin(times, keys)
        resampled = False
    if old is not None and not resampled:
        # keys of the track that the sample grid lacks (a track keyed off the clip's keys)
        extra = ~np.isin(old.times, times)
        t = np.concatenate([times[keep], old.times[extra]])
        v = np.concatenate([values[keep], old.key_values[extra]])
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        keep_t = distinct_mask(t)  # float32 storage must stay strictly increasing
        t, v = t[keep_t], v[keep_t]
    else:
        t, v = times[keep], values[keep]
    if path == "rotation":
        v = quat.make_continuous(quat.normalize(v))
    interp = old.interpolation if old is not None and not resampled else "LINEAR"
    if old is not None:
        return Track(node, path, t, v, interp, old.output_format), resampled
    return Track(node, path, t, v, interp), resampled
