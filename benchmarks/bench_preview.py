"""preview: a contact sheet of 16 poses of a ~30-bone rig renders in under 3 s.

Run: ``python benchmarks/bench_preview.py [--asset PATH] [--clip NAME] [--repeat 3]``

The rig is the shared Wizard.glb (33 bones, 32 skin joints) when ``../shared/assets`` is there,
else the 24-bone humanoid sample. Times :func:`animtool.preview.preview_png` end to end
(sampling, drawing with Agg, PNG encoding) for ``--view front`` and ``--view all`` (16 poses
per view, 48 panels), each with and without ``--mesh``; the best of ``--repeat`` runs after a
warm-up. Prints the table and writes it to ``benchmarks/results/bench_preview.txt``; exits 1
when a 16-pose skeleton sheet (front, or all three views) takes 3 s or more.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from _common import machine_line

from animtool.io.anyformat import load_any
from animtool.preview import preview_png

HERE = Path(__file__).resolve().parent
WIZARD = HERE.parents[1] / "shared" / "assets" / "gltf" / "Wizard.glb"
SAMPLE = HERE.parent / "sample_assets" / "humanoid.glb"
BAR = 3.0  # s, 16 poses, front view
POSES = 16


def _best(fn: object, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--asset", type=Path, default=WIZARD if WIZARD.is_file() else SAMPLE)
    parser.add_argument("--clip", default=None, help="[default: Run on Wizard, else Walk]")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", type=Path, default=HERE / "results" / "bench_preview.txt")
    args = parser.parse_args()
    asset = load_any(args.asset)
    clip = args.clip or ("Run" if "Run" in [c.name for c in asset.clips] else asset.clips[0].name)
    sk = max(asset.skeletons, key=lambda s: s.bone_count)
    lines = [machine_line(),
             f"rig: {args.asset.name} ({sk.bone_count} bones, {len(sk.joint_bones())} joints), "
             f"clip {clip!r}, {POSES} poses, best of {args.repeat}"]
    preview_png(asset, clip, POSES, view="front")  # warm-up: imports, fonts, FK compile
    results = {}
    for view in ("front", "all"):
        for mesh in (False, True):
            dt = _best(lambda v=view, m=mesh: preview_png(asset, clip, POSES, view=v, mesh=m),
                       args.repeat)
            results[(view, mesh)] = dt
            panels = POSES * (3 if view == "all" else 1)
            lines.append(f"  --view {view:<5} {'--mesh' if mesh else '      '}  {panels:>2} "
                         f"panels: {dt:.2f} s")
    worst = max(results[("front", False)], results[("all", False)])
    ok = worst < BAR
    lines.append(f"bar: {POSES}-pose sheet (front, and all three views) under {BAR:g} s: "
                 f"{'pass' if ok else 'FAIL'} (slowest {worst:.2f} s; --mesh not in the bar)")
    text = "\n".join(lines)
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
