"""animtool.options: one declaration per option, read back as OptionSpecs."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from animtool.options import BadValue, declared_options, option
from animtool.units import Length


@dataclass(frozen=True)
class _DemoOptions:
    clips: tuple[str, ...] = option((), key="clip", help="Clips to process.", metavar="NAME")
    bound: Length = option(Length(1e-4, relative=True), help="Error bound.")
    mode: str = option("a", choices=("a", "b"), help="Mode.")
    rate: float = option(30.0, unit="Hz", minimum=0.0, min_open=True, help="Rate.")
    internal: int = 3


def test_declared_options_in_field_order_with_kinds_and_toml_defaults() -> None:
    specs = declared_options(_DemoOptions)
    assert [s.key for s in specs] == ["clip", "bound", "mode", "rate"]
    assert [s.field for s in specs] == ["clips", "bound", "mode", "rate"]
    assert [s.kind for s in specs] == ["strings", "length", "choice", "number"]
    assert [s.default for s in specs] == [[], "0.01%", "a", 30.0]
    assert specs[0].metavar == "NAME" and specs[1].unit == "length"
    assert specs[2].choices == ("a", "b")


def test_declared_values_are_checked_as_declared() -> None:
    rate = declared_options(_DemoOptions)[3]
    assert rate.convert(60) == 60.0
    with pytest.raises(BadValue, match=r"expected > 0 Hz, got 0"):
        rate.convert(0)


def test_option_rejects_unknown_keywords_and_mutable_defaults() -> None:
    with pytest.raises(TypeError, match="unknown declaration"):
        option(1, help="x", colour="red")
    with pytest.raises(TypeError, match="mutable default"):
        option([], help="x")
