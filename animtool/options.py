"""options: how a pass declares its options, once, for the library, pipelines and the CLI.

A pass's options dataclass declares each user-facing option on its field with :func:`option`::

    @dataclass(frozen=True)
    class RootMotionOptions:
        clips: tuple[str, ...] = option((), key="clip", help="Clips to process ...",
                                        metavar="NAME", example=["Walk"])
        position: str = option("xz", choices=POSITION_MODES, help="Axes of the hips' ...")
        tolerance: Length = DEFAULT_TOLERANCE   # no option(): internal, not offered to users

The declaration (an :class:`OptionSpec` in the field's metadata) carries the TOML key (the CLI
option is ``--`` + the key with dashes), the kind (inferred from the type hint when not given),
the default (the field's own, written as TOML: ``Length(1e-4, relative=True)`` -> ``"0.01%"``),
the unit, the range, the help text and how a value becomes the field's. ``animtool.pipeline``
builds the pipeline spec, ``animtool passes --reference`` and each pass's click command from it,
so an option is written in exactly one place. :func:`declared_options` reads them back.

This module is below the passes (a pass may import it, like ``units`` and ``errors``) and knows
nothing of click, TOML files or the registry.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from animtool.units import Length, parse_length, parse_speed

__all__ = [
    "INLINE",
    "KINDS",
    "LENGTH_HELP",
    "BadValue",
    "OptionSpec",
    "auto_to_empty",
    "declared_options",
    "kind_of",
    "length_text",
    "names_or_auto",
    "option",
    "seconds_or_auto",
    "show",
    "speed",
    "toml_value",
]

KINDS = ("length", "number", "integer", "bool", "choice", "string", "strings", "numbers", "value",
         "file", "files", "output")
_KIND_TEXT = {
    "length": "length", "number": "number", "integer": "integer", "bool": "true/false",
    "choice": "string", "string": "string", "strings": "array of strings",
    "numbers": "array of numbers", "value": "any TOML value", "file": "path",
    "files": "array of paths", "output": "path",
}
LENGTH_HELP = "'0.1mm', '3cm', '0.03' (scene units, metres) or '0.01%' (of rig height)"
# the help of an option whose command takes a file (cli_parse) and whose pipeline key takes the
# file's content inline
INLINE = ("In a pipeline the value is written inline, not as a file path as on the command "
          "line: a pipeline runs in other processes and on other machines (batch, Dask), so it "
          "carries its data.")


_UNSET: Any = object()


class BadValue(ValueError):
    """One option value that cannot be used (message without the TOML path)."""


@dataclass(frozen=True)
class OptionSpec:
    """One option of a pass, as written in a pipeline file.

    Attributes:
        key: the TOML key: the CLI option name with dashes as underscores (``max_error``).
        kind: one of ``KINDS``: ``length`` (``'0.1mm'``, ``'0.01%'``, a number in scene units),
            ``number``, ``integer``, ``bool``, ``choice`` (a string of ``choices``), ``string``,
            ``strings`` / ``numbers`` (arrays), ``value`` (passed on as given; the pass checks),
            ``file`` / ``files`` (paths of other inputs: the pipeline and the CLI load them with
            ``io`` and set the field to the loaded ``Asset`` / tuple of them, so a pass never
            reads a file).
        default: the default as it would be written in TOML (``"0.01%"``); ``None``: unset (the
            pass decides, as ``default_text`` describes).
        help: what the option does.
        field: the options dataclass field it sets; ``None`` for options used by a hook only
            (compress's ``meshopt_fallback`` chooses the writer mode).
        unit: of numbers (``Hz``, ``scene units``); ``length`` for lengths.
        choices: allowed values (``choice``, or a short list of integers).
        minimum, maximum, min_open, max_open: the range of a number or integer.
        default_text: how an unset default is chosen.
        example: a valid value, shown (commented out) in the reference for unset options.
        size: the length of a ``numbers`` array (``None``: any).
        range_note: the range in words, when the numbers above do not say it all.
        type_note: the type in words, in place of the kind's (``"seconds or 'auto'"``).
        parse: converts the TOML value in place of the kind's rules (for ``value`` options
            with a form of their own: ``"auto"`` or bone names, a speed ``"20%/s"``); raises
            ``ValueError`` saying what was expected. Its result is what the command's option
            gives (``"auto"``, a tuple of names).
        to_field: the options dataclass value of a converted value, as the command turns
            its option into the field (``"auto"`` -> ``()``, degrees -> radians); ``None``:
            the value itself.
        metavar: how the command's ``--help`` names the value (``BONE``, ``NAME``, ``LEN``);
            empty: chosen from the kind.
        required: the command requires it (click ``required``); in a pipeline the pass's
            ``problems()`` says so. ``default_text`` defaults to ``"required"``.
        multiple: on the command line, ``True``: the option is repeated (``--clip A --clip
            B``), its values a list; ``False``: one comma-separated value (``--clips A,B``);
            ``None``: repeated for ``strings``, one value otherwise.
        cli_flags: more names of the command's option (``--name`` beside ``--as``).
        cli_help: the command's help in place of ``help`` (when the command line takes
            another form: a file path where a pipeline has the value inline).
        cli_parse: ``"module:function"`` called as ``function(text, where)`` on the command
            line's text in place of ``parse`` (reads a JSON file the user named; lives in
            ``animtool.cli``, so the pass never reads files).
        exclusive: a group label: at most one option of the group may be given on the
            command line (``exclusive_required``: exactly one).
        cli_argument: a ``file``/``files`` option that is a positional argument of the
            command (``merge BASE CLIPS...``) instead of ``--key PATH``.
        from_report: ``output`` kind only: the report attribute (``str`` or ``bytes``) the
            command writes to the path the user gives, atomically, after the main output.
            ``output`` options are command-line only (not pipeline keys): the field gets the
            path (``None`` when not asked), so the pass knows the extra output is wanted.
    """

    key: str
    kind: str
    default: Any
    help: str
    field: str | None = _UNSET
    unit: str = ""
    choices: tuple[Any, ...] = ()
    minimum: float | None = None
    maximum: float | None = None
    min_open: bool = False
    max_open: bool = False
    default_text: str = ""
    example: Any = None
    size: int | None = None
    range_note: str = ""
    type_note: str = ""
    parse: Callable[[Any], Any] | None = None
    to_field: Callable[[Any], Any] | None = None
    metavar: str = ""
    required: bool = False
    multiple: bool | None = None
    cli_flags: tuple[str, ...] = ()
    cli_help: str = ""
    cli_parse: str = ""
    exclusive: str = ""
    exclusive_required: bool = False
    cli_argument: bool = False
    from_report: str = ""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"OptionSpec {self.key}: expected kind in {KINDS}, got {self.kind!r}")
        if self.field is _UNSET:
            object.__setattr__(self, "field", self.key)
        if self.required and not self.default_text:
            object.__setattr__(self, "default_text", "required")
        if (self.kind == "output") != bool(self.from_report):
            raise ValueError(f"OptionSpec {self.key}: from_report goes with kind 'output'")
        if self.cli_argument and self.kind not in ("file", "files"):
            raise ValueError(f"OptionSpec {self.key}: cli_argument needs kind file or files")

    @property
    def pipeline_key(self) -> bool:
        """Whether a pipeline sets this option (``output`` options are command-line only)."""
        return self.kind != "output"

    @property
    def repeated(self) -> bool:
        """Whether the command-line option is given once per value."""
        return self.kind == "strings" if self.multiple is None else self.multiple

    @property
    def cli_name(self) -> str:
        return "--" + self.key.replace("_", "-")

    @property
    def type_text(self) -> str:
        if self.type_note:
            return self.type_note
        if self.kind == "choice":
            return "one of " + ", ".join(str(c) for c in self.choices)
        if self.kind == "numbers" and self.size:
            return f"array of {self.size} numbers"
        return _KIND_TEXT[self.kind]

    @property
    def range_text(self) -> str:
        if self.range_note:
            return self.range_note
        if self.kind == "length":
            return "> 0"
        if self.choices and self.kind != "choice":
            return " or ".join(str(c) for c in self.choices)
        parts = []
        if self.minimum is not None:
            parts.append(f"{'>' if self.min_open else '>='} {self.minimum:g}")
        if self.maximum is not None:
            parts.append(f"{'<' if self.max_open else '<='} {self.maximum:g}")
        return ", ".join(parts)

    @property
    def default_description(self) -> str:
        if self.default is None:
            return f"unset ({self.default_text})" if self.default_text else "unset"
        return toml_value(self.default)

    def convert(self, value: Any) -> Any:
        """The Python value for the TOML ``value``; ``BadValue`` says why it is not one."""
        kind = self.kind
        if self.parse is not None:
            try:
                return self.parse(value)
            except ValueError as exc:
                raise BadValue(str(exc)) from None
        if kind == "value":
            return value
        if kind in ("file", "output"):
            if not isinstance(value, str) or not value:
                raise BadValue(f"expected a file path, got {show(value)}")
            return value
        if kind == "files":
            if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
                raise BadValue(f"expected an array of file paths like [\"walk.glb\"], got "
                               f"{show(value)}")
            return tuple(value)
        if kind == "length":
            if isinstance(value, bool) or not isinstance(value, str | int | float):
                raise BadValue(f"expected a length like '0.1mm', '3cm', '0.03' or '0.01%', got "
                           f"{show(value)}")
            try:
                return parse_length(value)
            except ValueError as exc:
                raise BadValue(str(exc)) from None
        if kind == "bool":
            if not isinstance(value, bool):
                raise BadValue(f"expected true or false, got {show(value)}")
            return value
        if kind in ("number", "integer"):
            return self._number(value)
        if kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise BadValue(f"expected one of {', '.join(map(str, self.choices))}, got "
                           f"{show(value)}")
            return value
        if kind == "string":
            if not isinstance(value, str):
                raise BadValue(f"expected a string, got {show(value)}")
            return value
        if kind == "strings":
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise BadValue(f"expected an array of strings like [\"Walk\"], got {show(value)}")
            return tuple(value)
        # numbers
        if not isinstance(value, list) or not all(_is_number(v) for v in value):
            raise BadValue(f"expected an array of numbers like [0.0, 1.6, 2.0], got {show(value)}")
        if self.size is not None and len(value) != self.size:
            raise BadValue(f"expected an array of {self.size} numbers, got {len(value)}")
        if not all(math.isfinite(v) for v in value):
            raise BadValue(f"expected finite numbers, got {show(value)}")
        return tuple(float(v) for v in value)

    def _number(self, value: Any) -> Any:
        if self.kind == "integer":
            if isinstance(value, bool) or not isinstance(value, int):
                raise BadValue(f"expected an integer, got {show(value)}")
        elif not _is_number(value):
            raise BadValue(f"expected a number, got {show(value)}")
        elif not math.isfinite(value):
            raise BadValue(f"expected a finite number, got {show(value)}")
        if self.choices and value not in self.choices:
            raise BadValue(f"expected {' or '.join(map(str, self.choices))}, got {show(value)}")
        low, high = self.minimum, self.maximum
        if (low is not None and (value < low or (self.min_open and value == low))) or \
                (high is not None and (value > high or (self.max_open and value == high))):
            unit = f" {self.unit}" if self.unit else ""
            raise BadValue(f"expected {self.range_text}{unit}, got {show(value)}")
        return value if self.kind == "integer" else float(value)

    def field_value(self, value: Any) -> Any:
        """The options dataclass value of a converted ``value`` (see ``to_field``)."""
        return value if self.to_field is None else self.to_field(value)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def show(value: Any) -> str:
    """A value as the user wrote it: strings quoted, booleans as TOML writes them."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "a table"
    if _is_number(value):
        return repr(value)
    return f"a {type(value).__name__}"


