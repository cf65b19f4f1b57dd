"""Load time, and sampling + forward-kinematics throughput (bone-frames per second).

Run: ``python benchmarks/bench_core.py [--bones 100] [--frames 10000] [--repeat 5]``

Prints the machine, then for the shared assets (``../shared/assets/gltf``, when present) the
median load time, and for a synthetic B-bone x F-frame clip (one rotation track per bone and a
root translation, a key every frame) the median time and bone-frames per second of:
``Clip.sample`` (dense local TRS), forward kinematics (world matrices of every bone and frame)
and both together. FK runs single-threaded (numpy's small-matrix kernels do not use BLAS
threads), so the figure is per core.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import machine_line, median_time

import animtool
from animtool.core import transform
from animtool.synth import chain_rig

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "assets" / "gltf"




def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bones", type=int, default=100)
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    print(machine_line(numpy=True))

    if SHARED.is_dir():
        print("\nload (median of", args.repeat, "runs)")
        for path in sorted(SHARED.rglob("*.gl*")):
            t = median_time(lambda p=path: animtool.load(p), args.repeat)
            size = path.stat().st_size
            print(f"  {path.name:<28} {size / 1e6:7.3f} MB  {t * 1e3:8.2f} ms")
    else:
        print(f"\n(shared assets not found at {SHARED}: load timings skipped)")

    skeleton, clip = chain_rig(args.bones, args.frames)
    times = np.arange(args.frames) / 30.0
    bone_frames = args.bones * args.frames
    pose = clip.sample(skeleton, times)
    levels = skeleton.levels

    def fk() -> object:
        return transform.forward_kinematics_trs(skeleton.parents, pose.translation,
                                                pose.rotation, pose.scale, levels=levels)

    def both() -> object:
        p = clip.sample(skeleton, times)
        return skeleton.world_matrices(p.translation, p.rotation, p.scale)

    print(f"\nsynthetic clip: {args.bones} bones x {args.frames} frames, depth "
          f"{skeleton.depth}, {len(clip.tracks)} tracks (median of {args.repeat} runs)")
    for label, fn in (("sample", lambda: clip.sample(skeleton, times)), ("fk", fk),
                      ("sample+fk", both)):
        t = median_time(fn, args.repeat)
        print(f"  {label:<10} {t * 1e3:9.1f} ms  {bone_frames / t / 1e6:7.1f} M bone-frames/s")


if __name__ == "__main__":
    main()
