"""``animtool diff``: compare two files' clips with the compress error metric (a CI gate)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from animtool.cli.options import echo_json, format_option
from animtool.cli.params import LengthType
from animtool.cli.plotting import check_png_path
from animtool.units import Length

TOP_BONES = 3  # bones listed per clip in the text report

_file = click.Path(exists=True, dir_okay=False, path_type=Path)


def _text(report: Any) -> list[str]:
    lines = [f"rig height {report.rig_height:.4g}, shell {report.shell:.4g}"
             + ("" if report.max_error is None else f", max error {report.max_error:.4g}")]
    for c in report.clips:
        flag = "  OVER" if c.over else ""
        where = f" at {c.time:.4g}s on {c.bone}" if c.bone else ""
        lines.append(f"  {c.name}: max {c.max:.4g}{where}, p99 {c.p99:.4g}{flag}")
        for b in [b for b in c.bones if b.max > 0][:TOP_BONES]:
            lines.append(f"    {b.name}: max {b.max:.4g} at {b.time:.4g}s, p99 {b.p99:.4g}")
        if c.max_weights > 0:
            lines.append(f"    morph weights: max {c.max_weights:.4g}")
        if c.unmatched_nodes:
            lines.append(f"    not in A (ignored): {', '.join(c.unmatched_nodes)}")
    for n in report.only_in_a:
        lines.append(f"  {n}: only in A")
    for n in report.only_in_b:
        lines.append(f"  {n}: only in B")
    return lines


class OverBound(click.ClickException):
    """Some clip's error is over ``--max-error`` (exit 1)."""

    exit_code = 1


def _failure(report: Any) -> str:
    failed = report.failed
    worst = max(failed, key=lambda c: c.max)
    return (f"{len(failed)} clip(s) over --max-error {report.max_error:.4g}: worst "
            f"{worst.name!r} {worst.max:.4g} on bone {worst.bone!r} at {worst.time:.4g}s "
            f"({', '.join(c.name for c in failed)})")


@click.command()
@click.argument("a_path", metavar="A", type=_file)
@click.argument("b_path", metavar="B", type=_file)
@click.option("-o", "--output", "output_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Draw error over time per bone group to this .png (needs animtool[plot]).")
@click.option("--max-error", type=LengthType(), default=None,
              help="Exit 1 when any clip's max error is over this: a length (0.1mm, 3cm, "
                   "0.0002 scene units) or a percentage of A's rig height (0.01%).")
@click.option("--shell", type=LengthType(), default=None,
              help="Virtual vertex distance from each joint [default: as compress, max(0.03 "
                   "scene units, 1.67% of A's rig height)].")
@format_option
def diff(a_path: Path, b_path: Path, output_path: Path | None, max_error: Length | None,
         shell: Length | None, output_format: str) -> None:
    """Compare the clips of B with the same-named clips of A.

    Uses the world-space shell error of the compress pass, A as reference: per clip and bone
    the max and 99th-percentile error and the time where it peaks; clips found on one side
    only are listed. Exit codes: 0 within --max-error (or no bound given), 1 some clip over
    it, 2 bad input.
    """
    from animtool.diff import diff as run_diff
    from animtool.io.anyformat import load_any

    check_png_path(output_path, "'-o' / '--output'")  # fail before the work
    a = load_any(a_path)
    b = load_any(b_path)
    report = run_diff(a, b, max_error=max_error, shell=shell)
    if output_path is not None:
        from animtool.io.container import atomic_write
        from animtool.plot import diff_png

        atomic_write({output_path: diff_png(report)})
    if output_format == "json":
        data = report.as_dict()
        data["a"], data["b"] = str(a_path), str(b_path)
        data["plot"] = None if output_path is None else str(output_path)
        echo_json(data)
    else:
        for line in _text(report):
            click.echo(line)
    if report.failed:
        raise OverBound(_failure(report))
