"""root_motion: move the travel out of the hips into a root node, leaving the clip in place.

Result: ``animtool root-motion walk.glb -o out.glb`` -> the rig's top node (``Armature``) walks
along the ground and turns, the hips stay over it, and every joint is where it was in world
space (within 1e-6 x rig height, float32 storage included).

**Lossless** with ``output="node"`` and without ``loop``: the motion moves from the hips to the
root, nothing changes in world space. ``output="extras"``/``"none"`` make the clip in place
(lossy by design: the character no longer travels; ``extras`` keeps the motion as data).
``loop`` is lossy: it changes the in-place pose so that the last frame equals the first.

How, per clip (vectorised over frames; Python loops only over bones of the root chain):

1. **Source**: the hips' world transform ``W(t) = (p(t), q(t))``, by forward kinematics from the
   scene root, at every key of the tracks that move the hips (the hips, its ancestors, and the
   top node's children), and at sub-frames where needed (step 5).
2. **Reference** (``rest`` or ``first``): ``(p0, q0)``, the hips at rest or on the first frame.
3. **Motion** ``M(t)``, a rigid world-space transform with ``M(reference) = identity``:
   rotation ``R`` is the yaw (the twist about +Y of ``q q0^-1`` by swing-twist decomposition,
   unwrapped over time so turns past 180 degrees never flip), the full ``q q0^-1``, or none; the
   translation ``c = S p + (I - S) p0 - R p0``, ``S`` selecting the extracted axes (``xz``,
   ``xyz``, ``y``), so the hips at rest map exactly onto the hips now along the extracted axes,
   and rotation pivots about the hips' reference position on the others (for ``full`` with some
   axes, ``c`` solves for the hips in place in the tilted root frame; see
   :func:`animtool.core.root_path.solve_in_place`).
4. **Where it goes** (``output="node"``): the rig's top node ``T`` gets ``M . T`` and each of its
   children in the rig ``k`` gets ``T^-1 M^-1 T . k`` (the compensation), so ``M`` cancels below
   them and every joint keeps its world transform; the hips relative to the root keep only the
   in-place remainder (ground-plane position exactly the reference one, no yaw). When the top
   node is a skin joint (or the hips themselves), a new node ``Root`` is inserted above it
   (:meth:`animtool.core.asset.Asset.insert_parent`: appended, so no index moves, the skin stays
   valid) and carries the motion. ``extras``/``none``: ``T`` stays as it was and
   only the compensation is applied (the clip plays in place); ``extras`` writes the per-frame
   root translation, yaw, per-frame displacement, velocity and yaw rate into the animation's
   ``extras.animtool_root_motion`` at the clip's key times (through ``Clip.extras``).
5. **Baking**: the changed channels are baked to LINEAR keys (STEP when every source track is
   STEP) at the source key times. Where interpolating the products differs from the product of
   the interpolations (turning clips), key intervals are subdivided until the world-space error
   at every sub-interval midpoint is within ``tolerance`` (default 5e-7 x rig height).
6. **Loop** (``loop=True``): every in-place channel (all tracks but the root's) has its
   end-minus-start difference spread linearly over its keys, so the last pose equals the first;
   the root keeps the full travel.

The report gives per clip the root's displacement and path length, average speed, total turn,
the hips' remaining ground-plane drift relative to the root, loop quality (largest joint
difference between the first and last frame, in root space), and for ``node`` the measured
world-space change of every joint on every key and a 120 Hz grid.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat, transform
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track, sample_bones, uniform_times
from animtool.core.humanoid import find_hips, hips_candidates
from animtool.core.quat import twist_series as twist_angle
from animtool.core.rig import Rig, rig_height
from animtool.core.root_path import (
    frame_error,
    lerp_mid,
    matrices,
    path_length,
    slerp_mid,
    solve_in_place,
    subdivide,
)
from animtool.core.skeleton import Skeleton
from animtool.errors import PassError, UsageError
from animtool.metrics import DEFAULT_RATE
from animtool.options import option
from animtool.units import Length

NAME = "root_motion"
NEW_ROOT_NAME = "Root"  # the node inserted above a rig whose top node is a joint

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

POSITION_MODES = ("xz", "xyz", "y", "none")
ROTATION_MODES = ("yaw", "full", "none")
REFERENCES = ("rest", "first")
OUTPUTS = ("node", "extras", "none")
EXTRAS_KEY = "animtool_root_motion"

UP = np.array([0.0, 1.0, 0.0])  # glTF +Y up
UP.flags.writeable = False
_AXES = {"xz": (1.0, 0.0, 1.0), "xyz": (1.0, 1.0, 1.0), "y": (0.0, 1.0, 0.0),
         "none": (0.0, 0.0, 0.0)}

DEFAULT_TOLERANCE = Length(5e-7, relative=True)  # bake's world error: 5e-7 x rig height (0.9 um
# at 1.8 m), half of the 1e-6 x height the pass promises, leaving the rest to float32 storage
REACH_MARGIN = 1.1  # on the largest joint distance below a compensated node seen at the keys
DEFAULT_MAX_SUBDIVISIONS = 64  # sub-frames per source key interval, at most
STILL_FRACTION = 1e-9  # of rig height: motion below this everywhere counts as "does not move"
_BLOCK = 2048  # times per block when measuring whole skeletons


@dataclass(frozen=True)
class RootMotionOptions:
    """Settings of the root_motion pass.

    Attributes:
        clips: names of the clips to process; empty: every clip (clips whose hips do not move
            are then left as they are).
        source: the hips bone (the source of the motion); ``None`` finds it by name and shape
            (``Hips``, ``mixamorig:Hips``, ``pelvis``, ``b_Hip_01``, the first bone with two
            leg-like children ...).
        position: axes of the hips' translation moved to the root: ``xz`` (ground plane,
            default), ``xyz``, ``y`` or ``none``.
        rotation: ``yaw`` (about +Y, default), ``full`` or ``none``.
        reference: motion is measured against the hips' ``rest`` pose (default) or ``first``
            frame.
        output: ``node`` (default: animate the rig's top node), ``extras`` (clip in place, the
            motion as arrays in the animation's extras) or ``none`` (in place, motion dropped).
        loop: make the in-place clip's last pose equal its first (lossy).
        tolerance: bound on the world-space error the bake may add, checked at the midpoint of
            every baked interval (default 5e-7 x rig height, 0.9 um on a 1.8 m character).
        max_subdivisions: sub-frames per source key interval the bake may add, at most.
        rate: Hz of the grid the report measures on, besides every key (default 120).
        verify: measure world-space change, hips drift and loop quality for the report.
    """

    clips: tuple[str, ...] = option(
        (), key="clip", metavar="NAME", example=["Walk"],
        help="Clips to process, by name [default: every clip whose hips move].")
    source: str | None = option(
        None, key="root", metavar="BONE", example="Hips",
        default_text="found by name and shape: Hips, mixamorig:Hips, pelvis, b_Hip_01, the "
        "first bone with two legs ...", help="The hips bone the motion is taken from.")
    position: str = option(
        "xz", choices=POSITION_MODES, help="Axes of the hips' translation moved to the root "
        "(glTF +Y up: xz is the ground plane).")
    rotation: str = option(
        "yaw", choices=ROTATION_MODES, help="Rotation moved to the root: yaw about +Y "
        "(swing-twist, unwrapped over time), the full rotation, or none.")
    reference: str = option(
        "rest", choices=REFERENCES,
        help="Measure the motion against the hips' rest pose or the clip's first frame.")
    output: str = option(
        "node", choices=OUTPUTS, help="node: animate the rig's top node (lossless); extras: "
        "clip in place, motion as per-frame arrays in the animation's "
        "extras.animtool_root_motion; none: clip in place, motion dropped.")
    loop: bool = option(
        False, help="Make the in-place clip's last pose equal its first (lossy; the root keeps "
        "the full travel).")
    tolerance: Length = DEFAULT_TOLERANCE
    max_subdivisions: int = DEFAULT_MAX_SUBDIVISIONS
    rate: float = DEFAULT_RATE
    verify: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.clips, list):  # a list of names is as good as a tuple
            object.__setattr__(self, "clips", tuple(self.clips))

    def problems(self) -> list[str]:
        """Every reason these options cannot be used (empty when they are fine)."""
        out = []
        for name, allowed in (("position", POSITION_MODES), ("rotation", ROTATION_MODES),
                              ("reference", REFERENCES), ("output", OUTPUTS)):
            value = getattr(self, name)
            if value not in allowed:
                out.append(f"{name}: expected one of {', '.join(allowed)}, got {value!r}")
        if self.position == "none" and self.rotation == "none":
            out.append("position and rotation are both 'none': there is nothing to extract")
        if not isinstance(self.clips, tuple) or not all(isinstance(c, str) for c in self.clips):
            out.append(f"clips: expected a tuple of clip names, got {self.clips!r}")
        if self.source is not None and not (isinstance(self.source, str) and self.source):
            out.append(f"source: expected a bone name, got {self.source!r}")
        tol = self.tolerance
        if not isinstance(tol, Length) or not (tol.value > 0 and np.isfinite(tol.value)):
            out.append(f"tolerance: expected a positive length, got {tol}")
        if isinstance(self.max_subdivisions, bool) or not isinstance(self.max_subdivisions, int) \
                or self.max_subdivisions < 1:
            out.append(f"max_subdivisions: expected an integer >= 1, got {self.max_subdivisions!r}")
        if not (isinstance(self.rate, int | float) and self.rate > 0 and np.isfinite(self.rate)):
            out.append(f"rate: expected a positive number of Hz, got {self.rate!r}")
        return out


@dataclass
class ClipReport:
    """What root_motion did to one clip. Lengths in scene units, angles in degrees, seconds.

    The root carries the hips' reference point (their rest or first-frame position) along the
    hips' path: ``displacement`` (end minus start) and ``distance`` are that point's net move,
    ``path_length`` the length of its path, ``average_speed`` path length over duration; they
    equal the hips' own travel along the extracted axes. ``origin_distance`` and
    ``origin_path_length`` are the same for the root node's origin, which differs when the
    root turns and the hips sit off its vertical axis. ``total_turn`` is the yaw at the end
    minus the yaw at the start (unwrapped, so a full turn is 360). ``hips_drift`` is the largest
    ground-plane distance of the hips (relative to the root) from their reference position;
    ``loop_error_*`` / ``loop_angle_*`` the largest joint position / rotation difference between
    the first and last frame in root space, before and after ``loop``. ``max_world_error``: the
    largest change of any joint's world position (``node`` output; every key and the measuring
    grid). ``bake_error``: the bake's error at the worst sub-interval midpoint.
    """

    name: str
    status: str  # "extracted" or "skipped"
    reason: str = ""
    source: str = ""
    root: str | None = None
    compensated: list[str] = field(default_factory=list)
    moved: list[str] = field(default_factory=list)
    output: str = "node"
    duration: float = 0.0
    frames: int = 0
    keys_before: int = 0
    keys_after: int = 0
    subdivided_intervals: int = 0
    max_subdivisions: int = 1
    displacement: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    distance: float = 0.0
    path_length: float = 0.0
    average_speed: float = 0.0
    origin_distance: float = 0.0
    origin_path_length: float = 0.0
    total_turn: float = 0.0
    hips_drift: float = 0.0
    loop_error_before: float = 0.0
    loop_error_after: float = 0.0
    loop_angle_before: float = 0.0
    loop_angle_after: float = 0.0
    max_world_error: float | None = None
    bake_error: float = 0.0
    seconds: float = 0.0
    extras: dict[str, Any] | None = field(default=None, repr=False)

    def as_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k != "extras"}
        out["has_extras"] = self.extras is not None
        return out


@dataclass
class RootMotionReport:
    rig_height: float
    tolerance: float
    options: dict[str, Any]
    clips: list[ClipReport]

    def as_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k != "clips"}
        out["clips"] = [c.as_dict() for c in self.clips]
        return out


def root_motion(asset: Asset, options: RootMotionOptions | None = None) -> Asset:
    """The asset with root motion extracted (see :func:`run` for the report)."""
    return run(asset, options)[0]


def run(asset: Asset, options: RootMotionOptions | None = None
        ) -> tuple[Asset, RootMotionReport]:
    """Extract root motion from the selected clips of ``asset``; returns the asset and report.

    Raises UsageError (unknown clip or bone, bad options) or PassError (no hips found, the top
    node cannot carry the motion, a named clip does not move the hips), listing every reason.
    """
    options = options or RootMotionOptions()
    usage = list(options.problems())
    names = [c.name for c in asset.clips]
    missing = [n for n in options.clips if n not in names]
    if missing:
        have = ", ".join(repr(n) for n in names) or "none"
        usage.append(f"no clip named {', '.join(repr(n) for n in missing)}; the asset has {have}")
    rigs = tuple(asset.skeletons) or (asset.scene,)
    if options.source is not None and isinstance(options.source, str) and \
            not any(sk.get(options.source) is not None for sk in rigs):
        usage.append(f"no bone named {options.source!r}; candidates: "
                     f"{_candidates(rigs, options.source)}")
    if usage:
        raise UsageError(f"{NAME}: " + "; ".join(usage))

    found = _find_rigs(rigs, options.source)
    if not found:
        raise PassError(f"{NAME}: no recognisable hips bone; candidates: "
                        f"{_candidates(rigs, None)} (name one with --root)")
    if options.output == "node" and any(_needs_new_root(r) for r in found):
        # the top node is a joint (or the hips themselves): a new root goes above it
        for r in found:
            if _needs_new_root(r):
                asset = asset.insert_parent(int(r.skeleton.nodes[r.top]), NEW_ROOT_NAME)
        rigs = tuple(asset.skeletons) or (asset.scene,)
        found = _find_rigs(rigs, options.source)
    height = rig_height(asset, [r.skeleton for r in found])
    tol = options.tolerance.resolve(height)
    selected = [c for c in asset.clips if not options.clips or c.name in options.clips]
    failures = [f"{r.skeleton.names[r.top]!r}: {why}" for r in found
                if (why := _carrier_problem(r, options)) is not None]
    if failures:
        raise PassError(f"{NAME}: " + "; ".join(dict.fromkeys(failures)))

    reports: list[ClipReport] = []
    new_clips: dict[str, Clip] = {}
    for clip in selected:
        start = time.perf_counter()
        work = clip
        report: ClipReport | None = None
        for rig in found:
            if not _moves_chain(work, rig):
                continue
            result = _Extraction(rig, work, options, height, tol).run()
            if result is None:
                continue
            work, report = result[0], _merge(report, result[1])
        if report is None:
            why = "the clip does not move the hips" + (
                "" if any(_moves_chain(clip, r) for r in found) else
                " (no track on the hips or their ancestors)")
            report = ClipReport(clip.name, "skipped", why, source=_source_names(found),
                                output=options.output, duration=clip.duration)
        else:
            report.keys_before = sum(t.key_count for t in clip.tracks)
            report.keys_after = sum(t.key_count for t in work.tracks)
            new_clips[clip.name] = work
        report.seconds = time.perf_counter() - start
        reports.append(report)
    still = [r.name for r in reports if r.status == "skipped" and options.clips]
    if still:
        raise PassError(f"{NAME}: " + "; ".join(
            f"clip {r.name!r}: {r.reason}" for r in reports if r.name in still))
    extras = {r.name: r.extras for r in reports if r.extras is not None}
    for name, data in extras.items():  # the writer merges Clip.extras into the animation
        clip = new_clips[name]
        merged = {**dict(clip.extras or {}), EXTRAS_KEY: data}
        new_clips[name] = dataclasses.replace(clip, extras=merged)
    out = asset.with_clips([new_clips.get(c.name, c) for c in asset.clips])
    opts = {k: getattr(options, k) for k in ("clips", "source", "position", "rotation",
                                            "reference", "output", "loop")}
    opts["clips"] = list(opts["clips"])
    return out, RootMotionReport(height, tol, opts, reports)


# ---------------------------------------------------------------------------- the rig
def _find_rigs(rigs: tuple[Skeleton, ...], source: str | None) -> list[Rig]:
    out = []
    for sk in rigs:
        h = sk.get(source) if source is not None else find_hips(sk)
        if h is not None:
            out.append(Rig.of(sk, int(h)))
    return out


def _top_is_hips(rig: Rig) -> bool:
    """The hips are a root: they themselves carry (and are compensated for) the motion."""
    return rig.top == rig.hips


def _compensated(rig: Rig) -> tuple[int, ...]:
    """The bones that get the compensation: the top node's children (the hips themselves
    when they are the top)."""
    if _top_is_hips(rig):
        return (rig.top,)
    return tuple(int(k) for k in rig.skeleton.children(rig.top))


def _candidates(rigs: tuple[Skeleton, ...], name: str | None) -> str:
    out: list[str] = []
    for sk in rigs:
        if name:
            out += [n for n in sk.names if name.lower() in n.lower() or n.lower() in name.lower()]
        out += hips_candidates(sk)
    return ", ".join(dict.fromkeys(out)) or "none"


def _source_names(found: list[Rig]) -> str:
    return ", ".join(r.skeleton.names[r.hips] for r in found)


def _is_joint(sk: Skeleton, bone: int) -> bool:
    return any(bone in set(s.joints.tolist()) for s in sk.skins)


def _carrier_problem(rig: Rig, options: RootMotionOptions) -> str | None:
    if options.output != "node":
        return None
    if _needs_new_root(rig):
        return ("the rig's top node is a skin joint even after inserting a root above it "
                "(use --output extras or --output none)")
    return None


def _needs_new_root(rig: Rig) -> bool:
    """True when the rig's top node cannot carry the motion: it is the hips or a skin joint."""
    return _top_is_hips(rig) or _is_joint(rig.skeleton, rig.top)


