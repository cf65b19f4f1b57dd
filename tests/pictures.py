"""Helpers for the picture tests (plot, preview, diff): matplotlib presence, PNG size, CLI runs."""

from __future__ import annotations

import importlib.util

import pytest

from animtool.cli.main import main
from animtool.plot import PNG_SIGNATURE

HAS_MATPLOTLIB = importlib.util.find_spec("matplotlib") is not None
needs_matplotlib = pytest.mark.skipif(not HAS_MATPLOTLIB,
                                      reason="matplotlib not installed (animtool[plot])")


def run_cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    """``animtool ARGS`` in-process: ``(exit code, stdout, stderr)``."""
    capsys.readouterr()
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def png_size(png: bytes) -> tuple[int, int]:
    """``(width, height)`` from a PNG's IHDR chunk; asserts the signature."""
    assert png[:8] == PNG_SIGNATURE and png[12:16] == b"IHDR"
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
