"""foot_lock: find foot contacts and hold each planted foot with two-bone IK on its leg.

Result: ``animtool foot-lock walk.glb -o out.glb`` -> while a foot is planted it stays put
(travelling clips: still in world space; in-place clips: gliding back at the clip's ground
speed, so it matches an engine that moves the character at that speed); the legs bend to keep
it there, blending in and out around each contact; nothing above the hips moves.

**Lossy by design** around contacts (the legs' rotations change: that is the point);
**lossless** elsewhere: outside the blend windows the changed tracks play exactly as the input
(the input's keys are kept; a LINEAR or STEP track is only given extra keys inside windows;
CUBICSPLINE leg tracks are resampled to LINEAR and reported).

How, per clip (vectorised over frames; Python loops over feet, stances and their phases):

1. **Feet and legs**: the legs named (``legs``: thigh, shin, foot each), else the feet named,
   else the humanoid's feet (:func:`animtool.core.humanoid.find_humanoid`) together with the
   legs found by structure (:func:`animtool.core.legs.structural_legs`: the branches ending at
   the lowest joints over the clips, so a quadruped's four legs, BVH rigs and rigs whose names
   mean nothing are found; a low joint hanging beside the legs, an IK foot controller under
   the root, is paired with the shin whose tip sits on it at rest). A foot that ends its leg
   (``Hips > UpLeg > Leg > Foot``) is the effector of a two-bone chain of its grandparent and
   parent; a foot controller beside the leg (Blender IK rigs such as Wizard.glb) makes the
   chain's effector the point of the shin that sits on the controller at rest, and the
   controller itself is held by its translation. A named leg must be a parent line thigh ->
   shin -> foot, or thigh -> shin with the foot a controller outside the shin's subtree; a
   bone that is not there or breaks the line is a usage error naming it and the bones near it.
2. **Travel or in place** (``mode``): a clip whose hips move more than a quarter of the rig
   height over the ground travels (root motion on a root node or hips travel as in mocap);
   planted feet are held still in world space. An in-place clip's planted feet glide at the
   ground velocity of their stance.
3. **Stances** (:func:`animtool.metrics.stance.detect_stances`, shared with the transition
   metric; or the ``contacts`` given, per clip and foot, in seconds): each foot joint (heel)
   and its toe (the foot's lowest child) is down within ``height`` of its own ground level,
   with hysteresis; a stance runs from heel-strike to toe-off, trimmed to where the planted
   point is slow relative to the ground (``slow``; in place the ground velocity is estimated
   per stance, ``speed`` overrides its magnitude); shorter than ``min_contact``: no stance.
4. **Holds**: the foot is a rigid body from heel to toe. While only the heel is down the heel
   is held and the foot turns as animated; while both are down both are held (the foot stays
   as it came down: flat when the clip's foot is flat); while only the toe is down the toe is
   held and the foot rolls about it as animated. Each phase starts where the last left the
   foot, so the corrections are continuous; the heel keeps its animated height (corrections
   are horizontal). With ``adjust_hips`` the hips are lowered (smoothly, by a running maximum
   and mean over ``blend``) where a hold would be out of the leg's reach.
5. **Solve** :func:`animtool.core.ik.two_bone` on the frames with weight (a 120 Hz grid and
   the keys): the knee stays in its animated bend plane, softened near full extension
   (``soften``, default 0.995) so it never snaps straight; the leg never reaches past its
   length. A chain with non-uniform scales (stretchy bones) is solved as uniform, then aimed
   again by the exact forward kinematics' error. The foot keeps its animated world rotation
   turned by the hold's correction.
6. **Blend**: weight 1 during a stance and smoothstep over ``blend`` seconds (default 0.1)
   before and after, the corrections held at their end values; rotations are slerped from the
   input (the knee moves continuously).

The report gives per clip the stances (per foot: start/end frames and times, ground velocity,
the seconds eased in and out), the skate inside their cores before and after
(:func:`animtool.metrics.stance.stance_skate` over the middle 60% of each stance: the heel's
travel while it is down and the toe's while it is down, relative to the ground; the landing
and the push-off, where a hold gives way to the leg's reach, are left out), per foot and
summed, the IK residuals and how far the hips were lowered; ``contacts_toml`` is the
stances as a contacts file (``print_contacts``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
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
from animtool.core.legs import Leg, controller_frames, find_legs, lowest_heights, toe_of
from animtool.core.rig import rig_height, skeleton_height
from animtool.core.skeleton import Skeleton
from animtool.core.transform import rotation_of, trs_to_matrix
from animtool.errors import PassError, UsageError
from animtool.metrics.stance import (
    Stance,
    detect_stances,
    stance_skate,
    stances_from_intervals,
)
from animtool.options import auto_to_empty, names_or_auto, option, show, speed
from animtool.units import Length

NAME = "foot_lock"

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

MODES = ("auto", "travel", "in-place")
DEFAULT_HEIGHT = Length(0.015, relative=True)  # 1.5% of rig height: 2.6 cm on a 1.75 m rig
DEFAULT_SLOW = Length(0.6, relative=True)  # per second: 1.05 m/s on a 1.75 m rig
DEFAULT_BLEND = 0.1  # s, easing in before and out after each contact
DEFAULT_MIN_CONTACT = 0.05  # s, shorter low-and-slow runs are not contacts
DEFAULT_SOFTEN = 0.995  # fraction of the leg's reach where the knee starts easing straight
DEFAULT_RATE = 120.0  # Hz, the grid solved besides the clip's keys (where players sample)
LEAVE_RATIO = 1.5  # a foot is up again above this many times ``height`` (hysteresis)
CORE = 0.6  # the middle of each stance the report's skate is measured over (issue 20)
RELEASE = 1.0  # rig heights per second: the fastest a hold's correction eases in or out
HIPS_REACH = REACH  # adjust_hips: the hips come down until the hold is within this
CORRECTIONS = 4  # solves on a chain with non-uniform scales (each aims by the last error)
RESUME_RATIO = 0.75  # a sliding foot is planted again below this fraction of ``slow``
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
        height: a foot joint or toe comes down within this of its ground level, and is up
            again above 1.5 times it (default 1.5% of rig height; scene units when absolute).
        slow: a planted foot's horizontal speed relative to the ground stays under this many
            scene units per second; stances are trimmed to below 3/4 of it (default 60% of
            rig height per second; in place, also within the ground speed).
        speed: the ground speed of in-place clips, a length per second (scene units, or a
            fraction of rig height; default: estimated from the planted feet).
        mode: ``travel`` (planted feet still in world space), ``in-place`` (planted feet glide
            at the ground speed) or ``auto`` (default: by how far the hips move).
        blend: seconds of easing in before and out after each contact (default 0.1).
        min_contact: seconds a foot must stay down to count as planted, and the longest lift
            inside a stance that does not split it (default 0.05).
        soften: fraction of the leg's reach where the knee starts easing straight, (0, 1]
            (default 0.995; 1: exact, the knee may pop straight).
        rate: Hz of the grid solved besides the clip's keys (default 120).
        contacts: ``None`` / ``"auto"`` (detected) or ``{clip: {foot: ((start, end), ...)}}``
            seconds: the stances of the clips listed (the others are detected; a foot a
            listed clip does not list has no stance in it).
        adjust_hips: lower the hips smoothly where a planted foot is out of reach.
        print_contacts: the path the command writes the stances' TOML to (``None``: not).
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
        help="A foot (its joint or its toe) comes down within this of its own ground level "
        "(a low percentile of its height in the clip); it is up again above 1.5 times this.")
    slow: Length = option(  # per second
        DEFAULT_SLOW, kind="value", parse=speed, toml_default="60%/s", metavar="LEN/s",
        type_note="speed like '20%/s' (of rig height), '1.4m/s' or 1.4 (scene units/s)",
        range_note="> 0", help="A planted foot moves slower than this relative to the ground "
        "(in place: the ground's velocity is estimated per stance); a stance is trimmed at its "
        "ends to where it is slower than 3/4 of this (in place: or than the ground speed).")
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
    contacts: Any = option(
        None, kind="value", parse=lambda v: parse_contacts(v), metavar="auto|FILE",
        default_text="auto", cli_parse="animtool.cli.readers:toml_contacts_file",
        type_note="'auto' or a table clip = { foot = [[start, end], ...] } (seconds)",
        example={"Walk": {"LeftFoot": [[0.0, 0.6], [1.0, 1.6]]}},
        cli_help="The stances: auto (detected) or a TOML contacts file (what --print-contacts "
        "writes: per clip and foot the stance intervals in seconds; clips it does not list "
        "are detected).",
        help="The stances: auto (detected) or a table per clip and foot of stance intervals "
        "[start, end] in seconds (what --print-contacts writes); clips it does not list are "
        "detected.")
    adjust_hips: bool = option(
        False, help="Lower the hips a little (smoothly) where a planted foot would otherwise "
        "be out of the leg's reach.")
    print_contacts: str | None = option(
        None, kind="output", from_report="contacts_toml", metavar="PATH",
        help="Write the stances used as TOML to PATH (to edit and give back with --contacts).")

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
        if self.contacts not in (None, "auto"):
            try:
                parse_contacts(self.contacts)
            except ValueError as exc:
                out.append(f"contacts: {exc}")
        if not isinstance(self.adjust_hips, bool):
            out.append(f"adjust_hips: expected true or false, got {self.adjust_hips!r}")
        return out


def _number(v: Any) -> bool:
    return isinstance(v, int | float | np.floating | np.integer) and not isinstance(v, bool) \
        and math.isfinite(float(v))


# ---------------------------------------------------------------------------- report
@dataclass
class Contact:
    """One stance of one foot: frames (inclusive) and seconds; ``ground_velocity``: the
    ground's horizontal velocity under it (zero on travelling clips), scene units/s."""

    foot: str
    start_frame: int
    end_frame: int
    start: float  # s
    end: float  # s
    ground_velocity: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    blend_in: float = 0.0  # s, easing in before ``start`` (``blend``, or longer for a large hold)
    blend_out: float = 0.0  # s, easing out after ``end``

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
    feet_skate: list[dict[str, Any]] = field(default_factory=list)  # per foot: before, after
    hips_lowered: float = 0.0  # largest lowering of the hips by adjust_hips, scene units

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
    contacts_toml: str = ""  # the stances as a contacts file (what --print-contacts writes)

    def as_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k not in ("clips", "contacts_toml")}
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
    selected = [c for c in asset.clips if not options.clips or c.name in options.clips]
    if not usage:
        legs, why = find_legs(sk, options.feet, options.legs, _poses(sk, selected),
                              rig_height(asset))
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
    contacts = _contact_table(parse_contacts(options.contacts), selected,
                              [sk.names[leg.foot] for leg in legs])
    reports = []
    new_clips: dict[str, Clip] = {}
    for clip in selected:
        began = time.perf_counter()
        new, rep = _Lock(asset, clip, legs, options, height, low, slow,
                         contacts.get(clip.name)).run()
        rep.seconds = time.perf_counter() - began
        reports.append(rep)
        if new is not None:
            new_clips[clip.name] = new
    out = asset.with_clips([new_clips.get(c.name, c) for c in asset.clips])
    report = FootLockReport(height, low, slow, [leg.describe(sk) for leg in legs], reports)
    report.contacts_toml = contacts_toml(report)
    return out, report


