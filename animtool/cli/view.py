"""``animtool view``: look at a file's clips (and what a pass did to them) in the browser."""

from __future__ import annotations

from pathlib import Path

import click

_file = click.Path(exists=True, dir_okay=False, path_type=Path)


@click.command()
@click.argument("file_path", metavar="FILE", type=_file)
@click.argument("other_path", metavar="[OTHER]", type=_file, required=False)
@click.option("--clip", "clip_name", default=None,
              help="The clip shown first [default: the first].")
@click.option("--port", type=click.IntRange(0, 65535), default=0, show_default=True,
              help="Port on 127.0.0.1 to serve on; 0 picks a free one.")
@click.option("--no-browser", is_flag=True, help="Print the URL, do not open a browser.")
@click.option("--html", "html_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Write one self-contained .html page (three.js and the files embedded, "
                   "works offline) instead of serving.")
def view(file_path: Path, other_path: Path | None, clip_name: str | None, port: int,
         no_browser: bool, html_path: Path | None) -> None:
    """Show FILE's clips in the browser: mesh, skeleton, timeline with its keys, curves.

    With OTHER (e.g. the input and output of a pass) both rigs move together, each joint
    coloured by its error between the two (the measure of 'animtool diff', A = FILE), and the
    worst joint and time are listed. The page is served on 127.0.0.1 only (stop with Ctrl-C),
    answering only for the files named here; --html writes it to a file instead.
    """
    from animtool.viewer.build import open_file, page_data, write_html

    files = [open_file(file_path)]
    if other_path is not None:
        files.append(open_file(other_path))
    if html_path is not None:
        write_html(files, html_path, clip_name)
        click.echo(str(html_path))
        return
    page_data(files, clip_name)  # reject a bad --clip before binding the port
    from animtool.viewer.server import ViewerServer

    try:
        server = ViewerServer(files, clip_name, port)
    except OSError as exc:
        raise click.ClickException(f"cannot listen on 127.0.0.1:{port} ({exc.strerror})") from None
    click.echo(server.url)
    click.echo("serving on 127.0.0.1 only; press Ctrl-C to stop", err=True)
    if not no_browser:
        import webbrowser

        webbrowser.open(server.url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        click.echo("stopped", err=True)
    finally:
        server.server_close()
