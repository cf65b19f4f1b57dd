"""``animtool run``, ``passes`` and ``batch``: byte-identical to the commands, exit codes, reports.

The commands are registered on the ``animtool`` group here when main.py does not register them.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import click
import pytest

import animtool
from animtool import batch as batch_mod
from animtool import pipeline as pl
from animtool.cli.main import cli
from animtool.cli.pipeline import COMMANDS

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"
SHARED_GLTF = Path(__file__).resolve().parents[3] / "shared" / "assets" / "gltf"

for _command in COMMANDS:
    if _command.name not in cli.commands:
        cli.add_command(_command)

PIPELINE = """
[[pass]]
name = "root-motion"
position = "xz"

[[pass]]
name = "compress"
max_error = "0.1mm"
"""
# options of a pass command that are about files and output, not the pass
# per-run outputs (files, formats, pictures), not pass settings a pipeline carries
IO_PARAMS = {"input_path", "output_path", "report_path", "in_place", "output_format", "plot_path"}


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


@pytest.fixture
def toml(tmp_path: Path):
    def _write(text: str, name: str = "p.toml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return _write


def test_run_equals_the_passes_one_by_one_through_the_cli(run, toml, tmp_path: Path) -> None:
    out = tmp_path / "pipeline.glb"
    res = run("run", toml(PIPELINE), SAMPLE, "-o", out)
    assert res.code == 0, res.err
    assert res.out.splitlines()[0] == f"{SAMPLE} -> {out} ({tmp_path / 'p.toml'}: root-motion, " \
                                      "compress)"
    assert "pass[0] root-motion" in res.out and "pass[1] compress" in res.out
    assert run("root-motion", SAMPLE, "-o", tmp_path / "moved.glb", "--position", "xz").code == 0
    assert run("compress", tmp_path / "moved.glb", "-o", tmp_path / "chain.glb",
               "--max-error", "0.1mm").code == 0
    assert out.read_bytes() == (tmp_path / "chain.glb").read_bytes()


def test_run_json_and_report_file(run, toml, tmp_path: Path) -> None:
    out, report = tmp_path / "out.gltf", tmp_path / "r.json"
    res = run("run", toml('[[pass]]\nname = "compress"\n'), SAMPLE, "-o", out,
              "--format", "json", "--report", report)
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert data == json.loads(report.read_text())
    assert data["input"] == str(SAMPLE) and data["output"] == str(out)
    (step,) = data["passes"]
    assert step["pass"] == "compress" and step["summary"]["bytes_after"] > 0
    assert step["report"]["clips"][0]["name"] == "Idle"  # the pass's full report
    assert data["bytes_out"] == out.stat().st_size + out.with_suffix(".bin").stat().st_size


def test_run_rejects_a_bad_pipeline_before_reading_anything(run, toml, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("run", toml(PIPELINE.replace('"0.1mm"', '"fast"')), SAMPLE, "-o", out)
    assert res.code == 2
    line = _one_line(res.err)
    assert line == (f"animtool: error: {tmp_path / 'p.toml'}: pass[1].max_error: expected a "
                    "length like '0.1mm', '3cm', '0.03' or '0.01%', got 'fast'")
    assert not out.exists()
    res = run("run", toml('[[pass]]\nname = "squash"\nfoo = 1\n'), SAMPLE, "-o", out)
    assert res.code == 2 and "pass[0].name: unknown pass 'squash'; expected one of " in res.err
    assert "root-motion" in res.err and "compress" in res.err
    res = run("run", tmp_path / "none.toml", SAMPLE, "-o", out)
    assert res.code == 2 and "none.toml: no such file" in _one_line(res.err)
    assert not out.exists()


def test_run_pass_failure_exit_codes_and_nothing_written(run, toml, tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    res = run("run", toml('[[pass]]\nname = "root-motion"\nroot = "Nope"\n'), SAMPLE, "-o", out)
    assert res.code == 2  # an unknown bone is a usage error, as in root-motion
    assert _one_line(res.err).startswith("animtool: error: pass[0] root-motion: root_motion: "
                                         "no bone named 'Nope'")
    assert not out.exists()
    res = run("run", toml('[[pass]]\nname = "compress"\n'), SAMPLE, "-o", SAMPLE)
    assert res.code == 2 and "refusing to overwrite the input" in res.err


def test_passes_lists_options_defaults_units_and_ranges(run) -> None:
    res = run("passes")
    assert res.code == 0, res.err
    assert "compress: error-bounded keyframe reduction" in res.out
    assert '  max_error = "0.01%"  [length; range > 0]' in res.out
    assert "  rotation_bits = unset (chosen per track)  [integer; range 8 or 16 (4-16 with " \
           "meshopt)]" in res.out
    assert '  position = "xz"  [one of xz, xyz, y, none]' in res.out
    data = json.loads(run("passes", "--format", "json").out)
    names = [p["name"] for p in data["passes"]]
    assert names == pl.registry().names
    compress = data["passes"][names.index("compress")]
    assert compress["options"][0] == {
        "key": "max_error", "cli": "--max-error", "type": "length", "default": "0.01%",
        "default_text": '"0.01%"', "unit": "length", "range": "> 0", "choices": [],
        "help": pl.registry().get("compress").options[0].help}


def test_passes_reference_is_the_registry_reference_and_parses(run) -> None:
    res = run("passes", "--reference")
    assert res.code == 0, res.err
    assert res.out == pl.reference_toml()
    data = tomllib.loads(res.out)
    assert [t["name"] for t in data["pass"]] == pl.registry().names


@pytest.mark.parametrize("name", ["root-motion", "compress"])
def test_pipeline_options_are_the_commands_options(name: str) -> None:
    """Same names (dashes as underscores), defaults and choices as the pass's CLI command."""
    command = cli.commands[name]
    params = {p.opts[-1]: p for p in command.params
              if isinstance(p, click.Option) and p.name not in IO_PARAMS}
    spec = pl.registry().get(name)
    assert sorted(params) == sorted(o.cli_name for o in spec.options)
    # the values the command gets when no option is given (click's conversion applied)
    values = command.make_context(name, [str(SAMPLE), "-o", "x.glb"]).params
    for o in spec.options:
        param = params[o.cli_name]
        want = None if o.default is None else o.convert(o.default)
        assert values[param.name] == want, (o.key, values[param.name], want)
        if isinstance(param.type, click.Choice):
            assert tuple(param.type.choices) == o.choices, o.key
        if param.is_flag:
            assert o.kind == "bool", o.key