STRUCTURE_RATE = 20.0  # Hz, the poses legs are found on by structure


def _poses(sk: Skeleton, clips: list[Clip]) -> FloatArray:
    """``(F, B, 4, 4)`` world poses of the clips at :data:`STRUCTURE_RATE` (the rest pose when
    there is no clip)."""
    parts = []
    for clip in clips:
        pose = clip.sample(sk, uniform_times(clip.start, clip.end, STRUCTURE_RATE))
        parts.append(sk.world_matrices(pose.translation, pose.rotation, pose.scale))
    return np.concatenate(parts) if parts else sk.rest_world_matrices()[None]


def _contact_table(table: Any, clips: list[Clip], feet: list[str]
                   ) -> dict[str, list[list[tuple[float, float]]]]:
    """The contacts file's intervals per clip, per foot in leg order (clips it does not list
    are detected); UsageError naming the clip or foot it lists that is not there."""
    if not table or table == "auto":
        return {}
    problems = []
    out: dict[str, list[list[tuple[float, float]]]] = {}
    names = {c.name for c in clips}
    for clip, by_foot in table.items():
        if clip not in names:
            problems.append(f"contacts: clip {clip!r} is not one of the clips processed "
                            f"({', '.join(map(repr, sorted(names)))})")
            continue
        unknown = [f for f in by_foot if f not in feet]
        if unknown:
            problems.append(f"contacts: clip {clip!r}: no leg ends at "
                            f"{', '.join(map(repr, unknown))} (the feet are "
                            f"{', '.join(map(repr, feet))})")
            continue
        out[clip] = [list(by_foot.get(f, ())) for f in feet]
    if problems:
        raise UsageError(f"{NAME}: " + "; ".join(problems))
    return out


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


