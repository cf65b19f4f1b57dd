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
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core.asset import Asset
from animtool.core.clip import (
    Clip,
    uniform_times,
)
from animtool.core.legs import Leg, find_legs
from animtool.core.rig import rig_height, skeleton_height
from animtool.core.skeleton import Skeleton
from animtool.errors import PassError, UsageError
from animtool.options import auto_to_empty, names_or_auto, option, show, speed
from animtool.passes.foot_lock.report import (
    ClipReport,
    Contact,
    FootLockReport,
    contacts_toml,
)
from animtool.passes.foot_lock.solve import (
    UP,
    _Lock,
)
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
