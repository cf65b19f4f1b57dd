"""transition: time to bake a Walk->Run transition with ``--at auto`` on 1,000- and
10,000-frame clips.

Run: ``python benchmarks/bench_transition.py``

The humanoid sample's walk and run, lengthened to the frame counts at 30 Hz; the pass searches
every frame pair by motion matching (``at="auto"``) and bakes crossfade and inertialization.
"""

from __future__ import annotations

import time

from _common import machine_line

from animtool import synth
from animtool.passes import transition as tx


def main() -> None:
    print(machine_line())
    base = synth.humanoid_asset()
    sk = base.skeletons[0]
    for frames in (1_000, 10_000):
        walk = synth.walk_clip(sk, cycles=max(1, round(frames / 30.0)), name="Walk")
        run = synth.run_clip(sk, cycles=max(1, round(frames / 21.0)), name="Run")
        asset = base.with_clips([walk, run])
        for method in ("crossfade", "inertialize"):
            options = tx.TransitionOptions(from_clip="Walk", to_clip="Run", at="auto",
                                           method=method)
            t0 = time.perf_counter()
            tx.run(asset, options)
            dt = time.perf_counter() - t0
            n = len(walk.tracks[0].times)
            print(f"  {n:6d}-frame clips, {method:<11} --at auto: {dt:6.2f} s")


if __name__ == "__main__":
    main()