def parse_contacts(value: Any) -> Any:
    """``"auto"`` or a contacts table ``{clip: {foot: [[start, end], ...]}}`` (seconds; the
    file's ``[contacts]`` table or the table itself) -> ``{clip: {foot: ((s, e), ...)}}``."""
    if value is None or value == "auto":
        return value
    if isinstance(value, dict) and set(value) == {"contacts"}:
        value = value["contacts"]
    if not isinstance(value, dict):
        raise ValueError(f"expected 'auto' or a table clip = {{ foot = [[start, end], ...] }} "
                         f"(the file --print-contacts writes), got {show(value)}")
    out: dict[str, dict[str, tuple[tuple[float, float], ...]]] = {}
    for clip, feet in value.items():
        where = f"/contacts/{clip}"
        if not isinstance(feet, dict):
            raise ValueError(f"at {where}: expected a table foot = [[start, end], ...], got "
                             f"{show(feet)}")
        out[clip] = {}
        for foot, spans in feet.items():
            if not isinstance(spans, list | tuple):
                raise ValueError(f"at {where}/{foot}: expected an array of [start, end] "
                                 f"seconds, got {show(spans)}")
            got = []
            for i, span in enumerate(spans):
                ok = (isinstance(span, list | tuple) and len(span) == 2
                      and all(_number(x) for x in span) and 0 <= span[0] <= span[1])
                if not ok:
                    raise ValueError(f"at {where}/{foot}/{i}: expected [start, end] seconds "
                                     f"with 0 <= start <= end, got {show(span)}")
                got.append((float(span[0]), float(span[1])))
            out[clip][foot] = tuple(got)
    return out


