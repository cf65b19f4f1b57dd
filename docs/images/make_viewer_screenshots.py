"""Screenshots of ``animtool view`` on the sample humanoid, for the README's "Viewer" section.

Run from the repository root (needs the ``view`` extra and Chromium, ``apt-get install
chromium``): ``python docs/images/make_viewer_screenshots.py``. Writes docs/images/viewer_*.png.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from animtool.io import load, save  # noqa: E402
from animtool.passes.compress import CompressOptions, run  # noqa: E402
from animtool.units import Length  # noqa: E402
from animtool.viewer import open_file, write_html  # noqa: E402

SAMPLE = ROOT / "sample_assets" / "humanoid.glb"
OUT = ROOT / "docs" / "images"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
READY = "window.animtool && (window.animtool.ready || window.animtool.error !== null)"


def shoot(browser, html: Path, png: Path, script: str) -> None:
    page = browser.new_page(viewport={"width": 1400, "height": 860})
    page.goto(html.as_uri())
    page.wait_for_function(READY, timeout=120_000)
    error = page.evaluate("window.animtool.error")
    if error:
        raise SystemExit(f"viewer failed: {error}")
    page.evaluate(script)
    page.wait_for_timeout(500)
    page.screenshot(path=str(png))
    page.close()
    sys.stdout.write(f"{png.relative_to(ROOT)}\n")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp_dir = Path(tmp)
        # a coarse compression (1% of rig height, 8-bit rotations) so the error shows
        compressed = tmp_dir / "humanoid_compressed.glb"
        options = CompressOptions(max_error=Length(0.01, relative=True), rotation_bits=8)
        save(run(load(SAMPLE), options)[0], compressed)
        single = tmp_dir / "single.html"
        pair = tmp_dir / "pair.html"
        write_html([open_file(SAMPLE)], single, "Walk")
        write_html([open_file(SAMPLE), open_file(compressed)], pair, "Walk")
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
            shoot(browser, single, OUT / "viewer_walk.png", """(() => {
                const a = window.animtool;
                a.curves(a.node('LeftUpLeg')); a.setTime(0.6); a.orbit(35, 12, 0.8);
            })()""")
            shoot(browser, pair, OUT / "viewer_diff.png", """(() => {
                const a = window.animtool, d = a.diff('Walk');
                a.curves(a.node('LeftForeArm')); a.setTime(d.time); a.orbit(30, 10, 0.8);
            })()""")
            shoot(browser, pair, OUT / "viewer_side_by_side.png", """(() => {
                const a = window.animtool, d = a.diff('Walk');
                a.setLayout('side'); a.curves(a.node('LeftForeArm')); a.setTime(d.time);
                a.orbit(20, 8, 0.8);
            })()""")
            browser.close()


if __name__ == "__main__":
    main()
