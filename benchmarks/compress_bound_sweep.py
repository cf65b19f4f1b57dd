"""Compressed size as the error bound grows: how far the size depends on the bound.

Run: ``python benchmarks/compress_bound_sweep.py [--bounds 1,2,4] [--meshopt]``

For each multiple of the default bound (1e-4 x rig height), compresses every asset under
``../shared/assets/gltf``, writes it (with ``--meshopt``: EXT_meshopt_compression), reads the
bytes back and prints the total animation bytes as a fraction of the source's, per asset too.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from animtool.io.gltf import load, load_bytes
from animtool.io.writer import to_bytes
from animtool.passes import compress as C
from animtool.units import Length

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "assets" / "gltf"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--bounds", default="1,2,4", help="multiples of the default bound")
    parser.add_argument("--meshopt", action="store_true")
    args = parser.parse_args()
    files = sorted(p for p in SHARED.rglob("*") if p.suffix in (".glb", ".gltf"))
    for m in map(float, args.bounds.split(",")):
        after = before = 0
        per = []
        for f in files:
            asset = load(f)
            opts = C.CompressOptions(meshopt=args.meshopt,
                                     max_error=Length(m * 1e-4, relative=True))
            out, report = C.run(asset, opts)
            written = load_bytes(to_bytes(out, meshopt="fallback" if args.meshopt else None))
            C.check_written(asset, written, report)
            a = sum(c.bytes_after for c in report.clips)
            after += a
            before += sum(c.bytes_before for c in report.clips)
            per.append(f"{f.stem} {a}")
        print(f"bound x{m:g}: {after} of {before} B = {after / before:.4f}  ({', '.join(per)})")


if __name__ == "__main__":
    main()
