"""``animtool validate``: check glTF assets for broken or risky animation, for CI.

Exit codes: 0 no issue at or above ``--fail-on``; 1 some file has one (a file that cannot be
read at all counts as an error); 2 usage errors (bad option, config or code, a PATH that names
nothing).
"""

from __future__ import annotations

import glob
import os
import time
from pathlib import Path

import click

from animtool.cli.reports import WRITERS, FileReport, display, summary_line, text_report
from animtool.errors import AnimtoolError, UsageError
from animtool.io.container import atomic_write
from animtool.validate import (
    RULES,
    Config,
    Issue,
    check_codes,
    load_config,
    severity_name,
    validate_file,
)

SUFFIXES = (".glb", ".gltf")


class ValidationFailed(AnimtoolError):
    """Some file has an issue at or above ``--fail-on`` (exit 1)."""

    exit_code = 1
_GLOB_CHARS = set("*?[")


def _codes(values: tuple[str, ...], option: str) -> list[str]:
    return check_codes([c for v in values for c in v.split(",")], option)


def _inside(path: str, root: str) -> bool:
    return path == root or path.startswith(root.rstrip(os.sep) + os.sep)


def _walk(root: Path) -> list[tuple[str, Issue | None]]:
    """glTF files under ``root`` (sorted), never following a symlink out of it.

    Symlinked directories are not followed. A symlinked file that leads outside ``root`` is
    reported (PATH_OUTSIDE) and not read.
    """
    real_root = os.path.realpath(root)
    out: list[tuple[str, Issue | None]] = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        dirnames.sort()
        for name in sorted(filenames):
            if not name.lower().endswith(SUFFIXES):
                continue
            path = os.path.join(dirpath, name)
            if os.path.islink(path) and not _inside(os.path.realpath(path), real_root):
                out.append((path, Issue("PATH_OUTSIDE", RULES["PATH_OUTSIDE"].severity,
                                        f"Not read: the symlink leads outside {display(str(root))} "
                                        f"(to {display(os.path.realpath(path))})")))
                continue
            out.append((path, None))
    return out


def expand_paths(args: tuple[str, ...]) -> list[tuple[str, Issue | None]]:
    """Files to validate from PATH arguments: files, directories (recursive) and globs.

    Each entry is ``(path, issue)``; ``issue`` is set when the path must not be read. The same
    file named twice is validated once. UsageError for an argument that names nothing.
    """
    entries: list[tuple[str, Issue | None]] = []
    for arg in args:
        if os.path.lexists(arg):
            matches = [arg]
        elif _GLOB_CHARS & set(arg):
            matches = sorted(glob.glob(arg, recursive=True))
            if not matches:
                raise UsageError(f"no files match {display(arg)!r}")
        else:
            raise UsageError(f"no such file or directory: {display(arg)!r}")
        for m in matches:
            if os.path.isdir(m) and not os.path.islink(m):
                found = _walk(Path(m))
                if not found and not (_GLOB_CHARS & set(arg)):
                    raise UsageError(f"no .glb or .gltf files under {display(m)!r}")
                entries.extend(found)
            elif os.path.isdir(m):
                raise UsageError(f"{display(m)!r} is a symlink to a directory; name its target")
            else:
                entries.append((m, None))
    seen: set[str] = set()
    unique = []
    for path, issue in entries:
        key = os.path.realpath(path) if issue is None else path
        if key not in seen:
            seen.add(key)
            unique.append((path, issue))
    if not unique:
        raise UsageError("no .glb or .gltf files to validate")
    return unique


def _rules_text() -> str:
    width = max(len(code) for code in RULES)
    lines = [f"{'code':<{width}}  {'severity':<8}  what (fix)"]
    for rule in RULES.values():
        lines.append(f"{rule.code:<{width}}  {severity_name(rule.severity):<8}  {rule.summary} "
                     f"(fix: {rule.hint})")
    return "\n".join(lines) + "\n"


@click.command()
@click.argument("paths", nargs=-1, metavar="PATH...")
@click.option("--format", "output_format", type=click.Choice(["text", "json", "junit"]),
              default="text", show_default=True,
              help="Report format: text lines, JSON (Khronos report per file), JUnit XML.")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the report to FILE instead of stdout (a summary goes to stderr).")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path),
              help="TOML file: ignore/only code lists, [severity] overrides, fail_on, "
                   "max_issues. Options given on the command line win.")
@click.option("--ignore", multiple=True, metavar="CODE,...",
              help="Drop issues with these codes (repeatable, comma-separated).")
@click.option("--only", multiple=True, metavar="CODE,...",
              help="Keep only issues with these codes (files that cannot be read are always "
                   "reported).")
@click.option("--max-issues", type=click.IntRange(min=0), default=None,
              help="Messages listed per file, most severe first (default: all). Counts and "
                   "the exit code always cover every issue.")
@click.option("--fail-on", type=click.Choice(["error", "warning"]), default=None,
              help="Lowest severity that fails (exit 1).  [default: error]")
@click.option("-v", "--verbose", is_flag=True,
              help="Text format: also list infos and hints.")
@click.option("--list-rules", is_flag=True, help="Print every rule (code, severity, fix) and exit.")
def validate(paths: tuple[str, ...], output_format: str, output: Path | None,
             config_path: Path | None, ignore: tuple[str, ...], only: tuple[str, ...],
             max_issues: int | None, fail_on: str | None, verbose: bool,
             list_rules: bool) -> None:
    """Validate glTF assets for CI: structure animtool relies on, and animation semantics.

    PATH may be .glb/.gltf files, directories (searched recursively; symlinked directories are
    not followed) or quoted globs ('assets/**/*.glb'). Checks the structure the loader depends
    on (indices, accessor bounds, types per path, min/max, counts per interpolation), NaN/Inf,
    key times, non-unit and zero quaternions, hemisphere flips between LINEAR keys, duplicate
    targets, CUBICSPLINE key counts, skins and bind poses, clips that explode the rig, and URIs
    that leave the asset's folder (never opened). See --list-rules.

    Exit 0 when no issue is at or above --fail-on, 1 when one is, 2 for usage errors.
    """
    if list_rules:
        click.echo(_rules_text(), nl=False)
        return
    if not paths:
        raise click.UsageError("expected at least one PATH (file, directory or glob)")
    config, extras = load_config(config_path) if config_path else (Config(), {})
    config = config.merged(_codes(ignore, "--ignore"),
                           _codes(only, "--only") if only else None)
    fail_on = fail_on or extras.get("fail_on", "error")
    if max_issues is None:
        max_issues = extras.get("max_issues")
    files = expand_paths(paths)
    if output is not None:
        out_real = os.path.realpath(output)
        if any(os.path.realpath(p) == out_real for p, _ in files):
            raise click.BadParameter("refusing to write the report over an input file",
                                     param_hint="'-o' / '--output'")
    reports = []
    for path, issue in files:
        start = time.perf_counter()
        found = [issue] if issue is not None else validate_file(path)
        reports.append(FileReport(path, tuple(config.apply(found)),
                                  time.perf_counter() - start, max_issues))
    if output_format == "text":
        document = text_report(reports, fail_on, verbose)
    else:
        document = WRITERS[output_format](reports, fail_on)
    if output is not None:
        atomic_write({output: document.encode("utf-8")})
        click.echo(summary_line(reports, fail_on), err=True)
    else:
        click.echo(document, nl=False)
    failed = sum(r.failed(fail_on) for r in reports)
    if failed:
        raise ValidationFailed(f"validation failed: {failed} of {len(reports)} file"
                               f"{'s' if len(reports) != 1 else ''} with issues at or above "
                               f"{fail_on}")
