"""root-motion: extraction time per clip on the shared assets and on a 10,000-frame walk.

Run: ``python benchmarks/bench_root_motion.py``

Times ``animtool.passes.root_motion.run`` (default options: XZ + yaw onto the top node) per
asset, with the per-clip seconds the report gives, and on the humanoid sample with a walk of
10,000 frames (30 Hz, 334 cycles).
"""

from __future__ import annotations

import time
from pathlib import Path

from _common import machine_line

import animtool
from animtool import synth
from animtool.errors import AnimtoolError
from animtool.passes import root_motion as rm

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "assets" / "gltf"


def run(label: str, asset: animtool.Asset) -> None:
    t0 = time.perf_counter()
    try:
        _, report = rm.run(asset)
    except AnimtoolError as exc:
        print(f"  {label:<26} skipped: {exc}")
        return
    total = time.perf_counter() - t0
    done = [c for c in report.clips if c.status == "extracted"]
    per_clip = ", ".join(f"{c.name} {c.seconds * 1e3:.0f} ms" for c in done[:4])
    more = f" (+{len(done) - 4} more)" if len(done) > 4 else ""
    print(f"  {label:<26} {total:6.2f} s for {len(done)} clip(s): {per_clip}{more}")


def main() -> None:
    print(machine_line())
    for path in sorted(SHARED.rglob("*.gl*")) if SHARED.is_dir() else []:
        run(path.name, animtool.load(path))
    humanoid = synth.humanoid_asset()
    long_walk = synth.walk_clip(humanoid.skeletons[0], cycles=334, name="LongWalk")
    frames = sum(1 for _ in long_walk.tracks[0].times)
    run(f"humanoid walk {frames} frames", humanoid.with_clips([long_walk]))


if __name__ == "__main__":
    main()
