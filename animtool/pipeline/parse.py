"""pipeline.parse: pipeline files (TOML) and data, validated before anything runs.

:func:`parse_pipeline` checks the whole pipeline before any file is read: unknown passes and
options (with the valid ones listed), wrong types and out-of-range values, and the pass's own
``problems()``. Every message carries its TOML path (``pass[1].max_error: expected a length
like '0.1mm', ... got 'fast'``); all are reported at once in one :class:`PipelineError`.
"""

from __future__ import annotations

import difflib
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from animtool.errors import AnimtoolError, UsageError
from animtool.options import BadValue, OptionSpec, show, toml_value
from animtool.pipeline.registry import PASSES, PassSpec, Registry, registry

__all__ = ["Pipeline", "PipelineError", "Step", "from_passes", "load_pipeline",
           "loads_pipeline", "parse_pipeline"]


class PipelineError(UsageError):
    """A pipeline that cannot run: every problem, each with its TOML path (exit 2)."""

    def __init__(self, problems: Sequence[str], source: str = "<pipeline>") -> None:
        self.problems = list(problems)
        self.source = source
        count = len(self.problems)
        head = f"{source}: " + ("" if count == 1 else f"{count} problems: ")
        super().__init__(head + "; ".join(self.problems))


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
        return self.spec.write_mode(self.options) if self.spec.write_mode else None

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

    def extra_modules(self) -> tuple[str, ...]:
        """The modules of this pipeline's passes that the default registry does not hold (a
        pass registered with ``Registry(extra=...)``), in step order, each once."""
        default = registry()
        known = {name: entry.module for name, entry in default.entries.items()}
        extra = [s.spec.module for s in self.steps if known.get(s.name) != s.spec.module]
        return tuple(dict.fromkeys(extra))

    def worker_data(self) -> dict[str, Any]:
        """:meth:`data` plus, when there are any, the :meth:`extra_modules` under ``modules``:
        what a worker process needs to parse this pipeline again (:func:`from_worker_data`)."""
        extra = self.extra_modules()
        return {**self.data(), "modules": list(extra)} if extra else self.data()

    def to_toml(self) -> str:
        lines = []
        for step in self.steps:
            lines += ["[[pass]]", f"name = {toml_value(step.spec.name)}"]
            lines += [f"{k} = {toml_value(v)}" for k, v in step.given.items()]
            lines.append("")
        return "\n".join(lines)


def from_worker_data(data: Mapping[str, Any], source: str) -> Pipeline:
    """The pipeline of :meth:`Pipeline.worker_data`, parsed with its extra pass modules."""
    modules = tuple(data.get("modules", ()))
    passes = {k: v for k, v in data.items() if k != "modules"}
    return parse_pipeline(passes, source, Registry(PASSES, extra=modules) if modules else None)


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
    problems: list[str] = [f"{key}: unknown top-level key; a pipeline is a list of [[pass]] "
                           "tables" for key in data if key != "pass"]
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
        if not isinstance(table, dict):
            problems.append(f"pass[{i}]: expected a table with a name, got {show(table)}")
            continue
        step = _parse_step(i, table, reg, problems)
        if step is not None:
            steps.append(step)
    problems += _write_mode_problems(steps)
    if problems:
        raise PipelineError(problems, source)
    return Pipeline(tuple(steps), source)


def _write_mode_problems(steps: Sequence[Step]) -> list[str]:
    """A writer mode is the last pass's to choose, and meshopt modes need the package."""
    out = []
    for step in steps[:-1]:
        if step.write_mode is not None:
            later = steps[-1]
            out.append(f"pass[{step.index}]: writes {step.spec.name} output in "
                       f"'{step.write_mode}' meshopt mode, which only the last pass "
                       f"decides (pass[{later.index}] {later.spec.name} follows); move "
                       "it to the end or turn meshopt off")
    if steps and steps[-1].write_mode is not None:
        from animtool.io import meshopt as meshopt_io

        if not meshopt_io.AVAILABLE:
            out.append(f"pass[{steps[-1].index}].meshopt: needs the meshopt package; "
                       f"{meshopt_io.INSTALL_HINT}")
    return out


def _pass_of(where: str, table: dict[str, Any], reg: Registry,
             problems: list[str]) -> PassSpec | None:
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
    return spec


def _parse_step(i: int, table: dict[str, Any], reg: Registry,
                problems: list[str]) -> Step | None:
    where = f"pass[{i}]"
    spec = _pass_of(where, table, reg, problems)
    if spec is None:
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
            settings[option.key] = default_value(option)
    # only the options given go to the dataclass: the rest take the pass's own defaults; the
    # paths of file options are loaded when the pipeline runs (run.with_inputs)
    files = {o.key for o in spec.options if o.kind in ("file", "files")}
    options, pass_problems = build_options(
        spec, {k: settings[k] for k in given if k not in files})
    _add_pass_problems(where, spec, pass_problems, bad, problems, start)
    if len(problems) > start or options is None:
        return None
    return Step(i, spec, given, settings, options)


def build_options(spec: PassSpec, values: Mapping[str, Any]) -> tuple[Any, list[str]]:
    """The options dataclass of converted ``values`` (key -> value), and its ``problems()``.

    ``None`` and the reason when the dataclass refuses the values. Shared by the pipeline and
    the generated commands, so both build options the same way.
    """
    by_key = {o.key: o for o in spec.all_options}
    kwargs = {by_key[k].field: by_key[k].field_value(v) for k, v in values.items()
              if by_key[k].field is not None}
    try:
        options = spec.options_class(**kwargs)
    except (AnimtoolError, TypeError, ValueError) as exc:
        return None, [str(exc)]
    problems = options.problems() if callable(getattr(options, "problems", None)) else []
    return options, list(problems)


def _add_pass_problems(where: str, spec: PassSpec, messages: list[str], bad: set[str],
                       problems: list[str], start: int) -> None:
    """The pass's own problems, each under its option's TOML path when it names a field."""
    to_key = {o.field: o.key for o in spec.options if o.field is not None}
    seen = set(problems[start:])
    for message in messages:
        match = re.match(r"^(\w+): ", message)
        key = match.group(1) if match else None
        key = to_key.get(key, key) if key is not None else None
        if match and key is not None and spec.option(key) is not None:
            if key in bad:
                continue  # one problem per option: the first said (checks before problems())
            bad.add(key)
            text = f"{where}.{key}: {message[match.end():]}"
        else:
            text = f"{where}: {message}"
        if text not in seen:
            seen.add(text)
            problems.append(text)


def default_value(option: OptionSpec) -> Any:
    """The converted default of ``option`` (``None`` when unset)."""
    if option.default is None:
        return None
    try:
        return option.convert(option.default)
    except BadValue:
        return option.default


def _did_you_mean(word: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""