def _moves_chain(clip: Clip, rig: Rig) -> bool:
    nodes = {int(rig.skeleton.nodes[b]) for b in rig.hips_chain}
    return any(tr.node in nodes and tr.path != "weights" for tr in clip.tracks)


def _merge(old: ClipReport | None, new: ClipReport) -> ClipReport:
    if old is None:
        return new
    old.compensated += new.compensated
    old.source += f", {new.source}"
    return old


# ---------------------------------------------------------------------------- one clip
class _Extraction:
    """Extraction of one clip on one rig."""

    def __init__(self, rig: Rig, clip: Clip, options: RootMotionOptions, height: float,
                 tol: float) -> None:
        self.rig = rig
        self.children = _compensated(rig)
        self.clip = clip
        self.options = options
        self.height = height
        self.tol = tol
        self.axes = np.asarray(_AXES[options.position])
        sk = rig.skeleton
        self.node_of = {int(b): int(sk.nodes[b]) for b in range(sk.bone_count)}
        chain_nodes = {int(sk.nodes[b]) for b in rig.hips_chain}
        child_nodes = {int(sk.nodes[b]) for b in self.children}
        self.source_tracks = [tr for tr in clip.tracks if tr.path != "weights" and
                              (tr.node in chain_nodes or tr.node in child_nodes)]
        self.step = bool(self.source_tracks) and all(
            tr.interpolation == "STEP" for tr in self.source_tracks)
        self.rotates = options.rotation != "none"

    # -------------------------------------------------------------- sampling the source
    def _state(self, times: FloatArray) -> dict[str, Any]:
        """Everything the bake needs at ``times``: the top node's local TRS, the children's
        local TRS, the hips' world matrix."""
        rig = self.rig
        sk = rig.skeleton
        chain = rig.hips_chain
        bones = [int(b) for b in chain] + [k for k in self.children if k not in chain]
        t, r, s = sample_bones(sk, self.clip, bones, times)
        col = {b: i for i, b in enumerate(bones)}
        world = matrices(t[:, 0], r[:, 0], s[:, 0])
        for b in rig.hips_chain[1:]:
            i = col[int(b)]
            world = world @ matrices(t[:, i], r[:, i], s[:, i])
        kids = [col[k] for k in self.children]
        return {"top": (t[:, 0], r[:, 0], s[:, 0]), "hips_world": world,
                "kids": (t[:, kids], r[:, kids], s[:, kids])}

    def _reference(self, state: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        rig = self.rig
        if self.options.reference == "first":
            m = state["hips_world"][0]
        else:
            m = rig.skeleton.rest_world_matrices()[rig.hips]
        _, q0, _ = transform.matrix_to_trs(m)
        return m[:3, 3].copy(), q0

    def _motion(self, world: FloatArray, p0: FloatArray, q0: FloatArray
                ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Root motion ``(c (F, 3), R (F, 4), yaw (F,))`` of hips world matrices ``(F, 4, 4)``."""
        p = world[:, :3, 3]
        _, q, _ = transform.matrix_to_trs(world)
        delta = quat.mul(q, quat.conj(q0))
        yaw = twist_angle(delta)
        if self.options.rotation == "yaw":
            rot = quat.from_axis_angle(np.broadcast_to(UP, (len(yaw), 3)), yaw)
        elif self.options.rotation == "full":
            rot = quat.make_continuous(quat.normalize(delta))
        else:
            rot = np.tile(quat.IDENTITY, (len(yaw), 1))
        s = self.axes
        p0s = np.broadcast_to(p0, p.shape)
        c = s * p + (1.0 - s) * p0 - quat.rotate(rot, p0s)
        if self.options.rotation == "full" and 0 < s.sum() < 3:
            c = solve_in_place(p, p0s, rot, s, c)
        return c, rot, yaw

    def _bake(self, state: dict[str, Any], c: FloatArray, rot: FloatArray
              ) -> dict[str, Any]:
        """New local values of the top node and its children."""
        at, ar, a_s = state["top"]
        kt, kr, ks = state["kids"]
        if _top_is_hips(self.rig):  # top == hips (extras/none only): M^-1 . A
            inv = quat.conj(rot)
            new_t = quat.rotate(inv, at - c)[:, None]
            new_r = quat.mul(inv, ar)[:, None]
            return {"top": (at, ar, a_s), "kids": (new_t, new_r, a_s[:, None]),
                    "motion": (c, rot)}
        top_t = c + quat.rotate(rot, at)
        top_r = quat.mul(rot, ar)
        a = matrices(at, ar, a_s)
        m = matrices(c, rot, np.ones_like(c))
        comp = np.linalg.inv(a) @ np.linalg.inv(m) @ a  # (F, 4, 4): T^-1 M^-1 T
        lin = comp[:, :3, :3]
        if self.rotates:
            if transform.shear(lin).max() > transform.SIMILARITY_TOLERANCE:
                raise PassError(
                    f"{NAME}: the top node {self.rig.skeleton.names[self.rig.top]!r} has a "
                    "non-uniform scale; rotating it would shear its children (use --rotation "
                    "none, or --output extras)")
        cq = quat.from_matrix(lin)  # (F, 4)
        new_t = comp[:, None, :3, 3] + np.einsum("fij,fkj->fki", lin, kt)
        new_r = quat.mul(cq[:, None], kr) if self.rotates else kr
        return {"top": (top_t, top_r, a_s), "kids": (new_t, new_r, ks), "motion": (c, rot)}

    def _error(self, state_mid: dict[str, Any], baked: dict[str, Any]) -> FloatArray:
        """World error at the midpoints of consecutive baked samples (one per sub-interval)."""
        reach = self.reach
        at, ar, a_s = state_mid["top"]
        kt, kr, ks = state_mid["kids"]
        bt, br, _ = baked["kids"]
        it = lerp_mid(bt)
        ir = slerp_mid(br) if self.rotates else kr
        if _top_is_hips(self.rig):
            c, rot = baked["motion"]
            top = matrices(lerp_mid(c), slerp_mid(rot), np.ones_like(it[:, 0]))
            exact = matrices(at, ar, a_s)[:, None]
        else:
            tt, tr_, _ = baked["top"]
            top = matrices(lerp_mid(tt), slerp_mid(tr_) if self.rotates else ar, a_s)
            exact = matrices(at, ar, a_s)[:, None] @ matrices(kt, kr, ks)
        approx = top[:, None] @ matrices(it, ir, ks)
        return frame_error(exact, approx, reach).max(axis=-1)

    def _reach(self, times: FloatArray) -> FloatArray:
        """Per compensated node: how far its joints reach (scene units), at ``times``."""
        sk = self.rig.skeleton
        out = np.zeros(len(self.children))
        for block in _blocks(times):
            pose = self.clip.sample(sk, block)
            pos = sk.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]
            for i, k in enumerate(self.children):
                d = np.linalg.norm(pos[:, sk.subtree(k)] - pos[:, k:k + 1], axis=-1)
                out[i] = max(out[i], float(d.max(initial=0.0)))
        return np.maximum(REACH_MARGIN * out, 1e-3 * self.height)

    # -------------------------------------------------------------- the whole clip
    def run(self) -> tuple[Clip, ClipReport] | None:
        rig = self.rig
        sk = rig.skeleton
        clip = self.clip
        base = np.unique(np.concatenate(
            [tr.times for tr in self.source_tracks] + [np.array([clip.start, clip.end])]))
        n = np.ones(max(len(base) - 1, 0), dtype=np.int64)
        state0 = self._state(base)
        p0, q0 = self._reference(state0)
        self.reach = self._reach(base)
        limit = self.options.max_subdivisions
        while True:
            times, mids, idx = subdivide(base, n)
            state = self._state(times) if len(times) != len(base) else state0
            c, rot, yaw = self._motion(state["hips_world"], p0, q0)
            baked = self._bake(state, c, rot)
            if self.step or not len(mids):
                err_i = np.zeros(len(n))
                break
            err = self._error(self._state(mids), baked)
            err_i = np.zeros(len(n))
            np.maximum.at(err_i, idx, err)
            over = (err_i > self.tol) & (n < limit)
            if not over.any():
                break
            # error falls with the square of the sub-interval: aim for a quarter of the bound
            want = np.ceil(n * np.sqrt(err_i / (0.25 * self.tol))).astype(np.int64)
            n = np.where(over, np.clip(np.maximum(want, 2 * n), 1, limit), n)
        if np.abs(c).max(initial=0.0) <= STILL_FRACTION * self.height and \
                quat.angle(rot).max(initial=0.0) <= STILL_FRACTION:
            return None
        tracks = self._tracks(times, baked)
        new_clip = _replace_tracks(clip, tracks)
        report = ClipReport(
            name=clip.name, status="extracted", source=sk.names[rig.hips],
            root=None if self.options.output != "node" else sk.names[rig.top],
            compensated=[sk.names[k] for k in self.children], moved=self._moved(),
            output=self.options.output, duration=clip.duration, frames=len(times),
            subdivided_intervals=int((n > 1).sum()), max_subdivisions=int(n.max(initial=1)),
            bake_error=float(err_i.max(initial=0.0)),
        )
        self._travel(report, times, c, rot, yaw, p0)
        if self.options.verify:
            measure = _measure_times(clip, new_clip, self.options.rate)
            report.loop_error_before, report.loop_angle_before = self._loop_error(new_clip)
        if self.options.loop:
            carrier_nodes = set() if self.options.output != "node" else {self.node_of[rig.top]}
            new_clip = new_clip.with_tracks(
                [tr if tr.node in carrier_nodes or tr.path == "weights" else _spread_drift(tr)
                 for tr in new_clip.tracks])
        if self.options.verify:
            report.loop_error_after, report.loop_angle_after = self._loop_error(new_clip)
            report.hips_drift = self._drift(new_clip, measure, p0)
            if self.options.output == "node":
                report.max_world_error = self._world_error(new_clip, measure)
        if self.options.output == "extras":
            report.extras = self._extras(base, times, c, rot, yaw)
        return new_clip, report

    def _moved(self) -> list[str]:
        o = self.options
        out = [f"translation {o.position}"] if o.position != "none" else []
        if o.rotation != "none":
            out.append(o.rotation if o.rotation == "yaw" else "rotation")
        return out

    def _tracks(self, times: FloatArray, baked: dict[str, Any]) -> list[Track]:
        rig = self.rig
        interp = "STEP" if self.step else "LINEAR"
        out: list[Track] = []
        if self.options.output == "node" and not _top_is_hips(rig):
            tt, tr_, _ = baked["top"]
            node = self.node_of[rig.top]
            out.append(Track(node, "translation", times, tt, interp))
            if self.rotates:
                out.append(Track(node, "rotation", times, quat.make_continuous(tr_), interp))
        kt, kr, _ = baked["kids"]
        for i, k in enumerate(self.children):
            node = self.node_of[k]
            out.append(Track(node, "translation", times, kt[:, i], interp))
            if self.rotates:
                out.append(Track(node, "rotation", times, quat.make_continuous(kr[:, i]),
                                 interp))
        return out

    def _travel(self, report: ClipReport, times: FloatArray, c: FloatArray, rot: FloatArray,
                yaw: FloatArray, p0: FloatArray) -> None:
        pivot = c + quat.rotate(rot, np.broadcast_to(p0, c.shape))  # M(t) p0
        d = pivot[-1] - pivot[0]
        report.displacement = [float(v) for v in d]
        report.distance = float(np.linalg.norm(d))
        report.path_length = path_length(pivot)
        dur = float(times[-1] - times[0])
        report.average_speed = report.path_length / dur if dur > 0 else 0.0
        report.origin_distance = float(np.linalg.norm(c[-1] - c[0]))
        report.origin_path_length = path_length(c)
        report.total_turn = float(np.degrees(yaw[-1] - yaw[0]))

    # -------------------------------------------------------------- measuring the result
    def _root_space(self, clip: Clip, times: FloatArray, bones: IntArray
                    ) -> tuple[FloatArray, FloatArray]:
        """World matrices ``(F, n, 4, 4)`` of ``bones`` in ``clip`` with the root motion taken
        out (``M^-1 W``; for extras/none output the clip is in place already), and ``M``."""
        sk = self.rig.skeleton
        pose = clip.sample(sk, times)
        world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
        if self.options.output != "node" or _top_is_hips(self.rig):
            return world[:, bones], np.tile(np.eye(4), (len(times), 1, 1))
        top = self.rig.top
        at, ar, a_s = sample_bones(sk, self.clip, [top], times)
        motion = world[:, top] @ np.linalg.inv(matrices(at[:, 0], ar[:, 0], a_s[:, 0]))
        return np.linalg.inv(motion)[:, None] @ world[:, bones], motion

    def _loop_error(self, clip: Clip) -> tuple[float, float]:
        sk = self.rig.skeleton
        joints = np.asarray([b for b in sk.joint_bones() if b != self.rig.top], dtype=np.int64)
        if not len(joints):
            return 0.0, 0.0
        w, _ = self._root_space(clip, np.array([clip.start, clip.end]), joints)
        dp = float(np.linalg.norm(w[1, :, :3, 3] - w[0, :, :3, 3], axis=-1).max())
        _, r0, _ = transform.matrix_to_trs(w[0])
        _, r1, _ = transform.matrix_to_trs(w[1])
        return dp, float(np.degrees(quat.angle(r1, r0).max()))

    def _drift(self, clip: Clip, times: FloatArray, p0: FloatArray) -> float:
        out = 0.0
        for block in _blocks(times):
            w, _ = self._root_space(clip, block, np.array([self.rig.hips]))
            d = (w[:, 0, :3, 3] - p0)[:, [0, 2]]
            out = max(out, float(np.linalg.norm(d, axis=-1).max(initial=0.0)))
        return out

    def _world_error(self, clip: Clip, times: FloatArray) -> float:
        sk = self.rig.skeleton
        joints = np.asarray([b for b in sk.joint_bones() if b != self.rig.top], dtype=np.int64)
        out = 0.0
        for block in _blocks(times):
            a = self.clip.sample(sk, block)
            b = clip.sample(sk, block)
            wa = sk.world_matrices(a.translation, a.rotation, a.scale)[:, joints, :3, 3]
            wb = sk.world_matrices(b.translation, b.rotation, b.scale)[:, joints, :3, 3]
            out = max(out, float(np.linalg.norm(wa - wb, axis=-1).max(initial=0.0)))
        return out

    def _extras(self, base: FloatArray, times: FloatArray, c: FloatArray, rot: FloatArray,
                yaw: FloatArray) -> dict[str, Any]:
        pick = np.searchsorted(times, base)
        ct, ry, yw = c[pick], rot[pick], yaw[pick]
        delta = np.concatenate([np.zeros((1, 3)), np.diff(ct, axis=0)])
        if len(base) > 1:
            vel = np.gradient(ct, base, axis=0)
            yaw_rate = np.gradient(yw, base)
        else:
            vel, yaw_rate = np.zeros_like(ct), np.zeros_like(yw)
        sk = self.rig.skeleton
        out: dict[str, Any] = {
            "version": 1,
            "source": sk.names[self.rig.hips],
            "position": self.options.position,
            "rotation": self.options.rotation,
            "reference": self.options.reference,
            "units": "translation, delta: scene units; velocity: scene units/s; "
                     "yaw: rad about +Y; yawRate: rad/s; times: s",
            "times": _floats(base),
            "translation": _floats(ct),
            "yaw": _floats(yw),
            "delta": _floats(delta),
            "velocity": _floats(vel),
            "yawRate": _floats(yaw_rate),
        }
        if self.options.rotation == "full":
            out["quaternion"] = _floats(ry)
        return out


def _floats(a: FloatArray) -> list[Any]:
    return np.asarray(a, dtype=np.float64).tolist()


def _blocks(times: FloatArray) -> list[FloatArray]:
    return [times[i:i + _BLOCK] for i in range(0, len(times), _BLOCK)] or [times]


def _measure_times(clip: Clip, new_clip: Clip, rate: float) -> FloatArray:
    return np.unique(np.concatenate([clip.key_times(), new_clip.key_times(),
                                     uniform_times(clip.start, clip.end, rate)]))


def _replace_tracks(clip: Clip, tracks: list[Track]) -> Clip:
    """``clip`` with ``tracks`` in place of its tracks on the same (node, path), in order."""
    new = {(t.node, t.path): t for t in tracks}
    out = []
    for tr in clip.tracks:
        out.append(new.pop((tr.node, tr.path), tr))
    out += [t for t in tracks if (t.node, t.path) in new]
    return clip.with_tracks(out)


# ---------------------------------------------------------------------------- loop
def _spread_drift(tr: Track) -> Track:
    """``tr`` with its last-minus-first difference spread linearly over its keys.

    Translation and scale subtract ``(last - first) * u`` (exact for LINEAR and STEP; CUBICSPLINE
    tangents lose the slope ``(last - first) / span``); rotations are multiplied on the right by
    ``(last^-1 first)^u`` (values and tangents). ``u`` runs 0..1 over the track's key span.
    """
    if tr.key_count < 2 or tr.end <= tr.start:
        return tr
    u = (tr.times - tr.start) / (tr.end - tr.start)
    cubic = tr.interpolation == "CUBICSPLINE"
    keys = tr.key_values
    first, last = keys[0], keys[-1]
    if tr.path == "rotation":
        d = quat.ensure_positive_w(quat.mul(quat.conj(quat.normalize(last)),
                                            quat.normalize(first)))
        ang = quat.angle(d)
        if ang <= 0.0:
            return tr
        axis = d[:3] / np.linalg.norm(d[:3])
        corr = quat.from_axis_angle(np.broadcast_to(axis, (len(u), 3)), u * ang)  # (K, 4)
        if cubic:
            values = quat.mul(tr.values, corr[:, None])
        else:
            values = quat.mul(tr.values, corr)
    else:
        diff = last - first
        if not np.any(diff):
            return tr
        if cubic:
            values = tr.values.copy()
            values[:, 1] -= diff * u[:, None]
            slope = diff / (tr.end - tr.start)
            values[:, 0] -= slope
            values[:, 2] -= slope
        else:
            values = tr.values - diff * u[:, None]
    return Track(tr.node, tr.path, tr.times, values, tr.interpolation, tr.output_format)


__all__ = [
    "EXTRAS_KEY",
    "NAME",
    "OUTPUTS",
    "POSITION_MODES",
    "REFERENCES",
    "ROTATION_MODES",
    "ClipReport",
    "RootMotionOptions",
    "RootMotionReport",
    "root_motion",
    "run",
    "twist_angle",
]


# ---------------------------------------------------------------------------- command hooks
COMMAND_HELP = """Extract root motion: the hips' ground-plane travel and yaw move to a root node.

Unity's "Bake Into Pose" and ozz-animation's motion extractor, offline, on glTF: the rig's
top node (e.g. Armature) gets the travel and the turn, the hips keep only the in-place
remainder, and with --output node every joint stays where it was in world space. Exit 1
when the rig has no recognisable hips, its top node cannot carry the motion, or a named clip
does not move the hips; exit 2 for an unknown clip or bone. Nothing is written on error.
"""
PLOT = "animtool.before_after:root_motion_png"


def report_lines(data: dict[str, Any]) -> list[str]:
    """The command's text report of :meth:`RootMotionReport.as_dict` (plus input/output)."""
    o = data["options"]
    lines = [
        f"{data['input']} -> {data['output']}",
        f"moved translation {o['position']}, rotation {o['rotation']} against the "
        f"{o['reference']} pose, output {o['output']}{', looped' if o['loop'] else ''} "
        f"(rig height {data['rig_height']:.4g} scene units)",
    ]
    clips = data["clips"]
    width = max([4, *(len(c["name"]) for c in clips)])
    lines.append(f"  {'clip':<{width}}  {'distance':>9}  {'path':>9}  {'speed/s':>9}  "
                 f"{'turn deg':>8}  {'hips drift':>10}  {'world err':>9}  {'loop err':>9}  "
                 f"{'keys':>12}  root")
    for c in clips:
        if c["status"] != "extracted":
            lines.append(f"  {c['name']:<{width}}  skipped: {c['reason']}")
            continue
        err = "-" if c["max_world_error"] is None else f"{c['max_world_error']:.3g}"
        keys = f"{c['keys_before']}->{c['keys_after']}"
        where = c["root"] if c["root"] is not None else f"({c['output']})"
        lines.append(
            f"  {c['name']:<{width}}  {c['distance']:9.4g}  {c['path_length']:9.4g}  "
            f"{c['average_speed']:9.4g}  {c['total_turn']:8.2f}  {c['hips_drift']:10.3g}  "
            f"{err:>9}  {c['loop_error_after']:9.3g}  {keys:>12}  {where} <- {c['source']}"
        )
    return lines


def summarize(d: dict[str, Any]) -> dict[str, Any]:
    """The few figures a batch report keeps of a root_motion report."""
    clips = d.get("clips", [])
    done = [c for c in clips if c.get("status") == "extracted"]
    errors = [c["max_world_error"] for c in done if c.get("max_world_error") is not None]
    return {
        "clips": len(clips),
        "extracted": len(done),
        "skipped": len(clips) - len(done),
        "distance": max((c["distance"] for c in done), default=0.0),
        "max_world_error": max(errors, default=None),
    }


def describe(s: dict[str, Any]) -> str:
    """One line of :func:`summarize`'s figures."""
    err = "" if s["max_world_error"] is None else f", world error {s['max_world_error']:.3g}"
    return (f"{s['extracted']} of {s['clips']} clips extracted, longest travel "
            f"{s['distance']:.4g}{err}")
