"""ragdoll: switch a clip to physics at a chosen time and bake the fall as a new clip.

Result: ``animtool ragdoll in.glb -o out.glb --clip Walk --at 1.2`` -> the asset gains a clip
``Walk_ragdoll``: Walk up to 1.2 s, then the body falls as a ragdoll (MuJoCo, the optional
extra ``animtool[physics]``) from the pose and the motion Walk had, until it rests (at most
5 s), baked at ``rate`` Hz.

**Lossy by design** (a new motion); the source clips stay in the asset unchanged. Before
``--at`` the new clip is the source (LINEAR tracks keep their keys exactly; STEP and
CUBICSPLINE tracks are resampled to LINEAR at ``rate``).

How:

1. **Model** (:mod:`animtool.core.ragdoll`): one capsule per physical bone (fingers, face,
   props and end sites follow their parent), radii from the skinned vertices when the pipeline
   hands them over (``skin_meshes``, else the asset's own skinned meshes, read through its
   source handle; else from the bone lengths), masses from the volumes
   scaled to ``mass``, ball joints (hinges for recognised knees and elbows) limited to the
   ranges the rig's clips use plus a margin (humanoid or generic defaults for joints the clips
   do not move), a ground plane at the lowest point the capsules reach in the clip.
2. **Simulation** (:mod:`animtool.core.ragdoll_sim`): starts from the pose at ``at`` and the
   clip's velocities there (finite differences over one baked frame), applies the impulse,
   steps with a fixed timestep until the body rests or ``duration`` ends.
3. **Bake**: the bodies' frames become the bones' local rotations (and the free bodies' local
   translations); every other channel keeps its hand-off value, so bones keep their lengths.
   ``blend_back`` then blends from the rested pose into a get-up clip over 0.5 s and plays it.

The report: bodies (masses, radii, joints, limits), the simulation step, kinetic and potential
energy per baked frame, contacts, when the body came to rest, and the MJCF text
(``model_xml``, written by ``--write-model``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from animtool.core.asset import Asset
from animtool.core.clip import Clip, Pose
from animtool.core.ragdoll import RagdollModel, SkinMesh, build_model, source_skin_meshes
from animtool.core.ragdoll_sim import (
    BLEND_BACK,
    INSTALL_HINT,
    MAX_DURATION,
    PhysicsUnavailable,
    blend_back,
    fall_pose,
    mujoco_available,
    require_mujoco,
    simulate,
    splice_clip,
)
from animtool.core.skeleton import Skeleton
from animtool.errors import PassError, UsageError
from animtool.options import option

NAME = "ragdoll"
DEFAULT_RATE = 60.0  # Hz, the bake
RATE_RANGE = (1.0, 1000.0)  # Hz
MAX_SEED = 2 ** 32 - 1

COMMAND_HELP = """Switch a clip to physics at --at seconds and bake the fall as a new clip.

