"""``animtool convert``: load and save with no pass (the lossless round trip, glb <-> gltf), and
motion capture import (``.bvh`` in, glTF out)."""

from __future__ import annotations

from pathlib import Path

import click

from animtool.cli.options import check_output_path, in_place_option, input_argument
from animtool.io import save
from animtool.io.anyformat import load_any
from animtool.io.bvh import UNITS


@click.command()
@input_argument
@click.option("-o", "--output", "output_path", required=True,
              type=click.Path(dir_okay=False, path_type=Path),
              help="Output file; .glb or .gltf (+ .bin beside it) by its extension.")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), default=None,
              help="BVH input: resample the clip at this rate, Hz, > 0 "
                   "[default: every frame of the file].")
@click.option("--scale", type=click.FloatRange(min=0, min_open=True), default=None,
              help="BVH input: metres per file unit, > 0 (instead of --units).")
@click.option("--units", type=click.Choice(["auto", *UNITS]), default=None,
              help="BVH input: the file's length unit; cmu = 1/0.45 inch (CMU mocap) "
                   "[default: auto, from the figure's height].")
@click.option("--up", type=click.Choice(["y", "z"]), default=None,
              help="BVH input: the file's up axis; the output is always +Y up [default: y].")
@click.option("--max-influences", type=click.Choice(["4", "8"]), default=None,
              help="FBX input: joints kept per mesh vertex; 8 adds JOINTS_1/WEIGHTS_1 where a "
                   "vertex needs them (not every viewer reads them) [default: 4, the largest, "
                   "renormalised].")
@in_place_option
@click.option("-q", "--quiet", is_flag=True, help="Print nothing on success.")
def convert(input_path: Path, output_path: Path, fps: float | None, scale: float | None,
            units: str | None, up: str | None, max_influences: str | None, in_place: bool,
            quiet: bool) -> None:
    """Rewrite IN as OUT (.glb or .gltf) without changing any animation.

    Lossless for glTF input: every clip samples bit-identically, non-animation data is copied
    byte for byte, and the JSON (extras, extensions, copyright) is kept. External images are
    embedded when the output does not sit beside them.

    BVH input (.bvh) is imported: the joint tree becomes nodes with a skin and a stick mesh,
    one animation keyed on every frame (or resampled with --fps), lengths in metres (--units or
    --scale) and +Y up (--up z for Z-up files), baked into the data. The unit chosen is
    reported on stderr. The BVH options are refused for glTF input.
    """
    if scale is not None and units is not None:
        raise click.UsageError("--scale and --units are exclusive: give one")
    check_output_path(input_path, output_path, in_place)
    log = None if quiet else (lambda line: click.echo(line, err=True))
    asset = load_any(input_path, fps=fps, scale=scale, units=units, up=up, log=log,
                     max_influences=None if max_influences is None else int(max_influences))
    written = save(asset, output_path, overwrite_input=in_place)
    if not quiet:
        for path in written:
            click.echo(f"wrote {path} ({path.stat().st_size} bytes)", err=True)
