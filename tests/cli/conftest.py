"""Fixtures for CLI tests: run ``animtool`` in-process and capture exit code and output."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from animtool.cli.main import main

REPO = Path(__file__).resolve().parents[2]
SHARED_GLTF = REPO.parent / "shared" / "assets" / "gltf"
SAMPLES = REPO / "sample_assets"


@dataclass
class Result:
    code: int
    out: str
    err: str


@pytest.fixture
def run(capsys: pytest.CaptureFixture[str]):
    def _run(*args: str) -> Result:
        capsys.readouterr()
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as exc:
            code = int(exc.code or 0)
        captured = capsys.readouterr()
        return Result(code, captured.out, captured.err)

    return _run


@pytest.fixture
def shared_gltf() -> Path:
    if not SHARED_GLTF.is_dir():
        pytest.skip(f"shared assets not found at {SHARED_GLTF}")
    return SHARED_GLTF
