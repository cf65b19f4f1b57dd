"""``animtool split``: one file per clip, and/or animation-only files (no meshes or images),
that ``animtool merge`` takes back.

The Asset operations are in core (:meth:`Asset.only_clips`, :meth:`Asset.without_meshes`);
this command names the files and writes them all or none (temporary files renamed into place).
"""

from __future__ import annotations

import re
from pathlib import Path

import click

from animtool.cli.options import input_argument
from animtool.core.asset import Asset
from animtool.errors import UsageError
from animtool.io import container
from animtool.io.anyformat import load_any
from animtool.io.writer import to_bytes

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def file_stem(name: str) -> str:
    """A file-name-safe form of a clip name (``Rig|Walk 2`` -> ``Rig_Walk_2``)."""
    return _UNSAFE.sub("_", name).strip("._") or "clip"


def plan(asset: Asset, stem: str, per_clip: bool, animation_only: bool,
         clips: tuple[str, ...] = ()) -> list[tuple[str, Asset]]:
    """``(file name, asset)`` for each file to write (see :func:`split`'s help)."""
    if not per_clip and not animation_only:
        raise UsageError("split: give --per-clip and/or --animation-only")
    chosen = clips or tuple(c.name for c in asset.clips)
    if not chosen:
        raise UsageError("split: the input has no clips")
    base = asset.only_clips(chosen)
    if animation_only:
        base = base.without_meshes()
    if not per_clip:
        return [(f"{stem}.animations.glb", base)]
    out: list[tuple[str, Asset]] = []
    used: set[str] = set()
    for name in (c.name for c in base.clips):
        fname = file_stem(name)
        k = 2
        while fname.lower() in used:
            fname = f"{file_stem(name)}_{k}"
            k += 1
        used.add(fname.lower())
        out.append((f"{stem}.{fname}.glb", base.only_clips([name])))
    return out


@click.command()
@input_argument
@click.option("--out-dir", "out_dir", required=True,
              type=click.Path(file_okay=False, path_type=Path),
              help="Folder to write the files into (created when missing; its parent must "
                   "exist).")
@click.option("--per-clip", is_flag=True, help="One file per clip: <stem>.<clip>.glb.")
@click.option("--animation-only", is_flag=True,
              help="Files without meshes, materials, textures or images: the nodes (with the "
                   "skins' bind pose) and the animations. Without --per-clip: one file "
                   "<stem>.animations.glb with every clip.")
@click.option("--clip", "clips", multiple=True, metavar="NAME",
              help="Only these clips (repeatable) [default: every clip].")
@click.option("-q", "--quiet", is_flag=True, help="Print nothing on success.")
def split(input_path: Path, out_dir: Path, per_clip: bool, animation_only: bool,
          clips: tuple[str, ...], quiet: bool) -> None:
    """Write the clips of IN as separate .glb files in --out-dir.

    Lossless: each clip is written as it was (keys and storage); a per-clip file keeps the
    whole file but the other animations. ``animtool merge BASE.glb DIR/*.glb`` takes them back.
    """
    asset = load_any(input_path)
    files = plan(asset, file_stem(input_path.stem), per_clip, animation_only, clips)
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"split: --out-dir {out_dir} is not a folder")
    if not out_dir.parent.is_dir():
        raise UsageError(f"split: the parent of --out-dir {out_dir} does not exist")
    targets = {out_dir / name: part for name, part in files}
    source = input_path.resolve()
    for path in targets:
        if path.resolve() == source:
            raise UsageError(f"split: refusing to overwrite the input {input_path}")
    data = {path: to_bytes(part) for path, part in targets.items()}  # everything built first
    out_dir.mkdir(exist_ok=True)
    container.atomic_write(data)
    if not quiet:
        for (path, blob), part in zip(data.items(), targets.values(), strict=True):
            names = ", ".join(repr(c.name) for c in part.clips)
            click.echo(f"wrote {path} ({len(blob)} bytes): {names}")
