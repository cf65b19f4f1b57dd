"""The click command of a pass, generated from its option declarations and hooks.

:func:`build_command` makes ``animtool <pass>`` from the registry's :class:`PassSpec`: the
input ``IN``, ``-o`` (``--out``/``--output``, whichever the pass's own options leave free), one
click option per declared option, then ``--report``, ``--in-place``, ``--plot`` (when the pass
has a ``PLOT``) and ``--format``. Kinds map to click as:

========== ===========================================================================
kind       command line
========== ===========================================================================
bool       a flag (``--loop``; ``--x/--no-x`` when the default is true)
length     ``LengthType`` (``0.1mm``, ``3cm``, ``0.03``, ``0.01%``)
choice     ``click.Choice``
number     a number in the declared range; ``integer``: an integer in it
numbers    comma-separated numbers (``X,Y,Z`` when the size is 3)
string     text; ``strings``: repeated (``--clip A --clip B``) or, with
           ``multiple=False``, comma-separated (``--clips A,B``)
value      the declaration's ``parse`` on the text (``A,B`` becomes a list of items,
           numbers as numbers); with ``multiple=True`` on the list of the repeated texts
file(s)    existing paths loaded with ``animtool.io`` into Assets before the pass runs;
           ``cli_argument=True`` makes them positional (``merge BASE CLIPS...``)
output     a path; after the main output the command writes the report attribute
           ``from_report`` (str or bytes) there, atomically
========== ===========================================================================

``cli_parse`` (``"module:function"``) reads a file the option names into the value a pipeline
writes inline. Only the options given on the command line go to the options dataclass (the
rest keep the pass's defaults, as in a pipeline); an ``exclusive`` group is checked first, then
the options' ``problems()``, before the input is read. The run: load, pass, the ``finish``
hook (post-write check, through the writer in memory), picture, save, extra outputs, report.
"""

from __future__ import annotations

import importlib
import inspect
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click
from click.core import ParameterSource

from animtool.cli.options import (
    check_output_path,
    emit_report,
    format_option,
    in_place_option,
    input_argument,
    report_option,
)
from animtool.cli.params import LengthType, NumbersType, NumberType
from animtool.cli.plotting import check_png_path, plot_option, render_plot, write_plot
from animtool.errors import UsageError
from animtool.options import BadValue, OptionSpec
from animtool.pipeline.registry import PassSpec

__all__ = ["build_command", "cli_range", "dest", "metavar_of"]

_UNIT_METAVARS = {"s": "S", "Hz": "HZ", "degrees": "DEG"}
_GIVEN = (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT, ParameterSource.PROMPT)
_OUTPUT_NAMES = ("-o", "--out", "--output")


def dest(o: OptionSpec) -> str:
    """The click parameter name of an option (never one of the per-run options')."""
    return "opt_" + o.key


def resolve(path: str) -> Callable[..., Any]:
    """The function ``"package.module:function"`` names."""
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def metavar_of(o: OptionSpec) -> str:
    """How ``--help`` names the option's value."""
    if o.metavar:
        return o.metavar
    if o.kind == "numbers":
        return "X,Y,Z" if o.size == 3 else "N,N,..."
    if o.kind in ("number", "integer"):
        return _UNIT_METAVARS.get(o.unit, "NUMBER" if o.kind == "number" else "N")
    return {"length": "LEN", "strings": "NAME", "file": "FILE", "files": "FILE",
            "output": "FILE"}.get(o.kind, "TEXT" if o.kind == "string" else "VALUE")


def cli_range(o: OptionSpec) -> str:
    """The range in the words of a command's help (``0-1``, ``(0, 180]``, ``> 0``)."""
    if o.range_note or o.kind == "length" or o.kind == "choice":
        return o.range_text if o.kind != "choice" else ""
    low, high = o.minimum, o.maximum
    if low is not None and high is not None:
        if not o.min_open and not o.max_open:
            return f"{low:g}-{high:g}"
        return f"{'(' if o.min_open else '['}{low:g}, {high:g}{')' if o.max_open else ']'}"
    return o.range_text


