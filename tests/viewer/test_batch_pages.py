"""``batch --view-dir``: a page per output, output against input (write_page tested directly,
then through the CLI)."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest

from animtool.cli.main import main
from animtool.io.anyformat import load_any
from animtool.viewer import write_page
from animtool.viewer.batch_pages import page_path, write_batch_pages


@dataclass
class _Result:
    input: str
    output: str
    status: str


def _compressed(src: Path, out: Path) -> Path:
    with pytest.raises(SystemExit) as exc:
        main(["compress", str(src), "-o", str(out), "--max-error", "0.5%"])
    assert exc.value.code == 0
    return out


def test_write_page_shows_output_against_input(tmp_path: Path, asset_path, open_page) -> None:
    src = asset_path("humanoid.glb")
    out = _compressed(src, tmp_path / "out.glb")
    html = write_page(src, out, tmp_path / "page.html")
    page = open_page(html.as_uri())
    labels = page.js("[...document.querySelectorAll('#files div')].map(d => d.textContent)")
    assert labels == ["A: humanoid.glb", "B: out.glb"]
    assert page.js("window.animtool.diff('Walk').max") > 0
    assert page.js("document.getElementById('diff').hidden") is False
    assert page.errors == []


def test_page_names_follow_the_output_layout(tmp_path: Path) -> None:
    out_dir = tmp_path / "out"
    assert page_path(str(out_dir / "a" / "walk.glb"), out_dir, tmp_path / "v") == (
        tmp_path / "v" / "a" / "walk.glb.html")
    assert page_path("/elsewhere/x.glb", out_dir, tmp_path / "v") == tmp_path / "v" / "x.glb.html"


def test_failed_missing_and_url_files_get_no_page(tmp_path: Path, asset_path) -> None:
    src = asset_path("humanoid.glb")
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    good = _compressed(src, out_dir / "good.glb")
    results = [_Result(str(src), str(good), "ok"),
               _Result(str(src), str(out_dir / "failed.glb"), "failed"),
               _Result(str(src), str(out_dir / "gone.glb"), "ok"),
               _Result("s3://bucket/x.glb", "s3://bucket/out/x.glb", "ok")]
    lines: list[str] = []
    pages = write_batch_pages(results, out_dir, tmp_path / "pages", log=lines.append)
    assert [p.page for p in pages] == [tmp_path / "pages" / "good.glb.html", None, None]
    assert (tmp_path / "pages" / "good.glb.html").is_file()
    assert not (tmp_path / "pages" / "gone.glb.html").exists()
    assert lines[0] == f"view: 1 page in {tmp_path / 'pages'}"
    assert any("gone.glb" in line for line in lines)


def test_batch_view_dir_writes_a_page_per_output(tmp_path: Path, capsys) -> None:
    samples = Path(__file__).resolve().parents[2] / "sample_assets"
    lib = tmp_path / "lib"
    lib.mkdir()
    for name in ("a.glb", "b.glb"):
        shutil.copy(samples / "humanoid.glb", lib / name)
    toml = tmp_path / "p.toml"
    toml.write_text('[[pass]]\nname = "compress"\nmax_error = "0.5%"\n')
    with pytest.raises(SystemExit) as exc:
        main(["batch", str(toml), str(lib), "--out-dir", str(tmp_path / "out"), "--jobs", "1",
              "--report", str(tmp_path / "report.json"), "--format", "json",
              "--view-dir", str(tmp_path / "pages"), "-q"])
    assert exc.value.code == 0, capsys.readouterr().err
    pages = sorted(p.name for p in (tmp_path / "pages").iterdir())
    assert pages == ["a.glb.html", "b.glb.html"]
    text = (tmp_path / "pages" / "a.glb.html").read_text()
    clips = [c.name for c in load_any(samples / "humanoid.glb").clips]
    assert all(f'"name":"{c}"' in text for c in clips)