A MuJoCo ragdoll (one capsule per bone, masses from the volumes, joints limited to the ranges
the rig's clips use) starts from the pose and velocities the clip had, falls onto a ground
plane at the clip's lowest foot height and rests (at most 5 s). Needs the physics extra:
pip install 'animtool[physics]'."""
PLOT = "animtool.before_after:ragdoll_png"


class Impulse(NamedTuple):
    """An impulse on one bone's body: ``vector`` N s in world axes (x, y, z)."""

    bone: str
    vector: tuple[float, float, float]


def parse_impulse(value: Any) -> Impulse:
    """``"BONE:x,y,z"`` (N s, world axes) -> :class:`Impulse`; ValueError says what is
    expected."""
    if isinstance(value, Impulse):
        return value
    if not isinstance(value, str) or ":" not in value:
        raise ValueError(f"expected BONE:x,y,z (N s), got {value!r}")
    bone, _, vec = value.rpartition(":")
    parts = vec.split(",")
    try:
        xyz = tuple(float(p) for p in parts)
    except ValueError:
        xyz = ()
    if not bone or len(xyz) != 3 or not all(math.isfinite(v) for v in xyz):
        raise ValueError(f"expected BONE:x,y,z with three finite numbers (N s), got {value!r}")
    return Impulse(bone, (xyz[0], xyz[1], xyz[2]))


@dataclass(frozen=True)
class RagdollOptions:
    """Settings of the ragdoll pass (``skin_meshes`` is internal: no user option).

    Attributes:
        clip: the source clip.
        at: hand-off time, seconds on the clip's clock.
        duration: seconds simulated (``None``: until the body rests, at most 5 s).
        new_name: the new clip's name.
        impulse: an impulse on one bone's body at the hand-off.
        mass: total body mass, kg.
        blend_back: a get-up clip blended in from the rested pose.
        seed: velocity noise for variety (``None``: none).
        rate: Hz of the bake.
        write_model: where the CLI writes the MJCF model (the pass only reports it).
        skin_meshes: skinned vertices for the capsule radii; empty: the asset's own, read
            through its source handle (``animtool.core.ragdoll.source_skin_meshes``).
    """

    clip: str | None = option(None, help="The clip to hand off to physics.", metavar="NAME",
                              default_text="the first clip", example="Walk")
    at: float | None = option(None, unit="s", minimum=0.0, metavar="SECONDS",
                              help="Hand-off time on the clip's clock, within the clip.",
                              default_text="the clip's start", example=1.0)
    duration: float | None = option(None, unit="s", minimum=0.0, min_open=True,
                                    maximum=MAX_DURATION, metavar="SECONDS",
                                    help="Seconds of physics after the hand-off.",
                                    default_text="until the body rests, at most 5 s",
                                    example=2.0)
    new_name: str | None = option(None, key="as", metavar="NAME",
                                  help="Name of the new clip.",
                                  default_text="the clip's name + '_ragdoll'",
                                  example="Walk_fall")
    impulse: Impulse | None = option(None, kind="value", parse=parse_impulse,
                                     metavar="BONE:X,Y,Z", unit="N s",
                                     type_note="string BONE:x,y,z (N s, world axes)",
                                     help="An impulse on one bone's body at the hand-off (a "
                                     "hit), in newton seconds along world x, y, z.",
                                     default_text="none", example="Head:0,0,-20")
    mass: float | None = option(None, unit="kg", minimum=0.0, min_open=True, metavar="KG",
                                help="Total body mass, shared by volume.",
                                default_text="70 kg x (rig height / 1.75 m)^3", example=80.0)
    blend_back: str | None = option(None, metavar="CLIP",
                                    help="A get-up clip: blend from the rested pose into it "
                                    f"over {BLEND_BACK:g} s and play it.", default_text="none",
                                    example="GetUp")
    seed: int | None = option(None, minimum=0, maximum=MAX_SEED, metavar="N",
                              help="Seed of a small random spin added to the joints' start "
                              "velocities (variety between copies of one fall).",
                              default_text="no noise", example=1)
    rate: float = option(DEFAULT_RATE, unit="Hz", minimum=RATE_RANGE[0],
                         maximum=RATE_RANGE[1], help="Frames per second of the baked fall.")
    write_model: str | None = option(None, kind="output", from_report="model_xml",
                                     metavar="PATH", type_note="output path",
                                     help="Write the MuJoCo model built for the fall (MJCF "
                                     "XML) to this file.", default_text="not written",
                                     example="model.xml")
    skin_meshes: tuple[SkinMesh, ...] = ()

    def problems(self) -> list[str]:
        """Every reason these options cannot be used, whatever the asset (empty: fine); the
        first when MuJoCo is missing names the extra to install."""
        out = [] if mujoco_available() else [INSTALL_HINT]
        for key in ("clip", "new_name", "blend_back", "write_model"):
            v = getattr(self, key)
            if v is not None and not (isinstance(v, str) and v.strip()):
                out.append(f"{key}: expected a name, got {v!r}")
        for key, low, high in (("at", 0.0, None), ("duration", 0.0, MAX_DURATION),
                               ("mass", 0.0, None)):
            v = getattr(self, key)
            if v is None:
                continue
            unit = {"at": "s", "duration": "s", "mass": "kg"}[key]
            if not _is_number(v) or not math.isfinite(v):
                out.append(f"{key}: expected a number ({unit}), got {v!r}")
            elif key == "at" and v < low:
                out.append(f"{key}: expected >= 0 {unit}, got {v!r}")
            elif key != "at" and v <= low:
                out.append(f"{key}: expected > 0 {unit}, got {v!r}")
            elif high is not None and v > high:
                out.append(f"{key}: expected <= {high:g} {unit}, got {v!r}")
        if self.impulse is not None:
            try:
                parse_impulse(self.impulse)
            except ValueError as exc:
                out.append(f"impulse: {exc}")
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(
                self.seed, int) or not 0 <= self.seed <= MAX_SEED):
            out.append(f"seed: expected an integer 0-{MAX_SEED}, got {self.seed!r}")
        if not _is_number(self.rate) or not RATE_RANGE[0] <= self.rate <= RATE_RANGE[1]:
            out.append(f"rate: expected {RATE_RANGE[0]:g}-{RATE_RANGE[1]:g} Hz, got "
                       f"{self.rate!r}")
        return out


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


