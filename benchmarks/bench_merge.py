"""merge: 50 clip files onto one rig, time and peak memory.

Run: ``python benchmarks/bench_merge.py [--files 50] [--out benchmarks/results/bench_merge.txt]``

The clip files are the KayKit animation packs (``../shared/assets/multi/kaykit_animations``)
split one clip per animation-only file (26 files), copied under other names up to ``--files``.
Each base is timed for: loading the clip files, the merge pass, and writing the merged GLB in
memory (median of 3); peak memory is the tracemalloc peak of one full run (Python and numpy
allocations) and the process's maximum resident set. Bases: ``manny_med_mod.gltf`` (same rig:
tracks moved as they are) and ``Knight.glb`` (76 clips of its own; the rigs' rest poses differ
within float noise, so clips are re-expressed when they must be). The results file starts with
the machine line and the commit. (The traced run is several times slower than the timed
phases: tracemalloc's own overhead.)

Measured (2 shared cores, commit c42c636): manny, 50 clips moved as they are: load 1.49 s,
merge 0.57 s, write 0.33 s, peak 24 MB traced; Knight, 50 clips re-expressed next to its 76:
load 1.56 s, merge 3.86 s, write 1.78 s, peak 46 MB; max resident set 162 MB.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

from _common import machine_line, median_time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import animtool  # noqa: E402
from animtool.cli.split import plan  # noqa: E402
from animtool.io.writer import to_bytes  # noqa: E402
from animtool.passes.merge import MergeOptions, run  # noqa: E402

MULTI = REPO.parent / "shared" / "assets" / "multi"
PACKS = ("Med_General.glb", "Med_MovementBasic.glb")
BASES = ("kaykit_animations/manny_med_mod.gltf", "kaykit_adventurers/Knight.glb")


def commit() -> str:
    try:
        rev = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--",
                                "animtool"], capture_output=True, text=True).stdout.strip()
        return rev + (" (dirty)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def make_files(folder: Path, count: int) -> list[Path]:
    files = []
    for pack in PACKS:
        asset = animtool.load(MULTI / "kaykit_animations" / pack)
        for name, part in plan(asset, Path(pack).stem, per_clip=True, animation_only=True):
            path = folder / name
            path.write_bytes(to_bytes(part))
            files.append(path)
    k = 0
    while len(files) < count:
        src = files[k % len(files)]
        dst = folder / f"copy{k:03d}_{src.name}"
        shutil.copy(src, dst)
        files.append(dst)
        k += 1
    return files[:count]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--files", type=int, default=50)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_merge.txt")
    args = ap.parse_args()
    lines = [machine_line(numpy=True), f"commit: {commit()}"]
    with tempfile.TemporaryDirectory() as tmp:
        files = make_files(Path(tmp), args.files)
        size = sum(f.stat().st_size for f in files)
        lines.append(f"{len(files)} clip files, {size / 1e6:.2f} MB")
        for base_name in BASES:
            base = animtool.load(MULTI / base_name)

            def load_all() -> tuple:
                return tuple(animtool.load(f).with_origin(f.name) for f in files)

            clips = load_all()
            options = MergeOptions(clips=clips, prefix="file")
            t_load = median_time(load_all)
            t_merge = median_time(lambda options=options, base=base: run(base, options))
            merged, report = run(base, options)
            t_write = median_time(lambda merged=merged: to_bytes(merged))
            out_bytes = len(to_bytes(merged))
            modes = sorted({c.mode for f in report.files for c in f.clips})
            tracemalloc.start()
            t0 = time.perf_counter()
            again = load_all()
            merged2, _ = run(base, MergeOptions(clips=again, prefix="file"))
            to_bytes(merged2)
            total = time.perf_counter() - t0
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            lines.append(
                f"  {Path(base_name).name:22s} {len(merged.clips)} clips ({', '.join(modes)}): "
                f"load {t_load:.2f} s, merge {t_merge:.2f} s, write {t_write:.2f} s; one full "
                f"run {total:.2f} s, peak {peak / 1e6:.0f} MB traced; output "
                f"{out_bytes / 1e6:.2f} MB")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    lines.append(f"max resident set {rss:.0f} MB")
    text = "\n".join(lines)
    print(text)
    args.out.parent.mkdir(exist_ok=True)
    args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
