"""``animtool plot``: curves of a clip over time as a PNG (needs animtool[plot])."""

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
@click.option("--clip", "clip_name", required=True, help="The clip to draw.")
@click.option("--bones", default=None, metavar="B,...",
              help="Comma-separated bone (node) names [default: every animated bone].")
@click.option("--paths", default="rotation,translation", show_default=True,
              metavar="PATH,...", help="Channels to draw: rotation, translation, scale.")
def plot(input_path: Path, output_path: Path, clip_name: str, bones: str | None,
         paths: str) -> None:
    """Draw the curves of a clip of IN over time.

    Rotation as the angle from the rest pose and per-axis Euler angles; translation and scale
    by component. Keys are dots; the curves are sampled between keys, so steps and splines
    show.
    """
    from animtool.io.anyformat import load_any
    from animtool.io.container import atomic_write
    from animtool.plot import PATHS, curves_png

    check_png_path(output_path, "'-o' / '--output'")
    chosen = _names(paths)
    bad = [p for p in chosen if p not in PATHS]
    if bad or not chosen:
        raise click.BadParameter(f"expected some of {', '.join(PATHS)}, got {paths!r}",
                                 param_hint="'--paths'")
    asset = load_any(input_path)
    atomic_write({output_path: curves_png(asset, clip_name, _names(bones), chosen)})
    click.echo(f"wrote {output_path}")
