"""``animtool look-at``: bake a gaze toward a target into a clip, spread over head, neck, spine."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import click

from animtool import before_after
from animtool.cli.options import (
    check_output_path,
    format_option,
    in_place_option,
    input_argument,
    report_option,
)
from animtool.cli.params import NumbersType, NumberType
from animtool.cli.plotting import check_png_path, plot_option, run_pass
from animtool.errors import UsageError
from animtool.passes import look_at as la


class ForwardType(click.ParamType):
    """``auto``, a signed axis (``+z``, ``-x`` ...) or a vector ``X,Y,Z``."""

    name = "AXIS"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> str | tuple[float, ...]:
        if isinstance(value, tuple):
            return value
        try:
            return la.parse_forward(str(value))
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


def _read_json(path: Path, what: str) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"look-at: {what} {str(path)!r}: cannot read it ({exc})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"look-at: {what} {str(path)!r}: not JSON ({exc.msg} at line "
                         f"{exc.lineno} column {exc.colno})") from None


def _limits(path: Path | None) -> dict[str, float]:
    if path is None:
        return {}
    data = _read_json(path, "--limits")
    if not isinstance(data, dict):
        raise UsageError(f"look-at: --limits {str(path)!r}: expected an object of bone name "
                         f"to degrees ({{\"Head\": 70, \"Neck\": 45}}), got "
                         f"{type(data).__name__}")
    bad = [f"{k!r}: {v!r}" for k, v in data.items()
           if not (isinstance(v, int | float) and not isinstance(v, bool)
                   and math.isfinite(v) and 0 < v <= 180)]
    if bad:
        raise UsageError(f"look-at: --limits {str(path)!r}: expected degrees in (0, 180], got "
                         + ", ".join(bad))
    return {str(k): float(v) for k, v in data.items()}


@click.command("look-at")
@input_argument
@click.option("-o", "--out", "output_path", required=True,
              type=click.Path(dir_okay=False, path_type=Path), help="Output .glb or .gltf.")
@click.option("--clip", "clip", required=True, metavar="NAME", help="The clip to process.")
@click.option("--target", type=NumbersType(3), default=None,
              help="A fixed world point to look at, X,Y,Z in scene units (glTF: +Y up, +Z "
                   "forward).")
@click.option("--target-node", metavar="NODE", default=None,
              help="Look at this node's world position on every frame (animated by the clip, "
                   "so a moving node is followed). It must not move with the chain.")
@click.option("--target-track", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=None,
              help='Look at points over time: a JSON file {"times": [s, ...], "points": '
                   '[[x, y, z], ...]}, linearly interpolated and held before the first and '
                   'after the last time.')
@click.option("--chain", default="auto", show_default=True, metavar="auto|HEAD,NECK,...",
              help="Chain bones from the head down (tip first), e.g. Head,Neck,Spine2,Spine1; "
                   "auto finds head, neck and two spine joints (Mixamo, Blender, Fox "
                   "b_Head_05/b_Neck_04 ...).")
@click.option("--weights", type=NumbersType(None, "W,W,..."), default=None,
              help="Per chain joint, tip first; a joint turns w / sum(w) of the gaze "
                   "[default: 1,0.6,0.3,0.15, then halving]. Each > 0.")
@click.option("--weight", type=NumberType(0.0, 1.0), default=1.0, show_default=True,
              help="Global weight of the gaze. Range: 0-1.")
@click.option("--max-angle", type=NumberType(0.0, 180.0, low_open=True, metavar="DEG"),
              default=la.DEFAULT_MAX_ANGLE, show_default=True,
              help="Limit on each chain joint's added rotation, degrees (the seed's clamp: "
                   "the angle is cut to this, the axis kept). Range: (0, 180].")
@click.option("--limits", "limits_path", type=click.Path(exists=True, dir_okay=False,
                                                         path_type=Path), default=None,
              help='Per-joint limits, a JSON file {"Head": 70, "Neck": 45} in degrees; '
                   "joints not listed use --max-angle.")
@click.option("--forward", type=ForwardType(), default="auto", show_default=True,
              help="The head-local forward axis: auto (the head-local direction of the "
                   "character's facing, +Z, in the rest pose), +x, -x, +y, -y, +z, -z or X,Y,Z.")
@click.option("--eye-offset", type=NumbersType(3), default="0,0,0", show_default=True,
              help="The eyes relative to the head, X,Y,Z in head-local units (the head node's "
                   "own space, as the mesh is).")
@click.option("--blend-in", type=NumberType(0.0, metavar="S"), default=0.0, show_default=True,
              help="Seconds of smoothstep ramp from no gaze to the full gaze after --start. "
                   "Range: >= 0.")
@click.option("--blend-out", type=NumberType(0.0, metavar="S"), default=0.0,
              show_default=True,
              help="Seconds of smoothstep ramp back to no gaze before --end. Range: >= 0.")
@click.option("--start", type=NumberType(metavar="S"), default=None,
              help="Seconds where the gaze starts [default: the clip's start]; within the clip.")
@click.option("--end", type=NumberType(metavar="S"), default=None,
              help="Seconds where the gaze ends [default: the clip's end]; within the clip.")
@click.option("--as", "new_name", metavar="NEW_CLIP_NAME", default=None,
              help="Write the result as a new clip of this name and keep the original.")
@click.option("--rate", type=NumberType(0.0, low_open=True, metavar="HZ"),
              default=la.DEFAULT_RATE, show_default=True,
              help="Bake grid in Hz, besides the clip's own keys. Range: > 0.")
@report_option
@in_place_option
@plot_option
@format_option
def look_at(input_path: Path, output_path: Path, clip: str, target: tuple[float, ...] | None,
            target_node: str | None, target_track: Path | None, chain: str,
            weights: tuple[float, ...] | None, weight: float, max_angle: float,
            limits_path: Path | None, forward: str | tuple[float, ...],
            eye_offset: tuple[float, ...], blend_in: float, blend_out: float,
            start: float | None, end: float | None, new_name: str | None, rate: float,
            report_path: Path | None, in_place: bool, plot_path: Path | None,
            output_format: str) -> None:
    """Bake a look-at into a clip: the head turns toward a target, the turn shared by the
    head, neck and upper spine by weights, each joint's share clamped to its limit.

    Unity's SetLookAtWeight and ozz-animation's look-at, offline, on glTF: the chain's rotation
    channels are rebaked (LINEAR, the clip's keys plus a --rate grid); every other channel and
    the clip's duration stay exactly as they were. Behind the character the gaze fades back to
    straight ahead so it never flips sides. Exit 2 for bad options, an unknown clip, bone or
    node, or an unreadable target track; exit 1 when no head chain is found. Nothing is
    written on error.
    """
    check_output_path(input_path, output_path, in_place)
    check_png_path(plot_path, "'--plot'")
    given = [n for n, v in (("--target", target), ("--target-node", target_node),
                            ("--target-track", target_track)) if v is not None]
    if len(given) != 1:
        raise click.UsageError("expected exactly one of --target X,Y,Z, --target-node NODE, "
                               f"--target-track FILE, got {', '.join(given) or 'none'}")
    track = None
    if target_track is not None:
        track = la.target_track_from_json(_read_json(target_track, "--target-track"))
    names: tuple[str, ...] = ()
    if chain.strip().lower() != "auto":
        names = tuple(n.strip() for n in chain.split(","))
        if not all(names):
            raise click.BadParameter(f"expected bone names separated by commas, got {chain!r}",
                                     param_hint="'--chain'")
    options = la.LookAtOptions(
        clip=clip, target=target, target_node=target_node, target_track=track,
        chain=names, weights=weights or (), weight=weight, max_angle=max_angle,
        limits=_limits(limits_path), forward=forward,
        eye_offset=eye_offset, blend_in=blend_in, blend_out=blend_out,
        start=start, end=end, new_name=new_name, rate=rate,
    )
    run_pass(input_path, output_path, lambda asset: la.run(asset, options), in_place=in_place,
             report_path=report_path, output_format=output_format, text=_text,
             plot_path=plot_path, draw=before_after.look_at_png)


def _text(data: dict[str, Any]) -> list[str]:
    lines = [f"{data['input']} -> {data['output']}"]
    for c in data["clips"]:
        into = "replaced" if c["output_name"] == c["name"] else f"new clip {c['output_name']!r}"
        shares = "/".join(f"{100 * s:.0f}" for s in c["shares"])
        weights = ",".join(f"{w:g}" for w in c["weights"])
        lines.append(f"clip {c['name']!r} ({into}): look at {c['target']}, forward "
                     f"{c['forward_label']}, window {c['window'][0]:g}-{c['window'][1]:g} s, "
                     f"blend {c['blend_in']:g}/{c['blend_out']:g} s")
        lines.append(f"  chain {' > '.join(c['chain'])}, weights {weights} (shares {shares}%), "
                     f"reach {c['reach']:.1f} deg")
        lines.append(f"  residual to target: max {c['residual_max']:.3g} deg, mean "
                     f"{c['residual_mean']:.3g} deg over {c['full_weight_frames']} full-weight "
                     f"frames (between keys max {c['residual_between_max']:.3g} deg); faded "
                     f"behind {c['faded_frames']}, limited {c['frames_limited']} of "
                     f"{c['frames']} frames")
        width = max([5, *(len(n) for n in c["chain"])])
        lines.append(f"  {'joint':<{width}}  {'limit':>6}  {'bound':>13}  {'max added':>9}  "
                     f"{'mean added':>10}  {'max step':>8}")
        for i, n in enumerate(c["chain"]):
            bound = f"{c['limit_bound'][n]} ({100 * c['limit_bound_fraction'][n]:.0f}%)"
            lines.append(f"  {n:<{width}}  {c['limits'][i]:6.1f}  {bound:>13}  "
                         f"{c['max_added'][n]:9.2f}  {c['mean_added'][n]:10.2f}  "
                         f"{c['max_step'][n]:8.2f}")
        lines.append(f"  keys {c['keys_before']} -> {c['keys_after']}; solved {c['frames']} "
                     f"frames in {c['solve_seconds'] * 1e3:.1f} ms "
                     f"({c['solve_fps']:.0f} frames/s)")
    return lines