def _help(o: OptionSpec, cli_names: dict[str, str]) -> str:
    """The option's help on the command line: its text (pipeline keys with underscores named
    as their options: ``half_life`` -> ``--half-life``), unit, range, unset default."""
    text = o.cli_help or o.help
    if o.unit and o.unit not in ("length",):
        text += f" Unit: {o.unit}."
    rng = cli_range(o)
    if rng:
        text += f" Range: {rng}."
    if o.repeated:
        text += " Repeat for several."
    elif o.kind == "strings":
        text += " Comma-separated."
    if o.default is None and o.default_text and not o.required:
        text += f" [default: {o.default_text}]"
    return re.sub(r"\b[a-z]+(?:_[a-z]+)+\b", lambda m: cli_names.get(m.group(0), m.group(0)),
                  text)


def _default_text(o: OptionSpec) -> Any:
    """The click default (as the command line would spell it), ``None`` when unset."""
    d = o.default
    if d is None or o.kind in ("bool", "strings", "files", "output") or o.repeated:
        return None
    if isinstance(d, dict) or (isinstance(d, list) and not d):
        return None  # no command-line spelling: the dataclass default stands (an empty table)
    if isinstance(d, list):
        return ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in d)
    return d


class _Declared(click.ParamType):
    """A value converted by the declaration (``parse``/kind rules) from command-line text."""

    def __init__(self, o: OptionSpec, command: str) -> None:
        self.o, self.command = o, command
        self.name = metavar_of(o)

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> Any:
        o = self.o
        if o.cli_parse:
            if str(value).strip().lower() != "auto":  # 'auto' is a word, not a file
                click.Path(exists=True, dir_okay=False).convert(value, param, ctx)
            value = resolve(o.cli_parse)(str(value), f"{self.command}: {o.cli_name} "
                                                      f"{str(value)!r}")
        elif o.kind == "strings":
            value = [v.strip() for v in str(value).split(",")]
            if not all(value):
                self.fail(f"expected comma-separated names, got {value!r}", param, ctx)
        elif not isinstance(value, list):
            # the text as it was typed first (a form of the declaration's own, BONE:x,y,z),
            # then read as a TOML-like value (A,B a list, numbers as numbers)
            try:
                return o.convert(str(value))
            except BadValue as exc:
                first = exc
            try:
                return o.convert(_text_value(str(value)))
            except BadValue:
                self.fail(str(first), param, ctx)
        try:
            return o.convert(value)
        except BadValue as exc:
            self.fail(str(exc), param, ctx)


def _text_value(text: str) -> Any:
    """Command-line text as a TOML-like value: ``A,B`` a list, numbers as numbers."""
    if "," in text:
        return [_scalar(t) for t in text.split(",")]
    return _scalar(text)


def _scalar(text: str) -> Any:
    text = text.strip()
    if re.fullmatch(r"[+-]?\d+", text):
        return int(text)
    try:
        number = float(text)
    except ValueError:
        return text
    return number if math.isfinite(number) else text


def _param_type(o: OptionSpec, command: str) -> Any:
    if o.repeated and o.kind == "value":
        return click.STRING  # the list of texts is converted as one value (see _given)
    if o.cli_parse or o.kind in ("value", "integer") or (o.kind == "strings" and not o.repeated):
        return _Declared(o, command)
    if o.kind == "length":
        return LengthType()
    if o.kind == "choice":
        return click.Choice(o.choices)
    if o.kind == "number":
        return NumberType(o.minimum, o.maximum, o.min_open, metavar_of(o))
    if o.kind == "numbers":
        return NumbersType(o.size, metavar_of(o))
    if o.kind in ("file", "files"):
        return click.Path(exists=True, dir_okay=False, path_type=Path)
    if o.kind == "output":
        return click.Path(dir_okay=False, path_type=Path)
    return click.STRING


