"""``animtool run``, ``animtool passes`` and ``animtool batch``: pipelines of passes.

``run PIPELINE.toml IN -o OUT`` runs a pipeline on one file; ``passes`` lists the passes with
their options (``--reference`` prints a complete commented pipeline); ``batch PIPELINE.toml
INPUTS... --out-dir DIR`` runs it over many files on a process pool or a Dask cluster.
The pipeline is validated before any file is read (exit 2 with every problem and its TOML path).
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path
from typing import Any

import click

from animtool import batch as batch_mod
from animtool import pipeline as pl
from animtool.cli.options import (
    check_output_path,
    echo_json,
    format_option,
    in_place_option,
    input_argument,
)
from animtool.errors import AnimtoolError
from animtool.io.container import atomic_write


class Interrupted(AnimtoolError):
    """Ctrl-C: the command stopped early, leaving only whole outputs (exit 130)."""

    exit_code = 130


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
    pipeline = pl.load_pipeline(pipeline_path)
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


def _option_dict(o: pl.OptionSpec) -> dict[str, Any]:
    return {"key": o.key, "cli": o.cli_name, "type": o.type_text, "default": o.default,
            "default_text": o.default_description, "unit": o.unit, "range": o.range_text,
            "choices": list(o.choices), "help": o.help}


@click.command("passes")
@click.option("--reference", is_flag=True,
              help="Print a complete commented pipeline (TOML) with every option at its "
                   "default.")
@format_option
def passes(reference: bool, output_format: str) -> None:
    """List the passes a pipeline can use, with their options, defaults, units and ranges."""
    reg = pl.registry()
    if reference:
        click.echo(pl.reference_toml(reg), nl=False)
        return
    if output_format == "json":
        echo_json({"passes": [{"name": s.name, "summary": s.summary, "aliases": list(s.aliases),
                               "options": [_option_dict(o) for o in s.options]} for s in reg],
                   "absent": [e.name for e in reg.absent]})
        return
    wrap = textwrap.TextWrapper(width=96, initial_indent="      ", subsequent_indent="      ")
    for spec in reg:
        click.echo(f"{spec.name}: {spec.summary}")
        for o in spec.options:
            facts = [o.type_text]
            if o.unit and o.unit != "length":
                facts.append(o.unit)
            if o.range_text:
                facts.append(f"range {o.range_text}")
            click.echo(f"  {o.key} = {o.default_description}  [{'; '.join(facts)}]")
            if o.help:
                click.echo(wrap.fill(o.help))
        click.echo("")
    if reg.absent:
        click.echo("not in this version: " + ", ".join(e.name for e in reg.absent))
    click.echo(f"Lengths: {pl.LENGTH_HELP}. 'animtool passes --reference' prints a pipeline "
               "with every option.")


@click.command("batch")
@pipeline_argument
@click.argument("inputs", nargs=-1, required=True, metavar="INPUTS...")
@click.option("--out-dir", required=True, type=click.Path(file_okay=False),
              help="Where outputs go, keeping each input's path relative to the directory "
                   "given (a glob's fixed prefix; a file's name). Inputs are never overwritten. "
                   "Inputs and --out-dir may be fsspec URLs (s3://bucket/lib, file:///shared; "
                   "needs fsspec, from animtool[dask], and the protocol's package, e.g. s3fs).")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=None,
              help=f"Worker processes [default: the CPU count, {batch_mod.cpu_count()} here]; "
                   "1 runs in this process. Range: >= 1.")
@click.option("--scheduler", metavar="ADDR", default=None,
              help="Run on a Dask distributed cluster (tcp://HOST:8786; needs animtool[dask]). "
                   "Workers read and write the paths: inputs and --out-dir must be on a file "
                   "system they share, or URLs they can open.")
@click.option("--report", "report_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the report to FILE instead of stdout (a summary goes to stderr).")
@click.option("--format", "output_format", type=click.Choice(["text", "json", "junit"]),
              default="text", show_default=True,
              help="Report format: text lines, JSON, or JUnit XML (a test case per file).")
@click.option("--skip-existing", is_flag=True,
              help="Skip files whose output exists (resume an interrupted batch).")
@click.option("-q", "--quiet", is_flag=True, help="No progress on stderr.")
# viewer (issue 19): --view-dir
@click.option("--view-dir", "view_dir", type=click.Path(file_okay=False, path_type=Path),
              help="Also write one HTML page per output (output against input, see 'animtool "
                   "view') into this folder, e.g. next to the --report.")
def batch(pipeline_path: Path, inputs: tuple[str, ...], out_dir: str, jobs: int | None,
          scheduler: str | None, report_path: Path | None, output_format: str,
          skip_existing: bool, quiet: bool, view_dir: Path | None) -> None:
    """Run PIPELINE.toml on every file of INPUTS (files, directories, quoted globs, URLs).

    Each file is independent: one that fails is reported (file, pass, message) and the rest go
    on. Progress goes to stderr (a bar on a terminal, plain lines otherwise). Exit 1 when any
    file failed, 2 for a bad pipeline or inputs (nothing is written then); Ctrl-C lets the files
    in progress finish and leaves no partial output (--skip-existing resumes).
    """
    pipeline = pl.load_pipeline(pipeline_path)
    if report_path is not None and any(Path(i).resolve() == report_path.resolve()
                                       for i in inputs if Path(i).exists()):
        raise click.BadParameter("refusing to write the report over an input",
                                 param_hint="'--report'")
    try:
        report = batch_mod.run_batch(pipeline, inputs, out_dir, jobs=jobs, scheduler=scheduler,
                                     skip_existing=skip_existing, quiet=quiet)
    except batch_mod.BatchInterrupted as exc:
        report = exc.report
        if report_path is not None:
            atomic_write({report_path: batch_mod.WRITERS[output_format](report).encode()})
        done = len(report.files) - report.count(batch_mod.NOT_RUN)
        raise Interrupted(f"batch interrupted: {done} of {len(report.files)} files done, every "
                          "output written is whole; rerun with --skip-existing to resume"
                          ) from None
    if view_dir is not None:  # viewer (issue 19): a page per output
        from animtool.viewer.batch_pages import write_batch_pages

        write_batch_pages(report.files, out_dir, view_dir,
                          log=None if quiet else lambda line: click.echo(line, err=True))
    document = batch_mod.WRITERS[output_format](report)
    if report_path is not None:
        atomic_write({report_path: document.encode("utf-8")})
        click.echo(batch_mod.summary_line(report), err=True)
    else:
        click.echo(document, nl=False)
    failed = report.failed
    if failed:
        first = failed[0]
        raise batch_mod.BatchFailed(
            f"batch: {len(failed)} of {len(report.files)} files failed (first: {first.input}: "
            f"{batch_mod.error_text(first.error)})")


COMMANDS = (run, passes, batch)