@dataclass
class RagdollReport:
    """What ragdoll did. Seconds, scene units, kg, joules, degrees.

    ``energy`` holds per baked frame ``times``, ``kinetic`` and ``potential`` (MuJoCo's,
    potential relative to y = 0); ``contacts`` per frame the number of ground contacts and per
    body the first touch; ``rest_time`` is when the body came to rest (``None``: it had not by
    the end); ``model_xml`` the MJCF text simulated.
    """

    clip: str
    name: str
    at: float
    end: float
    skeleton_root: str
    rig_height: float
    total_mass: float
    ground: float
    rate: float
    timestep: float
    substeps: int
    bodies: list[dict[str, Any]]
    non_physical: list[str]
    impulse: dict[str, Any] | None
    seed: int | None
    rest_time: float | None
    rested: bool
    simulated: float
    frames: int
    energy: dict[str, list[float]]
    peak_kinetic: float
    final_kinetic: float
    contacts: dict[str, Any]
    blend_back: dict[str, Any] | None
    model_xml: str = field(repr=False, default="")
    keys: int = 0
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["units"] = {"time": "s", "length": "scene units", "mass": "kg", "energy": "J",
                        "angle": "deg"}
        return out


def _skeleton_of(asset: Asset, clip: Clip) -> Skeleton | None:
    """The skeleton the clip animates most (None when it animates none)."""
    best, count = None, 0
    nodes = clip.nodes()
    for sk in asset.skeletons:
        n = sum(1 for node in nodes if sk.bone_of_node(node) is not None)
        if n > count:
            best, count = sk, n
    return best


def run(asset: Asset, options: RagdollOptions) -> tuple[Asset, RagdollReport]:
    """The asset with the ragdoll clip added.

    Raises :class:`~animtool.core.ragdoll_sim.PhysicsUnavailable` (a UsageError) without
    MuJoCo, UsageError for bad options (every reason at once: unknown clip or bone, a time
    outside the clip, a name taken), PassError when the clip animates no skeleton.
    """
    started = time.perf_counter()
    require_mujoco()
    clip, sk, at, new_name = _checked(asset, options)
    clips = [c for c in asset.clips if _skeleton_of(asset, c) is sk]
    model = build_model(sk, clip, at, clips, options.mass, _meshes(asset, options))
    impulse = _impulse_body(model, sk, options)
    h = 1.0 / options.rate
    pose = clip.sample(sk, [at - h, at])
    world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    fall = simulate(model, world[0], world[1], at, options.rate, options.duration, impulse,
                    options.seed)
    handoff = Pose(pose.translation[1:], pose.rotation[1:], pose.scale[1:])
    baked = fall_pose(model, fall, handoff, world[1])
    times, baked, blend_info = _blend_back(asset, options, sk, model, fall.times, baked)
    new_clip = splice_clip(clip, sk, at, times, baked, new_name, options.rate)
    report = _report(options, clip, sk, model, fall, impulse, times, new_name, at, new_clip,
                     blend_info)
    report.seconds = time.perf_counter() - started
    return asset.add_clip(new_clip), report


def _checked(asset: Asset, options: RagdollOptions) -> tuple[Clip, Skeleton, float, str]:
    """The clip, its skeleton, the hand-off time and the new clip's name; UsageError with
    every reason the options do not fit the asset, PassError when no skeleton moves."""
    usage = list(options.problems())
    if usage:
        raise UsageError(f"{NAME}: " + "; ".join(usage))
    names = [c.name for c in asset.clips]
    have = ", ".join(repr(n) for n in names) or "none"
    clip_name = options.clip if options.clip is not None else (names[0] if names else None)
    if clip_name is None:
        raise UsageError(f"{NAME}: the asset has no clip to hand off")
    if clip_name not in names:
        usage.append(f"clip: no clip named {clip_name!r}; the asset has {have}")
    if options.blend_back is not None and options.blend_back not in names:
        usage.append(f"blend_back: no clip named {options.blend_back!r}; the asset has {have}")
    new_name = options.new_name if options.new_name is not None else f"{clip_name}_ragdoll"
    if new_name in names:
        usage.append(f"as: a clip named {new_name!r} already exists; choose another with --as")
    clip = asset.clip(clip_name) if clip_name in names else None
    sk = _skeleton_of(asset, clip) if clip is not None else None
    at = options.at if options.at is not None else (clip.start if clip is not None else 0.0)
    if clip is not None and not clip.start - 1e-9 <= at <= clip.end + 1e-9:
        usage.append(f"at: expected a time within the clip {clip_name!r} "
                     f"({clip.start:g}-{clip.end:g} s), got {at:g}")
    if sk is not None and options.impulse is not None:
        imp = parse_impulse(options.impulse)
        if sk.get(imp.bone) is None:
            close = [n for n in sk.names if imp.bone.lower() in n.lower()][:5]
            hint = f" (similar: {', '.join(close)})" if close else ""
            usage.append(f"impulse: no bone named {imp.bone!r}{hint}")
    if usage:
        raise UsageError(f"{NAME}: " + "; ".join(usage))
    if clip is None or sk is None:
        raise PassError(f"{NAME}: clip {clip_name!r} animates no skeleton's bones")
    return clip, sk, float(at), new_name


