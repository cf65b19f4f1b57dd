"""loop: make a clip loop seamlessly (last pose meets the first in pose and velocity).

``animtool loop walk.glb -o out.glb --clip Walk --blend 0.2`` corrects the seam; with
``--detect`` the best loop range inside a long take is found first (lowest pose and velocity
mismatch, see :func:`animtool.core.loop.detect_loop`) and the clip is cut to it (exactly, as
the clip pass cuts) before the seam is corrected.

**Lossy** in the blend zones by design: every animated channel gets a smooth (cubic Hermite)
offset over ``blend`` seconds at each end that closes its pose and velocity gaps; the middle
of the clip is untouched and the travel of the travelling bone (the horizontal world
displacement of the hips or root) is kept, so a walk continues its path. The changed tracks
are baked LINEAR (STEP stays STEP) at the clip's key times. ``--detect`` also cuts the clip.

The report gives the seam before and after (largest joint gap in world space with the travel
removed, and largest velocity gap), the clip's largest key-to-key joint velocity change, the
detected range and cycle length.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from animtool.core import clip_edit
from animtool.core import loop as core_loop
from animtool.core.asset import Asset
from animtool.core.clip import Clip
from animtool.core.skeleton import Skeleton
from animtool.errors import PassError, UsageError
from animtool.options import option

NAME = "loop"
DEFAULT_BLEND = 0.2  # s at each end
DEFAULT_MIN_LENGTH = 0.5  # s: shortest cycle --detect considers
PLOT = "animtool.before_after:loop_png"

COMMAND_HELP = (
    "Make a clip loop seamlessly: the last pose meets the first in pose and velocity, the "
    "correction spread over --blend seconds at each end, the root travel kept. --detect first "
    "finds the best loop range inside a long take and cuts the clip to it."
)


@dataclass(frozen=True)
class LoopOptions:
    """Settings of the loop pass."""

    clip: str | None = option(None, help="The clip to make loop.", metavar="NAME",
                              default_text="required", example="Walk")
    detect: bool = option(False, help="Find the best loop range inside the clip (a long take) "
                                      "and cut the clip to it first.")
    blend: float = option(DEFAULT_BLEND, unit="s", minimum=0.0, min_open=True,
                          help="Seconds at each end over which the seam correction is spread.")
    min_length: float = option(DEFAULT_MIN_LENGTH, unit="s", minimum=0.0, min_open=True,
                               help="--detect: shortest loop considered.")
    max_length: float | None = option(None, unit="s", minimum=0.0, min_open=True,
                                      help="--detect: longest loop considered.",
                                      default_text="the whole take", example=2.0)

    def problems(self) -> list[str]:
        out = []
        if not self.clip:
            out.append("--clip NAME is required")
        if not (self.blend > 0 and np.isfinite(self.blend)):
            out.append(f"expected --blend > 0 s, got {self.blend!r}")
        if not (self.min_length > 0 and np.isfinite(self.min_length)):
            out.append(f"expected --min-length > 0 s, got {self.min_length!r}")
        if self.max_length is not None and not (self.max_length >= self.min_length):
            out.append(f"expected --max-length >= --min-length ({self.min_length:g} s), got "
                       f"{self.max_length!r}")
        if self.detect and self.blend > self.min_length:
            out.append(f"--blend {self.blend:g} s is longer than --min-length "
                       f"{self.min_length:g} s: a detected loop could be shorter than its blend")
        return out


@dataclass
class LoopReport:
    """What the loop pass did to one clip (scene units, seconds)."""

    clip: str
    rig_height: float
    blend: float
    travel_bone: str | None
    detected: bool
    start: float
    end: float
    cycle_length: float
    seam_pose_before: float
    seam_velocity_before: float
    seam_pose_after: float
    seam_velocity_after: float
    max_key_velocity_change: float
    changed_tracks: int

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def skeleton_of(asset: Asset, clip: Clip) -> Skeleton:
    """The skeleton that ``clip`` animates most (the whole scene when it drives no skin)."""
    best, count = asset.scene, 0
    for sk in asset.skeletons:
        n = sum(sk.bone_of_node(tr.node) is not None for tr in clip.tracks)
        if n > count:
            best, count = sk, n
    return best


def positions(skeleton: Skeleton, clip: Clip, times: np.ndarray) -> np.ndarray:
    """``(F, B, 3)`` world positions of every bone playing ``clip`` at ``times``."""
    pose = clip.sample(skeleton, times)
    return skeleton.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]


def max_velocity_change(p: np.ndarray, times: np.ndarray) -> float:
    """Largest change of a joint's velocity between consecutive key intervals (units/s)."""
    if len(times) < 3:
        return 0.0
    v = np.diff(p, axis=0) / np.diff(times)[:, None, None]
    return float(np.linalg.norm(np.diff(v, axis=0), axis=-1).max())


