"""``animtool run``, ``passes`` and ``batch``: byte-identical to the commands, exit codes, reports;
every pass has a generated command whose options are the pass's declared ones."""

from __future__ import annotations

import importlib
import importlib.util
import json
import shutil
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import click
import pytest

import animtool
from animtool import pipeline as pl
from animtool.cli.main import cli

SAMPLE = Path(__file__).resolve().parents[2] / "sample_assets" / "humanoid.glb"
SHARED_GLTF = Path(__file__).resolve().parents[3] / "shared" / "assets" / "gltf"

PIPELINE = """
[[pass]]
name = "root-motion"
position = "xz"

[[pass]]
name = "compress"
max_error = "0.1mm"
"""
# options of a pass command that are per-run outputs (files, formats, pictures), not pass
# settings a pipeline carries. Every other option of every pass command is a pipeline option.
# (look-at's --limits and the --target-track of look-at and ik name a JSON file on the command
# line; in a pipeline the same key takes that file's content inline, because batch re-reads the
# pipeline in worker processes and on Dask machines where the path may not exist:
# test_pipeline_values_give_the_commands_options checks the two give the same options.)
IO_PARAMS = {"input_path", "output_path", "report_path", "in_place", "output_format", "plot_path"}
# options a command requires: given so that click computes the others' defaults
REQUIRED = {
    "transition": ["--from", "Walk", "--to", "Run"],
    "blend": ["--clips", "Walk,Run", "--weights", "1,1"],
    "look-at": ["--clip", "Idle"],
    "ik": ["--clip", "Idle", "--effector", "LeftHand"],
}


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
    assert "  rotation_bits = unset (chosen per track)  [integer; range 8, 16 or 32 (4-16 " \
           "with meshopt)]" in res.out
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


def _command(name: str) -> click.Command:
    ctx = click.Context(cli)
    command = cli.get_command(ctx, name)
    assert command is not None, name
    return command


def _matched(name: str) -> tuple[click.Command, dict[str, click.Option]]:
    """The command and, per pipeline option key, the command's option of that name."""
    command = _command(name)
    params = [p for p in command.params
              if isinstance(p, click.Option) and p.name not in IO_PARAMS]
    spec = pl.registry().get(name)
    arguments = {p.name for p in command.params if isinstance(p, click.Argument)}
    options = [o for o in spec.options if not (o.cli_argument and f"opt_{o.key}" in arguments)]
    matched = {o.key: [p for p in params if o.cli_name in p.opts] for o in options}
    unknown = [o.cli_name for o in options if len(matched[o.key]) != 1]
    assert not unknown, f"{name}: pipeline options the command does not have: {unknown}"
    command_only = {o.cli_name for o in spec.all_options if o.kind == "output"}
    extra = [p.opts[-1] for p in params if not any(p in m for m in matched.values())
             and not command_only & set(p.opts)]
    assert not extra, f"{name}: command options the pipeline does not have: {extra}"
    return command, {k: m[0] for k, m in matched.items()}


def test_every_pass_is_a_command() -> None:
    """Every registered pass has a command, generated from its declarations."""
    assert set(pl.registry().names) <= set(cli.list_commands(click.Context(cli)))
    for name in pl.registry().names:
        assert _command(name).name == name


@pytest.mark.parametrize("name", pl.registry().names)
def test_every_option_of_the_command_is_declared(name: str) -> None:
    """The command's options are the pass's declared options plus the per-run ones, and a
    pass option left out on the command line leaves the dataclass default (the declaration's
    default is that default)."""
    _, params = _matched(name)
    spec = pl.registry().get(name)
    defaults = spec.options_class()
    for o in spec.options:
        assert o.help, o.key
        if o.key not in params:  # a positional argument (retarget's TARGET)
            assert o.cli_argument, o.key
            continue
        if params[o.key].required:
            assert o.default_text == "required", o.key
        elif o.default is not None:
            assert o.field_value(o.convert(o.default)) == getattr(defaults, o.field), o.key


