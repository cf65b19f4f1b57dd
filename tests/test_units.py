"""``animtool.units``: lengths given by users, absolute or relative to the rig height."""

from __future__ import annotations

import pytest

from animtool.units import Length, parse_length


@pytest.mark.parametrize(
    ("text", "value", "relative"),
    [
        ("0.1mm", 1e-4, False),
        ("3cm", 0.03, False),
        ("0.03", 0.03, False),
        ("0.01%", 1e-4, True),
        ("2e-4", 2e-4, False),
        ("1m", 1.0, False),
        ("250um", 2.5e-4, False),
        ("1in", 0.0254, False),
        ("1ft", 0.3048, False),
        (".5mm", 5e-4, False),
        (" 3 cm ", 0.03, False),
        ("1E-3%", 1e-5, True),
    ],
)
def test_parse_length(text: str, value: float, relative: bool) -> None:
    length = parse_length(text)
    assert isinstance(length, Length)
    assert length.value == pytest.approx(value, rel=1e-12)
    assert length.relative is relative


@pytest.mark.parametrize("number", [0.03, 2, 1e-4])
def test_parse_number_is_scene_units(number: float) -> None:
    assert parse_length(number) == Length(float(number))


@pytest.mark.parametrize(
    "text",
    ["fast", "-1mm", "0", "nan", "inf", "1 parsec", "", "mm", "0mm", "0%", "-0.01%", "1e999",
     "1,5mm", "3 cm cm", "+-1", "NaNmm", "infcm"],
)
def test_parse_length_rejects(text: str) -> None:
    with pytest.raises(ValueError, match=r"expected a (positive )?length"):
        parse_length(text)


@pytest.mark.parametrize("number", [0, -1.0, float("nan"), float("inf"), float("-inf")])
def test_parse_number_rejects(number: float) -> None:
    with pytest.raises(ValueError, match="positive length"):
        parse_length(number)


def test_parse_bool_is_not_a_number() -> None:
    with pytest.raises(ValueError):
        parse_length(True)  # type: ignore[arg-type]


def test_message_names_the_input() -> None:
    with pytest.raises(ValueError) as info:
        parse_length("1 parsec")
    assert "'1 parsec'" in str(info.value)
    assert "0.1mm" in str(info.value)  # says what would have been accepted


def test_resolve() -> None:
    assert Length(1e-4, relative=True).resolve(1.8) == pytest.approx(1.8e-4, rel=1e-12)
    assert Length(1e-4, relative=True).resolve(100.0) == pytest.approx(0.01, rel=1e-12)
    assert Length(2e-4).resolve(1.8) == 2e-4
    assert Length(2e-4).resolve(100.0) == 2e-4
    assert parse_length("0.01%").resolve(1.75) == pytest.approx(1.75e-4, rel=1e-12)
    assert parse_length("0.1mm").resolve(60.0) == pytest.approx(1e-4, rel=1e-12)


def test_str_and_equality() -> None:
    assert str(Length(1e-4, relative=True)) == "0.01% of rig height"
    assert str(Length(0.03)) == "0.03"
    assert parse_length("3cm") == parse_length("30mm") == Length(0.03)
    assert Length(0.03) != Length(0.03, relative=True)
    with pytest.raises(AttributeError):
        Length(1.0).value = 2.0  # type: ignore[misc]
