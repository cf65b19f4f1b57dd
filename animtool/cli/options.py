"""Shared click options and output helpers for animtool commands."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

input_argument = click.argument(
    "input_path",
    metavar="IN",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
)

report_option = click.option(
    "--report", "report_path", type=click.Path(dir_okay=False, path_type=Path),
    help="Also write the JSON report to this file.")
in_place_option = click.option("--in-place", is_flag=True,
                               help="Allow the output to be the input file.")
format_option = click.option(
    "--format",
    "output_format",
    type=click.Choice(["text", "json"]),
    default="text",
    show_default=True,
    help="Result format on stdout.",
)


def echo_json(data: Any) -> None:
    click.echo(json.dumps(data, indent=2, ensure_ascii=False))


def check_output_path(input_path: Path, output_path: Path, in_place: bool) -> None:
    """Reject writing over the input unless ``--in-place`` was given."""
    if output_path.suffix.lower() not in (".glb", ".gltf"):
        raise click.BadParameter(
            f"expected a path ending in .glb or .gltf, got {output_path.name!r}",
            param_hint="'-o' / '--output'",
        )
    same = output_path.exists() and output_path.resolve() == input_path.resolve()
    if same and not in_place:
        raise click.BadParameter(
            "refusing to overwrite the input; name another output or pass --in-place",
            param_hint="'-o' / '--output'",
        )


def emit_report(data: dict[str, Any], input_path: Path, output_path: Path,
                report_path: Path | None, output_format: str,
                text: Callable[[dict[str, Any]], list[str]]) -> None:
    """A pass command's result: the JSON report to ``--report`` (written atomically), then the
    report on stdout as JSON or as the lines ``text`` makes of it."""
    from animtool.io.container import atomic_write

    data["input"] = str(input_path)
    data["output"] = str(output_path)
    if report_path is not None:
        atomic_write({report_path: (json.dumps(data, indent=2) + "\n").encode()})
    if output_format == "json":
        echo_json(data)
        return
    for line in text(data):
        click.echo(line)
    if data.get("plot"):
        click.echo(f"wrote plot {data['plot']}")
