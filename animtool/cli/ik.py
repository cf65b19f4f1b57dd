"""``animtool ik``: bake a reach into a clip with two-bone or CCD inverse kinematics."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import click
import numpy as np

from animtool import before_after
from animtool.cli.options import (
    check_output_path,
    format_option,
    in_place_option,
    input_argument,
    report_option,
)
from animtool.cli.params import LengthType, NumbersType, NumberType
from animtool.cli.plotting import check_png_path, plot_option, run_pass
from animtool.errors import UsageError
from animtool.passes import ik as ik_pass
from animtool.passes.look_at import TargetTrack
from animtool.units import Length, parse_speed

MAX_TRACK_BYTES = 64 << 20  # a target track file larger than this is refused


def read_target_track(path: Path) -> TargetTrack:
    """A target track from a JSON file ``{"times": [s, ...], "points": [[x, y, z], ...]}`` (the
    look-at format) or a CSV file of ``t,x,y,z`` rows (an optional header row is skipped).

    Raises UsageError saying what was expected and what was found.
    """
    where = f"ik: --target-track {str(path)!r}"
    try:
        if path.stat().st_size > MAX_TRACK_BYTES:
            raise UsageError(f"{where}: larger than {MAX_TRACK_BYTES >> 20} MiB")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{where}: cannot read it ({exc})") from None
    if path.suffix.lower() == ".csv":
        times, points = _csv_rows(text, where)
    else:
        times, points = _json_rows(text, where)
    track = TargetTrack(np.asarray(times, dtype=np.float64),
                        np.asarray(points, dtype=np.float64).reshape(-1, 3))
    problems = track.problems()
    if problems:
        raise UsageError(f"{where}: " + "; ".join(problems))
    return track


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _json_rows(text: str, where: str) -> tuple[list[float], list[list[float]]]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{where}: not JSON ({exc.msg} at line {exc.lineno} column "
                         f"{exc.colno}); expected {{\"times\": [...], \"points\": [[x, y, z], "
                         "...]} or a .csv of t,x,y,z rows") from None
    if not isinstance(data, dict) or "times" not in data or "points" not in data:
        raise UsageError(f"{where}: expected an object with 'times' and 'points', got "
                         f"{type(data).__name__}"
                         + (f" with keys {sorted(data)}" if isinstance(data, dict) else ""))
    times, points = data["times"], data["points"]
    if not isinstance(times, list) or not all(_number(v) for v in times):
        raise UsageError(f"{where}: 'times' must be a list of finite numbers (seconds)")
    if not isinstance(points, list):
        raise UsageError(f"{where}: 'points' must be a list of [x, y, z]")
    for i, p in enumerate(points):
        if not (isinstance(p, list) and len(p) == 3 and all(_number(v) for v in p)):
            raise UsageError(f"{where}: point {i} is {p!r}, expected [x, y, z] numbers")
    if len(times) != len(points) or not times:
        raise UsageError(f"{where}: expected as many points as times (at least one), got "
                         f"{len(points)} points and {len(times)} times")
    return times, points


def _csv_rows(text: str, where: str) -> tuple[list[float], list[list[float]]]:
    times: list[float] = []
    points: list[list[float]] = []
    for line_no, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        cells = [c.strip() for c in row]
        if not cells or all(not c for c in cells):
            continue
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if not times and line_no == 1:  # a header row
                continue
            raise UsageError(f"{where}: line {line_no}: expected t,x,y,z numbers, got "
                             f"{','.join(cells)!r}") from None
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise UsageError(f"{where}: line {line_no}: expected 4 finite numbers t,x,y,z, "
                             f"got {','.join(cells)!r}")
        times.append(values[0])
        points.append(values[1:])
    if not times:
        raise UsageError(f"{where}: no t,x,y,z rows")
    return times, points


@click.command("ik")
@input_argument
@click.option("-o", "--out", "output_path", required=True,
              type=click.Path(dir_okay=False, path_type=Path), help="Output .glb or .gltf.")
@click.option("--clip", required=True, metavar="NAME", help="The clip to change.")
@click.option("--effector", required=True, metavar="BONE",
              help="The bone that reaches: a hand, a foot, a tail tip.")
@click.option("--target", type=NumbersType(3), default=None,
              help="A fixed world point to reach, X,Y,Z in scene units (glTF: +Y up).")
@click.option("--target-node", metavar="NODE", default=None,
              help="Reach this node's world position on every frame (animated by the clip). "
                   "It must not move with the chain.")
@click.option("--target-track", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=None,
              help='Reach points over time: a JSON file {"times": [s, ...], "points": [[x, y, '
                   'z], ...]} or a .csv of t,x,y,z rows; linear, held before the first and '
                   "after the last time.")
@click.option("--chain-length", type=click.IntRange(min=1), default=None, metavar="N",
              help="Bones turned above the effector [default: 2, e.g. upper arm and forearm]. "
                   "Range: >= 1.")
@click.option("--root", metavar="BONE", default=None,
              help="The topmost bone turned: the chain is every bone from it down to the "
                   "effector's parent (instead of --chain-length).")
@click.option("--solver", type=click.Choice(ik_pass.SOLVERS), default="auto", show_default=True,
              help="two-bone (analytic, pole, softening), ccd (any length, limits), or auto: "
                   "two-bone for 2-bone chains, else ccd.")
@click.option("--max-angle", type=NumberType(0.0, 180.0, low_open=True, metavar="DEG"),
              default=None,
              help="CCD: each chain bone turns at most this many degrees from its --limit-from "
                   "pose (the seed's clamp) [default: no limit]. Range: (0, 180].")
@click.option("--limit-from", type=click.Choice(ik_pass.LIMIT_REFERENCES), default="input",
              show_default=True, help="What --max-angle is measured from: the animated pose or "
                                      "the rest pose.")
@click.option("--weight", type=NumberType(0.0, 1.0, metavar="W"), default=1.0,
              show_default=True, help="How much of the reach is applied. Range: 0-1.")
@click.option("--start", type=NumberType(metavar="S"), default=None,
              help="Seconds where the reach starts [default: the clip's start]; within the "
                   "clip.")
@click.option("--end", type=NumberType(metavar="S"), default=None,
              help="Seconds where the reach ends [default: the clip's end]; within the clip.")
@click.option("--blend", type=NumberType(0.0, metavar="S"), default=0.0, show_default=True,
              help="Seconds of smoothstep easing in after --start and out before --end. "
                   "Range: 0 to half the window.")
@click.option("--pole", type=NumbersType(3), default=None,
              help="two-bone: world direction X,Y,Z the knee or elbow bends toward [default: "
                   "where the animation bends it].")
@click.option("--soften", type=NumberType(0.0, 1.0, low_open=True, metavar="R"), default=1.0,
              show_default=True,
              help="two-bone: fraction of the chain's reach where softening starts; below 1 "
                   "the knee eases straight instead of popping (0.97 is typical). Range: "
                   "(0, 1].")
@click.option("--effector-rotation", type=click.Choice(ik_pass.EFFECTOR_ROTATIONS),
              default="local", show_default=True,
              help="local: the effector turns with the chain; world: it keeps its animated "
                   "world rotation.")
@click.option("--iterations", type=click.IntRange(min=1), default=16, show_default=True,
              help="CCD sweeps at most. Range: >= 1.")
@click.option("--tolerance", type=LengthType(), default="0.001%", show_default=True,
              help="A frame reaches its target within this distance: a length (0.1mm, "
                   "0.00002 scene units) or a percentage of rig height (0.001% = 1e-5 x "
                   "height). Range: > 0.")
@click.option("--rate", type=NumberType(0.0, low_open=True, metavar="HZ"),
              default=ik_pass.DEFAULT_RATE, show_default=True,
              help="Grid solved in the window, besides the clip's own keys. Range: > 0.")
@report_option
@in_place_option
@format_option
def ik(input_path: Path, output_path: Path, clip: str, effector: str,
       target: tuple[float, ...] | None, target_node: str | None, target_track: Path | None,
       chain_length: int | None, root: str | None, solver: str, max_angle: float | None,
       limit_from: str, weight: float, start: float | None, end: float | None, blend: float,
       pole: tuple[float, ...] | None, soften: float, effector_rotation: str, iterations: int,
       tolerance: Length, rate: float, report_path: Path | None, in_place: bool,
       output_format: str) -> None:
    """Bake a reach into a clip: the effector lands on a target, the bones above it turned by
    inverse kinematics (analytic two-bone with a pole vector and softening, or CCD with angle
    limits), blended in and out.

    Only the chain's rotation channels change (and the effector's with --effector-rotation
    world), and only inside the window: outside it playback is exactly the input's. Exit 2 for
    bad options, an unknown clip, bone or node, a chain that is not a parent line, an effector
    outside the chain, or an unreadable target track; exit 1 when a chain bone has a
    non-uniform scale. Nothing is written on error.
    """
    check_output_path(input_path, output_path, in_place)
    given = [n for n, v in (("--target", target), ("--target-node", target_node),
                            ("--target-track", target_track)) if v is not None]
    if len(given) != 1:
        raise click.UsageError("expected exactly one of --target X,Y,Z, --target-node NODE, "
                               f"--target-track FILE, got {', '.join(given) or 'none'}")
    if chain_length is not None and root is not None:
        raise click.UsageError("expected one of --chain-length and --root, got both")
    track = read_target_track(target_track) if target_track is not None else None
    options = ik_pass.IKOptions(
        clip=clip, effector=effector, target=target, target_node=target_node,
        target_track=track, chain_length=chain_length, root=root, solver=solver,
        max_angle=None if max_angle is None else math.radians(max_angle),
        limit_reference=limit_from, weight=weight, start=start, end=end, blend=blend,
        pole=pole, soften=soften, effector_rotation=effector_rotation,
        max_iterations=iterations, tolerance=tolerance, rate=rate)
    problems = options.problems()
    if problems:  # before reading the asset: bad options alone
        raise UsageError(f"{ik_pass.NAME}: " + "; ".join(problems))
    run_pass(input_path, output_path, lambda asset: ik_pass.run(asset, options),
             in_place=in_place, report_path=report_path, output_format=output_format, text=_text)


def _text(d: dict[str, Any]) -> list[str]:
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


# ---------------------------------------------------------------------------- foot-lock
class _SpeedType(click.ParamType):
    """A length per second: ``1.4``, ``1.4m/s``, ``140cm/s`` or ``80%/s`` (of rig height)."""

    name = "LEN/s"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> Length:
        if isinstance(value, Length):
            return value
        try:
            return parse_speed(str(value))
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


class _LegType(click.ParamType):
    """A leg: three bone names ``THIGH,SHIN,FOOT``."""

    name = "THIGH,SHIN,FOOT"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> tuple[str, str, str]:
        if isinstance(value, tuple):
            return value  # type: ignore[return-value]
        names = tuple(n.strip() for n in str(value).split(","))
        if len(names) != 3 or not all(names):
            self.fail(f"expected three bone names THIGH,SHIN,FOOT, got {value!r}", param, ctx)
        return names  # type: ignore[return-value]


@click.command("foot-lock")
@input_argument
@click.option("-o", "--out", "output_path", required=True,
              type=click.Path(dir_okay=False, path_type=Path), help="Output .glb or .gltf.")
@click.option("--clip", "clips", multiple=True, metavar="NAME",
              help="Clip to process; repeat for several [default: every clip].")
@click.option("--feet", default="auto", show_default=True, metavar="auto|BONE,BONE",
              help="The foot bones, or auto: the humanoid's feet by name and shape (Mixamo "
                   "LeftFoot, Blender Foot.L controllers, Fox b_LeftFoot01_017 ...).")
@click.option("--leg", "legs", type=_LegType(), multiple=True,
              help="A leg named by hand, repeat for each: the shin a child of the thigh, the "
                   "foot a child of the shin or a foot controller beside the leg (Blender IK "
                   "rigs) [default: found from --feet]. Not with --feet.")
@click.option("--height", type=LengthType(), default="1.2%", show_default=True,
              help="A foot is low when it is within this of its lowest point in the clip: a "
                   "length or a percentage of rig height. Range: > 0.")
@click.option("--slow", type=_SpeedType(), default="20%/s", show_default=True,
              help="A foot is slow when its speed over the ground (in place: relative to the "
                   "ground, or within half the ground speed) is under this: LEN/s or a "
                   "percentage of rig height per second. Range: > 0.")
@click.option("--speed", type=_SpeedType(), default=None,
              help="Ground speed of in-place clips, LEN/s [default: estimated from the planted "
                   "feet]. Range: >= 0.")
@click.option("--mode", type=click.Choice(("auto", "travel", "in-place")), default="auto",
              show_default=True,
              help="travel: planted feet still in world space; in-place: they glide at the "
                   "ground speed; auto: travel when the hips move a quarter of the rig height.")
@click.option("--blend", type=NumberType(0.0, metavar="S"), default=0.1, show_default=True,
              help="Seconds of easing in before and out after each contact. Range: >= 0.")
@click.option("--min-contact", type=NumberType(0.0, metavar="S"), default=0.05,
              show_default=True,
              help="Seconds a foot must stay low and slow to count as planted. Range: >= 0.")
@click.option("--soften", type=NumberType(0.0, 1.0, low_open=True, metavar="R"),
              default=0.995, show_default=True,
              help="Fraction of the leg's reach where the knee starts easing straight (1: "
                   "exact, the knee may pop). Range: (0, 1].")
@click.option("--rate", type=NumberType(0.0, low_open=True, metavar="HZ"), default=60.0,
              show_default=True, help="Grid solved besides the clip's keys. Range: > 0.")
@report_option
@in_place_option
@plot_option
@format_option
def foot_lock(input_path: Path, output_path: Path, clips: tuple[str, ...], feet: str,
              legs: tuple[tuple[str, str, str], ...], height: Length, slow: Length,
              speed: Length | None, mode: str, blend: float, min_contact: float,
              soften: float, rate: float, report_path: Path | None, in_place: bool,
              plot_path: Path | None, output_format: str) -> None:
    """Remove foot sliding: detect foot contacts (a foot near its lowest height and slow) and
    hold each planted foot with two-bone IK on its leg, blending in and out.

    Travelling clips hold a planted foot still in world space; in-place clips make it glide
    at the clip's ground speed, so it matches an engine moving the character. Only the legs
    and feet change, and only around contacts. The legs are found from the feet; name them
    with --leg THIGH,SHIN,FOOT (once per leg) when the rig's names are not recognised. Exit 2
    for bad options, an unknown clip or bone, or a --leg that is not a leg; exit 1 when no
    feet or legs are found. Nothing is written on error.
    """
    from animtool.passes import foot_lock as fl

    check_output_path(input_path, output_path, in_place)
    check_png_path(plot_path, "'--plot'")
    names: tuple[str, ...] = ()
    if feet.strip().lower() != "auto":
        names = tuple(n.strip() for n in feet.split(","))
        if not all(names):
            raise click.BadParameter(f"expected auto or bone names separated by commas, got "
                                     f"{feet!r}", param_hint="'--feet'")
    if names and legs:
        raise click.UsageError("expected --leg or --feet, got both (each --leg names its foot)")
    options = fl.FootLockOptions(clips=tuple(clips), feet=names, legs=tuple(legs),
                                 height=height, slow=slow, speed=speed, mode=mode, blend=blend,
                                 min_contact=min_contact, soften=soften, rate=rate)
    problems = options.problems()
    if problems:
        raise UsageError(f"{fl.NAME}: " + "; ".join(problems))
    run_pass(input_path, output_path, lambda asset: fl.run(asset, options), in_place=in_place,
             report_path=report_path, output_format=output_format, text=_foot_text,
             plot_path=plot_path, draw=before_after.foot_lock_png)


def _foot_text(d: dict[str, Any]) -> list[str]:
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
