"""Pipelines: the registry, TOML validation with paths, and runs equal to the passes by hand."""

from __future__ import annotations

import dataclasses
import re
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

import animtool
from animtool import pipeline as pl
from animtool.errors import UsageError
from animtool.passes import compress as cp
from animtool.passes import root_motion as rm
from animtool.units import Length

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_assets" / "humanoid.glb"
SHARED_GLTF = REPO.parent / "shared" / "assets" / "gltf"

ISSUE_EXAMPLE = """
[[pass]]
name = "root-motion"
position = "xz"
[[pass]]
name = "compress"
max_error = "0.1mm"
"""


def _shared(name: str) -> Path:
    path = SHARED_GLTF / name
    if not path.is_file():
        pytest.skip(f"shared asset not found at {path}")
    return path


def _problems(text: str) -> list[str]:
    with pytest.raises(pl.PipelineError) as info:
        pl.loads_pipeline(textwrap.dedent(text), "p.toml")
    assert str(info.value).startswith("p.toml: ")
    return info.value.problems


# ---------------------------------------------------------------------------- the registry
def test_registry_has_the_passes_with_cli_names_and_module_aliases() -> None:
    reg = pl.registry()
    assert {"root-motion", "compress"} <= set(reg.names)
    assert reg.names.index("root-motion") < reg.names.index("compress")  # pipeline order
    assert reg.get("root_motion") is reg.get("root-motion")  # the module's NAME spelling
    spec = reg.get("compress")
    assert spec.options_class is cp.CompressOptions and spec.run is cp.run
    assert spec.keys == ["max_error", "shell", "weights_tolerance", "rotation_bits",
                         "keep_constant", "meshopt", "meshopt_fallback", "meshopt_extension",
                         "jobs"]
    assert reg.get("root-motion").keys == ["clip", "root", "position", "rotation", "reference",
                                           "output", "loop"]
    assert reg.get("nope") is None


@pytest.mark.parametrize("name", pl.registry().names)
def test_spec_defaults_are_the_pass_defaults(name: str) -> None:
    """Every option's default, read as TOML and turned into the field as the command does, is
    the options dataclass's own default (unset options are not passed: the pass's default
    applies)."""
    spec = pl.registry().get(name)
    defaults = {f.name: (f.default if f.default is not dataclasses.MISSING else
                         f.default_factory() if f.default_factory is not dataclasses.MISSING
                         else None)
                for f in dataclasses.fields(spec.options_class)}
    for o in spec.options:
        assert o.help, (name, o.key)
        if o.field is None or o.default is None:
            continue
        assert o.field in defaults, (name, o.key)
        want = defaults[o.field]
        got = o.field_value(o.convert(o.default))
        if isinstance(want, tuple | list) and got is not None:
            want, got = list(want), list(got)
        assert got == want, (name, o.key, got, want)


