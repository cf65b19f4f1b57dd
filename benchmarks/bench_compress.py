"""compress: wall time and peak memory, per shared asset and on a large synthetic clip.

Run: ``python benchmarks/bench_compress.py [--bones 100] [--frames 10000]``

Each measurement runs in a fresh subprocess so its peak resident memory (``ru_maxrss``) is its
own: load + compress + save of every asset under ``../shared/assets/gltf`` (when present), and
the B-bone x F-frame clip from :func:`animtool.synth.chain_rig` (30 Hz, LINEAR, a rotation
track per bone). Prints seconds, MB, animation bytes before/after and max error / bound.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from _common import machine_line

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "assets" / "gltf"

CHILD = r"""
import json, resource, sys, tempfile, time
from pathlib import Path
import animtool
from animtool.passes import compress as C
arg = sys.argv[1]
t0 = time.perf_counter()
if arg.startswith("chain:"):
    from animtool import synth
    from animtool.io.build import new_asset
    bones, frames = map(int, arg[6:].split("x"))
    skeleton, clip = synth.chain_rig(bones, frames)
    asset = new_asset(skeleton, [clip])
    t0 = time.perf_counter()
else:
    asset = animtool.load(arg)
out, report = C.run(asset)
with tempfile.TemporaryDirectory() as tmp:
    animtool.save(out, Path(tmp) / "out.glb")
wall = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
worst = max((c.max_error for c in report.clips), default=0.0) / report.max_error
d = report.as_dict()
print(json.dumps({"wall_s": wall, "peak_mb": peak, "bytes_before": d["bytes_before"],
                  "bytes_after": d["bytes_after"], "err_over_bound": worst}))
"""


def measure(arg: str) -> dict[str, float]:
    proc = subprocess.run([sys.executable, "-c", CHILD, arg], capture_output=True, text=True,
                          check=True, timeout=600)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bones", type=int, default=100)
    parser.add_argument("--frames", type=int, default=10_000)
    args = parser.parse_args()
    print(machine_line())
    rows = []
    if SHARED.is_dir():
        for path in sorted(SHARED.rglob("*.gl*")):
            rows.append((path.name, measure(str(path))))
    rows.append((f"chain {args.bones}x{args.frames}", measure(f"chain:{args.bones}x{args.frames}")))
    print(f"{'asset':<28} {'wall s':>7} {'peak MB':>8} {'bytes':>21} {'err/bound':>9}")
    for name, r in rows:
        size = f"{r['bytes_before']}->{r['bytes_after']}"
        print(f"{name:<28} {r['wall_s']:7.2f} {r['peak_mb']:8.0f} {size:>21} "
              f"{r['err_over_bound']:9.3f}")


if __name__ == "__main__":
    main()
