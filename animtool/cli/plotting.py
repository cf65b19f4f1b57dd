"""Picture output shared by the commands: PNG paths checked before any work, and ``--plot``.

``preview``, ``plot`` and ``diff`` check their ``-o`` PNG with :func:`check_png_path`; the pass
commands (compress, root-motion, look-at, transition, foot-lock) take :data:`plot_option` and
follow one order, so a bad path or a failed pass writes nothing::

    check_png_path(plot_path, "'--plot'")          # before loading: exit 2 on a bad path
    result, report = run(asset, options)            # the pass; its errors exit before drawing
    png = render_plot(plot_path, lambda: draw(asset, result, report))
    save(result, output_path)
    data = write_plot(plot_path, png, report.as_dict())   # the picture, and "plot" in the report

:func:`run_pass` is that order for a command whose pass reads one file and writes one.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from animtool.errors import UsageError

plot_option = click.option(
    "--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
    metavar="OUT.png",
    help="Also draw a before/after picture of what the pass changed to this .png, written "
         "only when the pass succeeds (needs animtool[plot]).")


def check_png_path(path: Path | None, param_hint: str) -> None:
    """Reject a picture path before any work: not ``.png`` (click usage error), matplotlib
    missing, an existing directory, or a folder that does not exist or is not writable
    (UsageError); each exits 2 with one line. ``None`` (no picture asked for) passes."""
    if path is None:
        return
    if path.suffix.lower() != ".png":
        raise click.BadParameter(f"expected a path ending in .png, got {path.name!r}",
                                 param_hint=param_hint)
    from animtool.plot import require_matplotlib

    require_matplotlib()
    where = param_hint.split(" / ")[-1].strip("'")
    if path.is_dir():
        raise UsageError(f"{where}: cannot write {path}: it is a directory")
    folder = path.parent
    if not folder.is_dir():
        raise UsageError(f"{where}: cannot write {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"{where}: cannot write {path}: folder {folder} is not writable")
    if path.exists() and not os.access(path, os.W_OK):
        raise UsageError(f"{where}: cannot write {path}: the file is not writable")


def render_plot(path: Path | None, draw: Callable[[], bytes]) -> bytes | None:
    """``draw()`` when a picture was asked for (``path`` given), else ``None``."""
    return None if path is None else draw()


def write_plot(path: Path | None, png: bytes | None, data: dict[str, Any]) -> dict[str, Any]:
    """Write ``png`` to ``path`` (atomically) when both are given; returns the report ``data``,
    with ``"plot"``: the path written, when one was (the text report then ends with it)."""
    from animtool.io.container import atomic_write

    if path is not None and png is not None:
        atomic_write({path: png})
        data["plot"] = str(path)
    return data


def run_pass(input_path: Path, output_path: Path, run: Callable[[Any], tuple[Any, Any]], *,
             in_place: bool, report_path: Path | None, output_format: str,
             text: Callable[[dict[str, Any]], list[str]], plot_path: Path | None = None,
             draw: Callable[[Any, Any, Any], bytes] | None = None) -> None:
    """Load ``input_path``, ``run(asset) -> (result, report)``, draw ``draw(asset, result,
    report)`` when a picture was asked for, save the result, then the picture, then print the
    report: a failure at any step leaves nothing written after it."""
    from animtool.cli.options import emit_report
    from animtool.io import save
    from animtool.io.anyformat import load_any

    asset = load_any(input_path)
    result, report = run(asset)
    png = None if draw is None else render_plot(plot_path, lambda: draw(asset, result, report))
    save(result, output_path, overwrite_input=in_place)
    emit_report(write_plot(plot_path, png, report.as_dict()), input_path, output_path,
                report_path, output_format, text)

