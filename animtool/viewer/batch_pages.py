"""viewer.batch_pages: the pages ``batch --view-dir DIR`` writes, one per output.

Each page shows the output against its input (the input is A, the reference of the joint
error), named after the output's path under the batch's out-dir plus ``.html``
(``out/walk.glb`` -> ``DIR/walk.glb.html``), so a CI run can keep them as artifacts.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from animtool.errors import AnimtoolError
from animtool.viewer.build import write_page

PAGE_STATUSES = ("ok", "skipped")  # outputs that exist after the batch


class _Result(Protocol):
    input: str
    output: str
    status: str


@dataclass(frozen=True)
class PageResult:
    """One page: where it went (None when not written) and why not."""

    output: str
    page: Path | None
    problem: str | None = None


def page_path(output: str, out_dir: str | Path, view_dir: str | Path) -> Path:
    """``view_dir / <output relative to out_dir>.html``; outside out_dir: its file name."""
    rel = os.path.relpath(os.path.abspath(output), os.path.abspath(out_dir))
    if rel.startswith(os.pardir):
        rel = os.path.basename(output)
    return Path(view_dir) / f"{rel}.html"


def write_batch_pages(results: Iterable[_Result], out_dir: str | Path, view_dir: str | Path,
                      log: Callable[[str], None] | None = None) -> list[PageResult]:
    """Write a page per output that exists (status ok or skipped); others are passed over.

    A file the viewer cannot read (or a URL: pages are written for local files only) gets no
    page and a ``problem``; it never stops the others.
    """
    out: list[PageResult] = []
    for r in results:
        if r.status not in PAGE_STATUSES:
            continue
        if "://" in r.input or "://" in r.output:
            out.append(PageResult(r.output, None, "URL inputs and outputs get no page"))
            continue
        html = page_path(r.output, out_dir, view_dir)
        try:
            html.parent.mkdir(parents=True, exist_ok=True)
            write_page(r.input, r.output, html)
        except (AnimtoolError, OSError) as exc:
            out.append(PageResult(r.output, None, str(exc)))
            continue
        out.append(PageResult(r.output, html))
    if log is not None:
        written = sum(p.page is not None for p in out)
        log(f"view: {written} page{'s' if written != 1 else ''} in {view_dir}")
        for p in out:
            if p.problem:
                log(f"view: no page for {p.output}: {p.problem}")
    return out
