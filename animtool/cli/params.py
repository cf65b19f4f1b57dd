"""Click parameter types shared by the commands: lengths and numbers with ranges."""

from __future__ import annotations

import math
from typing import Any

import click

from animtool.units import Length, parse_length


class LengthType(click.ParamType):
    """A length option: ``0.1mm``, ``3cm``, ``0.03`` (scene units) or ``0.01%`` of rig height."""

    name = "LEN"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> Length:
        if isinstance(value, Length):
            return value
        try:
            return parse_length(value)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


class NumberType(click.ParamType):
    """A finite number, optionally within ``[low, high]`` (``low_open``: ``> low``)."""

    name = "NUMBER"

    def __init__(self, low: float | None = None, high: float | None = None,
                 low_open: bool = False, metavar: str = "NUMBER") -> None:
        self.low, self.high, self.low_open = low, high, low_open
        self.name = metavar

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> float:
        if isinstance(value, float) and not isinstance(value, bool):
            number = value
        else:
            try:
                number = float(str(value).strip())
            except ValueError:
                self.fail(f"expected a number, got {value!r}", param, ctx)
        if not math.isfinite(number):
            self.fail(f"expected a finite number, got {value!r}", param, ctx)
        if self.low is not None and (number < self.low or (self.low_open and number == self.low)):
            self.fail(f"expected a number {'>' if self.low_open else '>='} {self.low:g}, got "
                      f"{value!r}", param, ctx)
        if self.high is not None and number > self.high:
            self.fail(f"expected a number <= {self.high:g}, got {value!r}", param, ctx)
        return number


class NumbersType(click.ParamType):
    """Comma-separated finite numbers: exactly ``count`` of them, or any number >= 1."""

    def __init__(self, count: int | None = None, metavar: str = "X,Y,Z") -> None:
        self.count = count
        self.name = metavar

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> tuple[float, ...]:
        if isinstance(value, tuple):
            return value
        parts = [p.strip() for p in str(value).split(",")]
        out = []
        for p in parts:
            try:
                number = float(p)
            except ValueError:
                self.fail(f"expected comma-separated numbers ({self.name}), got {value!r}",
                          param, ctx)
            if not math.isfinite(number):
                self.fail(f"expected finite numbers, got {value!r}", param, ctx)
            out.append(number)
        if self.count is not None and len(out) != self.count:
            self.fail(f"expected {self.count} comma-separated numbers ({self.name}), got "
                      f"{len(out)} in {value!r}", param, ctx)
        return tuple(out)
