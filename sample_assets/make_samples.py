"""Regenerate the sample assets from animtool's own code.

Run from anywhere: ``python sample_assets/make_samples.py`` (writes beside this script), or
``python sample_assets/make_samples.py OUT_DIR``. The output is deterministic: running it twice
gives byte-identical files (the tests check that the committed files match a fresh run).
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import animtool
from animtool import synth

HERE = Path(__file__).resolve().parent
GLB_NAME = "humanoid.glb"
GLTF_NAME = "humanoid.gltf"  # written with its buffer beside it as humanoid.bin


def write_samples(out_dir: Path = HERE) -> list[Path]:
    """Write ``humanoid.glb``, ``humanoid.gltf`` and ``humanoid.bin`` into ``out_dir``."""
    out_dir = Path(out_dir)
    asset = synth.humanoid_asset()
    written = animtool.save(asset, out_dir / GLB_NAME)
    written += animtool.save(asset, out_dir / GLTF_NAME)
    return written


def main(argv: list[str]) -> int:
    out_dir = Path(argv[0]) if argv else HERE
    for path in sorted(write_samples(out_dir)):
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        print(f"{path.name:16} {path.stat().st_size:8d} bytes  sha256 {digest}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
