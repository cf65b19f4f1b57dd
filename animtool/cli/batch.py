"""``animtool batch PIPELINE.toml INPUTS... --out-dir DIR``: a pipeline over many files, on a
process pool or a Dask cluster."""

from __future__ import annotations

from pathlib import Path

import click

from animtool import batch as batch_mod
from animtool import pipeline as pl
from animtool.cli.run import pipeline_argument
from animtool.errors import AnimtoolError
from animtool.io.container import atomic_write


class Interrupted(AnimtoolError):
    """Ctrl-C: the command stopped early, leaving only whole outputs (exit 130)."""

    exit_code = 130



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
    if view_dir is not None:  # a viewer page per output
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
