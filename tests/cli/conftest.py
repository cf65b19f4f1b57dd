"""Fixtures for CLI tests: run ``animtool`` in-process and capture exit code and output."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED_GLTF = REPO.parent / "shared" / "assets" / "gltf"
SAMPLES = REPO / "sample_assets"


@pytest.fixture
def shared_gltf() -> Path:
    if not SHARED_GLTF.is_dir():
        pytest.skip(f"shared assets not found at {SHARED_GLTF}")
    return SHARED_GLTF
