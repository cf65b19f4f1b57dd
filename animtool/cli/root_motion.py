"""``animtool root-motion``: move the travel out of the hips into a root node."""

from __future__ import annotations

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
from animtool.cli.plotting import check_png_path, plot_option, run_pass
from animtool.passes import root_motion as rm


@click.command("root-motion")
@input_argument
@click.option("-o", "--out", "output_path", required=True,
              type=click.Path(dir_okay=False, path_type=Path), help="Output .glb or .gltf.")
@click.option("--clip", "clips", multiple=True, metavar="NAME",
              help="Clip to process; repeat for several [default: every clip whose hips move].")
@click.option("--root", "source", metavar="BONE", default=None,
              help="The hips bone the motion is taken from [default: found by name and shape: "
                   "Hips, mixamorig:Hips, pelvis, b_Hip_01, the first bone with two legs ...].")
@click.option("--position", type=click.Choice(rm.POSITION_MODES), default="xz",
              show_default=True,
              help="Axes of the hips' translation moved to the root (glTF +Y up: xz is the "
                   "ground plane).")
@click.option("--rotation", type=click.Choice(rm.ROTATION_MODES), default="yaw",
              show_default=True,
              help="Rotation moved to the root: yaw about +Y (swing-twist, unwrapped over "
                   "time), the full rotation, or none.")
@click.option("--reference", type=click.Choice(rm.REFERENCES), default="rest",
              show_default=True,
              help="Measure the motion against the hips' rest pose or the clip's first frame.")
@click.option("--output", "output_mode", type=click.Choice(rm.OUTPUTS), default="node",
              show_default=True,
              help="node: animate the rig's top node (lossless); extras: clip in place, motion "
                   "as per-frame arrays in the animation's extras.animtool_root_motion; none: "
                   "clip in place, motion dropped.")
@click.option("--loop", is_flag=True,
              help="Make the in-place clip's last pose equal its first (lossy; the root keeps "
                   "the full travel).")
@report_option
@in_place_option
@plot_option
@format_option
def root_motion(input_path: Path, output_path: Path, clips: tuple[str, ...], source: str | None,
                position: str, rotation: str, reference: str, output_mode: str, loop: bool,
                report_path: Path | None, in_place: bool, plot_path: Path | None,
                output_format: str) -> None:
    """Extract root motion: the hips' ground-plane travel and yaw move to a root node.

    Unity's "Bake Into Pose" and ozz-animation's motion extractor, offline, on glTF: the rig's
    top node (e.g. Armature) gets the travel and the turn, the hips keep only the in-place
    remainder, and with --output node every joint stays where it was in world space. Exit 1
    when the rig has no recognisable hips, its top node cannot carry the motion, or a named clip
    does not move the hips; exit 2 for an unknown clip or bone. Nothing is written on error.
    """
    check_output_path(input_path, output_path, in_place)
    check_png_path(plot_path, "'--plot'")
    options = rm.RootMotionOptions(
        clips=tuple(clips), source=source, position=position, rotation=rotation,
        reference=reference, output=output_mode, loop=loop,
    )
    run_pass(input_path, output_path, lambda asset: rm.run(asset, options), in_place=in_place,
             report_path=report_path, output_format=output_format, text=_text,
             plot_path=plot_path, draw=before_after.root_motion_png)


def _text(data: dict[str, Any]) -> list[str]:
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