def _param(o: OptionSpec, command: str, cli_names: dict[str, str]) -> click.Parameter:
    if o.cli_argument:
        return click.Argument([dest(o)], type=_param_type(o, command),
                              nargs=-1 if o.kind == "files" else 1, required=True,
                              metavar=o.key.upper() + ("..." if o.kind == "files" else ""))
    names = [o.cli_name, *o.cli_flags, dest(o)]
    if o.kind == "bool":
        if o.default:
            names[0] = f"{o.cli_name}/--no-{o.key.replace('_', '-')}"
        return click.Option(names, is_flag=True, default=bool(o.default), help=_help(o, cli_names),
                            show_default=bool(o.default))
    repeated = o.repeated or o.kind == "files"
    default = _default_text(o)
    return click.Option(names, type=_param_type(o, command), multiple=repeated,
                        required=o.required, default=default,
                        metavar=None if o.kind == "choice" else metavar_of(o),
                        show_default=default is not None, help=_help(o, cli_names))


def build_command(spec: PassSpec) -> click.Command:
    """``animtool <pass>``, from the pass's declarations and hooks."""
    own = {n for o in spec.all_options if not o.cli_argument for n in (o.cli_name, *o.cli_flags)}
    output_names = [n for n in _OUTPUT_NAMES if n not in own]
    names = {o.key: o.cli_name for o in spec.all_options if "_" in o.key}
    params: list[click.Parameter] = [_shared(input_argument)]
    params += [_param(o, spec.name, names) for o in spec.all_options if o.cli_argument]
    params.append(click.Option([*output_names, "output_path"], required=True,
                               type=click.Path(dir_okay=False, path_type=Path),
                               help="Output .glb or .gltf."))
    params += [_param(o, spec.name, names) for o in spec.all_options if not o.cli_argument]
    params.append(_shared(report_option))
    params.append(_shared(in_place_option))
    if spec.plot:
        params.append(_shared(plot_option))
    params.append(_shared(format_option))

    def callback(**values: Any) -> None:
        run_command(spec, click.get_current_context(), values)

    return click.Command(spec.name, params=params, callback=callback,
                         help=inspect.cleandoc(spec.command_help))


def _shared(decorator: Callable[[Any], Any]) -> click.Parameter:
    """The parameter a shared click decorator (``report_option`` ...) adds."""

    def target() -> None: ...

    decorator(target)
    return target.__click_params__[-1]  # type: ignore[attr-defined]


def _given(spec: PassSpec, ctx: click.Context, values: dict[str, Any]) -> dict[str, Any]:
    """Key -> value of every option the command line gave."""
    out = {}
    for o in spec.all_options:
        if ctx.get_parameter_source(dest(o)) in _GIVEN:
            value = values[dest(o)]
            if o.repeated and o.kind == "value":
                param = next(p for p in ctx.command.params if p.name == dest(o))
                value = _Declared(o, spec.name).convert(list(value), param, ctx)
            out[o.key] = value
    return out


def _check_exclusive(spec: PassSpec, given: dict[str, Any]) -> None:
    groups: dict[str, list[OptionSpec]] = {}
    for o in spec.all_options:
        if o.exclusive:
            groups.setdefault(o.exclusive, []).append(o)
    for group in groups.values():
        named = [o.cli_name for o in group if o.key in given]
        if any(o.exclusive_required for o in group) and len(named) != 1:
            forms = ", ".join(f"{o.cli_name} {metavar_of(o)}" for o in group)
            raise click.UsageError(f"expected exactly one of {forms}, got "
                                   f"{', '.join(named) or 'none'}")
        if len(named) > 1:
            options = " and ".join(o.cli_name for o in group)
            got = "both" if len(group) == 2 else ", ".join(named)
            raise click.UsageError(f"expected one of {options}, got {got}")