# per pass, a pipeline setting (nearly) every option away from its default; the same values
# on the command line must build the same options
PIPELINE_VALUES: dict[str, dict[str, object]] = {
    "normalize": {"apply_transforms": False, "up": "z", "units": "cm", "strip_prefix": "auto",
                  "dedupe_clips": True, "drop_constant": True, "keep_rest_tracks": True},
    "clip": {"clip": "Walk", "range": "0.1:0.6", "as": "WalkCut", "speed": 1.5, "fps": 60.0},
    "loop": {"clip": "Walk", "detect": True, "blend": 0.1, "min_length": 0.4,
             "max_length": 0.9},
    "ragdoll": {"clip": "Walk", "at": 0.5, "duration": 1.0, "as": "Fall",
                "impulse": "Head:0,0,-5", "mass": 80.0, "blend_back": "Idle", "seed": 3,
                "rate": 30.0},
    "transition": {"from": "Walk", "to": "Run", "at": "auto", "duration": 0.4,
                   "method": "inertialize", "curve": "linear", "decay": "damped",
                   "half_life": 0.1, "target_start": "auto", "root": "none", "hips": "Hips",
                   "velocity_time": 0.2, "rate": 60.0, "as": "WalkRun"},
    "blend": {"clips": ["Walk", "Run"], "weights": [0.25, 0.75], "mask": ["Spine"],
              "sync": "phase", "rate": 24.0, "as": "Jog"},
    "look-at": {"clip": "Idle", "target": [0.0, 1.6, 2.0], "chain": ["Head", "Neck"],
                "weights": [1.0, 0.5], "weight": 0.8, "max_angle": 45.0,
                "limits": {"Head": 70.0}, "forward": "+z", "eye_offset": [0.0, 0.1, 0.05],
                "blend_in": 0.2, "blend_out": 0.3, "start": 0.1, "end": 1.5, "as": "IdleLook",
                "rate": 24.0},
    "ik": {"clip": "Idle", "effector": "LeftHand", "target_node": "Head", "root": "LeftArm",
           "solver": "ccd", "max_angle": 45.0, "limit_from": "rest", "weight": 0.5,
           "start": 0.2, "end": 1.6, "blend": 0.3, "effector_rotation": "world",
           "iterations": 8, "tolerance": "0.1mm", "rate": 24.0},
    "foot-lock": {"clip": ["Walk", "Run"],
                  "leg": [["LeftUpLeg", "LeftLeg", "LeftFoot"], "RightUpLeg,RightLeg,RightFoot"],
                  "height": "2cm", "slow": "0.3m/s", "speed": "1.2m/s", "mode": "in-place",
                  "blend": 0.2, "min_contact": 0.1, "soften": 0.99, "rate": 30.0},
    "root-motion": {"clip": ["Walk"], "root": "Hips", "position": "xyz", "rotation": "full",
                    "reference": "first", "output": "extras", "loop": True},
    "compress": {"max_error": "1mm", "shell": "3cm", "weights_tolerance": 0.01,
                 "rotation_bits": 16, "keep_constant": True},
}


class _Captured(Exception):
    def __init__(self, options: object) -> None:
        super().__init__("captured")
        self.options = options


def _cli_args(params: dict[str, click.Option], values: dict[str, object],
              tmp_path: Path) -> list[str]:
    """The command-line form of pipeline values (tables become the JSON files the CLI reads)."""
    args: list[str] = []
    for key, value in values.items():
        flag = "--" + key.replace("_", "-")
        if params[key].multiple:
            for item in value:  # type: ignore[union-attr]
                args += [flag, item if isinstance(item, str) else ",".join(item)]
        elif isinstance(value, bool):  # a flag; --no-X turns off one that defaults on
            args += [flag] if value else (["--no-" + flag[2:]] if params[key].default else [])
        elif isinstance(value, list):
            args += [flag, ",".join(str(v) for v in value)]
        elif isinstance(value, dict):
            path = tmp_path / f"{key}.json"
            path.write_text(json.dumps(value))
            args += [flag, str(path)]
        else:
            args += [flag, str(value)]
    return args


# passes whose command takes another file as an argument (retarget SOURCE TARGET) load it
# before the pass, a pipeline when it runs: their own CLI tests cover them
WITH_FILE_ARGUMENTS = {n for n in pl.registry().names
                       if any(o.cli_argument for o in pl.registry().get(n).options)}


