"""``animtool preview``: a contact sheet of a clip's poses as a PNG (needs animtool[plot])."""

from __future__ import annotations

from pathlib import Path

import click

from animtool.cli.options import input_argument
from animtool.cli.plotting import check_png_path


def _names(value: str | None) -> tuple[str, ...]:
    return tuple(p.strip() for p in value.split(",") if p.strip()) if value else ()


@click.command()
@input_argument
@click.option("-o", "--output", "output_path", required=True,
              type=click.Path(dir_okay=False, path_type=Path), help="Output .png.")
@click.option("--clip", "clip_name", default=None,
              help="The clip to draw [default: the first clip].")
@click.option("--frames", type=int, default=None, metavar="N",
              help="Poses evenly spaced over the clip, ends included [default: 8].")
@click.option("--times", default=None, metavar="T,...",
              help="Comma-separated pose times in seconds (instead of --frames).")
@click.option("--view", type=click.Choice(["front", "side", "top", "all"]), default="front",
              show_default=True, help="Where the skeleton is seen from; all: one row each.")
@click.option("--size", default=None, metavar="WxH",
              help="Picture size in pixels [default: from the number of poses].")
@click.option("--trail", default=None, metavar="BONES",
              help="Comma-separated bone names whose path over the clip is drawn.")
@click.option("--mesh", is_flag=True,
              help="Draw the skinned mesh, posed by linear blend skinning, as a light "
                   "silhouette behind the skeleton (exit 2 when IN has no skinned mesh).")
def preview(input_path: Path, output_path: Path, clip_name: str | None, frames: int | None,
            times: str | None, view: str, size: str | None, trail: str | None,
            mesh: bool) -> None:
    """Draw a contact sheet of the skeleton of IN posed by a clip.

    Bones are lines, joints dots, the ground a line (a grid from above); the frame time is under
    each pose. Every panel of a view has the same frame (the clip's joint bounds), and an extra
    panel shows the root path seen from above. With --mesh, the skinned mesh (and meshes
    riding on a joint) posed at each frame is drawn as a silhouette behind the bones; morph
    targets are not applied.
    """
    from animtool.errors import UsageError
    from animtool.io.anyformat import load_any
    from animtool.io.container import atomic_write
    from animtool.preview import parse_size, parse_times, preview_png

    check_png_path(output_path, "'-o' / '--output'")
    if frames is not None and times is not None:
        raise click.BadParameter("give --frames or --times, not both", param_hint="'--times'")
    if frames is not None and frames < 1:
        raise click.BadParameter(f"expected at least 1, got {frames}", param_hint="'--frames'")
    pixels = parse_size(size) if size is not None else None
    at = parse_times(times) if times is not None else None
    asset = load_any(input_path)
    if clip_name is None:
        if not asset.clips:
            raise UsageError(f"{input_path.name} has no clips to preview")
        clip_name = asset.clips[0].name
    png = preview_png(asset, clip_name, 8 if frames is None else frames, at, view, pixels,
                      _names(trail), mesh)
    atomic_write({output_path: png})
    click.echo(f"wrote {output_path}")
