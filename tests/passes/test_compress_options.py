"""compress options: defaults in physical units, bad values rejected (every reason at once)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from animtool.errors import UsageError
from animtool.passes import compress as compress_pass
from animtool.passes.compress import CompressOptions, compress, run
from animtool.synth import humanoid_asset
from animtool.units import Length


@pytest.fixture(scope="module")
def asset():
    return humanoid_asset()


def test_defaults() -> None:
    o = CompressOptions()
    assert compress_pass.NAME == "compress"
    assert o.max_error == Length(1e-4, relative=True)
    assert o.shell is None and o.rotation_bits is None and o.keep_constant is False
    assert o.weights_tolerance == 1e-3
    assert o.rate == 120.0
    assert o.problems() == []


@pytest.mark.parametrize("bits", [None, 8, 16, 32])
def test_rotation_bits_accepted(bits) -> None:
    assert CompressOptions(rotation_bits=bits).problems() == []


@pytest.mark.parametrize(
    ("options", "needles"),
    [
        (CompressOptions(rotation_bits=12), ["rotation_bits", "got 12"]),
        (CompressOptions(rotation_bits=0), ["rotation_bits", "got 0"]),
        (CompressOptions(weights_tolerance=0.0), ["weights_tolerance", "got 0.0"]),
        (CompressOptions(weights_tolerance=math.nan), ["weights_tolerance"]),
        (CompressOptions(rate=0.0), ["rate"]),
        (CompressOptions(rate=math.inf), ["rate"]),
        (CompressOptions(max_attempts=0), ["max_attempts", "got 0"]),
        (CompressOptions(max_error=Length(0.0)), ["max_error"]),
        (CompressOptions(max_error=Length(-1e-4, relative=True)), ["max_error"]),
        (CompressOptions(max_error=Length(math.nan)), ["max_error"]),
        (CompressOptions(shell=Length(0.0)), ["shell"]),
        (CompressOptions(shell=Length(math.inf)), ["shell"]),
    ],
)
def test_bad_options_rejected(asset, options: CompressOptions, needles: list[str]) -> None:
    with pytest.raises(UsageError) as info:
        run(asset, options)
    message = str(info.value)
    assert message.startswith("compress:"), message
    for needle in needles:
        assert needle in message, message
    assert "expected" in message


def test_every_reason_at_once(asset) -> None:
    bad = CompressOptions(rotation_bits=12, weights_tolerance=-1.0, rate=0.0, max_attempts=0)
    with pytest.raises(UsageError) as info:
        compress(asset, bad)
    message = str(info.value)
    assert message.startswith("compress:")
    for needle in ("rotation_bits", "weights_tolerance", "rate", "max_attempts"):
        assert needle in message, message
    assert info.value.exit_code == 2


def test_input_not_mutated_and_default_options(asset) -> None:
    clips = asset.clips
    arrays = [(tr.times.copy(), tr.values.copy()) for c in clips for tr in c.tracks]
    out, report = run(asset)
    out2 = compress(asset)
    assert asset.clips is clips
    for (t, v), tr in zip(arrays, [tr for c in clips for tr in c.tracks], strict=True):
        assert np.array_equal(t, tr.times) and np.array_equal(v, tr.values)
    assert [c.name for c in out.clips] == [c.name for c in out2.clips]
    assert report.max_error == pytest.approx(1e-4 * report.rig_height)
    assert report.shell == pytest.approx(max(0.03, 0.0167 * report.rig_height))


def test_absolute_bound_and_shell(asset) -> None:
    _, report = run(asset, CompressOptions(max_error=Length(5e-4), shell=Length(0.1)))
    assert report.max_error == 5e-4 and report.shell == 0.1
    for c in report.clips:
        assert c.max_error <= 5e-4


def test_report_as_dict_totals(asset) -> None:
    _, report = run(asset)
    d = report.as_dict()
    assert d["bytes_before"] == sum(c.bytes_before for c in report.clips)
    assert d["bytes_after"] == sum(c.bytes_after for c in report.clips)
    assert [c["name"] for c in d["clips"]] == [c.name for c in asset.clips]
    known = {"hemisphere", "drop-rest", "constant", "cubic-to-linear", "quantize", "reduce"}
    for c in report.clips:
        assert set(c.stages) <= known, c.stages
        assert c.stages == sorted(c.stages)
        assert c.attempts >= 1