def _cli_problems(spec: PassSpec, problems: list[str]) -> str:
    """The options' problems, each naming its command-line option (``--rotation-bits: ...``)."""
    names = {o.field: o.cli_name for o in spec.all_options if o.field is not None}
    names.update({o.key: o.cli_name for o in spec.all_options})
    out = []
    for message in problems:
        match = re.match(r"^(\w+): ", message)
        if match and match.group(1) in names:
            message = f"{names[match.group(1)]}: {message[match.end():]}"
        out.append(message)
    return f"{spec.module.rsplit('.', 1)[-1]}: " + "; ".join(out)


def _load_inputs(spec: PassSpec, given: dict[str, Any]) -> dict[str, Any]:
    """``given`` with the paths of ``file``/``files`` options loaded as Assets."""
    from animtool.io.anyformat import load_any

    out = dict(given)
    for o in spec.all_options:
        if o.key not in out:
            continue
        if o.kind == "file":
            out[o.key] = load_any(Path(out[o.key]))
        elif o.kind == "files":
            out[o.key] = tuple(load_any(Path(p)) for p in out[o.key])
        elif o.kind == "output":
            out[o.key] = str(out[o.key])
    return out


def run_command(spec: PassSpec, ctx: click.Context, values: dict[str, Any]) -> None:
    """Check, load, run the pass (and its ``finish``), draw, save, write extras, report."""
    from animtool.io import meshopt as meshopt_io
    from animtool.io import save
    from animtool.io.anyformat import load_any
    from animtool.pipeline.parse import build_options
    from animtool.pipeline.run import run_step

    input_path, output_path = values["input_path"], values["output_path"]
    in_place, plot_path = values["in_place"], values.get("plot_path")
    check_output_path(input_path, output_path, in_place)
    check_png_path(plot_path, "'--plot'")
    given = _given(spec, ctx, values)
    _check_exclusive(spec, given)
    options, problems = build_options(spec, _load_inputs(spec, given))
    if options is None or problems:
        raise UsageError(_cli_problems(spec, problems))
    mode = spec.write_mode(options) if spec.write_mode else None
    if mode is not None:
        meshopt_io.require()
    asset = load_any(input_path)
    result, report, written = run_step(spec, asset, options, mode)
    for line in getattr(report, "warnings", None) or ():  # what the pass changed unasked
        click.echo(f"animtool: warning: {line}", err=True)
    draw = resolve(spec.plot) if spec.plot and plot_path is not None else None
    seen = written if written is not None else result
    png = render_plot(plot_path, lambda: draw(asset, seen, report)) if draw else None
    save(result, output_path, overwrite_input=in_place, meshopt=mode)
    _write_extra_outputs(spec, given, report)
    emit_report(write_plot(plot_path, png, report.as_dict()), input_path, output_path,
                values["report_path"], values["output_format"],
                spec.report_lines or _default_lines(spec))


def _write_extra_outputs(spec: PassSpec, given: dict[str, Any], report: Any) -> None:
    """The ``output`` options' files: a report attribute each, written atomically."""
    from animtool.io.container import atomic_write

    for o in spec.all_options:
        if o.kind != "output" or given.get(o.key) is None:
            continue
        data = getattr(report, o.from_report, None)
        if data is None:
            raise UsageError(f"{spec.name}: {o.cli_name}: the pass gave no {o.from_report}")
        atomic_write({Path(given[o.key]): data.encode() if isinstance(data, str) else data})


def _default_lines(spec: PassSpec) -> Callable[[dict[str, Any]], list[str]]:
    from animtool.pipeline.forms import default_describe, default_summary

    def lines(data: dict[str, Any]) -> list[str]:
        summary = (spec.summarize or default_summary)(data)
        return [f"{data['input']} -> {data['output']}",
                f"{spec.name}: {(spec.describe or default_describe)(summary)}"]

    return lines