@pytest.mark.parametrize("name", sorted(set(pl.registry().names) - WITH_FILE_ARGUMENTS))
def test_pipeline_values_give_the_commands_options(name: str, tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """A pipeline's values and the same values on the command line build equal options."""
    command, params = _matched(name)
    values = PIPELINE_VALUES[name]
    assert set(values) <= set(params)
    piped = pl.from_passes([(name, values)]).steps[0].options

    def capture(spec: object, asset: object, options: object, mode: object) -> None:
        raise _Captured(options)

    monkeypatch.setattr(importlib.import_module("animtool.pipeline.run"), "run_step", capture)
    with pytest.raises(_Captured) as got:
        command.main([str(SAMPLE), "-o", str(tmp_path / "x.glb"),
                      *_cli_args(params, values, tmp_path)], standalone_mode=False)
    assert got.value.options == piped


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

    monkeypatch.setattr(importlib.util, "find_spec", find_spec)
    res = run("batch", toml('[[pass]]\nname = "compress"\n'), SAMPLE, "--out-dir",
              tmp_path / "o", "--scheduler", "tcp://127.0.0.1:8786")
    assert res.code == 2
    assert _one_line(res.err) == ("animtool: error: --scheduler needs Dask distributed; install "
                                  "the dask extra: pip install 'animtool[dask]'")
    assert not (tmp_path / "o").exists()


def test_batch_memory_urls_exit_1_with_one_line_for_a_buffer_outside_its_folder(
        run, toml) -> None:
    fsspec = pytest.importorskip("fsspec", reason="fsspec not installed (animtool[dask])")
    fs = fsspec.filesystem("memory")
    root = "/animtool-cli-batch"
    doc = json.loads((SAMPLE.parent / "humanoid.gltf").read_text())
    doc["buffers"][0]["uri"] = "../x.bin"
    fs.pipe({f"{root}/lib/a.glb": SAMPLE.read_bytes(),
             f"{root}/lib/up.gltf": json.dumps(doc).encode(),
             f"{root}/x.bin": (SAMPLE.parent / "humanoid.bin").read_bytes()})
    try:
        res = run("batch", toml('[[pass]]\nname = "compress"\n'), f"memory://{root}/lib",
                  "--out-dir", f"memory://{root}/out", "--jobs", "1", "--format", "json")
        assert res.code == 1
        (line,) = [x for x in res.err.splitlines() if x.startswith("batch: FAILED memory:")]
        assert line == (f"batch: FAILED memory://{root}/lib/up.gltf: load: memory://{root}/lib/"
                        "up.gltf: Refusing URI '../x.bin': it points outside the asset's folder "
                        "(at /buffers/0/uri)")
        files = {f["input"]: f for f in json.loads(res.out)["files"]}
        ok = files[f"memory://{root}/lib/a.glb"]
        assert ok["status"] == "ok" and ok["output"] == f"memory://{root}/out/a.glb"
        assert fs.find(f"{root}/out") == [f"{root}/out/a.glb"]
    finally:
        fs.rm(root, recursive=True)


def test_batch_url_without_its_package_says_what_to_install(
        run, toml, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("fsspec", reason="fsspec not installed (animtool[dask])")
    from animtool.io import fsspec_paths

    p = toml('[[pass]]\nname = "compress"\n')
    missing = [(proto, pkg) for proto, pkg in (("s3", "s3fs"), ("gs", "gcsfs"), ("abfs", "adlfs"))
               if importlib.util.find_spec(pkg) is None]
    if not missing:
        pytest.skip("s3fs, gcsfs and adlfs are all installed")
    proto, pkg = missing[0]
    res = run("batch", p, SAMPLE, "--out-dir", f"{proto}://bucket/out")
    assert res.code == 2
    assert _one_line(res.err) == (f"animtool: error: {proto}://bucket/out: {proto}:// URLs need "
                                  f"the {pkg} package: pip install {pkg}")
    real = importlib.util.find_spec
    monkeypatch.setattr(fsspec_paths.importlib.util, "find_spec",
                        lambda name, *a: None if name == "fsspec" else real(name, *a))
    res = run("batch", p, "memory://lib", "--out-dir", tmp_path / "o")
    assert res.code == 2
    assert _one_line(res.err) == ("animtool: error: memory://lib: URLs need fsspec; install "
                                  "fsspec: pip install 'animtool[dask]' (or pip install fsspec)")
    assert not (tmp_path / "o").exists()  # nothing touched