def _toml_key(name: str) -> str:
    return name if all(c.isalnum() or c in "_-" for c in name) and name else \
        '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def contacts_toml(report: FootLockReport) -> str:
    """The stances of ``report`` as a contacts file (``--contacts`` reads it back)."""
    lines = ["# foot-lock contacts: per clip and foot, the stance intervals [start, end] in "
             "seconds.", "# Edit and give back with --contacts FILE.", ""]
    for c in report.clips:
        if not c.contacts and c.status != "locked":
            continue
        lines.append(f"[contacts.{_toml_key(c.name)}]")
        for f in report.feet:
            spans = [x for x in c.contacts if x.foot == f["foot"]]
            text = ", ".join(f"[{x.start:.4f}, {x.end:.4f}]" for x in spans)
            lines.append(f"{_toml_key(f['foot'])} = [{text}]")
        lines.append("")
    return "\n".join(lines)


# ---------------------------------------------------------------------------- command hooks
COMMAND_HELP = """Remove foot sliding: find each foot's stances (heel or toe near its own
ground level, slow relative to the ground) and hold the planted foot with two-bone IK on
its leg, heel-strike to toe-off, blending in and out.

Travelling clips hold a planted foot still in world space; in-place clips make it glide
at the stance's ground speed, so it matches an engine moving the character. Only the legs
and feet change (and the hips with --adjust-hips), and only around stances. Legs are found
by name and by structure (quadrupeds, BVH and IK-controller rigs); name them with --leg
THIGH,SHIN,FOOT (once per leg) when that fails. --print-contacts writes the stances as TOML
to edit and give back with --contacts. Exit 2 for bad options, an unknown clip or bone, a
bad contacts file, or a --leg that is not a leg; exit 1 when no feet or legs are found.
Nothing is written on error.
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
        for f in c.get("feet_skate", []):
            lines.append(f"    {f['foot']}: {f['stances']} stance"
                         f"{'' if f['stances'] == 1 else 's'}, skate {f['before']:.4g} -> "
                         f"{f['after']:.3g}")
        if c.get("hips_lowered"):
            lines.append(f"    hips lowered by up to {c['hips_lowered']:.3g}")
    return lines