def test_optional_entries_need_their_module_and_never_hide_import_errors(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "atool_fake_good.py").write_text(textwrap.dedent('''
        """fake: a pass for the registry test."""
        from dataclasses import dataclass

        from animtool.units import Length

        NAME = "fake_good"

        @dataclass(frozen=True)
        class FakeOptions:
            """Settings.

            Attributes:
                amount: how much, metres.
                label: a name.
                flags: names, several.
                mode: one of a, b.
                size: a length.
                name: the new clip's name.
            """

            amount: float = 0.5
            label: str | None = None
            flags: tuple[str, ...] = ()
            mode: str = "a"
            size: Length = Length(0.01)
            name: str | None = None

            def problems(self):
                ok = self.mode in ("a", "b")
                return [] if ok else [f"mode: expected a or b, got {self.mode!r}"]

        def run(asset, options):
            return asset, {"clips": [], "amount": options.amount}
    '''))
    (tmp_path / "atool_fake_broken.py").write_text("import atool_no_such_module_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for mod in ("atool_fake_good", "atool_fake_broken"):
        sys.modules.pop(mod, None)
    reg = pl.Registry([
        pl.PassEntry("fake-absent", "atool_fake_absent_xyz", optional=True),
        pl.PassEntry("fake-broken", "atool_fake_broken", optional=True),
        pl.PassEntry("fake-good", "atool_fake_good", optional=True),
    ])
    assert [e.name for e in reg.absent] == ["fake-absent"]
    assert reg.names == ["fake-broken", "fake-good"]  # present modules are registered
    with pytest.raises(pl.RegistryError, match="fake-broken: module atool_fake_broken failed "
                                               "to import: ModuleNotFoundError"):
        reg.get("fake-broken")
    with pytest.raises(pl.RegistryError):
        list(reg)  # listing every pass reports it too
    spec = reg.get("fake_good")  # the alias
    assert [(o.key, o.kind, o.default) for o in spec.options] == [
        ("amount", "number", 0.5), ("label", "string", None), ("flags", "strings", []),
        ("mode", "string", "a"), ("size", "length", "0.01"),
        ("new_name", "string", None)]  # "name" names the pass in a [[pass]] table
    assert spec.option("new_name").field == "name"
    assert spec.option("amount").help == "how much, metres."
    assert spec.summary == "a pass for the registry test."
    p = pl.loads_pipeline('[[pass]]\nname = "fake-good"\namount = 2\nflags = ["x"]\n',
                          registry_=reg)
    assert p.steps[0].options.amount == 2.0 and p.steps[0].options.flags == ("x",)
    problems = _problems_with(reg, '[[pass]]\nname = "fake-good"\nmode = "c"\namount = "x"\n'
                                   '[[pass]]\nname = "fake-absent"\n')
    assert problems == [
        "pass[0].amount: expected a number, got 'x'",
        "pass[0].mode: expected a or b, got 'c'",
        "pass[1].name: unknown pass 'fake-absent' (not in this version of animtool); expected "
        "one of fake-broken, fake-good",
    ]
    asset = animtool.load(SAMPLE)
    out, reports = pl.run_pipeline(asset, p)
    assert out is asset and reports[0].summary()["amount"] == 2.0


def _problems_with(reg: pl.Registry, text: str) -> list[str]:
    with pytest.raises(pl.PipelineError) as info:
        pl.loads_pipeline(text, "p.toml", reg)
    return info.value.problems


# ---------------------------------------------------------------------------- validation
def test_the_issue_example_parses_into_pass_options() -> None:
    p = pl.loads_pipeline(ISSUE_EXAMPLE, "example.toml")
    assert [s.name for s in p.steps] == ["root-motion", "compress"]
    assert p.steps[0].options == rm.RootMotionOptions(position="xz")
    assert p.steps[1].options == cp.CompressOptions(max_error=Length(1e-4))
    assert p.write_mode is None
    again = pl.loads_pipeline(p.to_toml())
    assert again.data() == p.data() == {"pass": [{"name": "root-motion", "position": "xz"},
                                                 {"name": "compress", "max_error": "0.1mm"}]}
    assert pl.from_passes([("root-motion", {"position": "xz"}),
                           ("compress", {"max_error": "0.1mm"})]).data() == p.data()
    assert pl.from_passes(["root-motion"]).steps[0].options == rm.RootMotionOptions()


def test_the_issue_message_for_a_bad_length() -> None:
    problems = _problems(ISSUE_EXAMPLE.replace('"0.1mm"', '"fast"'))
    assert problems == ["pass[1].max_error: expected a length like '0.1mm', '3cm', '0.03' or "
                        "'0.01%', got 'fast'"]


@pytest.mark.parametrize(("text", "expected"), [
    ('[[pass]]\nname = "compres"\n',
     ["pass[0].name: unknown pass 'compres' (did you mean compress?); expected one of "]),
    ('[[pass]]\nname = "compress"\nmax_eror = "1mm"\n',
     ["pass[0].max_eror: unknown option of compress (did you mean max_error?); expected one of "
      "max_error, shell, weights_tolerance, rotation_bits, keep_constant, meshopt, "
      "meshopt_fallback"]),
    ('[[pass]]\nname = "compress"\nmax-error = "1mm"\n',
     ["pass[0].max-error: unknown option of compress (did you mean max_error?)"]),
    ('[[pass]]\nname = "root-motion"\nloop = "yes"\n',
     ["pass[0].loop: expected true or false, got 'yes'"]),
    ('[[pass]]\nname = "root-motion"\nposition = "zx"\n',
     ["pass[0].position: expected one of xz, xyz, y, none, got 'zx'"]),
    ('[[pass]]\nname = "root-motion"\nclip = "Walk"\n',
     ["pass[0].clip: expected an array of strings like [\"Walk\"], got 'Walk'"]),
    ('[[pass]]\nname = "root-motion"\nroot = ""\n',
     ["pass[0].root: expected a bone name, got ''"]),  # the pass's problems(), key renamed
    ('[[pass]]\nname = "root-motion"\nposition = "none"\nrotation = "none"\n',
     ["pass[0]: position and rotation are both 'none': there is nothing to extract"]),
    ('[[pass]]\nname = "compress"\nweights_tolerance = 0\n',
     ["pass[0].weights_tolerance: expected > 0, got 0"]),
    ('[[pass]]\nname = "compress"\nweights_tolerance = true\n',
     ["pass[0].weights_tolerance: expected a number, got true"]),
    ('[[pass]]\nname = "compress"\nrotation_bits = 33\n',
     ["pass[0].rotation_bits: expected 8, 16 or 32 (4-16 with meshopt), got 33"]),
    ('[[pass]]\nname = "compress"\nrotation_bits = 12\n',
     ["pass[0].rotation_bits: expected 8, 16 or 32 (glTF stores rotations as normalized BYTE, "
      "SHORT or FLOAT), got 12"]),
    ('[[pass]]\nname = "compress"\nmax_error = -1\n',
     ["pass[0].max_error: expected a positive length, got -1"]),
    ('[[pass]]\nname = "compress"\nmeshopt_fallback = true\n',
     ["pass[0].meshopt_fallback: needs meshopt = true"]),
    ('[[pass]]\nname = "compress"\nmeshopt_extension = "khr"\n',
     ["pass[0].meshopt_extension: khr needs meshopt = true"]),
    ('[[pass]]\nname = "compress"\nmeshopt = true\nmeshopt_extension = "KHR_"\n',
     ["pass[0].meshopt_extension: expected one of ext, khr, got 'KHR_'"]),
    ('[[pass]]\nname = "compress"\nmeshopt = true\n[[pass]]\nname = "root-motion"\n',
     ["pass[0]: writes compress output in 'required' meshopt mode, which only the last pass "
      "decides (pass[1] root-motion follows)"]),
    ('[[pass]]\nmax_error = "1mm"\n', ["pass[0].name: missing; expected one of "]),
    ('[[pass]]\nname = 3\n', ["pass[0].name: expected a pass name (one of "]),
    ('[pass]\nname = "compress"\n',
     ["pass: expected [[pass]] tables (an array of tables), got one [pass] table"]),
    ('name = "compress"\n', ["name: unknown top-level key", "pass: expected at least one "
                                                             "[[pass]] table, got none"]),
    ('[[pass]]\nname = "compress"\nmax_error = \n', ["not valid TOML: "]),
])
def test_bad_pipelines_are_rejected_with_toml_paths(text: str, expected: list[str]) -> None:
    problems = _problems(text)
    assert len(problems) == len(expected), problems
    for got, want in zip(problems, expected, strict=True):
        assert got.startswith(want), (got, want)


def test_every_problem_of_every_pass_at_once() -> None:
    problems = _problems("""
        [[pass]]
        name = "root-motion"
        position = "sideways"
        loop = 1
        [[pass]]
        name = "teleport"
        [[pass]]
        name = "compress"
        max_error = "fast"
        shell = "-3cm"
        keep_constant = "no"
    """)
    assert [p.split(":")[0] for p in problems] == [
        "pass[0].position", "pass[0].loop", "pass[1].name", "pass[2].max_error",
        "pass[2].shell", "pass[2].keep_constant"]
    assert "expected one of transition" in problems[2] or "expected one of root-motion" in \
        problems[2] or "root-motion, compress" in problems[2]


def test_python_pipelines_are_validated_the_same_way() -> None:
    with pytest.raises(pl.PipelineError, match=r"<python>: pass\[0\]\.max_error: expected a "
                                               r"length like '0.1mm'"):
        pl.from_passes([("compress", {"max_error": "fast"})])
    assert isinstance(pl.PipelineError(["x"]), UsageError)  # exit code 2 in the CLI


def test_a_missing_pipeline_file_is_a_usage_error(tmp_path: Path) -> None:
    with pytest.raises(pl.PipelineError, match="no such file"):
        pl.load_pipeline(tmp_path / "nope.toml")


# ---------------------------------------------------------------------------- the reference
def test_reference_is_complete_parses_and_matches_the_registry() -> None:
    text = pl.reference_toml()
    data = tomllib.loads(text)
    reg = pl.registry()
    assert [t["name"] for t in data["pass"]] == reg.names
    for table, spec in zip(data["pass"], reg, strict=True):
        live = {k: v for k, v in table.items() if k != "name"}
        assert live == {o.key: o.default for o in spec.options if o.default is not None}
    # unset options are there, commented out with an example; uncommented they still validate
    commented = re.findall(r"^# (\w+) = (.+)$", text, flags=re.MULTILINE)
    for spec in reg:
        for o in spec.options:
            if o.default is None:
                assert re.search(rf"^# {o.key} =", text, flags=re.MULTILINE), (spec.name, o.key)
    uncommented = re.sub(r"^# (\w+ = .+)$", r"\1", text, flags=re.MULTILINE)
    tables = [t for t in tomllib.loads(uncommented)["pass"]
              if t["name"] in ("root-motion", "compress")]
    p = pl.parse_pipeline({"pass": tables})
    assert p.steps[0].options.source == "Hips" and p.steps[1].options.rotation_bits == 16
    assert ("shell", '"3cm"') in commented
    # the core passes at their defaults are a valid pipeline equal to the default options
    core = [t for t in data["pass"] if t["name"] in ("root-motion", "compress")]
    p = pl.parse_pipeline({"pass": core})
    assert p.steps[0].options == rm.RootMotionOptions()
    assert p.steps[1].options == cp.CompressOptions()


# ---------------------------------------------------------------------------- running
def test_root_motion_then_compress_equals_the_passes_by_hand(tmp_path: Path) -> None:
    p = pl.loads_pipeline(ISSUE_EXAMPLE)
    out = tmp_path / "pipeline.glb"
    run = pl.run_file(p, SAMPLE, out)
    assert [s.name for s in run.steps] == ["root-motion", "compress"]
    assert run.written == [out] and run.bytes_out == out.stat().st_size
    # by hand: each pass on what the previous one wrote, compress checked on its written file
    asset = animtool.load(SAMPLE)
    moved, rm_report = rm.run(asset, rm.RootMotionOptions(position="xz"))
    animtool.save(moved, tmp_path / "moved.glb")
    moved = animtool.load(tmp_path / "moved.glb")
    small, cp_report = cp.run(moved, cp.CompressOptions(max_error=Length(1e-4)))
    animtool.save(small, tmp_path / "hand.glb")
    assert out.read_bytes() == (tmp_path / "hand.glb").read_bytes()
    assert run.steps[0].report_dict() == rm_report.as_dict() | {
        "clips": [dict(c, seconds=run.steps[0].report_dict()["clips"][i]["seconds"])
                  for i, c in enumerate(rm_report.as_dict()["clips"])]}
    got = run.steps[1].summary()
    assert got["bytes_before"] == cp_report.as_dict()["bytes_before"]
    assert 0 < got["bytes_after"] < got["bytes_before"] and got["max_error"] <= 1e-4
    assert run.steps[1].describe().startswith("bytes ")


def test_run_pipeline_returns_the_asset_and_a_report_per_pass() -> None:
    asset = animtool.load(SAMPLE)
    p = pl.from_passes([("root-motion", {"clip": ["Walk"]})])
    out, reports = pl.run_pipeline(asset, p)
    assert len(reports) == 1 and reports[0].name == "root-motion" and reports[0].seconds > 0
    assert out.clip("Walk") is not asset.clip("Walk") and out.clip("Idle") is asset.clip("Idle")
    d = reports[0].as_dict()
    assert d["summary"]["extracted"] == 1 and d["report"]["clips"][0]["name"] == "Walk"


def test_a_failing_pass_names_itself_and_nothing_is_written(tmp_path: Path) -> None:
    p = pl.from_passes([("compress", {}), ("root-motion", {"root": "NoSuchBone"})])
    out = tmp_path / "out.glb"
    with pytest.raises(pl.StepFailed) as info:
        pl.run_file(p, SAMPLE, out)
    err = info.value
    assert (err.index, err.pass_name, err.exit_code) == (1, "root-motion", 2)
    assert str(err).startswith("pass[1] root-motion: root_motion: no bone named 'NoSuchBone'")
    assert list(tmp_path.iterdir()) == []


def test_a_pass_error_keeps_its_exit_code(tmp_path: Path) -> None:
    p = pl.from_passes(["root-motion"])
    with pytest.raises(pl.StepFailed) as info:
        pl.run_file(p, _shared("SimpleSkin.gltf"), tmp_path / "out.glb")
    assert info.value.exit_code == 1 and "no recognisable hips bone" in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_unreadable_input_and_overwriting_the_input_are_refused(tmp_path: Path) -> None:
    p = pl.from_passes(["compress"])
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00")
    with pytest.raises(pl.StageFailed) as info:
        pl.run_file(p, bad, tmp_path / "out.glb")
    assert info.value.stage == "load" and info.value.exit_code == 2
    copy = tmp_path / "in.gltf"
    animtool.save(animtool.load(SAMPLE), copy)
    before = copy.read_bytes(), copy.with_suffix(".bin").read_bytes()
    with pytest.raises(pl.StageFailed, match="Refusing to overwrite the input"):
        pl.run_file(p, copy, copy)
    assert (copy.read_bytes(), copy.with_suffix(".bin").read_bytes()) == before
    with pytest.raises(animtool.OutputError, match=r"ending in \.glb or \.gltf"):
        pl.run_file(p, copy, tmp_path / "out.fbx")


@pytest.mark.parametrize(("extension", "name"), [("ext", "EXT_meshopt_compression"),
                                               ("khr", "KHR_meshopt_compression")])
def test_meshopt_on_the_last_pass_writes_the_extension(tmp_path: Path, extension: str,
                                                        name: str) -> None:
    pytest.importorskip("meshopt", reason="meshopt extra not installed")
    src = _shared("SimpleSkin.gltf")
    p = pl.from_passes([("compress", {"meshopt": True, "meshopt_fallback": True,
                                      "meshopt_extension": extension})])
    assert p.write_mode == ("fallback" if extension == "ext" else "khr-fallback")
    out = tmp_path / "m.glb"
    pl.run_file(p, src, out)
    doc = animtool.load(out).source.document
    assert doc.get("extensionsUsed", []) == [name]
    assert name not in doc.get("extensionsRequired", [])


def test_the_passes_being_written_run_in_a_pipeline_too(tmp_path: Path) -> None:
    """transition and look-at run in a pipeline, with their commands' option names."""
    p = pl.loads_pipeline(textwrap.dedent("""
        [[pass]]
        name = "transition"
        from = "Walk"
        to = "Run"
        as = "WalkToRun"
        [[pass]]
        name = "look-at"
        clip = "WalkToRun"
        target = [0.0, 1.6, 3.0]
        [[pass]]
        name = "compress"
    """))
    run = pl.run_file(p, SAMPLE, tmp_path / "out.glb")
    assert [s.name for s in run.steps] == ["transition", "look-at", "compress"]
    assert [c.name for c in animtool.load(tmp_path / "out.glb").clips] == [
        "Idle", "Walk", "Run", "TurnLeft", "WalkToRun"]


def test_the_commands_option_forms_in_a_pipeline() -> None:
    """Keys and values as the commands take them: renamed fields, 'auto', degrees, speeds."""
    p = pl.loads_pipeline(textwrap.dedent("""
        [[pass]]
        name = "transition"
        from = "Walk"
        to = "Run"
        at = "auto"
        as = "WalkRun"
        [[pass]]
        name = "look-at"
        clip = "WalkRun"
        target = [0.0, 1.6, 2.0]
        chain = "Head,Neck"
        limits = { Head = 70 }
        forward = "z"
        [[pass]]
        name = "ik"
        clip = "Idle"
        effector = "LeftHand"
        target = [0.4, 1.2, 0.3]
        solver = "ccd"
        max_angle = 90
        limit_from = "rest"
        iterations = 4
        [[pass]]
        name = "foot-lock"
        leg = ["LeftUpLeg,LeftLeg,LeftFoot", ["RightUpLeg", "RightLeg", "RightFoot"]]
        slow = "40cm/s"
    """))
    tx, la, ik, fl = (s.options for s in p.steps)
    assert (tx.from_clip, tx.to_clip, tx.at, tx.name) == ("Walk", "Run", "auto", "WalkRun")
    assert (la.chain, la.limits, la.forward) == (("Head", "Neck"), {"Head": 70.0}, "+z")
    assert ik.max_angle == pytest.approx(1.5707963267948966)  # degrees in, radians to the pass
    assert (ik.limit_reference, ik.max_iterations) == ("rest", 4)
    assert fl.legs == (("LeftUpLeg", "LeftLeg", "LeftFoot"), ("RightUpLeg", "RightLeg",
                                                              "RightFoot"))
    assert fl.slow == Length(0.4)
    assert pl.from_passes([("look-at", {"clip": "Idle", "target": [0, 1, 2]})]).steps[0] \
        .options.chain == ()  # chain = "auto" (the default): found on the rig


def test_the_commands_option_forms_are_checked_with_their_keys() -> None:
    problems = _problems("""
        [[pass]]
        name = "foot-lock"
        feet = ["LeftFoot"]
        leg = [["LeftUpLeg", "LeftLeg", "LeftFoot"]]
        slow = "fast"
        [[pass]]
        name = "look-at"
        clip = "Idle"
        target = [0.0, 1.6, 2.0]
        limits = { Head = 270 }
        forward = "up"
        chain = ""
        [[pass]]
        name = "transition"
        from = "Walk"
        as = ""
        at = -1
        new_name = "old key"
    """)
    assert problems == [
        "pass[0].slow: expected a length like '0.1mm', '3cm', '0.03' or '0.01%', got 'fast' "
        "(per second)",
        "pass[0].leg: the legs name their feet; give legs or feet, not both",
        "pass[1].limits: expected degrees in (0, 180], got Head: 270",
        "pass[1].forward: expected auto, +x, -x, +y, -y, +z, -z or [x, y, z], got 'up'",
        "pass[1].chain: expected 'auto' or bone names like [\"Head\", \"Neck\"], got ''",
        "pass[2].at: expected a time >= 0 s or 'auto', got -1",
        "pass[2].new_name: unknown option of transition; expected one of from, to, at, "
        "duration, method, curve, decay, half_life, sync, target_start, root, hips, "
        "velocity_time, rate, as",
        "pass[2].to: expected a clip name, got ''",
        "pass[2].as: expected a clip name, got ''",
    ]


def test_foot_lock_legs_named_in_a_pipeline(tmp_path: Path) -> None:
    from passes.foot_lock_helpers import LEFT_LEG, RIGHT_LEG, renamed_humanoid

    src = renamed_humanoid(tmp_path / "renamed.glb")
    p = pl.from_passes([("foot-lock", {"clip": ["Walk"], "leg": [list(LEFT_LEG),
                                                                 ",".join(RIGHT_LEG)]})])
    run = pl.run_file(p, src, tmp_path / "out.glb")
    report = run.steps[0].report
    assert [f["foot"] for f in report.feet] == ["Widget", "Whatsit"]
    c = report.clips[0]  # the hold gives way a little where the legs cannot reach
    assert c.skate_before > 0.01 and c.skate_after < 0.05 * c.skate_before
    auto = pl.run_file(pl.from_passes(["foot-lock"]), src, tmp_path / "auto.glb")
    assert [f["foot"] for f in auto.steps[0].report.feet] == ["Widget", "Whatsit"]  # structure
