"""pipeline.forms: option specs of a pass without declarations, and report summaries.

A pass module declares its options with :func:`animtool.options.option` (the normal case,
read by :func:`animtool.options.declared_options`). A pass being written may not have
declarations yet: :func:`options_from_dataclass` derives them from the options dataclass
(field names, type hints, defaults and the docstring's ``Attributes:`` section).
"""

from __future__ import annotations

import dataclasses
import re
import textwrap
import typing
from typing import Any

from animtool.options import OptionSpec, _is_number, kind_of, length_text, toml_value
from animtool.units import Length

__all__ = ["RESERVED_KEYS", "default_describe", "default_summary", "options_from_dataclass"]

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


def default_summary(d: dict[str, Any]) -> dict[str, Any]:
    """The top-level numbers of a report, and how many clips it lists."""
    out: dict[str, Any] = {k: v for k, v in d.items() if _is_number(v)}
    if isinstance(d.get("clips"), list):
        out["clips"] = len(d["clips"])
    return out


def default_describe(s: dict[str, Any]) -> str:
    """A summary's figures in one line (``key value, ...``)."""
    return ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                     for k, v in s.items()) or "done"
