"""``animtool`` entry point: the click group, error handling and exit codes.

Exit codes: 0 ok, 1 the asset has errors or a pass failed, 2 usage or unreadable input.
Errors are one line on stderr (``animtool: error: ...``); ``--debug`` shows the traceback.
"""

from __future__ import annotations

import sys

import click

from animtool import __version__
from animtool.cli.compress import compress
from animtool.cli.convert import convert
from animtool.cli.diff import diff
from animtool.cli.ik import foot_lock, ik
from animtool.cli.info import info
from animtool.cli.look_at import look_at
from animtool.cli.pipeline import batch, passes, run
from animtool.cli.plot import plot
from animtool.cli.preview import preview
from animtool.cli.root_motion import root_motion
from animtool.cli.split import split
from animtool.cli.transition import blend, transition
from animtool.cli.validate import validate
from animtool.errors import AnimtoolError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="animtool")
@click.option("--debug", is_flag=True, help="Show tracebacks on errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """animtool: load, inspect, process and write rigged glTF animation.

    \b
    Inspect:    info, validate, diff, plot, preview
    Animation:  compress, root-motion, look-at, transition, blend, ik, foot-lock
    Pipelines:  run, batch, passes
    Package:    convert
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


cli.add_command(info)
cli.add_command(convert)
cli.add_command(compress)
cli.add_command(root_motion)
cli.add_command(look_at)
cli.add_command(transition)
cli.add_command(blend)
cli.add_command(ik)
cli.add_command(foot_lock)
cli.add_command(validate)
cli.add_command(run)
cli.add_command(batch)
cli.add_command(passes)
cli.add_command(diff)
cli.add_command(plot)
cli.add_command(preview)
cli.add_command(split)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main(argv: list[str] | None = None) -> None:
    """Run the CLI and exit with its code; errors become one line on stderr."""
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    try:
        cli.main(args=args, prog_name="animtool", standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.Abort:  # click's form of Ctrl-C (and of an aborted prompt)
        click.echo("animtool: interrupted", err=True)
        sys.exit(130)
    except click.UsageError as exc:
        if debug:
            raise
        hint = f" (see 'animtool {exc.ctx.info_name} --help')" if exc.ctx and exc.ctx.parent else ""
        click.echo(f"animtool: error: {_one_line(exc.format_message())}{hint}", err=True)
        sys.exit(EXIT_USAGE)
    except click.ClickException as exc:
        if debug:
            raise
        click.echo(f"animtool: error: {_one_line(exc.format_message())}", err=True)
        sys.exit(exc.exit_code)
    except AnimtoolError as exc:
        if debug:
            raise
        click.echo(f"animtool: error: {_one_line(str(exc))}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        click.echo("animtool: interrupted", err=True)
        sys.exit(130)
    except Exception as exc:
        if debug:
            raise
        click.echo(
            f"animtool: internal error: {type(exc).__name__}: {_one_line(str(exc))} "
            "(rerun with --debug for the traceback, and please report it)",
            err=True,
        )
        sys.exit(EXIT_FAILED)
    sys.exit(EXIT_OK)


if __name__ == "__main__":  # pragma: no cover
    main()
