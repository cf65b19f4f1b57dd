"""Fixtures for the viewer tests: a headless Chromium driven by Playwright, and the assets.

The browser tests skip, saying why, when Playwright (the ``view`` extra) or Chromium
(``/usr/bin/chromium``, Debian's ``chromium`` package; override with ANIMTOOL_CHROMIUM) is
missing; ``.ci/run`` installs both so they run in CI.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "sample_assets"
SHARED_GLTF = REPO.parent / "shared" / "assets" / "gltf"
CHROMIUM = Path(os.environ.get("ANIMTOOL_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
READY = "window.animtool && (window.animtool.ready || window.animtool.error !== null)"
LOCAL = ("file:", "blob:", "data:")
LOAD_TIMEOUT_MS = 120_000  # software WebGL on a shared 2-core machine


def _asset_path(name: str) -> Path:
    path = SAMPLES / name if name.startswith("humanoid.") else SHARED_GLTF / name
    if not path.is_file():
        pytest.skip(f"asset missing: {path}")
    return path


@pytest.fixture(scope="session")
def asset_path() -> Callable[[str], Path]:
    """``asset_path("Fox.glb")``: humanoid.glb/.gltf from sample_assets, the rest from the shared
    assets (the test skips, naming the path, when it is missing)."""
    return _asset_path


def _missing(reason: str) -> None:
    # CI (.ci/run) sets ANIMTOOL_CHROMIUM after installing it: there a missing browser fails
    if "ANIMTOOL_CHROMIUM" in os.environ:
        pytest.fail(f"viewer browser tests cannot run: {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("playwright not installed (pip install 'animtool[view]')")
    if not CHROMIUM.is_file():
        _missing(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


class Page:
    """A viewer page in its own browser context, with its console errors collected."""

    def __init__(self, browser: Any, offline: bool = False) -> None:
        self.context = browser.new_context(viewport={"width": 1200, "height": 800})
        if offline:  # no network at all: offline, and every non-local request aborted
            self.context.set_offline(True)
            self.context.route(lambda url: not url.startswith(LOCAL), lambda r: r.abort())
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))
        self.page.on("request", lambda r: self.requests.append(r.url))

    def open(self, url: str) -> Page:
        self.page.goto(url)
        self.page.wait_for_function(READY, timeout=LOAD_TIMEOUT_MS)
        error = self.page.evaluate("window.animtool.error")
        assert error is None, f"viewer failed: {error}; console: {self.errors}"
        return self

    def js(self, expression: str, arg: Any = None) -> Any:
        return self.page.evaluate(expression, arg)

    def close(self) -> None:
        self.context.close()


@pytest.fixture
def open_page(browser: Any) -> Iterator[Callable[..., Page]]:
    pages: list[Page] = []

    def _open(url: str, offline: bool = False) -> Page:
        p = Page(browser, offline)
        pages.append(p)
        return p.open(url)

    yield _open
    for p in pages:
        p.close()
