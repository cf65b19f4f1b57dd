"""``animtool compress``: error-bounded keyframe reduction and rotation quantization."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from animtool import before_after
from animtool.cli.options import (
    check_output_path,
    emit_report,
    format_option,
    in_place_option,
    input_argument,
    report_option,
)
from animtool.cli.params import LengthType
from animtool.cli.plotting import check_png_path, plot_option, render_plot, write_plot
from animtool.core.asset import Asset
from animtool.io import load, save
from animtool.io import meshopt as meshopt_io
from animtool.io.anyformat import load_any
from animtool.passes import compress as compress_pass
from animtool.units import Length


@click.command()
@input_argument
@click.option("-o", "--output", "output_path", required=True,
              type=click.Path(dir_okay=False, path_type=Path), help="Output .glb or .gltf.")
@click.option("--max-error", type=LengthType(), default="0.01%", show_default=True,
              help="Bound on world-space vertex error per clip: a length (0.1mm, 3cm, 0.0002 "
                   "scene units) or a percentage of rig height (0.01% = 1e-4 x height, "
                   "0.18 mm on a 1.8 m character). Range: > 0.")
@click.option("--shell", type=LengthType(), default=None,
              help="Virtual vertex distance from each joint [default: max(0.03 scene units, "
                   "1.67% of rig height)]. Range: > 0.")
@click.option("--weights-tolerance", type=click.FloatRange(min=0, min_open=True), default=1e-3,
              show_default=True, help="Bound on morph weight error (absolute). Range: > 0.")
@click.option("--rotation-bits", type=int, default=None,
              help="Rotation storage: 16 (normalized SHORT), 8 (BYTE where it fits, else "
                   "SHORT) [default: chosen per track]. Range: 8 or 16 (4-16 with --meshopt).")
@click.option("--keep-constant", is_flag=True,
              help="Keep tracks that equal the rest pose (as one key) instead of dropping them.")
@click.option("--meshopt", is_flag=True,
              help="Write EXT_meshopt_compression buffer views: quaternion filter with bits "
                   "per track from the budget, exponential filter for translation and scale, "
                   "times unfiltered (needs animtool[meshopt]). The extension is required.")
@click.option("--meshopt-fallback", is_flag=True,
              help="With --meshopt: keep plain data beside the compressed streams, so readers "
                   "without the extension still load the file (the extension is then optional).")
@report_option
@in_place_option
@plot_option
@format_option
def compress(input_path: Path, output_path: Path, max_error: Length, shell: Length | None,
             weights_tolerance: float, rotation_bits: int | None, keep_constant: bool,
             meshopt: bool, meshopt_fallback: bool, report_path: Path | None, in_place: bool,
             plot_path: Path | None, output_format: str) -> None:
    """Compress every clip of IN within a guaranteed world-space error bound.

    Drops tracks that equal the rest pose, collapses constant tracks, removes keys that
    interpolation reproduces, and stores rotations as normalized SHORT or BYTE; the result is
    decoded and measured against IN on every key and a 120 Hz grid, and any clip over the bound
    is rebuilt tighter (or kept as it came). Timing and interpolation meaning never change.
    """
    if meshopt_fallback and not meshopt:
        raise click.UsageError("--meshopt-fallback needs --meshopt")
    allowed = range(4, 17) if meshopt else (8, 16)
    if rotation_bits is not None and rotation_bits not in allowed:
        what = ("4-16 (the meshopt quaternion filter)" if meshopt else
                "8 or 16 (glTF stores rotations as normalized BYTE or SHORT)")
        raise click.BadParameter(f"expected {what}, got {rotation_bits}",
                                 param_hint="'--rotation-bits'")
    if meshopt:
        meshopt_io.require()
    check_output_path(input_path, output_path, in_place)
    check_png_path(plot_path, "'--plot'")
    options = compress_pass.CompressOptions(
        max_error=max_error, shell=shell, weights_tolerance=weights_tolerance,
        rotation_bits=rotation_bits, keep_constant=keep_constant, meshopt=meshopt,
    )
    mode = ("fallback" if meshopt_fallback else "required") if meshopt else None
    asset = load_any(input_path)
    result, report = compress_pass.run(asset, options)
    result, report = _write_verified(asset, result, report, output_path, in_place, mode)
    data = report.as_dict()
    png = render_plot(plot_path, lambda: _plot(asset, output_path, data))
    emit_report(write_plot(plot_path, png, data), input_path, output_path, report_path,
                output_format, _text)


def _plot(asset: Asset, output_path: Path, data: dict[str, Any]) -> bytes:
    """The error of the file as written against the input, per bone group (``--plot``)."""
    return before_after.compress_png(asset, load(output_path), data["max_error"], data["shell"])


def _write_verified(asset: Asset, result: Asset, report: compress_pass.CompressReport,
                    output_path: Path, in_place: bool,
                    mode: str | None) -> tuple[Asset, compress_pass.CompressReport]:
    """Save, decode the written file, and measure it against the input.

    The report's errors and bytes become those of the file as written. A clip over the bound
    (which the pass's own check makes unexpected) is replaced by the input clip, exactly as it
    came, and the file is written again.
    """
    for _ in range(len(asset.clips) + 1):  # each round keeps at least one more clip as it came
        save(result, output_path, overwrite_input=in_place, meshopt=mode)
        failed = compress_pass.check_written(asset, load(output_path), report)
        if not failed:
            return result, report
        result = compress_pass.keep_as_they_came(result, asset, report, failed)
    raise AssertionError("unreachable: every clip kept as it came passes the check")


def _text(data: dict[str, Any]) -> list[str]:
    lines = [
        f"{data['input']} -> {data['output']}",
        f"bound {data['max_error']:.4g} scene units (rig height {data['rig_height']:.4g}), "
        f"shell {data['shell']:.4g}",
    ]
    width = max([4, *(len(c["name"]) for c in data["clips"])])
    lines.append(f"  {'clip':<{width}}  {'keys':>15}  {'bytes':>17}  {'max err':>9}  "
                 f"{'p99 err':>9}  stages")
    for c in data["clips"]:
        keys = f"{c['keys_before']}->{c['keys_after']}"
        size = f"{c['bytes_before']}->{c['bytes_after']}"
        stages = "kept as it came" if c["kept_original"] else ", ".join(c["stages"]) or "-"
        lines.append(f"  {c['name']:<{width}}  {keys:>15}  {size:>17}  {c['max_error']:9.3g}  "
                     f"{c['p99_error']:9.3g}  {stages}")
    before, after = data["bytes_before"], data["bytes_after"]
    ratio = after / before if before else 1.0
    lines.append(f"animation bytes {before} -> {after} ({ratio:.1%})")
    return lines