def toml_value(value: Any) -> str:
    """``value`` as TOML text (strings, numbers, booleans and arrays of them)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        out = value.replace("\\", "\\\\").replace('"', '\\"')
        return f'"{out}"'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        items = ", ".join(f"{_toml_key(k)} = {toml_value(v)}" for k, v in value.items())
        return "{" + (f" {items} " if items else "") + "}"
    if isinstance(value, Length):
        return toml_value(length_text(value))
    raise TypeError(f"cannot write {value!r} as TOML")


def _toml_key(key: Any) -> str:
    key = str(key)
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else toml_value(key)


def length_text(value: Length) -> str:
    """The text :func:`animtool.units.parse_length` reads back as ``value``."""
    if value.relative:
        return f"{value.value * 100:.12g}%"
    return f"{value.value:.12g}"


def kind_of(hint: Any) -> tuple[str, tuple[Any, ...], int | None]:
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType) and len(args) == 1:
        return kind_of(args[0])
    if hint is Length:
        return "length", (), None
    if hint is bool:
        return "bool", (), None
    if hint is int:
        return "integer", (), None
    if hint is float:
        return "number", (), None
    if hint is str:
        return "string", (), None
    if origin is typing.Literal and all(isinstance(a, str) for a in args):
        return "choice", tuple(args), None
    if origin in (tuple, list):
        items = typing.get_args(hint)
        variadic = len(items) == 2 and items[1] is Ellipsis
        inner = set(items[:1] if variadic else items)
        if inner == {str}:
            return "strings", (), None
        if inner and inner <= {float, int}:
            return "numbers", (), None if variadic or origin is list else len(items)
    return "value", (), None




# ---------------------------------------------------------------------------- declarations
_METADATA_KEY = "animtool.option"


def option(default: Any = None, *, help: str, key: str | None = None, kind: str | None = None,
           toml_default: Any = _UNSET, default_factory: Callable[[], Any] | None = None,
           **spec: Any) -> Any:
    """A dataclass field that is a user-facing option of its pass, declared once.

    ``default`` is the field's default (a tuple, a :class:`~animtool.units.Length`, a number, a
    string or ``None``: unset, the pass decides, as ``default_text`` says). ``key`` is the TOML
    key (default: the field name; the CLI option is ``--`` + key with dashes). ``kind``
    defaults to the one the field's type hint implies (:func:`kind_of`). ``toml_default`` is
    the default as written in TOML when it cannot be derived from ``default`` (a speed
    ``"20%/s"``). Every other keyword is an :class:`OptionSpec` attribute (``unit``,
    ``choices``, ``minimum``, ``maximum``, ``min_open``, ``max_open``, ``default_text``,
    ``example``, ``size``, ``range_note``, ``type_note``, ``parse``, ``to_field``, ``metavar``,
    and the command-line ones: ``required``, ``multiple``, ``cli_flags``, ``cli_help``,
    ``cli_parse``, ``exclusive``, ``exclusive_required``, ``cli_argument``, ``from_report``).
    ``default_factory`` makes the default per instance (a mapping; written as its value).
    """
    unknown = set(spec) - {f.name for f in dataclasses.fields(OptionSpec)}
    if unknown or {"default", "field"} & set(spec):
        raise TypeError(f"option(): unknown declaration keyword(s) {sorted(unknown)}")
    declaration = {"help": help, "key": key, "kind": kind, "toml_default": toml_default, **spec}
    metadata = {_METADATA_KEY: declaration}
    if isinstance(default, list | dict | set):
        raise TypeError("option(): a mutable default; use a tuple or default_factory")
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def toml_default_of(default: Any) -> Any:
    """A field default as written in TOML: lengths as text, tuples as arrays, None unset."""
    if isinstance(default, Length):
        return length_text(default)
    if isinstance(default, tuple):
        return [toml_default_of(v) for v in default]
    return default


def declared_options(cls: type) -> tuple[OptionSpec, ...]:
    """The :class:`OptionSpec` of every :func:`option` field of the options dataclass ``cls``,
    in field order (fields declared without :func:`option` are internal and not listed)."""
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"declared_options: expected an options dataclass, got {cls!r}")
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        declaration = f.metadata.get(_METADATA_KEY)
        if declaration is None:
            continue
        spec = dict(declaration)
        key = spec.pop("key") or f.name
        kind = spec.pop("kind")
        toml_default = spec.pop("toml_default")
        inferred, choices, size = kind_of(hints.get(f.name, Any))
        if kind is None:
            kind = "choice" if inferred == "string" and spec.get("choices") else inferred
        if choices and "choices" not in spec:
            spec["choices"] = choices
        if size is not None and "size" not in spec:
            spec["size"] = size
        if kind == "length" and "unit" not in spec:
            spec["unit"] = "length"
        value = f.default_factory() if f.default is dataclasses.MISSING else f.default
        default = toml_default_of(value) if toml_default is _UNSET else toml_default
        out.append(OptionSpec(key, kind, default, field=f.name, **spec))
    return tuple(out)



# ---------------------------------------------------------------------------- shared value forms
# ``parse=`` functions for forms several passes take (a pass-specific one lives in its pass).
# Each takes the TOML value (or the command line's, as text or a list of comma-separated
# items) and raises ValueError saying what was expected.
def names_or_auto(value: Any) -> str | tuple[str, ...]:
    """``"auto"``, names as a TOML array, or names separated by commas (as on the CLI)."""
    if isinstance(value, str):
        if value.strip().lower() == "auto":
            return "auto"
        names = tuple(n.strip() for n in value.split(","))
    elif isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
        names = tuple(v.strip() for v in value)
    else:
        names = ()
    if not names or not all(names):
        raise ValueError(f"expected 'auto' or bone names like [\"Head\", \"Neck\"], got "
                         f"{show(value)}")
    return names


def auto_to_empty(value: str | tuple[str, ...]) -> tuple[str, ...]:
    """The field value of :func:`names_or_auto`'s result: ``"auto"`` is no names given."""
    return () if value == "auto" else tuple(value)


def speed(value: Any) -> Length:
    """A length per second: ``"20%/s"``, ``"1.4m/s"``, ``"1.4"`` or ``1.4`` (scene units/s)."""
    if isinstance(value, bool) or not isinstance(value, str | int | float):
        raise ValueError(f"expected a speed like '20%/s', '1.4m/s' or 1.4, got {show(value)}")
    return parse_speed(value)


def seconds_or_auto(value: Any) -> float | str:
    """A time in seconds (>= 0) or ``"auto"``."""
    if isinstance(value, str) and value.strip().lower() == "auto":
        return "auto"
    if _is_number(value) and math.isfinite(value) and value >= 0:
        return float(value)
    raise ValueError(f"expected a time >= 0 s or 'auto', got {show(value)}")
