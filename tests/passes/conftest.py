"""Fixtures for the pass tests: the shared assets compressed once per session.

``compressed_shared(path)`` loads a shared asset, compresses it with default settings, writes
the result next to nothing else (a session temp folder, same container as the input), and
decodes the written file again. Results are cached for the session, so the guarantee, storage,
validator and size tests all look at the same written files.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

import animtool
from animtool.core.asset import Asset
from animtool.passes.compress import CompressReport, run

SHARED_GLTF = Path(__file__).resolve().parents[2].parent / "shared" / "assets" / "gltf"


@dataclass
class Compressed:
    source: Path
    original: Asset
    result: Asset
    report: CompressReport
    output: Path
    loaded: Asset
    seconds: float


@pytest.fixture(scope="session")
def compressed_shared(tmp_path_factory: pytest.TempPathFactory) -> Callable[[Path], Compressed]:
    if not SHARED_GLTF.is_dir():
        pytest.skip(f"shared assets not found at {SHARED_GLTF}")
    out_dir = tmp_path_factory.mktemp("compress_shared")
    cache: dict[Path, Compressed] = {}

    def get(path: Path) -> Compressed:
        if path not in cache:
            original = animtool.load(path)
            start = time.perf_counter()
            result, report = run(original)
            seconds = time.perf_counter() - start
            output = out_dir / f"{path.stem}.compressed{path.suffix}"
            animtool.save(result, output)
            cache[path] = Compressed(path, original, result, report, output,
                                     animtool.load(output), seconds)
        return cache[path]

    return get
