"""Lengths given by users: ``0.1mm``, ``3cm``, ``0.03`` (scene units), ``0.01%`` (of rig height).

Scene units are glTF's metres. A percentage is resolved against the rig height of the asset at
hand, so one pipeline setting suits a 1.8 m character and a fox authored 100 units tall.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "um": 1e-6, "in": 0.0254, "ft": 0.3048, "": 1.0}
_PATTERN = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(m|cm|mm|um|in|ft|%|)\s*$")


@dataclass(frozen=True)
class Length:
    """A length: absolute (scene units) or relative (a fraction of rig height)."""

    value: float
    relative: bool = False

    def resolve(self, rig_height: float) -> float:
        """Scene units for a rig ``rig_height`` scene units tall."""
        return self.value * rig_height if self.relative else self.value

    def __str__(self) -> str:
        return f"{self.value * 100:g}% of rig height" if self.relative else f"{self.value:g}"


def parse_length(text: str | float) -> Length:
    """Parse ``'0.1mm'``, ``'3cm'``, ``'0.03'`` or ``'0.01%'``; ValueError on anything else.

    Negative, zero, NaN and infinite lengths are rejected.
    """
    if isinstance(text, int | float) and not isinstance(text, bool):
        value, unit = float(text), ""
    else:
        match = _PATTERN.match(str(text))
        if not match:
            raise ValueError(
                f"expected a length like '0.1mm', '3cm', '0.03' or '0.01%', got {text!r}"
            )
        value, unit = float(match.group(1)), match.group(2)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"expected a positive length, got {text!r}")
    if unit == "%":
        return Length(value / 100.0, relative=True)
    return Length(value * _UNITS[unit])


def parse_speed(value: str | float) -> Length:
    """A length per second: ``'20%/s'``, ``'1.4m/s'``, ``'1.4'`` or ``1.4`` (scene units/s);
    ValueError on anything else (as :func:`parse_length`, "per second")."""
    if isinstance(value, bool) or not isinstance(value, str | int | float):
        raise ValueError(f"expected a speed like '20%/s', '1.4m/s' or 1.4, got {value!r}")
    text = value.strip() if isinstance(value, str) else value
    if isinstance(text, str) and text.endswith("/s"):
        text = text[:-2]
    try:
        return parse_length(text)
    except ValueError as exc:
        raise ValueError(f"{exc} (per second)") from None
