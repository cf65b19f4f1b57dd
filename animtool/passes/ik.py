"""ik: bake a reach into a clip: a chain of bones turns so its effector lands on a target.

Result: ``animtool ik walk.glb -o out.glb --clip Walk --effector LeftHand --target 0.4,1.3,0.5``
-> during the window the left hand is on the target (within 1e-5 x rig height), the arm chain
turned by two-bone or CCD IK, blended in and out; nothing else moves.

**Lossy by design** inside the window (the chain's rotations change; that is the point);
**lossless** outside it: the changed rotation tracks keep their own keys there (LINEAR and STEP
tracks are spliced, so playback outside the window is the input's, within float32 storage).
CUBICSPLINE chain tracks are resampled to LINEAR at ``rate`` Hz over the whole clip
(reported as ``resampled``).

How, for the one clip named (vectorised over frames; Python loops only over chain joints):

1. **Chain**: the ``chain_length`` bones above the effector (default 2), or every bone from
   ``root`` down to the effector's parent. Each must have a uniform scale (IK turns bones; a
   non-uniform scale would shear them) - the pass says so otherwise.
2. **Frames**: the clip's key times inside the window ``[start, end]``, a grid at ``rate`` Hz
   (default 30) and the window's and blends' edges.
3. **Target** per frame, in world space: a fixed point, a node's world position (animated by
   the same clip), or a track of (time, point) keys, interpolated linearly and held at its ends.
4. **Solve** in the chain root's parent space (exact under any parent transform, armature
   scales included): :func:`animtool.core.ik.two_bone` (pole, softening; the knee bends in its
   animated plane, about its animated bend axis where the input leg is straight) or
   :func:`animtool.core.ik.ccd` (optional ``max_angle`` per joint from the input or rest pose).
5. **Blend**: weight ``weight`` on ``[start + blend, end - blend]``, eased (smoothstep) from 0
   over the first and last ``blend`` seconds of the window (as look-at does); the rotations are
   slerped from the input. With ``blend`` 0 the reach starts and stops within the key interval
   before ``start`` and after ``end`` (LINEAR playback cannot jump). ``effector_rotation``
   ``world`` keeps the effector's animated world rotation (a planted foot, a hand on a rail);
   ``local`` lets it turn with the chain.
6. **Bake** the chain's rotation tracks (and the effector's with ``world``).

The report gives the chain, the window, frames solved, how many reached the target, residuals
(world space, scene units, and as a fraction of the chain length), CCD sweeps, solve speed and
key counts.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import ik, quat
from animtool.core import target_options as targets
from animtool.core.asset import Asset
from animtool.core.chain import (
    Chain,
    ChainFrames,
    chain_frames,
    chain_problems,
    keep_world_rotation,
    scale_problem,
    similar_hint,
)
from animtool.core.clip import (
    Clip,
    Track,
    distinct_mask,
    distinct_times,
    replace_tracks,
    uniform_times,
)
from animtool.core.rig import skeleton_height
from animtool.core.skeleton import Skeleton
from animtool.core.target import TargetTrack, target_points
from animtool.errors import PassError, UsageError
from animtool.options import option
from animtool.units import Length

NAME = "ik"

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

SOLVERS = ("auto", "two-bone", "ccd")
EFFECTOR_ROTATIONS = ("local", "world")
LIMIT_REFERENCES = ("input", "rest")
DEFAULT_CHAIN_LENGTH = 2  # bones turned above the effector (upper arm + forearm, thigh + shin)
DEFAULT_TOLERANCE = Length(1e-5, relative=True)  # 1e-5 x rig height: 18 um on a 1.8 m rig
DEFAULT_RATE = 30.0  # Hz, the grid solved inside the window besides the clip's keys


# ---------------------------------------------------------------------------- options


@dataclass(frozen=True)
class IKOptions:
    """Settings of the ik pass.

    Attributes:
        clip: the clip to change.
        effector: the bone that reaches (a hand, a foot, a tail tip).
        target: a fixed world-space point, scene units; or
        target_node: a node whose world position (animated by this clip) is the target; or
        target_track: a :class:`~animtool.passes.look_at.TargetTrack` of world-space points
            over time (linear, held at its ends; the type look-at uses).
        chain_length: bones turned above the effector (default 2); or
        root: the topmost bone turned (every bone from it down to the effector's parent).
        solver: ``two-bone``, ``ccd``, or ``auto`` (default: two-bone for 2-bone chains).
        max_angle: CCD only: each chain bone turns at most this many radians from its
            ``limit_reference`` pose.
        limit_reference: the pose ``max_angle`` is measured from: ``input`` (the animated
            pose, default) or ``rest``.
        weight: how much of the reach is applied on ``[start, end]``, in [0, 1] (default 1).
        start, end: seconds, the window of the reach (default: the whole clip).
        blend: seconds of easing in after ``start`` and out before ``end`` (smoothstep,
            default 0), at most half the window.
        pole: two-bone only: world-space direction the middle joint (knee, elbow) bends
            toward; ``None`` keeps the bend plane of the animation.
        soften: two-bone only: fraction of the chain's reach where softening starts, (0, 1]
            (default 1: off; 0.97 eases the knee straight instead of popping).
        effector_rotation: ``local`` (default: the effector turns with the chain) or
            ``world`` (it keeps its animated world rotation).
        max_iterations: CCD sweeps at most (default 16).
        tolerance: a frame reaches when the effector ends this close to the target (default
            1e-5 x rig height).
        rate: Hz of the grid solved in the window, besides the clip's keys (default 30).
    """

    clip: str = option("", required=True, metavar="NAME", toml_default=None, example="Idle",
                       help="The clip to change.")
    effector: str = option("", required=True, metavar="BONE", toml_default=None,
                           example="LeftHand",
                           help="The bone that reaches: a hand, a foot, a tail tip.")
    target: tuple[float, float, float] | None = targets.point("reach", [0.45, 1.2, 0.3])
    target_node: str | None = targets.node("reach")
    target_track: TargetTrack | None = targets.track("reach")
    chain_length: int | None = option(
        None, minimum=1, metavar="N", exclusive="chain", example=2,
        default_text=f"{DEFAULT_CHAIN_LENGTH}, e.g. upper arm and forearm",
        help="Bones turned above the effector.")
    root: str | None = option(
        None, metavar="BONE", exclusive="chain", default_text="see chain_length",
        example="LeftArm", help="The topmost bone turned: the chain is every bone from it down "
        "to the effector's parent (instead of chain_length).")
    solver: str = option(
        "auto", choices=SOLVERS, help="two-bone (analytic, pole, softening), ccd (any length, "
        "limits), or auto: two-bone for 2-bone chains, else ccd.")
    max_angle: float | None = option(  # rad
        None, unit="degrees", minimum=0.0, min_open=True, maximum=180.0,
        default_text="no limit", example=45.0, to_field=math.radians,
        help="CCD: each chain bone turns at most this many degrees from its limit_from pose.")
    limit_reference: str = option(
        "input", key="limit_from", choices=LIMIT_REFERENCES,
        help="What max_angle is measured from: the animated pose or the rest pose.")
    weight: float = option(1.0, minimum=0.0, maximum=1.0, metavar="W",
                           help="How much of the reach is applied.")
    start: float | None = option(None, unit="s", default_text="the clip's start", example=0.5,
                                 help="Where the reach starts, within the clip.")
    end: float | None = option(None, unit="s", default_text="the clip's end", example=1.5,
                               help="Where the reach ends, within the clip.")
    blend: float = option(
        0.0, unit="s", minimum=0.0, range_note=">= 0, at most half the window",
        help="Seconds of smoothstep easing in after start and out before end.")
    pole: tuple[float, float, float] | None = option(  # world direction
        None, default_text="where the animation bends it", example=[0.0, 0.0, 1.0],
        help="two-bone: world direction [x, y, z] the knee or elbow bends toward.")
    soften: float = option(  # fraction of the reach
        1.0, minimum=0.0, min_open=True, maximum=1.0, metavar="R",
        help="two-bone: fraction of the chain's reach where softening starts; below 1 the knee "
        "eases straight instead of popping (0.97 is typical).")
    effector_rotation: str = option(
        "local", choices=EFFECTOR_ROTATIONS, help="local: the effector turns with the chain; "
        "world: it keeps its animated world rotation.")
    max_iterations: int = option(ik.DEFAULT_MAX_ITERATIONS, key="iterations", minimum=1,
                                 help="CCD sweeps at most.")
    tolerance: Length = option(
        DEFAULT_TOLERANCE, help="A frame reaches its target within this distance (0.001% = "
        "1e-5 x rig height).")
    rate: float = option(DEFAULT_RATE, unit="Hz", minimum=0.0, min_open=True,  # Hz
                         help="Grid solved in the window, besides the clip's own keys.")

    def problems(self) -> list[str]:
        """Every reason these options cannot be used (empty when they are fine)."""
        out: list[str] = []
        if not (isinstance(self.clip, str) and self.clip):
            out.append(f"clip: expected a clip name, got {self.clip!r}")
        if not (isinstance(self.effector, str) and self.effector):
            out.append(f"effector: expected a bone name, got {self.effector!r}")
        given = [n for n, v in (("target", self.target), ("target_node", self.target_node),
                                ("target_track", self.target_track)) if v is not None]
        if len(given) != 1:
            out.append("expected exactly one of target, target_node and target_track, got "
                       + (", ".join(given) if given else "none"))
        if self.target is not None and not _finite_vector(self.target):
            out.append(f"target: expected 3 finite numbers, got {self.target!r}")
        if self.target_node is not None and not (isinstance(self.target_node, str)
                                                 and self.target_node):
            out.append(f"target_node: expected a node name, got {self.target_node!r}")
        if self.target_track is not None:
            out += self.target_track.problems()
        if self.chain_length is not None and self.root is not None:
            out.append("chain_length and root both given: name the chain one way")
        if self.chain_length is not None and (isinstance(self.chain_length, bool) or not
                                              isinstance(self.chain_length, int | np.integer)
                                              or self.chain_length < 1):
            out.append(f"chain_length: expected an integer >= 1, got {self.chain_length!r}")
        if self.root is not None and not (isinstance(self.root, str) and self.root):
            out.append(f"root: expected a bone name, got {self.root!r}")
        if self.solver not in SOLVERS:
            out.append(f"solver: expected one of {', '.join(SOLVERS)}, got {self.solver!r}")
        if self.solver == "two-bone" and self.chain_length not in (None, 2):
            out.append(f"solver two-bone: expected a chain of 2 bones, got chain_length "
                       f"{self.chain_length}")
        if self.max_angle is not None:
            if not (_number(self.max_angle) and 0.0 < self.max_angle <= math.pi):
                out.append(f"max_angle: expected 0 < max_angle <= 180 degrees, got "
                           f"{_degrees(self.max_angle)}")
            if self.solver == "two-bone":
                out.append("max_angle: joint limits need the ccd solver, got two-bone")
        if self.limit_reference not in LIMIT_REFERENCES:
            out.append(f"limit_reference: expected one of {', '.join(LIMIT_REFERENCES)}, "
                       f"got {self.limit_reference!r}")
        if not (_number(self.weight) and 0.0 <= self.weight <= 1.0):
            out.append(f"weight: expected a number in [0, 1], got {self.weight!r}")
        for name in ("start", "end"):
            v = getattr(self, name)
            if v is not None and not _number(v):
                out.append(f"{name}: expected a finite number of seconds, got {v!r}")
        if _number(self.start) and _number(self.end) and self.start > self.end:
            out.append(f"start ({self.start:g} s) is after end ({self.end:g} s)")
        if not (_number(self.blend) and self.blend >= 0.0):
            out.append(f"blend: expected seconds >= 0, got {self.blend!r}")
        if self.pole is not None:
            if not _finite_vector(self.pole) or not np.linalg.norm(self.pole) > 0:
                out.append(f"pole: expected a non-zero direction of 3 finite numbers, "
                           f"got {self.pole!r}")
            if self.solver == "ccd":
                out.append("pole: a pole vector needs the two-bone solver, got ccd")
        if not (_number(self.soften) and 0.0 < self.soften <= 1.0):
            out.append(f"soften: expected a fraction in (0, 1], got {self.soften!r}")
        elif self.soften < 1.0 and self.solver == "ccd":
            out.append("soften: softening needs the two-bone solver, got ccd")
        if self.effector_rotation not in EFFECTOR_ROTATIONS:
            out.append(f"effector_rotation: expected one of {', '.join(EFFECTOR_ROTATIONS)}, "
                       f"got {self.effector_rotation!r}")
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations,
                                                                   int | np.integer) \
                or self.max_iterations < 1:
            out.append(f"max_iterations: expected an integer >= 1, got {self.max_iterations!r}")
        tol = self.tolerance
        if not isinstance(tol, Length) or not (tol.value > 0 and math.isfinite(tol.value)):
            out.append(f"tolerance: expected a positive length, got {tol}")
        if not (_number(self.rate) and self.rate > 0):
            out.append(f"rate: expected a positive number of Hz, got {self.rate!r}")
        return out


def _number(v: Any) -> bool:
    return isinstance(v, int | float | np.floating | np.integer) and not isinstance(v, bool) \
        and math.isfinite(float(v))


def _finite_vector(v: Any) -> bool:
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return a.shape == (3,) and bool(np.all(np.isfinite(a)))


def _degrees(v: Any) -> str:
    return f"{math.degrees(v):g}" if _number(v) else repr(v)


# ---------------------------------------------------------------------------- report
@dataclass
class IKReport:
    """What ik did. Lengths in scene units, times in seconds.

    ``residual_*`` are world-space distances from the effector to the target over the frames
    where the reach holds fully (weight 1 on ``[start, end]``; all solved frames when the weight
    is below 1, measured on the solve); ``*_relative`` divides by the chain's rest length.
    ``reached``: frames within ``tolerance``; ``unreachable``: frames whose target lies beyond
    the chain's reach. ``frames_per_second``: the solve alone.
    """

    clip: str
    effector: str
    chain: list[str]
    solver: str
    target: str
    window: list[float]
    blend: float
    weight: float
    rig_height: float
    tolerance: float
    chain_length: float
    frames: int = 0
    reached: int = 0
    unreachable: int = 0
    residual_max: float = 0.0
    residual_mean: float = 0.0
    residual_p99: float = 0.0
    residual_max_relative: float = 0.0
    iterations_mean: float = 0.0
    iterations_max: int = 0
    solve_seconds: float = 0.0
    frames_per_second: float = 0.0
    seconds: float = 0.0
    keys_before: int = 0
    keys_after: int = 0
    changed: list[str] = field(default_factory=list)
    resampled: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def ik_pass(asset: Asset, options: IKOptions) -> Asset:
    """The asset with the reach baked in (see :func:`run` for the report)."""
    return run(asset, options)[0]


# ---------------------------------------------------------------------------- shared helpers
def smooth_window(times: FloatArray, start: float, end: float, blend: float) -> FloatArray:
    """``(F,)`` weights: 0 outside ``[start, end]``, smoothstep up over the first ``blend``
    seconds and down over the last, 1 between."""
    inside = (times >= start) & (times <= end)
    if blend <= 0:
        return inside.astype(np.float64)
    x = np.clip(np.minimum(times - start, end - times) / blend, 0.0, 1.0)
    return np.where(inside, x * x * (3.0 - 2.0 * x), 0.0)


def splice_rotation_track(clip: Clip, sk: Skeleton, bone: int, times: FloatArray,
                          values: FloatArray, span: tuple[float, float], rate: float
                          ) -> tuple[Track, bool]:
    """The rotation track of ``bone`` holding ``values`` ``(F, 4)`` at ``times`` on ``span``
    and the input elsewhere. Returns ``(track, resampled)``.

    LINEAR and STEP tracks (and bones without one) keep their own keys outside ``span``: the
    result plays exactly as the input there. CUBICSPLINE tracks are resampled to LINEAR at
    ``rate`` Hz over the whole clip (``resampled`` True).
    """
    node = int(sk.nodes[bone])
    old = clip.track(node, "rotation")
    lo, hi = span
    if old is not None and old.interpolation == "CUBICSPLINE":
        grid = distinct_times(np.concatenate([uniform_times(clip.start, clip.end, rate),
                                              old.times, times]))
        vals = old.sample(grid)
        inside = (grid >= lo) & (grid <= hi)
        vals[inside] = _interp_rotations(times, values, grid[inside])
        return Track(node, "rotation", grid, quat.make_continuous(vals),
                     "LINEAR", old.output_format), True
    interp = old.interpolation if old is not None else "LINEAR"
    if old is None:
        rest = sk.rest_rotation[bone]
        before_t = np.array([clip.start]) if clip.start < lo else np.zeros(0)
        after_t = np.array([clip.end]) if clip.end > hi else np.zeros(0)
        bt, bv = before_t, np.repeat(rest[None], len(before_t), axis=0)
        at, av = after_t, np.repeat(rest[None], len(after_t), axis=0)
        fmt = None
    else:
        keep_b = old.times < lo
        keep_a = old.times > hi
        bt, bv = old.times[keep_b], old.values[keep_b]
        at, av = old.times[keep_a], old.values[keep_a]
        fmt = old.output_format
    t = np.concatenate([bt, times, at])
    v = np.concatenate([bv, values, av])
    keep = distinct_mask(t)  # a kept input key a hair from the window's edge
    t, v = t[keep], quat.make_continuous(v[keep])
    if fmt is None:
        return Track(node, "rotation", t, v, interp), False
    return Track(node, "rotation", t, v, interp, fmt), False


def _interp_rotations(times: FloatArray, values: FloatArray, at: FloatArray) -> FloatArray:
    if len(times) == 1:
        return np.repeat(values, len(at), axis=0)
    i = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 2)
    u = np.clip((at - times[i]) / np.maximum(times[i + 1] - times[i], 1e-300), 0.0, 1.0)
    return quat.slerp(values[i], values[i + 1], u)


# ---------------------------------------------------------------------------- the pass
def run(asset: Asset, options: IKOptions) -> tuple[Asset, IKReport]:
    """Bake the reach of ``options`` into its clip; returns the new asset and the report.

    Raises UsageError listing every reason when options, clip, bones or chain are unusable,
    and PassError when the chain cannot be turned (a non-uniform scale on it).

    Stages: check; the window and its frames; the chain's solver inputs and the target per
    frame; solve and blend (lossy inside the window); splice the tracks (lossless outside).
    """
    began = time.perf_counter()
    clip, chain, target_bone = _checked(asset, options)
    sk = asset.scene
    start, end, blend = _window(clip, options)
    times = _solve_times(clip, options, start, end, blend)
    pose = clip.sample(sk, times)
    problem = scale_problem(chain, pose)
    if problem is not None:
        raise PassError(f"{NAME}: {problem}")
    world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    frames = chain_frames(chain, pose, world)
    target_world = target_points(
        times, options.target, None if target_bone is None else world[:, target_bone, :3, 3],
        options.target_track)
    height = skeleton_height(asset, int(sk.nodes[chain.effector]))
    tol_world = options.tolerance.resolve(height)
    n = len(chain.joints)
    solver = options.solver if options.solver != "auto" else ("two-bone" if n == 2 else "ccd")
    weights = options.weight * smooth_window(times, start, end, blend)
    tick = time.perf_counter()
    reference = None
    if options.limit_reference == "rest":
        reference = chain.skeleton.rest_rotation[chain.joints]
    result = solve(frames, target_world, solver, options, tol_world, reference)
    solve_seconds = time.perf_counter() - tick
    rotations = ik.blend(frames.rotations, result.rotations, weights)
    new_clip, changed, resampled = _splice(clip, chain, options, frames, times, rotations)
    report = IKReport(
        clip=clip.name, effector=sk.names[chain.effector], chain=chain.names, solver=solver,
        target=_target_label(options), window=[start, end], blend=blend,
        weight=float(options.weight), rig_height=height, tolerance=tol_world,
        chain_length=chain.rest_length(), frames=len(times), solve_seconds=solve_seconds,
        frames_per_second=len(times) / solve_seconds if solve_seconds > 0 else 0.0,
        keys_before=sum(t.key_count for t in clip.tracks),
        keys_after=sum(t.key_count for t in new_clip.tracks),
        changed=changed, resampled=resampled)
    _residuals(report, options, frames, result, target_world, weights)
    out = asset.replace_clip(clip.name, new_clip)
    report.seconds = time.perf_counter() - began
    return out, report


def _checked(asset: Asset, options: IKOptions) -> tuple[Clip, Chain, int | None]:
    """The clip, the chain and the target node's bone; UsageError listing every reason."""
    usage = options.problems()
    sk = asset.scene
    clip = None
    if isinstance(options.clip, str) and options.clip:
        clip = next((c for c in asset.clips if c.name == options.clip), None)
        if clip is None:
            have = ", ".join(repr(c.name) for c in asset.clips) or "none"
            usage.append(f"no clip named {options.clip!r}; the asset has {have}")
    chain = None
    if isinstance(options.effector, str) and options.effector and \
            (options.root is None or isinstance(options.root, str)):
        length = options.chain_length if isinstance(options.chain_length, int) else None
        chain, why = chain_problems(sk, options.effector, options.root,
                                    DEFAULT_CHAIN_LENGTH if length is None else length)
        usage += why
    if chain is not None:
        n = len(chain.joints)
        if options.solver == "two-bone" and n != 2:
            usage.append(f"solver two-bone: expected a chain of 2 bones, got {n} "
                         f"({', '.join(chain.names)})")
    target_bone = None
    if isinstance(options.target_node, str) and options.target_node:
        target_bone = sk.get(options.target_node)
        if target_bone is None:
            usage.append(f"no node named {options.target_node!r}"
                         f"{similar_hint(sk, options.target_node)}")
        elif chain is not None and _below(sk, target_bone, int(chain.joints[0])):
            usage.append(f"target node {options.target_node!r} moves with the chain (it is "
                         f"below {sk.names[chain.joints[0]]!r}): pick a node outside it")
    if clip is not None:
        for name in ("start", "end"):
            v = getattr(options, name)
            if _number(v) and not (clip.start - 1e-9 <= v <= clip.end + 1e-9):
                usage.append(f"{name} {v:g} s is outside the clip {clip.name!r} "
                             f"[{clip.start:g}, {clip.end:g}] s")
    if usage or clip is None or chain is None:
        raise UsageError(f"{NAME}: " + "; ".join(usage))
    return clip, chain, target_bone


def _window(clip: Clip, options: IKOptions) -> tuple[float, float, float]:
    """``(start, end, blend)`` seconds; UsageError when the blends do not fit the window."""
    start = clip.start if options.start is None else float(options.start)
    end = clip.end if options.end is None else float(options.end)
    blend = float(options.blend)
    if 2.0 * blend > end - start + 1e-12:
        raise UsageError(f"{NAME}: blend {blend:g} s is longer than half the window "
                         f"[{start:g}, {end:g}] s (it eases in after start and out before end)")
    return start, end, blend


def _target_label(options: IKOptions) -> str:
    if options.target is not None:
        return f"point {list(map(float, options.target))}"
    if options.target_node is not None:
        return f"node {options.target_node!r}"
    assert options.target_track is not None  # problems() guarantees one of the three
    return f"track of {len(options.target_track.times)} points"


def _splice(clip: Clip, chain: Chain, options: IKOptions, frames: ChainFrames,
            times: FloatArray, rotations: FloatArray) -> tuple[Clip, list[str], list[str]]:
    """The clip with the chain's (and with ``world``, the effector's) rotation tracks holding
    ``rotations`` ``(F, n, 4)`` over ``times``; the bones changed and those resampled."""
    sk = chain.skeleton
    new_tracks: list[Track] = []
    resampled: list[str] = []
    span = (float(times[0]), float(times[-1]))
    bones = [(int(b), rotations[:, k]) for k, b in enumerate(chain.joints)]
    if options.effector_rotation == "world":
        bones.append((chain.effector, keep_world_rotation(frames, rotations)))
    for bone, values in bones:
        track, res = splice_rotation_track(clip, sk, bone, times, values, span, options.rate)
        new_tracks.append(track)
        if res:
            resampled.append(sk.names[bone])
    return replace_tracks(clip, new_tracks), [sk.names[b] for b, _ in bones], resampled


def _residuals(report: IKReport, options: IKOptions, frames: ChainFrames,
               result: ik.IKResult, target_world: FloatArray, weights: FloatArray) -> None:
    """Fill the report's reach figures: residuals (world, where the reach holds fully),
    frames reached and unreachable, CCD sweeps."""
    residual = np.linalg.norm(frames.effector_world(result.rotations) - target_world, axis=-1)
    full = weights >= options.weight - 1e-12 if options.weight > 0 else weights >= 0
    held = residual[full] if full.any() else residual
    reach_now = ik.chain_length(frames.offsets)
    dist = np.linalg.norm(frames.to_local(target_world) - frames.root, axis=-1)
    report.reached = int((residual <= report.tolerance).sum())
    report.unreachable = int((dist > reach_now * (1.0 + 1e-9)).sum())
    report.residual_max = float(held.max())
    report.residual_mean = float(held.mean())
    report.residual_p99 = float(np.percentile(held, 99))
    report.residual_max_relative = float(held.max() / report.chain_length) \
        if report.chain_length > 0 else 0.0
    report.iterations_mean = float(result.iterations.mean())
    report.iterations_max = int(result.iterations.max())


def _below(sk: Skeleton, bone: int, top: int) -> bool:
    sub = sk.subtree(top)
    return sub.start <= bone < sub.stop


def _solve_times(clip: Clip, options: IKOptions, lo: float, hi: float,
                 blend: float) -> FloatArray:
    keys = clip.key_times()
    keys = keys[(keys >= lo) & (keys <= hi)]
    edges = np.array([lo, hi, lo + blend, hi - blend])
    if options.target_track is not None:
        tk = options.target_track.times
        edges = np.concatenate([edges, tk[(tk >= lo) & (tk <= hi)]])
    fixed = np.unique(np.concatenate([keys, edges]))
    grid = uniform_times(lo, hi, options.rate)
    if len(fixed):  # grid points within a quarter step of a key or an edge add nothing
        i = np.clip(np.searchsorted(fixed, grid), 1, len(fixed) - 1) if len(fixed) > 1 else \
            np.zeros(len(grid), dtype=np.int64)
        near = np.minimum(np.abs(grid - fixed[i]), np.abs(grid - fixed[np.maximum(i - 1, 0)]))
        grid = grid[near > 0.25 / options.rate]
    return distinct_times(np.concatenate([fixed, grid]))


def solve(frames: ChainFrames, target_world: FloatArray, solver: str, options: IKOptions,
          tolerance: float, rest: FloatArray | None = None) -> ik.IKResult:
    """Run the chosen solver on ``frames`` for world-space targets (see :func:`run`);
    ``rest`` ``(n, 4)``: the chain's rest rotations, the limits' reference for ``rest``."""
    target = frames.to_local(target_world)
    # the world tolerance in the parent's space (exact for uniform parent scales)
    scale = np.cbrt(np.abs(np.linalg.det(frames.parent_inverse[:, :3, :3])))
    tol = tolerance * scale
    if solver == "two-bone":
        pole = None
        if options.pole is not None:
            pole = frames.direction_to_local(np.asarray(options.pole, dtype=np.float64))
        return ik.two_bone(frames.rotations, frames.offsets, frames.root, target, pole=pole,
                           mid_axis=frames.bend_axes(), soften=float(options.soften),
                           tolerance=tol)
    limits = None
    reference = None
    if options.max_angle is not None:
        limits = [ik.AngleLimit(float(options.max_angle))] * frames.rotations.shape[1]
        reference = frames.rotations if options.limit_reference == "input" else rest
    return ik.ccd(frames.rotations, frames.offsets, frames.root, target, limits=limits,
                  reference=reference, max_iterations=int(options.max_iterations),
                  tolerance=tol)


__all__ = [
    "DEFAULT_CHAIN_LENGTH",
    "DEFAULT_RATE",
    "DEFAULT_TOLERANCE",
    "EFFECTOR_ROTATIONS",
    "LIMIT_REFERENCES",
    "NAME",
    "SOLVERS",
    "Chain",
    "IKOptions",
    "IKReport",
    "TargetTrack",  # re-exported from core.target: one target-track type for ik and look_at
    "ik_pass",
    "run",
]


# ---------------------------------------------------------------------------- option forms
# ---------------------------------------------------------------------------- command hooks
COMMAND_HELP = """Bake a reach into a clip: the effector lands on a target, the bones above it
turned by inverse kinematics (analytic two-bone with a pole vector and softening, or CCD with angle
limits), blended in and out.

Only the chain's rotation channels change (and the effector's with --effector-rotation
world), and only inside the window: outside it playback is exactly the input's. Exit 2 for
bad options, an unknown clip, bone or node, a chain that is not a parent line, an effector
outside the chain, or an unreadable target track; exit 1 when a chain bone has a
non-uniform scale. Nothing is written on error.
"""


def report_lines(d: dict[str, Any]) -> list[str]:
    """The command's text report of :meth:`IKReport.as_dict` (plus input/output)."""
    rel = d["residual_max_relative"]
    return [
        f"{d['input']} -> {d['output']}",
        f"clip {d['clip']!r}: {d['effector']} reaches {d['target']} with {d['solver']} on "
        f"{' > '.join(d['chain'])} (chain {d['chain_length']:.4g} scene units), window "
        f"{d['window'][0]:g}-{d['window'][1]:g} s, blend {d['blend']:g} s, weight "
        f"{d['weight']:g}",
        f"  reached {d['reached']} of {d['frames']} frames ({d['unreachable']} out of reach); "
        f"residual max {d['residual_max']:.3g} (x{rel:.2g} of the chain), mean "
        f"{d['residual_mean']:.3g}, p99 {d['residual_p99']:.3g} scene units",
        f"  changed {', '.join(d['changed'])}"
        + (f" (resampled {', '.join(d['resampled'])})" if d["resampled"] else "")
        + f"; keys {d['keys_before']} -> {d['keys_after']}; solved in "
        f"{d['solve_seconds'] * 1e3:.1f} ms ({d['frames_per_second']:,.0f} frames/s, "
        f"{d['iterations_max']} sweeps at most)",
    ]
