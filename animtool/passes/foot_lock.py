"""foot_lock: find foot contacts and hold each planted foot with two-bone IK on its leg.

Result: ``animtool foot-lock walk.glb -o out.glb`` -> while a foot is planted it stays put
(travelling clips: still in world space; in-place clips: gliding back at the clip's ground
speed, so it matches an engine that moves the character at that speed); the legs bend to keep
it there, blending in and out around each contact; nothing above the hips moves.

**Lossy by design** around contacts (the legs' rotations change: that is the point);
**lossless** elsewhere: outside the blend windows the changed tracks play exactly as the input
(the input's keys are kept; a LINEAR or STEP track is only given extra keys inside windows;
CUBICSPLINE leg tracks are resampled to LINEAR and reported).

How, per clip (vectorised over frames; Python loops over feet and contacts):

1. **Feet and legs**: the legs named (``legs``: thigh, shin, foot each), else the humanoid's
   feet (:func:`animtool.core.humanoid.find_humanoid`) or the feet named. A foot that ends its
   leg (``Hips > UpLeg > Leg > Foot``) is the effector of a two-bone chain of its grandparent
   and parent. A foot controller beside the leg (Blender IK rigs such as Wizard.glb export
   ``Foot.L`` as a child of the root) is paired with the leg on its side (a leg-named child of
   the bone the legs hang from, down to its deepest bone); the chain's effector is then the
   point of the shin that sits on the controller at rest, and the controller itself is held by
   its translation. A named leg must be a parent line thigh -> shin -> foot, or thigh -> shin
   with the foot a controller outside the shin's subtree (held as above); a bone that is not
   there or breaks the line is a usage error naming it and the bones near it.
2. **Contacts**: the foot's height above its lowest point in the clip is under ``height``
   (default 1.2% of rig height) and its horizontal speed, relative to the ground, under ``slow``
   (default 20% of rig height per second; in place, also anything within half the ground
   speed of it); runs shorter than ``min_contact`` are dropped.
3. **Travel or in place** (``mode``): a clip whose hips move more than a quarter of the rig
   height over the ground travels (root motion on a root node or hips travel as in mocap): a
   planted foot is held still in world space at its mean position over the contact. An in-place
   clip's planted feet glide backward at the ground velocity (``speed`` if given, along the
   feet's mean direction, else the mean velocity of the feet while low), so held points move
   at exactly that velocity.
4. **Solve** :func:`animtool.core.ik.two_bone` on every frame with weight: the knee stays in its
   animated bend plane (pole from the animation, hinge about its animated bend axis), softened
   near full extension (``soften``, default 0.995) so it never snaps straight. The foot keeps
   its animated world rotation.
5. **Blend**: weight 1 during a contact and smoothstep over ``blend`` seconds (default 0.1)
   before and after; rotations are slerped from the input (the knee moves continuously).

The report gives per clip the contacts (per foot: start/end frames and times), the foot-skate
distance during contacts (horizontal travel of the planted foot, world space or in the frame
moving at the ground speed; :func:`animtool.metrics.foot_skate`) before and after, and the
IK residuals.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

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
from animtool.core.humanoid import find_humanoid
from animtool.core.legs import Leg, controller_frames, find_legs
from animtool.core.rig import skeleton_height
from animtool.core.skeleton import Skeleton
from animtool.errors import PassError, UsageError
from animtool.metrics import foot_skate
from animtool.options import auto_to_empty, names_or_auto, option, show, speed
from animtool.units import Length

NAME = "foot_lock"

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

MODES = ("auto", "travel", "in-place")
DEFAULT_HEIGHT = Length(0.012, relative=True)  # 1.2% of rig height: 2.1 cm on a 1.75 m rig
DEFAULT_SLOW = Length(0.2, relative=True)  # per second: 0.35 m/s on a 1.75 m rig
DEFAULT_BLEND = 0.1  # s, easing in before and out after each contact
DEFAULT_MIN_CONTACT = 0.05  # s, shorter low-and-slow runs are not contacts
DEFAULT_SOFTEN = 0.995  # fraction of the leg's reach where the knee starts easing straight
DEFAULT_RATE = 60.0  # Hz, the grid solved besides the clip's keys
SLOW_GROUND = 0.5  # in place: slow is also anything within half the ground speed of it
TRAVEL = 0.25  # of rig height: hips moving further than this over the ground travel
UP = np.array([0.0, 1.0, 0.0])  # glTF +Y up
UP.flags.writeable = False


@dataclass(frozen=True)
class FootLockOptions:
    """Settings of the foot_lock pass (lengths resolve against the rig height).

    Attributes:
        clips: names of the clips to process; empty: every clip.
        feet: foot bones; empty: the humanoid's left and right feet, found by name and shape.
        legs: legs named by hand, each ``(thigh, shin, foot)``: the shin a child of the thigh,
            the foot a child of the shin, or a foot controller outside the shin's subtree
            (Blender IK rigs, held by its translation); empty: found from ``feet``. Not with
            ``feet``.
        height: a foot is low when its height above its lowest point in the clip is under
            this (default 1.2% of rig height; scene units when absolute).
        slow: a foot is slow when its horizontal speed relative to the ground is under this
            many scene units per second (default 20% of rig height per second; in place, also
            within half the ground speed of it).
        speed: the ground speed of in-place clips, a length per second (scene units, or a
            fraction of rig height; default: estimated from the planted feet).
        mode: ``travel`` (planted feet still in world space), ``in-place`` (planted feet glide
            at the ground speed) or ``auto`` (default: by how far the hips move).
        blend: seconds of easing in before and out after each contact (default 0.1).
        min_contact: seconds a foot must stay low and slow to count as planted (default 0.05).
        soften: fraction of the leg's reach where the knee starts easing straight, (0, 1]
            (default 0.995; 1: exact, the knee may pop straight).
        rate: Hz of the grid solved besides the clip's keys (default 60).
    """

    clips: tuple[str, ...] = option(
        (), key="clip", metavar="NAME", example=["Walk"],
        help="Clips to process, by name [default: every clip].")
    feet: tuple[str, ...] = option(
        (), kind="value", parse=names_or_auto, to_field=auto_to_empty, toml_default="auto",
        metavar="auto|BONE,BONE", exclusive="legs", type_note="'auto' or an array of bone names",
        help="The foot bones, or auto: the humanoid's feet by name and shape (Mixamo LeftFoot, "
        "Blender Foot.L controllers, Fox b_LeftFoot01_017 ...).")
    legs: tuple[tuple[str, str, str], ...] = option(
        (), key="leg", kind="value", parse=lambda v: parse_legs(v), multiple=True,
        metavar="THIGH,SHIN,FOOT", exclusive="legs",
        type_note="array of [thigh, shin, foot] bone names",
        help="Legs named by hand, each [thigh, shin, foot] (or \"THIGH,SHIN,FOOT\"): the thigh "
        "the shin's parent, the foot the shin's child or a foot controller beside the leg "
        "(Blender IK rigs) [default: found from feet].")
    height: Length = option(
        DEFAULT_HEIGHT,
        help="A foot is low when it is within this of its lowest point in the clip.")
    slow: Length = option(  # per second
        DEFAULT_SLOW, kind="value", parse=speed, toml_default="20%/s", metavar="LEN/s",
        type_note="speed like '20%/s' (of rig height), '1.4m/s' or 1.4 (scene units/s)",
        range_note="> 0", help="A foot is slow when its speed over the ground (in place: "
        "relative to the ground, or within half the ground speed) is under this.")
    speed: Length | None = option(  # per second
        None, kind="value", parse=speed, metavar="LEN/s",
        type_note="speed like '1.4m/s', '80%/s' or 1.4 (scene units/s)", range_note="> 0",
        default_text="estimated from the planted feet", example="1.4m/s",
        help="Ground speed of in-place clips.")
    mode: str = option(
        "auto", choices=MODES, help="travel: planted feet still in world space; in-place: they "
        "glide at the ground speed; auto: travel when the hips move a quarter of the rig "
        "height.")
    blend: float = option(DEFAULT_BLEND, unit="s", minimum=0.0,  # s
                          help="Seconds of easing in before and out after each contact.")
    min_contact: float = option(DEFAULT_MIN_CONTACT, unit="s", minimum=0.0,  # s
                                help="Seconds a foot must stay low and slow to count as "
                                "planted.")
    soften: float = option(
        DEFAULT_SOFTEN, minimum=0.0, min_open=True, maximum=1.0, metavar="R",
        help="Fraction of the leg's reach where the knee starts easing straight (1: exact, the "
        "knee may pop).")
    rate: float = option(DEFAULT_RATE, unit="Hz", minimum=0.0, min_open=True,  # Hz
                         help="Grid solved besides the clip's keys.")

    def __post_init__(self) -> None:
        for name in ("clips", "feet"):
            if isinstance(getattr(self, name), list):
                object.__setattr__(self, name, tuple(getattr(self, name)))
        if isinstance(self.legs, list | tuple):
            object.__setattr__(self, "legs", tuple(
                tuple(leg) if isinstance(leg, list) else leg for leg in self.legs))

    def problems(self) -> list[str]:
        out = []
        for name in ("clips", "feet"):
            v = getattr(self, name)
            if not isinstance(v, tuple) or not all(isinstance(c, str) and c for c in v):
                out.append(f"{name}: expected a tuple of names, got {v!r}")
        legs = self.legs
        if not isinstance(legs, tuple) or not all(
                isinstance(leg, tuple) and len(leg) == 3 and
                all(isinstance(n, str) and n for n in leg) for leg in legs):
            out.append(f"legs: expected (thigh, shin, foot) bone names per leg, got {legs!r}")
        else:
            bones = [n for leg in legs for n in leg]
            twice = sorted({n for n in bones if bones.count(n) > 1})
            if twice:
                out.append(f"legs: expected each bone in one leg once, got "
                           f"{', '.join(map(repr, twice))} more than once")
            if legs and self.feet:
                out.append("legs: the legs name their feet; give legs or feet, not both")
        for name in ("height", "slow"):
            v = getattr(self, name)
            if not isinstance(v, Length) or not (v.value > 0 and math.isfinite(v.value)):
                out.append(f"{name}: expected a positive length, got {v}")
        if self.speed is not None and not (isinstance(self.speed, Length) and
                                           self.speed.value >= 0 and
                                           math.isfinite(self.speed.value)):
            out.append(f"speed: expected a length per second >= 0, got {self.speed!r}")
        if self.mode not in MODES:
            out.append(f"mode: expected one of {', '.join(MODES)}, got {self.mode!r}")
        if self.speed is not None and self.mode == "travel":
            out.append("speed: a ground speed applies to in-place clips, got mode travel")
        for name in ("blend", "min_contact"):
            v = getattr(self, name)
            if not (_number(v) and v >= 0):
                out.append(f"{name}: expected seconds >= 0, got {v!r}")
        if not (_number(self.soften) and 0.0 < self.soften <= 1.0):
            out.append(f"soften: expected a fraction in (0, 1], got {self.soften!r}")
        if not (_number(self.rate) and self.rate > 0):
            out.append(f"rate: expected a positive number of Hz, got {self.rate!r}")
        return out


def _number(v: Any) -> bool:
    return isinstance(v, int | float | np.floating | np.integer) and not isinstance(v, bool) \
        and math.isfinite(float(v))


# ---------------------------------------------------------------------------- report
@dataclass
class Contact:
    foot: str
    start_frame: int
    end_frame: int
    start: float  # s
    end: float  # s

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class ClipReport:
    """What foot_lock did to one clip (scene units, seconds).

    ``skate_before`` / ``skate_after``: horizontal travel of planted feet summed over every
    contact (world space for travelling clips; in the frame moving at ``ground_speed`` along
    ``ground_direction`` for in-place ones). ``residual_max``: largest distance of a held foot
    from its hold point at full weight. ``frames``: frames sampled (keys and the grid).
    """

    name: str
    status: str  # "locked" or "skipped"
    reason: str = ""
    mode: str = ""
    ground_speed: float = 0.0
    ground_direction: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    frames: int = 0
    contacts: list[Contact] = field(default_factory=list)
    skate_before: float = 0.0
    skate_after: float = 0.0
    skate_cut: float = 0.0  # fraction of the skate removed
    residual_max: float = 0.0
    residual_mean: float = 0.0
    changed: list[str] = field(default_factory=list)
    resampled: list[str] = field(default_factory=list)
    keys_before: int = 0
    keys_after: int = 0
    seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["contacts"] = [c.as_dict() for c in self.contacts]
        return out


@dataclass
class FootLockReport:
    rig_height: float
    height: float
    slow: float
    feet: list[dict[str, Any]]
    clips: list[ClipReport]

    def as_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k != "clips"}
        out["clips"] = [c.as_dict() for c in self.clips]
        return out


def foot_lock(asset: Asset, options: FootLockOptions | None = None) -> Asset:
    """The asset with planted feet held (see :func:`run` for the report)."""
    return run(asset, options)[0]


# ---------------------------------------------------------------------------- the pass
def run(asset: Asset, options: FootLockOptions | None = None
        ) -> tuple[Asset, FootLockReport]:
    """Hold the planted feet of the selected clips; returns the new asset and the report.

    Raises UsageError for bad options and unknown clips or bones, PassError when no feet or
    legs are found or a leg cannot be turned.
    """
    options = options or FootLockOptions()
    usage = options.problems()
    names = [c.name for c in asset.clips]
    missing = [n for n in options.clips if isinstance(n, str) and n not in names]
    if missing:
        have = ", ".join(repr(n) for n in names) or "none"
        usage.append(f"no clip named {', '.join(repr(n) for n in missing)}; the asset has {have}")
    sk = asset.scene
    legs: list[Leg] = []
    if not usage:
        legs, why = find_legs(sk, options.feet, options.legs)
        if why and options.legs:
            usage += why  # legs named by hand: a usage error, each naming its bone
        elif why and options.feet and any(w.startswith("no bone named") for w in why):
            usage += why
        elif why:
            raise PassError(f"{NAME}: " + "; ".join(why))
    if usage:
        raise UsageError(f"{NAME}: " + "; ".join(usage))
    height = skeleton_height(asset, int(sk.nodes[legs[0].foot]))
    low = options.height.resolve(height)
    slow = options.slow.resolve(height)
    reports = []
    new_clips: dict[str, Clip] = {}
    for clip in asset.clips:
        if options.clips and clip.name not in options.clips:
            continue
        began = time.perf_counter()
        new, rep = _Lock(asset, clip, legs, options, height, low, slow).run()
        rep.seconds = time.perf_counter() - began
        reports.append(rep)
        if new is not None:
            new_clips[clip.name] = new
    out = asset.with_clips([new_clips.get(c.name, c) for c in asset.clips])
    return out, FootLockReport(height, low, slow, [leg.describe(sk) for leg in legs], reports)


class _Lock:
    def __init__(self, asset: Asset, clip: Clip, legs: list[Leg], options: FootLockOptions,
                 height: float, low: float, slow: float) -> None:
        self.asset, self.clip, self.legs, self.options = asset, clip, legs, options
        self.height, self.low, self.slow = height, low, slow
        self.sk = asset.scene

    def run(self) -> tuple[Clip | None, ClipReport]:
        clip, sk, opt = self.clip, self.sk, self.options
        if clip.duration <= 0:
            return None, ClipReport(clip.name, "skipped", "the clip has a single pose")
        times = distinct_times(np.concatenate([clip.key_times(),
                                               uniform_times(clip.start, clip.end, opt.rate)]))
        pose = clip.sample(sk, times)
        for leg in self.legs:
            problem = scale_problem(leg.chain, pose)
            if problem is not None:
                raise PassError(f"{NAME}: clip {clip.name!r}: {problem}")
        world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
        feet = np.stack([world[:, leg.foot, :3, 3] for leg in self.legs], axis=1)  # (F, K, 3)
        mode = opt.mode if opt.mode != "auto" else self._mode(world)
        ground = self._ground_velocity(times, feet, mode)
        contacts = self._contacts(times, feet, ground)
        report = ClipReport(clip.name, "locked", mode=mode, frames=len(times),
                            ground_speed=float(np.linalg.norm(ground)),
                            ground_direction=(ground / max(np.linalg.norm(ground), 1e-300)
                                              ).tolist() if np.linalg.norm(ground) > 0
                            else [0.0, 0.0, 0.0])
        if not any(len(c) for c in contacts):
            report.status, report.reason = "skipped", "no foot contact found"
            return None, report
        tracks: list[Track] = []
        residuals: list[FloatArray] = []
        for k, leg in enumerate(self.legs):
            if not len(contacts[k]):
                continue
            weight, target = self._holds(times, feet[:, k], contacts[k], ground)
            new_tracks, res, names, resampled = self._solve_leg(leg, times, pose, world,
                                                                weight, target)
            tracks += new_tracks
            residuals.append(res)
            report.changed += names
            report.resampled += resampled
            for a, b in contacts[k]:
                report.contacts.append(Contact(sk.names[leg.foot], int(a), int(b),
                                               float(times[a]), float(times[b])))
        new_clip = replace_tracks(clip, tracks)
        after_pose = new_clip.sample(sk, times)
        after_world = sk.world_matrices(after_pose.translation, after_pose.rotation,
                                        after_pose.scale)
        after = np.stack([after_world[:, leg.foot, :3, 3] for leg in self.legs], axis=1)
        report.skate_before = self._skate(times, feet, contacts, ground)
        report.skate_after = self._skate(times, after, contacts, ground)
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

    def _ground_velocity(self, times: FloatArray, feet: FloatArray, mode: str) -> FloatArray:
        if mode == "travel":
            return np.zeros(3)
        v = _velocity(times, feet)
        flat_v = v - (v @ UP)[..., None] * UP
        h = feet @ UP
        planted = (h - h.min(axis=0)) < self.low  # first guess: low feet
        mean = np.zeros(3)
        for _ in range(3):  # then: feet low and slow relative to the last estimate
            if not planted.any():
                break
            mean = flat_v[planted].mean(axis=0)
            planted = self._planted(times, feet, mean)
        if self.options.speed is None:
            return mean
        n = np.linalg.norm(mean)
        direction = mean / n if n > 0 else np.array([0.0, 0.0, -1.0])  # feet glide back (-Z)
        return direction * self.options.speed.resolve(self.height)

    def _planted(self, times: FloatArray, feet: FloatArray,
                 ground: FloatArray) -> NDArray[np.bool_]:
        """``(F, K)``: each foot near its lowest height and slow relative to the ground."""
        v = _velocity(times, feet) - ground
        speed = np.linalg.norm(v - (v @ UP)[..., None] * UP, axis=-1)
        h = feet @ UP
        # in place, a planted foot may wander about the ground speed by half of it
        slow = max(self.slow, SLOW_GROUND * float(np.linalg.norm(ground)))
        return ((h - h.min(axis=0)) < self.low) & (speed < slow)

    def _contacts(self, times: FloatArray, feet: FloatArray,
                  ground: FloatArray) -> list[list[tuple[int, int]]]:
        planted = self._planted(times, feet, ground)
        out = []
        for k in range(feet.shape[1]):
            runs = _runs(planted[:, k])
            out.append([(a, b) for a, b in runs
                        if times[b] - times[a] >= self.options.min_contact - 1e-9])
        return out

    def _holds(self, times: FloatArray, foot: FloatArray, contacts: list[tuple[int, int]],
               ground: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Per frame the weight ``(F,)`` and the hold point ``(F, 3)`` of the nearest contact."""
        starts = np.array([times[a] for a, _ in contacts])
        ends = np.array([times[b] for _, b in contacts])
        mids = 0.5 * (starts + ends)
        anchors = np.zeros((len(contacts), 3))
        for c, (a, b) in enumerate(contacts):  # a loop over contacts, not frames
            seg = slice(a, b + 1)
            anchors[c] = (foot[seg] - np.outer(times[seg] - mids[c], ground)).mean(axis=0)
        gap = np.maximum(starts[None] - times[:, None], times[:, None] - ends[None])  # (F, C)
        gap = np.maximum(gap, 0.0)
        nearest = np.argmin(gap, axis=1)
        d = gap[np.arange(len(times)), nearest]
        blend = self.options.blend
        if blend > 0:
            x = np.clip(1.0 - d / blend, 0.0, 1.0)
            weight = x * x * (3.0 - 2.0 * x)
        else:
            weight = (d <= 0).astype(np.float64)
        target = anchors[nearest] + np.outer(times - mids[nearest], ground)
        # held over the ground only: the foot keeps its animated height (heel strike, roll)
        target += np.outer((foot - target) @ UP, UP)
        return weight, target

    def _skate(self, times: FloatArray, feet: FloatArray, contacts: list[list[tuple[int, int]]],
               ground: FloatArray) -> float:
        moving = feet - times[:, None, None] * ground  # the frame moving with the ground
        flat = moving - (moving @ UP)[..., None] * UP
        xz = flat[..., [0, 2]]
        inside = np.ones(feet.shape[:2])
        for k, runs in enumerate(contacts):
            for a, b in runs:
                inside[a:b + 1, k] = 0.0
        return foot_skate(inside, xz, np.full(feet.shape[1], 0.5))

    # ------------------------------------------------------------------ solving
    def _solve_leg(self, leg: Leg, times: FloatArray, pose: Any, world: FloatArray,
                   weight: FloatArray, target: FloatArray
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
        local = frames.to_local(goal)
        scale = np.cbrt(np.abs(np.linalg.det(frames.parent_inverse[:, :3, :3])))
        result = ik.two_bone(frames.rotations, frames.offsets, frames.root, local,
                             mid_axis=frames.bend_axes(), soften=float(self.options.soften),
                             tolerance=1e-5 * self.height * scale)
        w = weight[idx]
        rotations = ik.blend(frames.rotations, result.rotations, w)
        full = w >= 1.0
        reached = np.linalg.norm(frames.effector_world(result.rotations) - goal, axis=-1)
        residual = reached[full]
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
        else:  # the foot keeps its animated world rotation
            kept = keep_world_rotation(frames, rotations)
            values = pose.rotation[:, leg.foot].copy()
            values[idx] = kept
            tr, res = _bake(self.clip, sk, leg.foot, "rotation", times, values, on,
                            self.options.rate)
        tracks.append(tr)
        names.append(sk.names[leg.foot])
        if res:
            resampled.append(sk.names[leg.foot])
        return tracks, residual, names, resampled


def _take(pose: Any, idx: IntArray) -> Any:
    return Pose(pose.translation[idx], pose.rotation[idx], pose.scale[idx])


def _velocity(times: FloatArray, p: FloatArray) -> FloatArray:
    if len(times) < 2:
        return np.zeros_like(p)
    return np.gradient(p, times, axis=0)


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """``(first, last)`` frame of every run of True in ``mask`` (inclusive)."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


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


__all__ = [
    "DEFAULT_BLEND",
    "DEFAULT_HEIGHT",
    "DEFAULT_SLOW",
    "DEFAULT_SOFTEN",
    "MODES",
    "NAME",
    "ClipReport",
    "Contact",
    "FootLockOptions",
    "FootLockReport",
    "foot_lock",
    "run",
]


# ---------------------------------------------------------------------------- option forms
def parse_legs(value: Any) -> tuple[tuple[str, str, str], ...]:
    """Legs, each ``[thigh, shin, foot]`` or ``"THIGH,SHIN,FOOT"`` (the command's --leg)."""
    if not isinstance(value, list | tuple):
        raise ValueError(f"expected an array of legs like [[\"LeftUpLeg\", \"LeftLeg\", "
                         f"\"LeftFoot\"]], got {show(value)}")
    out = []
    for leg in value:
        names = leg.split(",") if isinstance(leg, str) else leg
        if not (isinstance(names, list | tuple) and len(names) == 3 and
                all(isinstance(n, str) and n.strip() for n in names)):
            raise ValueError(f"expected three bone names THIGH,SHIN,FOOT, got {show(leg)} (a "
                             "pipeline also takes [thigh, shin, foot])")
        out.append(tuple(n.strip() for n in names))
    return tuple(out)  # type: ignore[return-value]


# ---------------------------------------------------------------------------- command hooks
COMMAND_HELP = """Remove foot sliding: detect foot contacts (a foot near its lowest height and
slow) and hold each planted foot with two-bone IK on its leg, blending in and out.

Travelling clips hold a planted foot still in world space; in-place clips make it glide
at the clip's ground speed, so it matches an engine moving the character. Only the legs
and feet change, and only around contacts. The legs are found from the feet; name them
with --leg THIGH,SHIN,FOOT (once per leg) when the rig's names are not recognised. Exit 2
for bad options, an unknown clip or bone, or a --leg that is not a leg; exit 1 when no
feet or legs are found. Nothing is written on error.
"""
PLOT = "animtool.before_after:foot_lock_png"


def report_lines(d: dict[str, Any]) -> list[str]:
    """The command's text report of :meth:`FootLockReport.as_dict` (plus input/output)."""
    legs = "; ".join(f"{f['foot']} on {' > '.join(f['leg'])}"
                     + (" (controller)" if f["controller"] else "") for f in d["feet"])
    lines = [f"{d['input']} -> {d['output']}",
             f"feet: {legs}; low < {d['height']:.3g}, slow < {d['slow']:.3g}/s (rig height "
             f"{d['rig_height']:.4g})"]
    width = max([4, *(len(c["name"]) for c in d["clips"])])
    lines.append(f"  {'clip':<{width}}  {'mode':>8}  {'contacts':>8}  {'skate before':>12}  "
                 f"{'after':>9}  {'cut':>6}  {'residual':>9}  keys")
    for c in d["clips"]:
        if c["status"] != "locked":
            lines.append(f"  {c['name']:<{width}}  skipped: {c['reason']}")
            continue
        lines.append(f"  {c['name']:<{width}}  {c['mode']:>8}  {len(c['contacts']):>8}  "
                     f"{c['skate_before']:12.4g}  {c['skate_after']:9.3g}  "
                     f"{100 * c['skate_cut']:5.1f}%  {c['residual_max']:9.3g}  "
                     f"{c['keys_before']}->{c['keys_after']}")
    return lines
