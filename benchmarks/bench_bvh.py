"""BVH import time: a synthetic 120 Hz, 3,000-frame, 31-joint BVH (the issue's target: < 0.5 s).

Run: ``python benchmarks/bench_bvh.py [--frames 3000] [--joints 31] [--repeat 5]``

The file is generated here (a CMU-like tree: hips with two legs, a spine with neck/head and two
arms, then chains to reach ``--joints``; 6 channels on the root, 3 rotation channels in ZXY or
ZYX order on every other joint, End Sites on the leaves; 4-decimal values as mocap exporters
write them) and written to a temporary file. Timed, median of ``--repeat`` runs:

- ``parse``: :func:`animtool.io.bvh.read_bvh` (read the file, hierarchy and motion arrays);
- ``import``: :func:`animtool.io.bvh.load_bvh`, the whole import to an Asset (parse, Euler to
  quaternions, tracks, the glTF document with skin and stick mesh);
- ``import + save``: the import and writing the ``.glb``.

Also the shared CMU files (``../shared/assets/bvh``) when present.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from _common import machine_line, median_time

import animtool
from animtool.io.bvh import load_bvh, read_bvh

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "assets" / "bvh"
TARGET_S = 0.5




def synthetic_bvh(joints: int = 31, frames: int = 3000, rate: float = 120.0,
                  seed: int = 0) -> str:
    """BVH text of a ``joints``-joint humanoid-like tree with smooth random motion."""
    rng = np.random.default_rng(seed)
    # (parent index, offset) in depth-first order; the first 20 form a humanoid
    base = [
        (-1, (0, 0, 0)),
        (0, (9, -8, 0)), (1, (0, -42, 0)), (2, (0, -40, 0)), (3, (0, -5, 12)),
        (0, (-9, -8, 0)), (5, (0, -42, 0)), (6, (0, -40, 0)), (7, (0, -5, 12)),
        (0, (0, 10, 0)), (9, (0, 12, 0)), (10, (0, 12, 0)), (11, (0, 14, 0)), (12, (0, 9, 2)),
        (11, (5, 8, 0)), (14, (13, 0, 0)), (15, (28, 0, 0)), (16, (25, 0, 0)),
        (11, (-5, 8, 0)), (18, (-13, 0, 0)), (19, (-28, 0, 0)), (20, (-25, 0, 0)),
    ]
    tree = base[: max(1, joints)]
    while len(tree) < joints:  # extra finger-like chains off the last hand
        tree.append((len(tree) - 1, (3, 0, 0)))
    children: dict[int, list[int]] = {}
    for j, (p, _) in enumerate(tree):
        children.setdefault(p, []).append(j)
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        kind = "ROOT" if j == 0 else "JOINT"
        lines.append(f"{pad}{kind} joint{j}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET " + " ".join(f"{v:.5f}" for v in tree[j][1]))
        order = "Zrotation Xrotation Yrotation" if j % 2 else "Zrotation Yrotation Xrotation"
        if j == 0:
            lines.append(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition {order}")
        else:
            lines.append(f"{pad}\tCHANNELS 3 {order}")
        kids = children.get(j, [])
        for c in kids:
            emit(c, depth + 1)
        if not kids:
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{",
                          f"{pad}\t\tOFFSET 0.00000 3.00000 0.00000", f"{pad}\t}}"])
        lines.append(f"{pad}}}")

    emit(0, 0)
    width = 3 + 3 * joints
    t = np.arange(frames)[:, None] / rate
    freq = rng.uniform(0.2, 2.0, width)
    phase = rng.uniform(0, 2 * np.pi, width)
    amp = rng.uniform(5, 90, width)
    motion = amp * np.sin(2 * np.pi * freq * t + phase)
    motion[:, 1] += 95.0  # hips height
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {1.0 / rate:.7f}"]
    body = "\n".join(" ".join(f"{v:.4f}" for v in row) for row in motion)
    return "\n".join(lines) + "\n" + body + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=3000)
    parser.add_argument("--joints", type=int, default=31)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print(machine_line(numpy=True))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "synthetic.bvh"
        path.write_text(synthetic_bvh(args.joints, args.frames))
        data = read_bvh(path)
        print(f"\nsynthetic: {args.joints} joints ({data.bone_count} bones with End Sites), "
              f"{data.frame_count} frames at {data.frame_rate:.6g} Hz, {data.channel_count} "
              f"channels, {path.stat().st_size / 1e6:.2f} MB (median of {args.repeat} runs)")
        load_bvh(path)  # warm-up (imports, first-call costs)
        parse = median_time(lambda: read_bvh(path), args.repeat)
        full = median_time(lambda: load_bvh(path), args.repeat)
        out = Path(tmp) / "out.glb"
        both = median_time(lambda: animtool.save(load_bvh(path), out), args.repeat)
        print(f"  parse            {parse * 1e3:8.1f} ms")
        print(f"  import           {full * 1e3:8.1f} ms   (target < {TARGET_S * 1e3:.0f} ms: "
              f"{'met' if full < TARGET_S else 'MISSED'})")
        print(f"  import + save    {both * 1e3:8.1f} ms   ({out.stat().st_size / 1e6:.2f} MB glb)")
    if SHARED.is_dir():
        print("\nshared CMU files: import")
        for p in sorted(SHARED.glob("*.bvh")):
            t = median_time(lambda p=p: load_bvh(p), args.repeat)
            print(f"  {p.name:<14} {p.stat().st_size / 1e6:6.2f} MB  {t * 1e3:8.1f} ms")
    else:
        print(f"\n(shared BVH assets not found at {SHARED})")


if __name__ == "__main__":
    main()
