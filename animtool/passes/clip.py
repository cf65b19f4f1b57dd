"""clip: cut, re-time, resample, rename, delete or reorder clips.

``animtool clip take.glb -o out.glb --clip "Take 001" --range f120:f240 --as Walk`` cuts frames
120 to 240 of the take into a new clip ``Walk`` (the take is kept; without ``--as`` the clip is
replaced by its cut).

**Lossless**: ``range`` (the cut is exact: each track gets a key sampled at each range end, not
snapped to a key; CUBICSPLINE cut with its value and per-second tangent, so every remaining
interval is the source's cubic), ``speed`` (times scaled, CUBICSPLINE tangents scaled by the
speed: the same curve, reparametrised), ``as`` (rename), ``delete`` and ``order``.
**Lossy**: ``fps`` (every track sampled on a uniform grid and stored LINEAR, STEP kept STEP).

Order of operations on the clip: range, speed, fps, rename; ``order`` applies last, to the
whole asset. ``range`` is in the clip's own time (glTF seconds), ``"0.5:1.2"``, or in frames
``"f120:f240"`` of the clip's key rate (one over its median key interval; frame 0 is its
first key).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from animtool.core import clip_edit
from animtool.core.asset import Asset
from animtool.core.clip import Clip
from animtool.errors import UsageError
from animtool.options import option

NAME = "clip"

DEFAULT_SPEED = 1.0  # x: unchanged
RANGE_EPS = 1e-6  # s: range ends this far outside the clip still count as inside (float32 keys)

COMMAND_HELP = (
    "Cut a sub-clip exactly at the range ends (--range 0.5:1.2 seconds or f120:f240 frames), "
    "re-time it (--speed), resample it (--fps), rename it (--as), delete it (--delete), or "
    "reorder the clips (--order A,B,...). Lossless except --fps."
)

_RANGE = re.compile(r"^\s*(f?)([-+0-9.eE]+)\s*:\s*(f?)([-+0-9.eE]+)\s*$")


@dataclass(frozen=True)
class ClipRange:
    """A range ``start:end`` in seconds, or in frames when ``frames`` (``f120:f240``)."""

    start: float
    end: float
    frames: bool = False

    def __str__(self) -> str:
        if self.frames:
            return f"f{self.start:g}:f{self.end:g}"
        return f"{self.start:g}:{self.end:g}"

    def seconds(self, clip: Clip) -> tuple[float, float]:
        """The range in seconds on ``clip`` (frames at its key rate from its first key)."""
        if not self.frames:
            return self.start, self.end
        rate = key_rate(clip)
        keys = clip.key_times()
        out = []
        for n in (self.start, self.end):
            t = clip.start + n / rate
            near = keys[np.argmin(np.abs(keys - t))] if len(keys) else t
            out.append(float(near) if abs(near - t) <= 1e-3 / rate else t)  # on a key: that key
        return out[0], out[1]


def parse_range(value: Any) -> ClipRange:
    """``"0.5:1.2"`` (seconds) or ``"f120:f240"`` (frames) -> :class:`ClipRange`."""
    if isinstance(value, ClipRange):
        return value
    match = _RANGE.match(value) if isinstance(value, str) else None
    if match is None or bool(match.group(1)) != bool(match.group(3)):
        raise ValueError(f"expected a range like '0.5:1.2' (seconds) or 'f120:f240' (frames), "
                         f"got {value!r}")
    try:
        start, end = float(match.group(2)), float(match.group(4))
    except ValueError:
        raise ValueError(f"expected numbers in the range, got {value!r}") from None
    if not (np.isfinite(start) and np.isfinite(end)) or start < 0 or end <= start:
        raise ValueError(f"expected 0 <= start < end in the range, got {value!r}")
    return ClipRange(start, end, frames=bool(match.group(1)))


def _names(value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        return tuple(n.strip() for n in value.split(",") if n.strip())
    if isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
        return tuple(value)
    raise ValueError(f"expected clip names like 'Idle,Walk' or [\"Idle\", \"Walk\"], got {value!r}")


def key_rate(clip: Clip) -> float:
    """Frames per second of ``clip``: one over its median key interval (30 when it has one key)."""
    times = clip.key_times()
    steps = np.diff(times)
    steps = steps[steps > 0]
    return 30.0 if len(steps) == 0 else float(1.0 / np.median(steps))


@dataclass(frozen=True)
class ClipOptions:
    """Settings of the clip pass (see the module docstring for the order of operations)."""

    clip: str | None = option(None, help="The clip to edit.", metavar="NAME",
                              default_text="required unless only --order is given",
                              example="Take 001")
    range: ClipRange | None = option(
        None, kind="value", parse=parse_range, metavar="START:END",
        type_note="'START:END' seconds or 'fSTART:fEND' frames",
        help="Cut the clip to this range: seconds '0.5:1.2' or frames 'f120:f240' (at the "
             "clip's key rate); exact at both ends.", default_text="the whole clip",
        example="f120:f240")
    as_name: str | None = option(None, key="as", metavar="NEW", example="Walk",
                                 help="Name of the result. With --range, the cut is added as a "
                                      "new clip and the source kept; otherwise a rename.",
                                 default_text="the clip's name")
    speed: float = option(DEFAULT_SPEED, unit="x", minimum=0.0, min_open=True,
                          help="Play speed factor (2 = twice as fast, half as long).")
    fps: float | None = option(None, unit="Hz", minimum=0.0, min_open=True, example=30.0,
                               help="Resample every track at this rate (lossy).",
                               default_text="keys kept as they are")
    delete: bool = option(False, help="Delete the clip.")
    order: tuple[str, ...] = option((), kind="value", parse=_names, metavar="A,B,...",
                                    type_note="clip names, comma separated",
                                    help="Clip order: these clips first, in this order, the "
                                         "others after them as they were.",
                                    example=["Idle", "Walk"])

    def __post_init__(self) -> None:
        if isinstance(self.range, str):
            object.__setattr__(self, "range", parse_range(self.range))
        if isinstance(self.order, str | list):
            object.__setattr__(self, "order", _names(self.order))

    def problems(self) -> list[str]:
        out = []
        edits = self.range is not None or self.speed != DEFAULT_SPEED or self.fps is not None
        if self.clip is None and (edits or self.delete or self.as_name is not None):
            out.append("--clip is required to edit, rename or delete a clip")
        if self.clip is None and not self.order:
            out.append("nothing to do: give --clip NAME with an edit, or --order")
        if self.delete and (edits or self.as_name is not None):
            out.append("--delete cannot be combined with --range, --speed, --fps or --as")
        if not (self.speed > 0 and np.isfinite(self.speed)):
            out.append(f"expected --speed > 0, got {self.speed!r}")
        if self.fps is not None and not (self.fps > 0 and np.isfinite(self.fps)):
            out.append(f"expected --fps > 0 Hz, got {self.fps!r}")
        if self.as_name is not None and not self.as_name:
            out.append("expected a non-empty --as name")
        if len(set(self.order)) != len(self.order):
            out.append(f"--order names a clip twice: {', '.join(self.order)}")
        return out


@dataclass
class ClipReport:
    """What the clip pass did: the operations in order and the clips before and after."""

    clip: str | None
    operations: list[str]
    result: str | None
    keys_before: int
    keys_after: int
    duration_before: float
    duration_after: float
    clips_before: list[str]
    clips_after: list[str]

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _keys(clip: Clip | None) -> int:
    return 0 if clip is None else sum(tr.key_count for tr in clip.tracks)


def run(asset: Asset, options: ClipOptions | None = None) -> tuple[Asset, ClipReport]:
    """Apply the edits of ``options``; returns the new asset and the report.

    Raises UsageError for bad options, an unknown clip, a range outside the clip, a name
    already taken, or an ``order`` naming clips the asset does not have.
    """
    options = options or ClipOptions()
    problems = list(options.problems())
    names = [c.name for c in asset.clips]
    source = None
    if options.clip is not None:
        if options.clip not in names:
            problems.append(f"no clip named {options.clip!r}; the asset has "
                            f"{', '.join(map(repr, names)) or 'none'}")
        else:
            source = asset.clip(options.clip)
    start = end = None
    if source is not None and options.range is not None:
        start, end = options.range.seconds(source)
        if start < source.start - RANGE_EPS or end > source.end + RANGE_EPS:
            problems.append(f"range {options.range} ({start:.6g}:{end:.6g} s) is outside clip "
                            f"{source.name!r} ({source.start:.6g}:{source.end:.6g} s)")
    target = options.as_name
    if target is not None and source is not None and target != source.name and target in names:
        problems.append(f"--as {target!r}: the asset already has a clip of that name")
    unknown = [n for n in options.order if n not in names]
    if unknown:
        problems.append(f"--order names clips the asset does not have: {', '.join(unknown)}")
    if problems:
        raise UsageError(f"{NAME}: " + "; ".join(problems))

    operations: list[str] = []
    out = asset
    result = None
    if source is not None:
        if options.delete:
            out = out.remove_clip(source.name)
            operations.append(f"deleted {source.name!r}")
        else:
            edited = source
            if start is not None and end is not None:
                edited = clip_edit.cut(edited, max(start, source.start), min(end, source.end))
                operations.append(f"cut {start:.6g}:{end:.6g} s")
            if options.speed != DEFAULT_SPEED:
                edited = clip_edit.retime(edited, options.speed)
                operations.append(f"speed x{options.speed:g}")
            if options.fps is not None:
                edited = clip_edit.resample(edited, options.fps)
                operations.append(f"resampled at {options.fps:g} Hz")
            new_name = target or source.name
            if new_name != source.name:
                edited = Clip(new_name, edited.tracks, edited.extras)
            if target is not None and options.range is not None and target != source.name:
                out = out.add_clip(edited)
                operations.append(f"added as {target!r}")
            elif edited is not source:
                out = out.replace_clip(source.name, edited)
                if new_name != source.name:
                    operations.append(f"renamed to {new_name!r}")
            result = edited
    if options.order:
        first = [out.clip(n) for n in options.order]
        rest = [c for c in out.clips if c.name not in options.order]
        out = out.with_clips([*first, *rest])
        operations.append("ordered " + ", ".join(options.order))
    report = ClipReport(
        clip=options.clip, operations=operations, result=None if result is None else result.name,
        keys_before=_keys(source), keys_after=_keys(result),
        duration_before=0.0 if source is None else source.duration,
        duration_after=0.0 if result is None else result.duration,
        clips_before=names, clips_after=[c.name for c in out.clips])
    return out, report


def report_lines(data: dict[str, Any]) -> list[str]:
    """The CLI's text report."""
    lines = [f"clip: {op}" for op in data.get("operations", [])] or ["clip: nothing changed"]
    if data.get("result"):
        lines.append(f"clip {data['result']!r}: {data['duration_before']:.4g} s -> "
                     f"{data['duration_after']:.4g} s, {data['keys_before']} -> "
                     f"{data['keys_after']} keys")
    lines.append("clips: " + ", ".join(data.get("clips_after", [])))
    return lines
