"""``animtool convert``: load and save with no pass (the lossless round trip, glb <-> gltf)."""

from __future__ import annotations

from pathlib import Path

import click

from animtool.cli.options import check_output_path, input_argument
from animtool.io import load, save


@click.command()
@input_argument
@click.option("-o", "--output", "output_path", required=True,
              type=click.Path(dir_okay=False, path_type=Path),
              help="Output file; .glb or .gltf (+ .bin beside it) by its extension.")
@click.option("--in-place", is_flag=True, help="Allow the output to be the input file.")
@click.option("-q", "--quiet", is_flag=True, help="Print nothing on success.")
def convert(input_path: Path, output_path: Path, in_place: bool, quiet: bool) -> None:
    """Rewrite IN as OUT (.glb or .gltf) without changing any animation.

    Lossless: every clip samples bit-identically, non-animation data is copied byte for byte,
    and the JSON (extras, extensions, copyright) is kept. External images are embedded when the
    output does not sit beside them.
    """
    check_output_path(input_path, output_path, in_place)
    asset = load(input_path)
    written = save(asset, output_path, overwrite_input=in_place)
    if not quiet:
        for path in written:
            click.echo(f"wrote {path} ({path.stat().st_size} bytes)", err=True)
