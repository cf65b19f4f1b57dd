"""pipeline: the pass registry, pipeline files (TOML), and a pipeline run on one asset or file.

A pipeline is an ordered list of passes with their options, written as TOML::

    [[pass]]
    name = "root-motion"
    position = "xz"

    [[pass]]
    name = "compress"
    max_error = "0.1mm"

Option keys are the pass's CLI options with dashes as underscores (``--max-error`` ->
``max_error``, look-at's ``--as`` -> ``as``), with the same defaults, choices and ranges;
``animtool passes --reference`` prints every one. The per-run options of a command (input,
``-o``, ``--report``, ``--format``, ``--in-place``, ``--plot``) are not pipeline options. Options
that name a JSON file on the command line (look-at's ``--limits``, the ``--target-track`` of
look-at and ik) take that file's content inline in a pipeline (``limits = { Head = 70 }``):
batch re-reads the pipeline in worker processes and on Dask machines, where a path may not
exist. tests/cli/test_cli_pipeline.py checks every pass against its command.

**Registry.** Each pass is one :class:`PassEntry` in ``ENTRIES``: its name, its module (which has
``NAME``, an options dataclass, ``run(asset, options) -> (Asset, report)`` and the report's
``as_dict()``), hand-written :class:`OptionSpec` s (TOML key, the dataclass field it sets,
type, default, unit, range, help, and how the command's value becomes the field's: ``"auto"``
-> no names, degrees -> radians) plus hooks (cross-option checks, the writer mode, post-write
verification, a summary of the report). Every built-in pass has specs; an entry without them
(a pass being written) derives its options from the dataclass: field names, type hints,
defaults and the docstring's ``Attributes:`` section (a field ``name`` is set with
``new_name``: ``name`` names the pass). Entries marked ``optional`` are registered only when
their module exists (``importlib.util.find_spec``); modules are imported when their pass is
first used or listed (option specs may be a function, called then, so they can use the
module's constants), and one that exists but fails to import raises :class:`RegistryError`
then, never skipped.

**Validation.** :func:`parse_pipeline` checks the whole pipeline before any file is read:
unknown passes and options (with the valid ones listed), wrong types and out-of-range values,
and the pass's own ``problems()``. Every message carries its TOML path
(``pass[1].max_error: expected a length like '0.1mm', ... got 'fast'``); all are reported at once
in one :class:`PipelineError`.

**Running.** :func:`run_pipeline` runs the passes in order. Between passes the asset goes through
the writer and back (in memory), so each pass sees exactly what a file written by the previous
one would hold: ``animtool run`` on a pipeline gives the bytes that running the same passes one
by one through the CLI gives. compress's post-write check (the written data is decoded and
measured against the pass's input; a clip over the bound is kept as it came) runs after its
pass, as in ``animtool compress``. The file is written in the writer mode of the last pass
(compress with ``meshopt`` writes EXT_meshopt_compression); a pass asking for a writer mode must
therefore be the last one.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import importlib.util
import math
import re
import textwrap
import time
import tomllib
import types
import typing
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from animtool.core.asset import Asset
from animtool.errors import AnimtoolError, OutputError, UsageError
from animtool.options import (
    _UNSET,
    KINDS,  # noqa: F401 (re-exported)
    LENGTH_HELP,
    BadValue,
    OptionSpec,
    _is_number,
    declared_options,
    kind_of,
    length_text,
    show,
    toml_value,
)
from animtool.units import Length, parse_speed

__all__ = [
    "ENTRIES",
    "FileRun",
    "OptionSpec",
    "PassEntry",
    "PassSpec",
    "Pipeline",
    "PipelineError",
    "Registry",
    "RegistryError",
    "StageFailed",
    "Step",
    "StepFailed",
    "StepReport",
    "from_passes",
    "load_pipeline",
    "loads_pipeline",
    "parse_pipeline",
    "reference_toml",
    "registry",
    "run_file",
    "run_pipeline",
]

class PipelineError(UsageError):
    """A pipeline that cannot run: every problem, each with its TOML path (exit 2)."""

    def __init__(self, problems: Sequence[str], source: str = "<pipeline>") -> None:
        self.problems = list(problems)
        self.source = source
        count = len(self.problems)
        head = f"{source}: " + ("" if count == 1 else f"{count} problems: ")
        super().__init__(head + "; ".join(self.problems))


class RegistryError(AnimtoolError):
    """A registered pass module is present but unusable (import error, no options class)."""

    exit_code = 1


class StepFailed(AnimtoolError):
    """A pass of a pipeline failed on an asset; ``index`` and ``pass_name`` say which."""

    def __init__(self, index: int, pass_name: str, cause: BaseException) -> None:
        if isinstance(cause, AnimtoolError):
            detail = str(cause)
            self.exit_code = cause.exit_code
        else:
            detail = f"internal error: {type(cause).__name__}: {cause}"
            self.exit_code = 1
        super().__init__(f"pass[{index}] {pass_name}: {detail}")
        self.index = index
        self.pass_name = pass_name
        self.detail = detail


# ---------------------------------------------------------------------------- pass specs
@dataclass(frozen=True)
class PassSpec:
    """A registered pass, resolved: what the pipeline needs to validate and run it.

    ``check(settings)`` returns extra problems (``"key: message"``) from the converted values
    (``settings``: key -> value, defaults filled); ``write_mode(settings)`` the writer's meshopt
    mode after this pass (``None``: plain); ``finish(before, after, report, mode)`` verifies the
    pass through the writer and returns ``(after, report, written)`` where ``written`` is the
    asset as read back; ``summarize(report_dict)`` the few figures a batch report keeps.
    """

    name: str
    module: str
    options_class: type
    run: Callable[[Asset, Any], tuple[Asset, Any]]
    options: tuple[OptionSpec, ...]
    summary: str = ""
    aliases: tuple[str, ...] = ()
    check: Callable[[Mapping[str, Any]], list[str]] | None = None
    write_mode: Callable[[Mapping[str, Any]], str | None] | None = None
    finish: Callable[[Asset, Asset, Any, str | None], tuple[Asset, Any, Asset]] | None = None
    summarize: Callable[[dict[str, Any]], dict[str, Any]] | None = None
    describe: Callable[[dict[str, Any]], str] | None = None

    def option(self, key: str) -> OptionSpec | None:
        return next((o for o in self.options if o.key == key), None)

    @property
    def keys(self) -> list[str]:
        return [o.key for o in self.options]


@dataclass(frozen=True)
class PassEntry:
    """One line of the registry: a pass name, its module, and what is not derived.

    Attributes:
        name: the pipeline and CLI name (``root-motion``).
        module: the pass module's import path.
        options: hand-written option specs, or a function returning them (called when the
            pass is resolved, after its module is imported, so specs can use the module's
            constants); ``None`` derives them from the options dataclass.
        options_class: the dataclass's name; ``None`` finds the one dataclass whose name ends
            in ``Options`` defined in the module.
        optional: register only when the module exists (a pass still being written).
        aliases: other names accepted in pipelines (default: the name with underscores, as the
            module's ``NAME`` spells it: ``root_motion``).
        hooks: ``check``, ``write_mode``, ``finish``, ``summarize``, ``describe`` (see
            :class:`PassSpec`).
    """

    name: str
    module: str
    options: tuple[OptionSpec, ...] | Callable[[], tuple[OptionSpec, ...]] | None = None
    options_class: str | None = None
    optional: bool = False
    hooks: Mapping[str, Callable[..., Any]] = field(default_factory=dict)
    aliases: tuple[str, ...] = _UNSET

    def __post_init__(self) -> None:
        if self.aliases is _UNSET:
            alias = self.name.replace("-", "_")
            object.__setattr__(self, "aliases", (alias,) if alias != self.name else ())

    def resolve(self) -> PassSpec:
        try:
            mod = importlib.import_module(self.module)
        except Exception as exc:
            raise RegistryError(f"pass {self.name}: module {self.module} failed to import: "
                                f"{type(exc).__name__}: {exc}") from exc
        cls = self._options_class(mod)
        run = getattr(mod, "run", None)
        if not callable(run):
            raise RegistryError(f"pass {self.name}: {self.module} has no run(asset, options)")
        if self.options is None:
            options = declared_options(cls) or options_from_dataclass(cls)
        elif callable(self.options):
            options = tuple(self.options())
        else:
            options = self.options
        fields = {f.name for f in dataclasses.fields(cls)}
        keys = [o.key for o in options]
        clash = sorted({k for k in keys if keys.count(k) > 1 or k in RESERVED_KEYS})
        if clash:
            raise RegistryError(f"pass {self.name}: option key(s) {', '.join(clash)} are "
                                "reserved or repeated")
        bad = [o.key for o in options if o.field is not None and o.field not in fields]
        if bad:
            raise RegistryError(f"pass {self.name}: option(s) {', '.join(bad)} name no field "
                                f"of {cls.__name__}")
        doc = (mod.__doc__ or "").strip().splitlines()
        summary = doc[0].split(":", 1)[-1].strip() if doc else ""
        unknown = set(self.hooks) - {"check", "write_mode", "finish", "summarize", "describe"}
        if unknown:
            raise RegistryError(f"pass {self.name}: unknown hook(s) {', '.join(sorted(unknown))}")
        return PassSpec(self.name, self.module, cls, run, tuple(options), summary,
                        self.aliases, **self.hooks)

    def _options_class(self, mod: types.ModuleType) -> type:
        if self.options_class is not None:
            cls = getattr(mod, self.options_class, None)
            if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
                raise RegistryError(f"pass {self.name}: {self.module}.{self.options_class} "
                                    "is not an options dataclass")
            return cls
        found = [v for k, v in vars(mod).items() if k.endswith("Options") and
                 isinstance(v, type) and dataclasses.is_dataclass(v) and
                 v.__module__ == mod.__name__]
        if len(found) != 1:
            names = ", ".join(c.__name__ for c in found) or "none"
            raise RegistryError(f"pass {self.name}: expected one options dataclass (a name "
                                f"ending in 'Options') in {self.module}, found {names}")
        return found[0]


# TOML keys a pass option cannot have, and the key a field of that name gets instead:
# ``name`` names the pass in a [[pass]] table (a new clip's name is ``new_name``, as in look-at)
RESERVED_KEYS = {"name": "new_name"}


def options_from_dataclass(cls: type) -> tuple[OptionSpec, ...]:
    """Option specs from an options dataclass: field names, type hints, defaults, docstring.

    The TOML key is the field name, except for the reserved keys (:data:`RESERVED_KEYS`:
    a field ``name`` is set with ``new_name``).

    ``Length`` fields become lengths, ``bool``/``int``/``float``/``str`` the matching kinds,
    ``tuple[str, ...]`` an array of strings, ``tuple[float, ...]`` an array of numbers,
    ``Literal[...]`` a choice; ``X | None`` with a ``None`` default is unset by default. Other
    types are passed on as given (``value``) for the pass's ``problems()`` to check.
    """
    hints = typing.get_type_hints(cls)
    helps = _attribute_docs(cls.__doc__ or "")
    out = []
    for f in dataclasses.fields(cls):
        if not f.init or f.name.startswith("_"):
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = None
        kind, choices, size = kind_of(hints.get(f.name, Any))
        if isinstance(default, Length):
            default = length_text(default)
        elif isinstance(default, tuple):
            default = list(default)
        elif default is not None and kind != "value" and not isinstance(
                default, str | int | float | bool | list | dict):
            kind = "value"
        if kind == "value" and default is not None:
            try:
                toml_value(default)
            except TypeError:
                default = None
        key = RESERVED_KEYS.get(f.name, f.name)
        out.append(OptionSpec(key, kind, default, helps.get(f.name, ""), field=f.name,
                              choices=choices, size=size,
                              unit="length" if kind == "length" else ""))
    return tuple(out)


def _attribute_docs(doc: str) -> dict[str, str]:
    """``name: text`` entries of a Google-style ``Attributes:`` section."""
    lines = textwrap.dedent("\n".join(doc.splitlines()[1:])).splitlines()
    out: dict[str, str] = {}
    inside, indent = False, 0
    current: list[str] | None = None
    for line in lines:
        if line.strip() == "Attributes:":
            inside, indent = True, len(line) - len(line.lstrip())
            continue
        if not inside:
            continue
        if line.strip() and len(line) - len(line.lstrip()) <= indent:
            break
        match = re.match(r"^\s+(\w+(?:,\s*\w+)*):\s*(.*)$", line)
        if match and (current is None or len(line) - len(line.lstrip()) <= indent + 4):
            current = [n.strip() for n in match.group(1).split(",")]
            for name in current:
                out[name] = match.group(2)
        elif current is not None and line.strip():
            for name in current:
                out[name] += " " + line.strip()
    return out


# ---------------------------------------------------------------------------- the passes
def _compress_check(settings: Mapping[str, Any]) -> list[str]:
    from animtool.io import meshopt as meshopt_io

    out = []
    bits = settings.get("rotation_bits")
    if settings.get("meshopt"):
        if not meshopt_io.AVAILABLE:
            out.append(f"meshopt: needs the meshopt package; {meshopt_io.INSTALL_HINT}")
        if bits is not None and not 4 <= bits <= 16:
            out.append(f"rotation_bits: expected 4-16 (the meshopt quaternion filter), got "
                       f"{bits}")
    elif bits is not None and bits not in (8, 16):
        out.append(f"rotation_bits: expected 8 or 16 (glTF stores rotations as normalized BYTE "
                   f"or SHORT), got {bits}")
    if settings.get("meshopt_fallback") and not settings.get("meshopt"):
        out.append("meshopt_fallback: needs meshopt = true")
    return out


def _compress_write_mode(settings: Mapping[str, Any]) -> str | None:
    if not settings.get("meshopt"):
        return None
    return "fallback" if settings.get("meshopt_fallback") else "required"


def _compress_finish(before: Asset, after: Asset, report: Any,
                     mode: str | None) -> tuple[Asset, Any, Asset]:
    """compress's post-write check, in memory (``animtool compress`` does it on the file).

    The result is written and read back; each clip's errors and bytes become those of the
    written data, and a clip over the bound is replaced by the input clip, as it came.
    """
    from animtool.io import load_bytes, to_bytes
    from animtool.passes.compress import check_written, keep_as_they_came

    for _ in range(len(before.clips) + 1):  # each round keeps at least one more clip as it came
        written = load_bytes(to_bytes(after, meshopt=mode), source_name="<compress output>")
        failed = check_written(before, written, report)
        if not failed:
            break
        after = keep_as_they_came(after, before, report, failed)
    return after, report, written


def _compress_summary(d: dict[str, Any]) -> dict[str, Any]:
    clips = d.get("clips", [])
    return {
        "clips": len(clips),
        "bytes_before": d.get("bytes_before", 0),
        "bytes_after": d.get("bytes_after", 0),
        "max_error": max((c["max_error"] for c in clips), default=0.0),
        "bound": d.get("max_error"),
        "kept_original": sum(bool(c.get("kept_original")) for c in clips),
    }


def _compress_describe(s: dict[str, Any]) -> str:
    before, after = s["bytes_before"], s["bytes_after"]
    ratio = f" ({after / before:.1%})" if before else ""
    kept = f", {s['kept_original']} kept as they came" if s["kept_original"] else ""
    return (f"bytes {before} -> {after}{ratio}, max error {s['max_error']:.3g} <= "
            f"{s['bound']:.3g}{kept}")


def _root_motion_summary(d: dict[str, Any]) -> dict[str, Any]:
    clips = d.get("clips", [])
    done = [c for c in clips if c.get("status") == "extracted"]
    errors = [c["max_world_error"] for c in done if c.get("max_world_error") is not None]
    return {
        "clips": len(clips),
        "extracted": len(done),
        "skipped": len(clips) - len(done),
        "distance": max((c["distance"] for c in done), default=0.0),
        "max_world_error": max(errors, default=None),
    }


def _root_motion_describe(s: dict[str, Any]) -> str:
    err = "" if s["max_world_error"] is None else f", world error {s['max_world_error']:.3g}"
    return (f"{s['extracted']} of {s['clips']} clips extracted, longest travel "
            f"{s['distance']:.4g}{err}")


def default_summary(d: dict[str, Any]) -> dict[str, Any]:
    """The top-level numbers of a report, and how many clips it lists."""
    out: dict[str, Any] = {k: v for k, v in d.items() if _is_number(v)}
    if isinstance(d.get("clips"), list):
        out["clips"] = len(d["clips"])
    return out


def _default_describe(s: dict[str, Any]) -> str:
    return ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                     for k, v in s.items()) or "done"


ROOT_MOTION_OPTIONS = (
    OptionSpec("clip", "strings", [], "Clips to process, by name [default: every clip whose "
               "hips move].", field="clips", example=["Walk"]),
    OptionSpec("root", "string", None, "The hips bone the motion is taken from.",
               field="source", default_text="found by name and shape: Hips, mixamorig:Hips, "
               "pelvis, b_Hip_01, the first bone with two legs ...", example="Hips"),
    OptionSpec("position", "choice", "xz", "Axes of the hips' translation moved to the root "
               "(glTF +Y up: xz is the ground plane).", choices=("xz", "xyz", "y", "none")),
    OptionSpec("rotation", "choice", "yaw", "Rotation moved to the root: yaw about +Y "
               "(swing-twist, unwrapped over time), the full rotation, or none.",
               choices=("yaw", "full", "none")),
    OptionSpec("reference", "choice", "rest", "Measure the motion against the hips' rest pose "
               "or the clip's first frame.", choices=("rest", "first")),
    OptionSpec("output", "choice", "node", "node: animate the rig's top node (lossless); "
               "extras: clip in place, motion as per-frame arrays in the animation's "
               "extras.animtool_root_motion; none: clip in place, motion dropped.",
               choices=("node", "extras", "none")),
    OptionSpec("loop", "bool", False, "Make the in-place clip's last pose equal its first "
               "(lossy; the root keeps the full travel)."),
)

COMPRESS_OPTIONS = (
    OptionSpec("max_error", "length", "0.01%", "Bound on world-space vertex error per clip "
               "(0.01% = 1e-4 x rig height, 0.18 mm on a 1.8 m character).", unit="length"),
    OptionSpec("shell", "length", None, "Virtual vertex distance from each joint.",
               unit="length", default_text="max(0.03 scene units, 1.67% of rig height)",
               example="3cm"),
    OptionSpec("weights_tolerance", "number", 1e-3, "Bound on morph weight error (absolute, "
               "weights are unitless).", minimum=0.0, min_open=True),
    OptionSpec("rotation_bits", "integer", None, "Rotation storage: 16 (normalized SHORT), 8 "
               "(BYTE where it fits, else SHORT); 4-16 with meshopt.", minimum=4,
               maximum=16, range_note="8 or 16 (4-16 with meshopt)",
               default_text="chosen per track", example=16),
    OptionSpec("keep_constant", "bool", False, "Keep tracks that equal the rest pose (as one "
               "key) instead of dropping them."),
    OptionSpec("meshopt", "bool", False, "Write EXT_meshopt_compression buffer views "
               "(needs animtool[meshopt]; the extension is required). Only on the last pass."),
    OptionSpec("meshopt_fallback", "bool", False, "With meshopt: keep plain data beside the "
               "compressed streams, so readers without the extension still load the file.",
               field=None),
)

# ------------------------------------------------------------- pipeline forms of CLI option types
# Each parses a TOML value into what the command's click type gives (ValueError: the reason).
def _names_or_auto(value: Any) -> str | tuple[str, ...]:
    """``"auto"``, names as a TOML array, or names separated by commas (as on the CLI)."""
    if isinstance(value, str):
        if value.strip().lower() == "auto":
            return "auto"
        names = tuple(n.strip() for n in value.split(","))
    elif isinstance(value, list) and all(isinstance(v, str) for v in value):
        names = tuple(v.strip() for v in value)
    else:
        names = ()
    if not names or not all(names):
        raise ValueError(f"expected 'auto' or bone names like [\"Head\", \"Neck\"], got "
                         f"{show(value)}")
    return names


def _auto_to_empty(value: str | tuple[str, ...]) -> tuple[str, ...]:
    """The field value of :func:`_names_or_auto`'s result: ``"auto"`` is no names given."""
    return () if value == "auto" else tuple(value)


def _speed(value: Any) -> Length:
    """A length per second: ``"20%/s"``, ``"1.4m/s"``, ``"1.4"`` or ``1.4`` (scene units/s)."""
    if isinstance(value, bool) or not isinstance(value, str | int | float):
        raise ValueError(f"expected a speed like '20%/s', '1.4m/s' or 1.4, got {show(value)}")
    return parse_speed(value)


def _seconds_or_auto(value: Any) -> float | str:
    """A time in seconds (>= 0) or ``"auto"``."""
    if isinstance(value, str) and value.strip().lower() == "auto":
        return "auto"
    if _is_number(value) and math.isfinite(value) and value >= 0:
        return float(value)
    raise ValueError(f"expected a time >= 0 s or 'auto', got {show(value)}")


def _forward(value: Any) -> str | tuple[float, ...]:
    """``"auto"``, a signed axis (``"+z"``; ``"z"`` is ``"+z"``) or a non-zero [x, y, z]."""
    from animtool.passes.look_at import AXES, parse_forward

    if isinstance(value, str) and "," in value:  # a TOML value names a vector as an array
        raise ValueError(f"expected auto, {', '.join(AXES)} or [x, y, z], got {show(value)}")
    return parse_forward(value, "[x, y, z]")


def _limits(value: Any) -> dict[str, float]:
    """A table of bone name -> degrees in (0, 180] (the content of look-at's --limits file)."""
    if not isinstance(value, dict):
        raise ValueError(f"expected a table of bone name to degrees like {{ Head = 70, Neck = "
                         f"45 }}, got {show(value)}")
    bad = [f"{k}: {show(v)}" for k, v in value.items()
           if not (_is_number(v) and math.isfinite(v) and 0 < v <= 180)]
    if bad:
        raise ValueError("expected degrees in (0, 180], got " + ", ".join(bad))
    return {str(k): float(v) for k, v in value.items()}


def _target_track(value: Any) -> Any:
    """A table ``{ times = [s, ...], points = [[x, y, z], ...] }``: a look-at TargetTrack."""
    from animtool.passes.look_at import target_track_from_json

    try:
        track = target_track_from_json(value)
    except AnimtoolError as exc:
        raise ValueError(re.sub(r"^\w+: target track: ", "", str(exc))) from None
    problems = track.problems()
    if problems:
        raise ValueError("; ".join(problems))
    return track


def _legs(value: Any) -> tuple[tuple[str, str, str], ...]:
    """Legs, each ``[thigh, shin, foot]`` or ``"THIGH,SHIN,FOOT"`` (as foot-lock's --leg)."""
    if not isinstance(value, list):
        raise ValueError(f"expected an array of legs like [[\"LeftUpLeg\", \"LeftLeg\", "
                         f"\"LeftFoot\"]], got {show(value)}")
    out = []
    for leg in value:
        names = leg.split(",") if isinstance(leg, str) else leg
        if not (isinstance(names, list) and len(names) == 3 and
                all(isinstance(n, str) and n.strip() for n in names)):
            raise ValueError(f"expected each leg as three bone names [thigh, shin, foot], got "
                             f"{show(leg)}")
        out.append(tuple(n.strip() for n in names))
    return tuple(out)  # type: ignore[return-value]


_INLINE = ("In a pipeline the value is written inline, not as a file path as on the command "
           "line: a pipeline runs in other processes and on other machines (batch, Dask), so it "
           "carries its data.")
_TRACK_TYPE = "table { times = [s, ...], points = [[x, y, z], ...] }"
_TRACK_EXAMPLE = {"times": [0.0, 1.0], "points": [[0.0, 1.6, 2.0], [1.0, 1.6, 2.0]]}


# ------------------------------------------------------------------ the other passes' options
# Keys are the commands' option names (dashes as underscores) in the commands' order; the
# per-run options (input, -o, --report, --format, --in-place, --plot) are not pipeline options.
# tests/cli/test_cli_pipeline.py checks every pass against its command.
def _transition_options() -> tuple[OptionSpec, ...]:
    from animtool.passes import transition as tx

    rate = OptionSpec("rate", "number", None, "Bake rate.", unit="Hz",
                      minimum=tx.RATE_RANGE[0], maximum=tx.RATE_RANGE[1],
                      default_text=f"the clips' key rate, {tx.DEFAULT_RATE:g} Hz when they have "
                      "none", example=30.0)
    return (
        OptionSpec("from", "string", None, "The clip to transition from (A).",
                   field="from_clip", default_text="required", example="Walk"),
        OptionSpec("to", "string", None, "The clip to transition to (B).", field="to_clip",
                   default_text="required", example="Run"),
        OptionSpec("at", "value", None, "Time in A where the window starts, or 'auto' to "
                   "choose A's and B's frames by motion matching.", unit="s",
                   type_note="seconds or 'auto'", range_note=">= 0", parse=_seconds_or_auto,
                   default_text="the latest start: A's end minus the duration for crossfade, "
                   "A's end otherwise", example="auto"),
        OptionSpec("duration", "number", tx.DEFAULT_DURATION, "Window length (at most the "
                   "clips' lengths).", unit="s", minimum=0.0, min_open=True),
        OptionSpec("method", "choice", "crossfade", "crossfade: slerp/lerp A to B; "
                   "inertialize: B plus A's offset and velocity decaying to zero (Bollo); "
                   "dead-blend: A extrapolated with decaying velocity, faded to B (Holden).",
                   choices=tx.METHODS),
        OptionSpec("curve", "choice", "smootherstep", "Blend weight curve of crossfade and "
                   "dead-blend.", choices=tx.CURVES),
        OptionSpec("decay", "choice", "quintic", "Inertialization offset decay: Bollo's "
                   "quintic, or a critically damped spring with half_life.",
                   choices=tx.DECAYS),
        OptionSpec("half_life", "number", None, "Half-life of inertialize's damped spring or "
                   "dead-blend's extrapolated velocity.", unit="s", minimum=0.0,
                   min_open=True, default_text="duration / 2", example=0.15),
        OptionSpec("sync", "choice", "none", "phase: choose B's time so its locomotion phase "
                   "(left foot touchdown = 0) matches A's at the window's start.",
                   choices=tx.SYNCS),
        OptionSpec("target_start", "value", None, "B's time at the window's start, or "
                   "'auto'.", unit="s", type_note="seconds or 'auto'", range_note=">= 0",
                   parse=_seconds_or_auto, default_text="auto with at = 'auto', else B's "
                   "start", example=0.0),
        OptionSpec("root", "choice", "align", "align: B continues from A's position and "
                   "facing, the root's velocity is blended (when the clips travel or turn); "
                   "none: local transforms only.", choices=tx.ROOT_MODES),
        OptionSpec("hips", "string", None, "The hips bone.",
                   default_text="found by name and shape", example="Hips"),
        OptionSpec("velocity_time", "number", tx.DEFAULT_VELOCITY_TIME, "Weight of velocities "
                   "in the motion-matching cost of 'auto' times: a velocity difference of 1 "
                   "scene unit/s costs like this many scene units of pose.", unit="s",
                   minimum=0.0),
        rate,
        OptionSpec("as", "string", None, "Name of the new clip.", field="name",
                   default_text="<from>_to_<to>", example="Walk_to_Run"),
    )


def _blend_options() -> tuple[OptionSpec, ...]:
    from animtool.passes import blend as bl
    from animtool.passes import transition as tx

    return (
        OptionSpec("clips", "strings", None, "Clips to mix (the first is the base outside "
                   "mask).", default_text="required", example=["Walk", "Run"]),
        OptionSpec("weights", "numbers", None, "One weight per clip (>= 0), normalised to sum "
                   "to 1.", default_text="required", example=[0.5, 0.5]),
        OptionSpec("mask", "strings", None, "Mix only the subtrees of these bones; the rest "
                   "plays the first clip.", default_text="every bone", example=["Spine"]),
        OptionSpec("sync", "choice", "none", "none: every clip at the same normalised time "
                   "(the leader, the largest weight, sets the length); phase: follow the "
                   "leader's locomotion phase.", choices=bl.SYNCS),
        OptionSpec("rate", "number", None, "Bake rate.", unit="Hz", minimum=tx.RATE_RANGE[0],
                   maximum=tx.RATE_RANGE[1], default_text=f"the clips' key rate, "
                   f"{tx.DEFAULT_RATE:g} Hz when they have none", example=30.0),
        OptionSpec("as", "string", None, "Name of the new clip.", field="name",
                   default_text="the clip names joined by _ plus _blend", example="Walk_Run"),
    )


def _look_at_options() -> tuple[OptionSpec, ...]:
    from animtool.passes import look_at as la

    return (
        OptionSpec("clip", "string", None, "The clip to process.", default_text="required",
                   example="Idle"),
        OptionSpec("target", "numbers", None, "A fixed world point to look at, [x, y, z] in "
                   "scene units (glTF: +Y up, +Z forward); one of target, target_node, "
                   "target_track.", size=3, unit="scene units", default_text="one of the three "
                   "targets is required", example=[0.0, 1.6, 2.0]),
        OptionSpec("target_node", "string", None, "Look at this node's world position on "
                   "every frame (animated by the clip, so a moving node is followed). It must "
                   "not move with the chain.", default_text="see target", example="Target"),
        OptionSpec("target_track", "value", None, "Look at points over time, linearly "
                   "interpolated and held before the first and after the last time. " + _INLINE,
                   type_note=_TRACK_TYPE, parse=_target_track, default_text="see target",
                   example=_TRACK_EXAMPLE),
        OptionSpec("chain", "value", "auto", "Chain bones from the head down (tip first), "
                   "e.g. [\"Head\", \"Neck\", \"Spine2\", \"Spine1\"]; auto finds head, neck "
                   "and two spine joints (Mixamo, Blender, Fox b_Head_05/b_Neck_04 ...).",
                   type_note="'auto' or an array of bone names", parse=_names_or_auto,
                   to_field=_auto_to_empty),
        OptionSpec("weights", "numbers", None, "Per chain joint, tip first; a joint turns "
                   "w / sum(w) of the gaze. Each > 0.",
                   default_text="1, 0.6, 0.3, 0.15, then halving", example=[1.0, 0.6, 0.3]),
        OptionSpec("weight", "number", 1.0, "Global weight of the gaze.", minimum=0.0,
                   maximum=1.0),
        OptionSpec("max_angle", "number", la.DEFAULT_MAX_ANGLE, "Limit on each chain joint's "
                   "added rotation (the angle is cut to this, the axis kept).",
                   unit="degrees", minimum=0.0, min_open=True, maximum=180.0),
        OptionSpec("limits", "value", None, "Per-joint limits in degrees, e.g. { Head = 70, "
                   "Neck = 45 }; joints not listed use max_angle. " + _INLINE,
                   type_note="table of bone name to degrees", range_note="(0, 180]",
                   parse=_limits, default_text="every joint: max_angle",
                   example={"Head": 70.0, "Neck": 45.0}),
        OptionSpec("forward", "value", "auto", "The head-local forward axis: auto (the "
                   "head-local direction of the character's facing, +Z, in the rest pose), "
                   "+x, -x, +y, -y, +z, -z or [x, y, z].",
                   type_note="'auto', an axis or [x, y, z]", parse=_forward),
        OptionSpec("eye_offset", "numbers", [0.0, 0.0, 0.0], "The eyes relative to the head, "
                   "[x, y, z] in head-local units (the head node's own space, as the mesh is).",
                   size=3, unit="head-local units"),
        OptionSpec("blend_in", "number", 0.0, "Seconds of smoothstep ramp from no gaze to the "
                   "full gaze after start.", unit="s", minimum=0.0),
        OptionSpec("blend_out", "number", 0.0, "Seconds of smoothstep ramp back to no gaze "
                   "before end.", unit="s", minimum=0.0),
        OptionSpec("start", "number", None, "Where the gaze starts, within the clip.",
                   unit="s", default_text="the clip's start", example=0.5),
        OptionSpec("end", "number", None, "Where the gaze ends, within the clip.", unit="s",
                   default_text="the clip's end", example=1.5),
        OptionSpec("as", "string", None, "Write the result as a new clip of this name and "
                   "keep the original.", field="new_name",
                   default_text="the clip is changed in place", example="Idle_look"),
        OptionSpec("rate", "number", la.DEFAULT_RATE, "Bake grid, besides the clip's own keys.",
                   unit="Hz", minimum=0.0, min_open=True),
    )


def _ik_options() -> tuple[OptionSpec, ...]:
    from animtool.passes import ik

    return (
        OptionSpec("clip", "string", None, "The clip to change.", default_text="required",
                   example="Idle"),
        OptionSpec("effector", "string", None, "The bone that reaches: a hand, a foot, a tail "
                   "tip.", default_text="required", example="LeftHand"),
        OptionSpec("target", "numbers", None, "A fixed world point to reach, [x, y, z] in "
                   "scene units (glTF: +Y up); one of target, target_node, target_track.",
                   size=3, unit="scene units", default_text="one of the three targets is "
                   "required", example=[0.45, 1.2, 0.3]),
        OptionSpec("target_node", "string", None, "Reach this node's world position on every "
                   "frame (animated by the clip). It must not move with the chain.",
                   default_text="see target", example="Target"),
        OptionSpec("target_track", "value", None, "Reach points over time; linear, held "
                   "before the first and after the last time. " + _INLINE,
                   type_note=_TRACK_TYPE, parse=_target_track, default_text="see target",
                   example=_TRACK_EXAMPLE),
        OptionSpec("chain_length", "integer", None, "Bones turned above the effector.",
                   minimum=1, default_text=f"{ik.DEFAULT_CHAIN_LENGTH}, e.g. upper arm and "
                   "forearm", example=2),
        OptionSpec("root", "string", None, "The topmost bone turned: the chain is every bone "
                   "from it down to the effector's parent (instead of chain_length).",
                   default_text="see chain_length", example="LeftArm"),
        OptionSpec("solver", "choice", "auto", "two-bone (analytic, pole, softening), ccd (any "
                   "length, limits), or auto: two-bone for 2-bone chains, else ccd.",
                   choices=ik.SOLVERS),
        OptionSpec("max_angle", "number", None, "CCD: each chain bone turns at most this many "
                   "degrees from its limit_from pose.", unit="degrees", minimum=0.0,
                   min_open=True, maximum=180.0, default_text="no limit", example=45.0,
                   to_field=math.radians),
        OptionSpec("limit_from", "choice", "input", "What max_angle is measured from: the "
                   "animated pose or the rest pose.", field="limit_reference",
                   choices=ik.LIMIT_REFERENCES),
        OptionSpec("weight", "number", 1.0, "How much of the reach is applied.", minimum=0.0,
                   maximum=1.0),
        OptionSpec("start", "number", None, "Where the reach starts, within the clip.",
                   unit="s", default_text="the clip's start", example=0.5),
        OptionSpec("end", "number", None, "Where the reach ends, within the clip.", unit="s",
                   default_text="the clip's end", example=1.5),
        OptionSpec("blend", "number", 0.0, "Seconds of smoothstep easing in after start and "
                   "out before end.", unit="s", minimum=0.0,
                   range_note=">= 0, at most half the window"),
        OptionSpec("pole", "numbers", None, "two-bone: world direction [x, y, z] the knee or "
                   "elbow bends toward.", size=3, default_text="where the animation bends it",
                   example=[0.0, 0.0, 1.0]),
        OptionSpec("soften", "number", 1.0, "two-bone: fraction of the chain's reach where "
                   "softening starts; below 1 the knee eases straight instead of popping (0.97 "
                   "is typical).", minimum=0.0, min_open=True, maximum=1.0),
        OptionSpec("effector_rotation", "choice", "local", "local: the effector turns with the "
                   "chain; world: it keeps its animated world rotation.",
                   choices=ik.EFFECTOR_ROTATIONS),
        OptionSpec("iterations", "integer", 16, "CCD sweeps at most.",
                   field="max_iterations", minimum=1),
        OptionSpec("tolerance", "length", "0.001%", "A frame reaches its target within this "
                   "distance (0.001% = 1e-5 x rig height).", unit="length"),
        OptionSpec("rate", "number", ik.DEFAULT_RATE, "Grid solved in the window, besides the "
                   "clip's own keys.", unit="Hz", minimum=0.0, min_open=True),
    )


def _foot_lock_options() -> tuple[OptionSpec, ...]:
    from animtool.passes import foot_lock as fl

    return (
        OptionSpec("clip", "strings", [], "Clips to process, by name [default: every clip].",
                   field="clips", example=["Walk"]),
        OptionSpec("feet", "value", "auto", "The foot bones, or auto: the humanoid's feet by "
                   "name and shape (Mixamo LeftFoot, Blender Foot.L controllers, Fox "
                   "b_LeftFoot01_017 ...).", type_note="'auto' or an array of bone names",
                   parse=_names_or_auto, to_field=_auto_to_empty),
        OptionSpec("leg", "value", [], "Legs named by hand, each [thigh, shin, foot] (or "
                   "\"THIGH,SHIN,FOOT\"): the thigh the shin's parent, the foot the shin's "
                   "child or a foot controller beside the leg (Blender IK rigs) [default: "
                   "found from feet].", field="legs",
                   type_note="array of [thigh, shin, foot] bone names", parse=_legs),
        OptionSpec("height", "length", "1.2%", "A foot is low when it is within this of its "
                   "lowest point in the clip.", unit="length"),
        OptionSpec("slow", "value", "20%/s", "A foot is slow when its speed over the ground "
                   "(in place: relative to the ground, or within half the ground speed) is "
                   "under this.", type_note="speed like '20%/s' (of rig height), '1.4m/s' or "
                   "1.4 (scene units/s)", range_note="> 0", parse=_speed),
        OptionSpec("speed", "value", None, "Ground speed of in-place clips.",
                   type_note="speed like '1.4m/s', '80%/s' or 1.4 (scene units/s)",
                   range_note="> 0", parse=_speed,
                   default_text="estimated from the planted feet", example="1.4m/s"),
        OptionSpec("mode", "choice", "auto", "travel: planted feet still in world space; "
                   "in-place: they glide at the ground speed; auto: travel when the hips move "
                   "a quarter of the rig height.", choices=fl.MODES),
        OptionSpec("blend", "number", fl.DEFAULT_BLEND, "Seconds of easing in before and out "
                   "after each contact.", unit="s", minimum=0.0),
        OptionSpec("min_contact", "number", fl.DEFAULT_MIN_CONTACT, "Seconds a foot must stay "
                   "low and slow to count as planted.", unit="s", minimum=0.0),
        OptionSpec("soften", "number", fl.DEFAULT_SOFTEN, "Fraction of the leg's reach where "
                   "the knee starts easing straight (1: exact, the knee may pop).",
                   minimum=0.0, min_open=True, maximum=1.0),
        OptionSpec("rate", "number", fl.DEFAULT_RATE, "Grid solved besides the clip's keys.",
                   unit="Hz", minimum=0.0, min_open=True),
    )


ENTRIES: tuple[PassEntry, ...] = (
    PassEntry("transition", "animtool.passes.transition", _transition_options,
              "TransitionOptions", optional=True),
    PassEntry("blend", "animtool.passes.blend", _blend_options, "BlendOptions", optional=True),
    PassEntry("look-at", "animtool.passes.look_at", _look_at_options, "LookAtOptions",
              optional=True),
    PassEntry("ik", "animtool.passes.ik", _ik_options, "IKOptions", optional=True),
    PassEntry("foot-lock", "animtool.passes.foot_lock", _foot_lock_options, "FootLockOptions",
              optional=True),
    PassEntry("root-motion", "animtool.passes.root_motion", ROOT_MOTION_OPTIONS,
              "RootMotionOptions",
              hooks={"summarize": _root_motion_summary, "describe": _root_motion_describe}),
    PassEntry("compress", "animtool.passes.compress", COMPRESS_OPTIONS, "CompressOptions",
              hooks={"check": _compress_check, "write_mode": _compress_write_mode,
                     "finish": _compress_finish, "summarize": _compress_summary,
                     "describe": _compress_describe}),
)


class Registry:
    """Passes by name, in pipeline order (the order ``animtool passes`` lists them).

    An entry is registered when its module exists (``importlib.util.find_spec``; optional
    entries whose module is absent are listed in ``absent``). Modules are imported when a pass
    is first used or listed, so a pipeline does not import passes it does not name; a module
    that exists but does not import cleanly raises :class:`RegistryError` whenever it is used
    or listed, never skipped.
    """

    def __init__(self, entries: Iterable[PassEntry]) -> None:
        self.entries: dict[str, PassEntry] = {}
        self.absent: list[PassEntry] = []
        self._aliases: dict[str, str] = {}
        self._specs: dict[str, PassSpec] = {}
        for entry in entries:
            if entry.optional and importlib.util.find_spec(entry.module) is None:
                self.absent.append(entry)
                continue
            if entry.name in self.entries:
                raise RegistryError(f"pass {entry.name} is registered twice")
            self.entries[entry.name] = entry
            for alias in entry.aliases:
                self._aliases[alias] = entry.name

    @property
    def names(self) -> list[str]:
        return list(self.entries)

    def get(self, name: str) -> PassSpec | None:
        """The pass called ``name`` (or an alias), imported on first use; ``None`` if unknown."""
        name = self._aliases.get(name, name)
        entry = self.entries.get(name)
        if entry is None:
            return None
        if name not in self._specs:
            self._specs[name] = entry.resolve()
        return self._specs[name]

    def __iter__(self) -> Iterator[PassSpec]:
        return iter([self.get(name) for name in self.entries])  # type: ignore[misc]


@cache
def registry() -> Registry:
    """The registry of every pass in this installation (built once)."""
    return Registry(ENTRIES)


# ---------------------------------------------------------------------------- pipelines
@dataclass(frozen=True)
class Step:
    """One pass of a pipeline: its spec, the options as given, and the options object.

    ``given``: the TOML values the pipeline set (in its order); ``settings``: every option's
    converted value, defaults filled; ``options``: the pass's options dataclass.
    """

    index: int
    spec: PassSpec
    given: Mapping[str, Any]
    settings: Mapping[str, Any]
    options: Any

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def write_mode(self) -> str | None:
        return self.spec.write_mode(self.settings) if self.spec.write_mode else None

    def data(self) -> dict[str, Any]:
        return {"name": self.spec.name, **self.given}


@dataclass(frozen=True)
class Pipeline:
    """An ordered, validated list of passes (from :func:`parse_pipeline` and friends)."""

    steps: tuple[Step, ...]
    source: str = "<pipeline>"

    @property
    def write_mode(self) -> str | None:
        """The writer's meshopt mode for the output: the last pass's."""
        return self.steps[-1].write_mode if self.steps else None

    def data(self) -> dict[str, Any]:
        """The pipeline as TOML data (``{"pass": [...]}``); parsing it gives this pipeline."""
        return {"pass": [s.data() for s in self.steps]}

    def to_toml(self) -> str:
        lines = []
        for step in self.steps:
            lines += ["[[pass]]", f"name = {toml_value(step.spec.name)}"]
            lines += [f"{k} = {toml_value(v)}" for k, v in step.given.items()]
            lines.append("")
        return "\n".join(lines)


def load_pipeline(path: str | Path, registry_: Registry | None = None) -> Pipeline:
    """Read and validate a pipeline file (:class:`PipelineError` on any problem)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PipelineError(["no such file"], str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PipelineError([f"cannot read: {exc}"], str(path)) from None
    return loads_pipeline(text, str(path), registry_)


def loads_pipeline(text: str, source: str = "<pipeline>",
                   registry_: Registry | None = None) -> Pipeline:
    """Parse and validate pipeline TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PipelineError([f"not valid TOML: {exc}"], source) from None
    return parse_pipeline(data, source, registry_)


def from_passes(passes: Iterable[tuple[str, Mapping[str, Any]] | str],
                registry_: Registry | None = None) -> Pipeline:
    """A pipeline in Python: ``from_passes([("root-motion", {}), ("compress", {...})])``.

    Options take the TOML values (``{"max_error": "0.1mm"}``) and are validated the same way.
    """
    tables = []
    for item in passes:
        name, options = (item, {}) if isinstance(item, str) else item
        tables.append({"name": name, **options})
    return parse_pipeline({"pass": tables}, "<python>", registry_)


def parse_pipeline(data: Mapping[str, Any], source: str = "<pipeline>",
                   registry_: Registry | None = None) -> Pipeline:
    """Validate pipeline data (parsed TOML); every problem at once, with its TOML path."""
    reg = registry_ or registry()
    problems: list[str] = []
    for key in data:
        if key != "pass":
            problems.append(f"{key}: unknown top-level key; a pipeline is a list of [[pass]] "
                            "tables")
    tables = data.get("pass")
    if tables is None:
        problems.append("pass: expected at least one [[pass]] table, got none")
        raise PipelineError(problems, source)
    if isinstance(tables, dict):
        problems.append("pass: expected [[pass]] tables (an array of tables), got one [pass] "
                        "table; write [[pass]]")
        raise PipelineError(problems, source)
    if not isinstance(tables, list) or not tables:
        problems.append(f"pass: expected at least one [[pass]] table, got {show(tables)}")
        raise PipelineError(problems, source)
    steps = []
    for i, table in enumerate(tables):
        where = f"pass[{i}]"
        if not isinstance(table, dict):
            problems.append(f"{where}: expected a table with a name, got {show(table)}")
            continue
        step = _parse_step(i, table, reg, problems)
        if step is not None:
            steps.append(step)
    for step in steps[:-1]:
        if step.write_mode is not None:
            later = steps[-1]
            problems.append(f"pass[{step.index}]: writes {step.spec.name} output in "
                            f"'{step.write_mode}' meshopt mode, which only the last pass "
                            f"decides (pass[{later.index}] {later.spec.name} follows); move "
                            "it to the end or turn meshopt off")
    if problems:
        raise PipelineError(problems, source)
    return Pipeline(tuple(steps), source)


def _parse_step(i: int, table: dict[str, Any], reg: Registry,
                problems: list[str]) -> Step | None:
    where = f"pass[{i}]"
    valid = ", ".join(reg.names) or "none registered"
    name = table.get("name")
    if name is None:
        problems.append(f"{where}.name: missing; expected one of {valid}")
        return None
    if not isinstance(name, str):
        problems.append(f"{where}.name: expected a pass name (one of {valid}), got {show(name)}")
        return None
    spec = reg.get(name)
    if spec is None:
        absent = any(e.name == name or name in e.aliases for e in reg.absent)
        why = " (not in this version of animtool)" if absent else ""
        hint = "" if absent else _did_you_mean(
            name, reg.names + [a for e in reg.entries.values() for a in e.aliases])
        problems.append(f"{where}.name: unknown pass {name!r}{why}{hint}; expected one of "
                        f"{valid}")
        return None
    start = len(problems)
    settings: dict[str, Any] = {}
    given: dict[str, Any] = {}
    bad: set[str] = set()
    for key, value in table.items():
        if key == "name":
            continue
        option = spec.option(key)
        if option is None:
            hint = _did_you_mean(key.replace("-", "_"), spec.keys)
            problems.append(f"{where}.{key}: unknown option of {spec.name}{hint}; expected one "
                            f"of {', '.join(spec.keys) or 'none'}")
            continue
        try:
            settings[key] = option.convert(value)
            given[key] = value
        except BadValue as exc:
            problems.append(f"{where}.{key}: {exc}")
            bad.add(key)
    for option in spec.options:
        if option.key not in settings:
            settings[option.key] = _default(option)
    to_key = {o.field: o.key for o in spec.options if o.field is not None}
    pass_problems = list(spec.check(settings)) if spec.check else []
    # only the options given go to the dataclass: the rest take the pass's own defaults
    kwargs = {o.field: o.field_value(settings[o.key]) for o in spec.options
              if o.field is not None and o.key in given}
    options = None
    try:
        options = spec.options_class(**kwargs)
    except (AnimtoolError, TypeError, ValueError) as exc:
        pass_problems.append(str(exc))
    if options is not None and callable(getattr(options, "problems", None)):
        pass_problems += list(options.problems())
    seen = set(problems[start:])
    for message in pass_problems:
        match = re.match(r"^(\w+): ", message)
        key = match.group(1) if match else None
        key = to_key.get(key, key) if key is not None else None
        if key is not None and spec.option(key) is not None:
            if key in bad:
                continue  # one problem per option: the first said (checks before problems())
            bad.add(key)
            text = f"{where}.{key}: {message[match.end():]}"
        else:
            text = f"{where}: {message}"
        if text not in seen:
            seen.add(text)
            problems.append(text)
    if len(problems) > start or options is None:
        return None
    return Step(i, spec, given, settings, options)


def _default(option: OptionSpec) -> Any:
    if option.default is None:
        return None
    try:
        return option.convert(option.default)
    except BadValue:
        return option.default


def _did_you_mean(word: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


# ---------------------------------------------------------------------------- running
@dataclass
class StepReport:
    """What one pass of a pipeline did: its report, its figures, and how long it took."""

    index: int
    name: str
    seconds: float
    report: Any
    spec: PassSpec | None = field(default=None, repr=False)

    def report_dict(self) -> dict[str, Any]:
        as_dict = getattr(self.report, "as_dict", None)
        return as_dict() if callable(as_dict) else dict(self.report or {})

    def summary(self, spec: PassSpec | None = None) -> dict[str, Any]:
        spec = spec or self.spec or registry().get(self.name)
        d = self.report_dict()
        return (spec.summarize if spec and spec.summarize else default_summary)(d)

    def describe(self, spec: PassSpec | None = None) -> str:
        spec = spec or self.spec or registry().get(self.name)
        describe = spec.describe if spec and spec.describe else _default_describe
        return describe(self.summary(spec))

    def as_dict(self, full: bool = True) -> dict[str, Any]:
        out = {"pass": self.name, "index": self.index, "seconds": self.seconds,
               "summary": self.summary()}
        if full:
            out["report"] = self.report_dict()
        return out


def _reload(asset: Asset, mode: str | None, name: str) -> Asset:
    from animtool.io import load_bytes, to_bytes

    return load_bytes(to_bytes(asset, meshopt=mode), source_name=name)


def run_pipeline(asset: Asset, pipeline: Pipeline) -> tuple[Asset, list[StepReport]]:
    """Run every pass of ``pipeline`` on ``asset``; returns the result and a report per pass.

    Between passes the asset goes through the writer and back, as a file would (see the module
    docstring). A failing pass raises :class:`StepFailed` (its ``exit_code`` is the cause's).
    """
    reports: list[StepReport] = []
    current = asset
    last = len(pipeline.steps) - 1
    for step in pipeline.steps:
        start = time.perf_counter()
        try:
            result, report = step.spec.run(current, step.options)
            mode = step.write_mode
            written = None
            if step.spec.finish is not None:
                result, report, written = step.spec.finish(current, result, report, mode)
            if step.index < last:
                result = written if written is not None else _reload(
                    result, mode, f"<after pass[{step.index}] {step.name}>")
        except Exception as exc:
            raise StepFailed(step.index, step.name, exc) from exc
        reports.append(StepReport(step.index, step.name, time.perf_counter() - start, report,
                                  step.spec))
        current = result
    return current, reports


@dataclass
class FileRun:
    """One file through a pipeline: the step reports, files written, sizes and time."""

    input: Path
    output: Path
    steps: list[StepReport]
    written: list[Path]
    bytes_in: int
    bytes_out: int
    seconds: float


def output_files(output: Path) -> list[Path]:
    """The files saving to ``output`` writes (``.gltf`` also writes a ``.bin`` beside it)."""
    output = Path(output)
    return [output, output.with_suffix(".bin")] if output.suffix.lower() == ".gltf" else [output]


def check_output(output: Path) -> None:
    if Path(output).suffix.lower() not in (".glb", ".gltf"):
        raise OutputError(f"Expected an output path ending in .glb or .gltf, got "
                          f"{Path(output).name!r}")


class StageFailed(AnimtoolError):
    """Loading or saving failed (``stage`` is ``load`` or ``save``)."""

    def __init__(self, stage: str, cause: AnimtoolError) -> None:
        super().__init__(str(cause))
        self.stage = stage
        self.exit_code = cause.exit_code


def run_file(pipeline: Pipeline, input_path: str | Path, output_path: str | Path, *,
             overwrite_input: bool = False, make_dirs: bool = False) -> FileRun:
    """Load ``input_path`` (.glb, .gltf, .bvh), run ``pipeline``, save to ``output_path``.

    Nothing is written unless every pass succeeds; the output never replaces the input or one
    of its buffer files unless ``overwrite_input``. Errors: :class:`StageFailed` (load, save)
    and :class:`StepFailed` (a pass).
    """
    from animtool.io import save
    from animtool.io.anyformat import load_any

    start = time.perf_counter()
    input_path, output_path = Path(input_path), Path(output_path)
    check_output(output_path)
    try:
        asset = load_any(input_path)
    except AnimtoolError as exc:
        raise StageFailed("load", exc) from exc
    src = asset.source
    inputs = [input_path, *(getattr(src, "buffer_files", None) or [])]
    bytes_in = sum(p.stat().st_size for p in inputs if p.is_file())
    if not overwrite_input:
        taken = {p.resolve() for p in inputs}
        clash = [p for p in output_files(output_path) if p.resolve() in taken]
        if clash:
            raise StageFailed("save", OutputError(
                f"Refusing to overwrite the input {clash[0]}: name another output"))
    result, steps = run_pipeline(asset, pipeline)
    try:
        if make_dirs:
            output_path.parent.mkdir(parents=True, exist_ok=True)
        written = save(result, output_path, overwrite_input=overwrite_input,
                       meshopt=pipeline.write_mode)
    except AnimtoolError as exc:
        raise StageFailed("save", exc) from exc
    except OSError as exc:
        raise StageFailed("save", OutputError(f"Cannot write {output_path}: {exc}")) from exc
    bytes_out = sum(p.stat().st_size for p in written)
    return FileRun(input_path, output_path, steps, written, bytes_in, bytes_out,
                   time.perf_counter() - start)


# ---------------------------------------------------------------------------- reference
def reference_toml(registry_: Registry | None = None, width: int = 96) -> str:
    """A complete, commented pipeline: every registered pass with every option at its default.

    Options that are unset by default are written commented out, with an example value. The
    text parses as a valid pipeline (each pass once, in registry order).
    """
    reg = registry_ or registry()
    wrap = textwrap.TextWrapper(width=width, initial_indent="# ", subsequent_indent="# ")
    lines = [
        "# animtool pipeline reference: every pass and every option, at its default.",
        "# A pipeline is an ordered list of [[pass]] tables; an option left out takes its",
        "# default. Keys are the pass's CLI options with dashes as underscores",
        "# (--max-error -> max_error).",
        f"# Lengths: {LENGTH_HELP}.",
        "# Run: animtool run PIPELINE.toml IN -o OUT; animtool batch PIPELINE.toml INPUTS... "
        "--out-dir DIR",
    ]
    if reg.absent:
        lines.append("# Not in this version: " + ", ".join(e.name for e in reg.absent) + ".")
    for spec in reg:
        lines += ["", wrap.fill(f"{spec.name}: {spec.summary}"), "[[pass]]",
                  f"name = {toml_value(spec.name)}"]
        for o in spec.options:
            lines.append("")
            if o.help:
                lines.append(wrap.fill(o.help))
            facts = [o.type_text]
            if o.unit and o.unit != "length":
                facts.append(f"unit: {o.unit}")
            if o.range_text:
                facts.append(f"range: {o.range_text}")
            facts.append(f"default: {o.default_description}")
            lines.append(wrap.fill("; ".join(facts)))
            if o.default is not None:
                lines.append(f"{o.key} = {toml_value(o.default)}")
            elif o.example is not None:
                lines.append(f"# {o.key} = {toml_value(o.example)}")
            else:
                lines.append(f"# {o.key} =")
    return "\n".join(lines) + "\n"
