"""viewer: look at clips in the browser (``animtool view``), three.js shipped inside.

:func:`write_html` writes one self-contained page (works offline); :func:`serve` serves the page
and the named files on 127.0.0.1 only; :func:`write_page` is the page ``batch --view-dir``
writes per output. A CLI-level tool, not a pass: it reads files through :mod:`animtool.io`.
"""

from animtool.viewer.build import ViewFile, build_html, open_file, page_data, write_html, write_page
from animtool.viewer.server import ViewerServer, serve

__all__ = ["ViewFile", "ViewerServer", "build_html", "open_file", "page_data", "serve",
           "write_html", "write_page"]
