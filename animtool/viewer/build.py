"""viewer.build: load the files (through animtool.io), gather the page data, write pages."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from animtool.core.asset import Asset
from animtool.errors import UsageError
from animtool.viewer.data import file_data, pair_data
from animtool.viewer.page import THREE_VERSION, render

GLB_MAGIC = b"glTF"


@dataclass(frozen=True)
class ViewFile:
    """One file named on the command line: its path, the Asset, the bytes three.js loads."""

    path: Path
    asset: Asset
    model: bytes  # GLB or glTF bytes: the file itself when it is a GLB, else written by io


def open_file(path: str | Path) -> ViewFile:
    """Load ``path`` with :func:`animtool.io.anyformat.load_any`.

    three.js gets the original bytes of a GLB; a ``.gltf`` (whose external buffers three.js
    would have to fetch), BVH or FBX file is handed over as the GLB animtool writes from it.
    """
    from animtool.io import to_bytes
    from animtool.io.anyformat import load_any
    from animtool.io.container import read_file

    path = Path(path)
    asset = load_any(path)
    raw = read_file(path)
    model = raw if raw[:4] == GLB_MAGIC else to_bytes(asset)
    return ViewFile(path, asset, model)


def page_data(files: list[ViewFile], clip: str | None = None,
              urls: list[str] | None = None) -> dict[str, Any]:
    """The JSON the page reads: per file its nodes and clips, for two files the diff set-up.

    Raises :class:`UsageError` when ``clip`` is not a clip of the first file.
    """
    if not 1 <= len(files) <= 2:
        raise UsageError(f"view: expected one or two files, got {len(files)}")
    first = files[0].asset
    names = [c.name for c in first.clips]
    if clip is not None and clip not in names:
        raise UsageError(f"view: no clip {clip!r} in {files[0].path} (clips: "
                         f"{', '.join(repr(n) for n in names) or 'none'})")
    entries = []
    for i, f in enumerate(files):
        entry = file_data(f.asset, f.path.name)
        entry["url"] = None if urls is None else urls[i]
        entries.append(entry)
    return {"three": THREE_VERSION, "files": entries, "clip": clip,
            "pair": pair_data(first, files[1].asset) if len(files) == 2 else None}


def build_html(files: list[ViewFile], clip: str | None = None) -> str:
    """A self-contained page (three.js and the models embedded) for ``files``."""
    return render(page_data(files, clip), [f.model for f in files])


def write_html(files: list[ViewFile], out: str | Path, clip: str | None = None) -> Path:
    """Write :func:`build_html` to ``out`` (temp file then rename); never over an input."""
    from animtool.io.container import atomic_write

    out = Path(out)
    for f in files:
        if out.resolve() == f.path.resolve():
            raise UsageError(f"view: --html {out} would overwrite the input {f.path}")
    atomic_write({out: build_html(files, clip).encode("utf-8")})
    return out


def write_page(input_path: str | Path, output_path: str | Path | None,
               html_path: str | Path) -> Path:
    """The page for one batch output: ``output_path`` against ``input_path``, both clips
    overlaid with the diff colouring (just ``input_path`` when ``output_path`` is None)."""
    files = [open_file(input_path)]
    if output_path is not None:
        files.append(open_file(output_path))
    return write_html(files, html_path)