def run(asset: Asset, options: LoopOptions | None = None) -> tuple[Asset, LoopReport]:
    """Make ``options.clip`` loop; returns the new asset and the report.

    Raises UsageError for bad options, an unknown clip, a clip (or detected range) shorter
    than its blend; PassError when the clip has fewer than two keys or no range fits.
    """
    options = options or LoopOptions()
    problems = list(options.problems())
    source = None
    if options.clip:
        names = [c.name for c in asset.clips]
        if options.clip not in names:
            problems.append(f"no clip named {options.clip!r}; the asset has "
                            f"{', '.join(map(repr, names)) or 'none'}")
        else:
            source = asset.clip(options.clip)
            if not options.detect and source.duration < options.blend:
                problems.append(f"clip {source.name!r} ({source.duration:.6g} s) is shorter "
                                f"than its blend ({options.blend:g} s)")
    if problems or source is None:
        raise UsageError(f"{NAME}: " + "; ".join(problems))
    times = source.key_times()
    if len(times) < 2:
        raise PassError(f"{NAME}: clip {source.name!r} has fewer than two key times")
    skeleton = skeleton_of(asset, source)
    height = skeleton.rig_height()
    travel = core_loop.travel_bone(skeleton, source)
    mask = core_loop.travel_mask(skeleton, travel)
    clip = source
    start, end = source.start, source.end
    if options.detect:
        p = positions(skeleton, source, times)
        try:
            found = core_loop.detect_loop(p, times, travel, options.min_length,
                                          options.max_length, mask)
        except ValueError as exc:
            raise PassError(f"{NAME}: clip {source.name!r}: {exc}") from None
        start, end = found.start, found.end
        clip = clip_edit.cut(source, start, end, name=source.name)
    t = clip.key_times()
    before = core_loop.seam(positions(skeleton, clip, t), t, travel, mask)
    result = core_loop.make_loop(skeleton, clip, options.blend, travel)
    p_after = positions(skeleton, result.clip, t)
    after = core_loop.seam(p_after, t, travel, mask)
    out = asset.replace_clip(source.name, result.clip)
    report = LoopReport(
        clip=source.name, rig_height=height, blend=options.blend,
        travel_bone=None if travel is None else skeleton.names[travel],
        detected=options.detect, start=start, end=end, cycle_length=end - start,
        seam_pose_before=before.pose, seam_velocity_before=before.velocity,
        seam_pose_after=after.pose, seam_velocity_after=after.velocity,
        max_key_velocity_change=max_velocity_change(positions(skeleton, clip, t), t),
        changed_tracks=result.changed)
    return out, report


def report_lines(data: dict[str, Any]) -> list[str]:
    """The CLI's text report."""
    h = data["rig_height"] or 1.0
    lines = []
    if data["detected"]:
        lines.append(f"loop {data['clip']!r}: detected {data['start']:.4f}:{data['end']:.4f} s "
                     f"(cycle {data['cycle_length']:.4f} s)")
    lines.append(f"loop {data['clip']!r}: seam pose jump {data['seam_pose_before'] / h:.3g} -> "
                 f"{data['seam_pose_after'] / h:.3g} x rig height, velocity jump "
                 f"{data['seam_velocity_before']:.4g} -> {data['seam_velocity_after']:.4g} "
                 f"units/s (largest key-to-key change {data['max_key_velocity_change']:.4g}); "
                 f"{data['changed_tracks']} tracks changed over {data['blend']:g} s at each end"
                 + (f", travel of {data['travel_bone']!r} kept" if data["travel_bone"] else ""))
    return lines
