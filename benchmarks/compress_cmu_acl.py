"""animtool compress on the CMU clips at ACL's metric, against raw float TRS (ACL: 21.77:1).

Run: ``python benchmarks/compress_cmu_acl.py [--out FILE.txt]``

ACL's published figure: 21.77:1 on the CMU database at 0.01 cm error on virtual vertices 3 cm
from each joint, against raw float TRS (rotation, translation and scale as 32-bit floats: 10
floats per animated joint per frame; BVH end sites are not joints). Here: every ``*.bvh`` in
``../shared/assets/bvh`` compressed with ``max_error = 0.1 mm``, ``shell = 0.03 m`` (the BVH
loader converts CMU units to metres) and ``--meshopt``, in EXT_meshopt_compression and in
KHR_meshopt_compression (``--meshopt-extension khr``, bitstream version 1); output bytes are
the animation data of the written file (meshopt views by their share of the compressed
length), read back from the bytes; the error is the pass's own post-write measurement
(``check_written``) on every key and a 120 Hz grid.

ACL's CMU set is not these files as they are: it is the Unity-store FBX conversion, 2534 clips
of 44 bones sampled at 24 FPS (nfrechette.github.io, "Animation Compression Library: Paragon
Results"), where the BVH files here are 120 Hz with 31 joints. ``--every 5`` keeps every 5th
frame (24 Hz) for a closer anchor; raw TRS is then counted on the kept frames.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import animtool
from animtool.core.clip import Track
from animtool.core.storage import clip_bytes
from animtool.passes import compress as C
from animtool.units import Length

ROOT = Path(__file__).resolve().parents[1]
BVH = ROOT.parent / "shared" / "assets" / "bvh"
ACL_RATIO = 21.77


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--core", action="store_true", help="core glTF instead of --meshopt")
    parser.add_argument("--every", type=int, default=1,
                        help="keep every Nth frame (5: 24 Hz, the rate of ACL's CMU set)")
    args = parser.parse_args()
    rate = f", every {args.every} frames" if args.every > 1 else ""
    lines: list[str] = []
    # (label, writer mode, options) per output kind
    kinds = ([("core glTF", None, {})] if args.core else
             [("meshopt", "required", {"meshopt": True}),
              ("meshopt, KHR_meshopt_compression (--meshopt-extension khr)", "khr-required",
               {"meshopt": True, "meshopt_extension": "khr"})])
    assets = []
    for path in sorted(BVH.glob("*.bvh")):
        asset = animtool.load(path)
        if args.every > 1:
            asset = asset.with_clips([c.with_tracks([
                Track(t.node, t.path, t.times[::args.every], t.values[::args.every],
                      t.interpolation) for t in c.tracks]) for c in asset.clips])
        assets.append((path, asset))
    for kind, mode, flags in kinds:
        if lines:
            lines.append("")
        lines.append(f"ACL metric: max_error 0.1 mm, shell 0.03 m, {kind}{rate}; ACL on CMU: "
                     f"{ACL_RATIO}:1")
        raw_total = out_total = 0
        for path, asset in assets:
            # raw float TRS of every animated joint (end sites carry no channels): 10 floats
            raw = sum(len(c.key_times()) * len(c.nodes()) * 40 for c in asset.clips)
            options = C.CompressOptions(max_error=Length(1e-4), shell=Length(0.03), **flags)
            t0 = time.perf_counter()
            result, report = C.run(asset, options)
            seconds = time.perf_counter() - t0
            back = animtool.load_bytes(animtool.to_bytes(result, meshopt=mode))
            failed = C.check_written(asset, back, report)
            out = sum(clip_bytes(back, c) for c in back.clips)
            worst = max(c.max_error for c in report.clips) / report.max_error
            raw_total += raw
            out_total += out
            lines.append(f"{path.name:<12} raw {raw:>10,} B  out {out:>8,} B  ratio "
                         f"{raw / out:6.2f}:1  err/bound {worst:.2f}{' OVER' if failed else ''}"
                         f"  {seconds:.1f} s")
        lines.append(f"total        raw {raw_total:>10,} B  out {out_total:>8,} B  ratio "
                     f"{raw_total / out_total:6.2f}:1  (ACL {ACL_RATIO}:1)")
    print("\n".join(lines))
    if args.out is not None:
        args.out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
