"""``animtool run PIPELINE.toml IN -o OUT``: run a pipeline on one file.

The pipeline is validated before any file is read (exit 2 with every problem and its TOML
path).
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from animtool import pipeline as pl
from animtool.cli.options import (
    check_output_path,
    echo_json,
    format_option,
    in_place_option,
    input_argument,
)
from animtool.io.container import atomic_write

pipeline_argument = click.argument(
    "pipeline_path", metavar="PIPELINE.toml",
    type=click.Path(dir_okay=False, path_type=Path),
)


@click.command("run")
@pipeline_argument
@input_argument
@click.option("-o", "--output", "output_path", required=True,
              type=click.Path(dir_okay=False, path_type=Path), help="Output .glb or .gltf.")
@click.option("--report", "report_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the JSON report (every pass's full report) to this file.")
@in_place_option
@format_option
def run(pipeline_path: Path, input_path: Path, output_path: Path, report_path: Path | None,
        in_place: bool, output_format: str) -> None:
    """Run the passes of PIPELINE.toml on IN, in order, and write OUT.

    The result is byte for byte what running the same passes one by one through their commands
    gives (each pass sees what the previous one would have written). Exit 2 for a bad pipeline
    (every problem, with its TOML path) or unreadable input, 1 when a pass fails; nothing is
    written on error.
    """
    from animtool.cli.main import current_registry

    pipeline = pl.load_pipeline(pipeline_path, current_registry())
    check_output_path(input_path, output_path, in_place)
    result = pl.run_file(pipeline, input_path, output_path, overwrite_input=in_place)
    data = {
        "input": str(input_path), "output": str(output_path),
        "pipeline": str(pipeline_path), "passes": [s.as_dict() for s in result.steps],
        "bytes_in": result.bytes_in, "bytes_out": result.bytes_out,
        "seconds": result.seconds,
    }
    if report_path is not None:
        atomic_write({report_path: (json.dumps(data, indent=2) + "\n").encode()})
    if output_format == "json":
        echo_json(data)
        return
    click.echo(f"{input_path} -> {output_path} ({pipeline_path}: "
               f"{', '.join(s.name for s in pipeline.steps)})")
    width = max(len(s.name) for s in pipeline.steps)
    for step in result.steps:
        click.echo(f"  pass[{step.index}] {step.name:<{width}}  {step.seconds:6.2f} s  "
                   f"{step.describe()}")
    click.echo(f"file bytes {result.bytes_in} -> {result.bytes_out} in {result.seconds:.2f} s")
