"""The shipped three.js is the pinned npm release, unchanged, and complete for the page."""

from __future__ import annotations

import hashlib
import re
from importlib import resources

from animtool.viewer.page import THREE_MODULES, THREE_VERSION, _module_scripts

STATIC = resources.files("animtool.viewer").joinpath("static", "three")


def _listed() -> dict[str, str]:
    text = STATIC.joinpath("VERSION").read_text("utf-8")
    assert text.startswith(f"three {THREE_VERSION}, from the npm release")
    return {path: digest for digest, path in re.findall(r"^([0-9a-f]{64})  (\S+)$", text, re.M)}


def test_files_match_the_npm_release() -> None:
    listed = _listed()
    assert set(THREE_MODULES.values()) | {"LICENSE"} == set(listed)
    for path, digest in listed.items():
        assert hashlib.sha256(STATIC.joinpath(path).read_bytes()).hexdigest() == digest, path
    assert "MIT License" in STATIC.joinpath("LICENSE").read_text("utf-8")


def test_every_import_is_shipped() -> None:
    scripts = _module_scripts()  # raises when a module imports a file that is not shipped
    for key in (*THREE_MODULES, "animtool-viewer"):
        assert f'data-module="{key}"' in scripts
