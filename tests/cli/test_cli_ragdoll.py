"""``animtool ragdoll``: the command generated from the pass's declaration (issue 18).

"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

pytest.importorskip("mujoco")

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


def test_writes_the_fall_the_model_and_a_json_report(run, tmp_path: Path) -> None:
    out, model = tmp_path / "out.glb", tmp_path / "model.xml"
    res = run("ragdoll", SAMPLE, "-o", out, "--clip", "Walk", "--at", "0.7", "--as", "Fall",
              "--impulse", "Head:0,0,-20", "--write-model", model, "--format", "json")
    assert res.code == 0, res.err
    report = json.loads(res.out)
    data = report.get("ragdoll", report)
    assert data["name"] == "Fall" and out.is_file()
    assert model.read_text(encoding="utf-8") == data["model_xml"]


def test_same_command_same_bytes(run, tmp_path: Path) -> None:
    outs = [tmp_path / "a.glb", tmp_path / "b.glb"]
    for out in outs:
        assert run("ragdoll", SAMPLE, "-o", out, "--clip", "Walk", "--at", "0.7").code == 0
    assert outs[0].read_bytes() == outs[1].read_bytes()


@pytest.mark.parametrize(("args", "words"), [
    (["--at", "99"], "at: expected a time within the clip"),
    (["--at", "0.5", "--impulse", "Tail:1,0,0"], "no bone named 'Tail'"),
    (["--at", "0.5", "--mass", "-3"], "mass"),
    (["--at", "0.5", "--impulse", "Head"], "BONE:x,y,z"),
])
def test_bad_options_exit_2_one_line_nothing_written(run, tmp_path: Path, args: list[str],
                                                      words: str) -> None:
    out = tmp_path / "out.glb"
    res = run("ragdoll", SAMPLE, "-o", out, "--clip", "Walk", *args)
    assert res.code == 2 and words in _one_line(res.err)
    assert not out.exists()


def test_without_mujoco_exit_2_naming_the_extra(run, tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "mujoco", None)
    out = tmp_path / "out.glb"
    res = run("ragdoll", SAMPLE, "-o", out, "--clip", "Walk", "--at", "0.5")
    assert res.code == 2 and "pip install 'animtool[physics]'" in _one_line(res.err)
    assert not out.exists()


def test_help_states_units_and_defaults(run) -> None:
    res = run("ragdoll", "--help")
    assert res.code == 0
    for words in ("--at", "--impulse", "BONE:X,Y,Z", "--mass", "kg", "--write-model",
                  "--blend-back", "--as"):
        assert words in res.out
