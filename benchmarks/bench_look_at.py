"""look-at: solver frames per second on a 10,000-frame clip (vectorised over frames).

Run: ``python benchmarks/bench_look_at.py [--frames 10000]``

The humanoid sample with an Idle of ``--frames`` frames at 30 Hz and a fixed target in front
and to the side; times the whole pass (``animtool.passes.look_at.run``: sampling, solve, bake).
"""

from __future__ import annotations

import argparse
import time

from _common import machine_line

from animtool import synth
from animtool.passes import look_at as la


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10_000)
    args = parser.parse_args()
    print(machine_line())
    asset = synth.humanoid_asset()
    idle = synth.idle_clip(asset.skeletons[0], duration=args.frames / 30.0, name="LongIdle")
    asset = asset.with_clips([idle])
    options = la.LookAtOptions(clip="LongIdle", target=(0.8, 1.7, 2.0))
    la.run(asset, options)  # warm-up (FK kernel compile)
    t0 = time.perf_counter()
    la.run(asset, options)
    dt = time.perf_counter() - t0
    frames = len(idle.tracks[0].times)
    print(f"look-at over {frames} frames: {dt:.2f} s, {frames / dt:,.0f} frames/s (whole pass)")


if __name__ == "__main__":
    main()
