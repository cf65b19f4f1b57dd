"""viewer.server: serve the page and the named files on 127.0.0.1, nothing else.

The server answers exactly these paths (the raw request path, query string ignored):
``/`` (the page) and ``/files/<i>`` (the bytes three.js loads for the i-th file named on the
command line). Anything else, including ``../`` escapes, absolute paths and their URL-encoded
forms, is a 404 without touching the file system: no path from a request is ever joined to a
directory. A request whose ``Host`` is not this server (DNS rebinding) is refused with 403.
"""

from __future__ import annotations

import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from animtool.viewer.build import ViewFile, page_data
from animtool.viewer.page import render

HOST = "127.0.0.1"


class ViewerServer(ThreadingHTTPServer):
    """An HTTP server on 127.0.0.1 for one set of files (``port=0``: a free port)."""

    daemon_threads = True

    def __init__(self, files: list[ViewFile], clip: str | None = None, port: int = 0) -> None:
        self.routes: dict[str, tuple[bytes, str]] = {}
        for i, f in enumerate(files):
            self.routes[f"/files/{i}"] = (f.model, "model/gltf-binary")
        data = page_data(files, clip, urls=[f"/files/{i}" for i in range(len(files))])
        page = render(data).encode("utf-8")
        self.routes["/"] = (page, "text/html; charset=utf-8")
        self.routes["/index.html"] = self.routes["/"]
        super().__init__((HOST, port), _Handler)

    @property
    def port(self) -> int:
        return int(self.server_address[1])

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}/"

    def start(self) -> threading.Thread:
        """Serve in a background thread (for tests); stop with :meth:`shutdown`."""
        thread = threading.Thread(target=self.serve_forever, daemon=True)
        thread.start()
        return thread


class _Handler(BaseHTTPRequestHandler):
    server: ViewerServer
    server_version = "animtool-view"
    sys_version = ""

    def log_message(self, format: str, *args: Any) -> None:
        pass  # quiet: the CLI prints the URL, not every request

    def _allowed_host(self) -> bool:
        host = (self.headers.get("Host") or "").strip().lower()
        return host in {f"{HOST}:{self.server.port}", f"localhost:{self.server.port}"}

    def _answer(self, body: bool) -> None:
        if not self._allowed_host():
            self.send_error(HTTPStatus.FORBIDDEN, "unexpected Host header")
            return
        route = self.server.routes.get(self.path.split("?", 1)[0])
        if route is None:
            self.send_error(HTTPStatus.NOT_FOUND)
            return
        data, kind = route
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(data)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        if body:
            self.wfile.write(data)

    def do_GET(self) -> None:
        self._answer(True)

    def do_HEAD(self) -> None:
        self._answer(False)


def serve(files: list[ViewFile], clip: str | None = None, port: int = 0) -> ViewerServer:
    """A started :class:`ViewerServer` (bound, serving in a thread)."""
    server = ViewerServer(files, clip, port)
    server.start()
    return server
