"""The generated pass command's less common kinds, on a throw-away pass: ``files`` as a
positional argument (paths loaded into Assets before the pass runs, in the CLI and the
pipeline) and an ``output`` option (a report attribute the command writes after the main
output; not a pipeline key)."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest

from animtool import pipeline as pl
from animtool.cli import main as cli_main

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"

MODULE = '''
"""atool_extras: count the clips of other files (a test pass)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from animtool.core.asset import Asset
from animtool.options import option

NAME = "atool_extras"


@dataclass(frozen=True)
class ExtrasOptions:
    others: tuple[Asset, ...] = option((), kind="files", cli_argument=True,
                                       help="Other files whose clips are counted.")
    write_note: str | None = option(None, kind="output", from_report="note",
                                    help="Also write a note to this file.")


@dataclass
class ExtrasReport:
    counts: list[int]
    note: str | None

    def as_dict(self) -> dict[str, Any]:
        return {"counts": self.counts}


def run(asset: Asset, options: ExtrasOptions) -> tuple[Asset, ExtrasReport]:
    counts = [len(o.clips) for o in options.others]
    note = f"{sum(counts)} clips in {len(counts)} files\\n" if options.write_note else None
    return asset, ExtrasReport(counts, note)
'''


@pytest.fixture
def extras(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    (tmp_path / "atool_extras.py").write_text(textwrap.dedent(MODULE))
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("atool_extras", None)
    reg = pl.Registry(pl.PASSES, extra=("atool_extras",))
    cli_main.use_registry(reg)
    yield reg
    cli_main.use_registry(None)
    sys.modules.pop("atool_extras", None)


def test_files_argument_and_output_option(extras: pl.Registry, run, tmp_path: Path) -> None:
    res = run("atool-extras", "--help")
    assert res.code == 0, res.err
    assert "atool-extras [OPTIONS] IN OTHERS..." in res.out
    assert "--write-note FILE" in res.out
    out, note = tmp_path / "out.glb", tmp_path / "note.txt"
    res = run("atool-extras", SAMPLE, SAMPLE, SAMPLE, "-o", out, "--write-note", note,
              "--format", "json")
    assert res.code == 0, res.err
    assert '"counts": [\n    4,\n    4\n  ]' in res.out
    assert note.read_text() == "8 clips in 2 files\n" and out.is_file()
    res = run("atool-extras", SAMPLE, tmp_path / "missing.glb", "-o", tmp_path / "o2.glb")
    assert res.code == 2 and "missing.glb" in res.err and not (tmp_path / "o2.glb").exists()


def test_files_in_a_pipeline_are_loaded_when_it_runs(extras: pl.Registry) -> None:
    spec = extras.get("atool-extras")
    assert spec.keys == ["others"]  # the output option is command-line only
    p = pl.from_passes([("atool-extras", {"others": [str(SAMPLE)]})], extras)
    import animtool

    _, steps = pl.run_pipeline(animtool.load(SAMPLE), p)
    assert steps[0].report_dict() == {"counts": [4]}
    with pytest.raises(pl.PipelineError, match="unknown option of atool-extras"):
        pl.from_passes([("atool-extras", {"write_note": "x.txt"})], extras)