def _impulse_body(model: RagdollModel, sk: Skeleton, options: RagdollOptions
                  ) -> tuple[int, Any] | None:
    """``(body index, impulse vector)``: the impulse's bone, or its nearest simulated
    ancestor when the bone itself is not simulated (a finger); ``None`` without one."""
    if options.impulse is None:
        return None
    imp = parse_impulse(options.impulse)
    bone = sk.find(imp.bone)
    while model.body_of_bone(bone) is None and sk.parents[bone] >= 0:
        bone = int(sk.parents[bone])  # a non-physical bone: its physical ancestor
    body = model.body_of_bone(bone)
    if body is None:
        raise UsageError(f"{NAME}: impulse: bone {imp.bone!r} is not simulated and has no "
                         "simulated ancestor")
    return body, imp.vector


def _blend_back(asset: Asset, options: RagdollOptions, sk: Skeleton, model: RagdollModel,
                times: Any, baked: Pose) -> tuple[Any, Pose, dict[str, Any] | None]:
    """The fall, followed by the blend into the get-up clip when one is asked for."""
    if options.blend_back is None:
        return times, baked, None
    getup = asset.clip(options.blend_back)
    roots = [b.bone for b in model.bodies if b.parent < 0]
    last = Pose(baked.translation[-1:], baked.rotation[-1:], baked.scale[-1:])
    bt, bp = blend_back(sk, last, roots, getup, float(times[-1]), options.rate)
    info = {"clip": getup.name, "start": float(times[-1]), "blend": BLEND_BACK,
            "end": float(bt[-1]) if len(bt) else float(times[-1])}
    return (np.concatenate([times, bt]),
            Pose(np.concatenate([baked.translation, bp.translation]),
                 np.concatenate([baked.rotation, bp.rotation]),
                 np.concatenate([baked.scale, bp.scale])), info)


def _report(options: RagdollOptions, clip: Clip, sk: Skeleton, model: RagdollModel, fall: Any,
            impulse: tuple[int, Any] | None, times: Any, new_name: str, at: float,
            new_clip: Clip, blend_info: dict[str, Any] | None) -> RagdollReport:
    """The report: the model built, the simulation and its energy, contacts and rest."""
    names_of = [b.name for b in model.bodies]
    bodies = [b.as_dict(names_of[b.parent] if b.parent >= 0 else None) for b in model.bodies]
    non_physical = [sk.names[i] for i in range(sk.bone_count) if not model.physical[i]]
    report = RagdollReport(
        clip=clip.name, name=new_name, at=float(at), end=float(times[-1]),
        skeleton_root=sk.names[0], rig_height=model.rig_height, total_mass=model.total_mass,
        ground=model.ground, rate=float(options.rate), timestep=fall.timestep,
        substeps=fall.substeps, bodies=bodies, non_physical=non_physical,
        impulse=None if impulse is None else {
            "bone": parse_impulse(options.impulse).bone, "body": names_of[impulse[0]],
            "vector": list(impulse[1])},
        seed=options.seed, rest_time=fall.rest_time, rested=fall.rest_time is not None,
        simulated=float(fall.times[-1] - at), frames=len(fall.times),
        energy={"times": [float(t) for t in fall.times],
                "kinetic": [float(v) for v in fall.kinetic],
                "potential": [float(v) for v in fall.potential]},
        peak_kinetic=float(fall.kinetic.max()), final_kinetic=float(fall.kinetic[-1]),
        contacts={"per_frame": [int(c) for c in fall.contacts],
                  "max": int(fall.contacts.max(initial=0)),
                  "first_touch": {names_of[i]: t for i, t in sorted(
                      fall.first_contact.items(), key=lambda kv: (kv[1], kv[0]))}},
        blend_back=blend_info, model_xml=fall.model_xml,
        keys=sum(tr.key_count for tr in new_clip.tracks),
    )
    if fall.rest_time is None and options.duration is None:
        report.notes.append(f"the body had not come to rest after {MAX_DURATION:g} s")
    return report