def _library(root: Path) -> Path:
    lib = root / "lib"
    (lib / "sub").mkdir(parents=True)
    shutil.copy(SAMPLE, lib / "a.glb")
    shutil.copy(SAMPLE, lib / "sub" / "b.glb")
    (lib / "sub" / "bad.glb").write_bytes(b"not a glTF at all")
    small = SHARED_GLTF / "SimpleSkin.gltf"
    if small.is_file():
        shutil.copy(small, lib / "sub" / "skin.gltf")
    return lib


def test_batch_jobs_2_junit_report_progress_and_exit_1(run, toml, tmp_path: Path) -> None:
    lib, out, report = _library(tmp_path), tmp_path / "out", tmp_path / "report.xml"
    n = len([p for p in lib.rglob("*") if p.is_file()])
    res = run("batch", toml('[[pass]]\nname = "compress"\n'), lib, "--out-dir", out,
              "--jobs", "2", "--format", "junit", "--report", report)
    assert res.code == 1
    assert res.out == ""
    err = res.err.splitlines()
    assert err[0] == f"batch: {n} files, 1 pass (compress), 2 jobs"
    assert any(line.startswith(f"batch: {n}/{n} files, 1 failed, ") for line in err)
    assert any(line.startswith("batch: FAILED ") and "bad.glb" in line for line in err)
    assert any(line.startswith(f"batch: FAILED: {n} files: {n - 1} ok, 1 failed") for line in err)
    assert err[-1].startswith(f"animtool: error: batch: 1 of {n} files failed (first: ")
    suite = ET.parse(report).getroot().find("testsuite")
    assert suite.get("tests") == str(n) and suite.get("failures") == "1"
    (case,) = [c for c in suite.findall("testcase") if c.find("failure") is not None]
    assert case.get("name").endswith("bad.glb") and case.find("failure").get("type") == "load"
    assert (out / "a.glb").is_file() and (out / "sub" / "b.glb").is_file()
    assert not (out / "sub" / "bad.glb").exists()
    assert animtool.load(out / "sub" / "b.glb").clips


def test_batch_json_to_stdout_and_skip_existing(run, toml, tmp_path: Path) -> None:
    lib, out = _library(tmp_path), tmp_path / "out"
    (lib / "sub" / "bad.glb").unlink()
    p = toml('[[pass]]\nname = "compress"\nmax_error = "1mm"\n')
    res = run("batch", p, str(lib / "**" / "*.glb"), "--out-dir", out, "--jobs", "1",
              "--format", "json", "--quiet")
    assert res.code == 0, res.err
    assert res.err == ""  # --quiet
    data = json.loads(res.out)
    assert [f["status"] for f in data["files"]] == ["ok", "ok"]
    assert data["summary"]["jobs"] == 1
    res = run("batch", p, str(lib / "**" / "*.glb"), "--out-dir", out, "--skip-existing",
              "--format", "json", "-q")
    assert res.code == 0, res.err
    assert [f["status"] for f in json.loads(res.out)["files"]] == ["skipped", "skipped"]


def test_batch_usage_errors(run, toml, tmp_path: Path) -> None:
    lib = _library(tmp_path)
    p = toml('[[pass]]\nname = "compress"\n')
    res = run("batch", p, lib, "--out-dir", lib)
    assert res.code == 2 and "refusing to overwrite the input" in _one_line(res.err)
    res = run("batch", p, tmp_path / "nothing", "--out-dir", tmp_path / "o")
    assert res.code == 2 and "no such file or directory" in _one_line(res.err)
    res = run("batch", toml('[[pass]]\nname = "compress"\nshell = 0\n'), lib, "--out-dir",
              tmp_path / "o")
    assert res.code == 2 and "pass[0].shell: expected a positive length, got 0" in res.err
    assert not (tmp_path / "o").exists()  # nothing touched
    res = run("batch", p, lib, "--out-dir", tmp_path / "o", "--jobs", "0")
    assert res.code == 2


def test_batch_scheduler_without_dask_says_which_extra(run, toml, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    real = importlib.util.find_spec

    def find_spec(name: str, *args):
        return None if name == "distributed" else real(name, *args)

    monkeypatch.setattr(batch_mod.importlib.util, "find_spec", find_spec)
    res = run("batch", toml('[[pass]]\nname = "compress"\n'), SAMPLE, "--out-dir",
              tmp_path / "o", "--scheduler", "tcp://127.0.0.1:8786")
    assert res.code == 2
    assert _one_line(res.err) == ("animtool: error: --scheduler needs Dask distributed; install "
                                  "the dask extra: pip install 'animtool[dask]'")
    assert not (tmp_path / "o").exists()
