"""viewer.page: the viewer page as one HTML document.

three.js (pinned, shipped in ``static/three``) and the viewer's own module are embedded in the
page as base64 text; a small classic script turns them into blob URLs and an import map, so the
page needs no network and no file access: the same document works served from 127.0.0.1 and
opened from disk. The models are either embedded too (``--html``) or fetched from the server's
``/files/<i>`` URLs.
"""

from __future__ import annotations

import base64
import json
import posixpath
import re
from functools import lru_cache
from importlib import resources
from typing import Any

THREE_VERSION = "0.187.0"

# module key (what ``import`` names) -> file under static/three
THREE_MODULES = {
    "three": "lib/three.module.js",
    "three/lib/three.core.js": "lib/three.core.js",
    "three/addons/loaders/GLTFLoader.js": "examples/jsm/loaders/GLTFLoader.js",
    "three/addons/utils/BufferGeometryUtils.js": "examples/jsm/utils/BufferGeometryUtils.js",
    "three/addons/utils/SkeletonUtils.js": "examples/jsm/utils/SkeletonUtils.js",
    "three/addons/controls/OrbitControls.js": "examples/jsm/controls/OrbitControls.js",
    "three/addons/libs/meshopt_decoder.module.js": "examples/jsm/libs/meshopt_decoder.module.js",
}
VIEWER_MODULE = "animtool-viewer"
_PLACEHOLDER = re.compile(r"@(TITLE|STYLE|DATA|FILES|MODULES)@")
_RELATIVE = re.compile(r"""(\bfrom\s*)(['"])(\.{1,2}/[^'"]+)\2""")


def _static(name: str) -> str:
    return resources.files("animtool.viewer").joinpath("static", name).read_text("utf-8")


def _rewrite(source: str, file: str) -> str:
    """``source`` with its relative imports (``'./three.core.js'``) named by module key."""
    by_file = {f: k for k, f in THREE_MODULES.items()}

    def key(match: re.Match[str]) -> str:
        target = posixpath.normpath(posixpath.join(posixpath.dirname(file), match[3]))
        if target not in by_file:
            raise RuntimeError(f"viewer: {file} imports {match[3]!r}, not shipped")
        return f"{match[1]}{match[2]}{by_file[target]}{match[2]}"

    return _RELATIVE.sub(key, source)


@lru_cache(maxsize=1)
def _module_scripts() -> str:
    """``<script type="text/plain" data-module=KEY>`` elements holding every module, base64."""
    parts = []
    modules = {k: _rewrite(_static(f"three/{f}"), f) for k, f in THREE_MODULES.items()}
    modules[VIEWER_MODULE] = _static("viewer.js")
    for key, source in modules.items():
        b64 = base64.b64encode(source.encode("utf-8")).decode("ascii")
        parts.append(f'<script type="text/plain" data-module="{key}">{b64}</script>')
    return "\n".join(parts)


def _json_script(data: Any) -> str:
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    # nothing in it can end the script element or open a comment
    text = text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    return f'<script type="application/json" id="animtool-data">{text}</script>'


def render(data: dict[str, Any], embedded: list[bytes] | None = None) -> str:
    """The page for ``data`` (see :func:`animtool.viewer.build.page_data`).

    Args:
        embedded: the model bytes to embed, one per file (``--html``); ``None`` when the page
            fetches them from the URLs in ``data["files"][i]["url"]``.
    """
    files = ""
    if embedded is not None:
        files = "\n".join(
            f'<script type="text/plain" data-file="{i}">'
            f'{base64.b64encode(b).decode("ascii")}</script>' for i, b in enumerate(embedded))
    title = " vs ".join(f["label"] for f in data["files"])
    values = {"TITLE": _html_escape(f"animtool view: {title}"), "STYLE": _static("viewer.css"),
              "DATA": _json_script(data), "FILES": files, "MODULES": _module_scripts()}
    # one pass over the template, so a placeholder inside a value is never replaced
    return _PLACEHOLDER.sub(lambda m: values[m[1]], _static("page.html"))


def _html_escape(text: str) -> str:
    return (text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace('"', "&quot;"))