def ragdoll(asset: Asset, options: RagdollOptions) -> Asset:
    """The asset with the ragdoll clip added (see :func:`run` for the report)."""
    return run(asset, options)[0]


def model_of(asset: Asset, options: RagdollOptions) -> RagdollModel:
    """The body model :func:`run` would simulate (for inspection and tests)."""
    clip = asset.clip(options.clip) if options.clip is not None else asset.clips[0]
    sk = _skeleton_of(asset, clip)
    if sk is None:
        raise PassError(f"{NAME}: clip {clip.name!r} animates no skeleton's bones")
    at = options.at if options.at is not None else clip.start
    clips = [c for c in asset.clips if _skeleton_of(asset, c) is sk]
    return build_model(sk, clip, at, clips, options.mass, _meshes(asset, options))


# ---------------------------------------------------------------------------- hooks
def report_lines(data: dict[str, Any]) -> list[str]:
    """The text report of the command."""
    rest = data.get("rest_time")
    lines = [
        f"ragdoll: {data['clip']} -> {data['name']}: physics from {data['at']:.3g} s to "
        f"{data['end']:.3g} s ({data['frames']} frames at {data['rate']:g} Hz, step "
        f"{data['timestep'] * 1000:.3g} ms)",
        f"  bodies: {len(data['bodies'])}, {data['total_mass']:.3g} kg, rig height "
        f"{data['rig_height']:.3g}, ground at y = {data['ground']:.4g}; "
        f"{len(data['non_physical'])} bones follow their parent",
        "  at rest at " + (f"{rest:.3g} s" if rest is not None else "-- (not at rest)") +
        f"; kinetic energy peak {data['peak_kinetic']:.3g} J, final "
        f"{data['final_kinetic']:.3g} J; up to {data['contacts']['max']} ground contacts",
    ]
    if data.get("impulse"):
        imp = data["impulse"]
        lines.append(f"  impulse on {imp['body']}: ({', '.join(f'{v:g}' for v in imp['vector'])})"
                     " N s")
    if data.get("blend_back"):
        b = data["blend_back"]
        lines.append(f"  blend back into {b['clip']} from {b['start']:.3g} s to {b['end']:.3g} s")
    for b in data["bodies"]:
        if b["joint"] == "ball":
            lim = f"cone {b['limit_deg']:.0f} deg"
        elif b["joint"] == "hinge":
            lim = f"hinge {b['range_deg'][0]:.0f}..{b['range_deg'][1]:.0f} deg"
        else:
            lim = "free"
        lines.append(f"    {b['bone']}: {b['mass']:.3g} kg, r {b['radius']:.3g}, {lim}"
                     + (f" ({b['limit_source']})" if b["limit_source"] else ""))
    lines += [f"  note: {n}" for n in data.get("notes", [])]
    return lines


def summarize(data: dict[str, Any]) -> dict[str, Any]:
    """The few figures a batch report keeps."""
    return {"name": data["name"], "bodies": len(data["bodies"]), "at": data["at"],
            "rest_time": data["rest_time"], "frames": data["frames"]}


def describe(summary: dict[str, Any]) -> str:
    rest = summary.get("rest_time")
    return (f"{summary['name']}: {summary['bodies']} bodies from {summary['at']:.3g} s, "
            + (f"rest at {rest:.3g} s" if rest is not None else "not at rest"))


__all__ = [
    "COMMAND_HELP",
    "DEFAULT_RATE",
    "INSTALL_HINT",
    "NAME",
    "PLOT",
    "Impulse",
    "PhysicsUnavailable",
    "RagdollOptions",
    "RagdollReport",
    "describe",
    "model_of",
    "parse_impulse",
    "ragdoll",
    "report_lines",
    "run",
    "summarize",
]


def _meshes(asset: Asset, options: RagdollOptions) -> tuple[SkinMesh, ...]:
    """The skinned vertices the capsule radii come from: given ones, else the asset's own."""
    return options.skin_meshes or source_skin_meshes(asset)
