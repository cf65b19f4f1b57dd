"""foot-lock: seconds per clip on real clips, and frames per second on a long mocap take.

Run: ``python benchmarks/bench_foot_lock.py [--repeat 3]``

The whole pass (stances, legs, the solve, the bake, the report) through its Python API on the
sample humanoid's Walk and Run, the Fox's Walk and Run (four legs), KayKit's Walking_A and
Running_A and every CMU BVH clip in ``../shared/assets/bvh`` (read as animtool reads a .bvh).
Median of ``--repeat`` runs; assets that are not there are listed as missing.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _common import machine_line, median_time

import animtool
from animtool.passes import foot_lock

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "assets"
CASES = [
    (REPO / "sample_assets" / "humanoid.glb", ("Walk", "Run")),
    (SHARED / "gltf" / "Fox.glb", ("Walk", "Run")),
    (SHARED / "multi" / "kaykit_animations" / "Med_MovementBasic.glb",
     ("Rig_Medium|Walking_A", "Rig_Medium|Running_A")),
    *[(p, ()) for p in sorted((SHARED / "bvh").glob("*.bvh"))],
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(machine_line(numpy=True))
    for path, clips in CASES:
        if not path.is_file():
            print(f"{path.name:<28} missing")
            continue
        asset = animtool.load(path)
        names = clips or tuple(c.name for c in asset.clips)
        for name in names:
            clip = asset.clip(name)
            frames = round(clip.duration * 120) + 1
            options = foot_lock.FootLockOptions(clips=(name,))
            seconds = median_time(lambda a=asset, o=options: foot_lock.run(a, o), args.repeat)
            print(f"{path.name:<28} {name:<24} {clip.duration:6.2f} s clip: {seconds:7.3f} s, "
                  f"{frames / seconds:9,.0f} frames/s at 120 Hz")


if __name__ == "__main__":
    main()
