"""batch: files per second for compress over N copies of the shared assets, --jobs 1 vs 2.

Run: ``python benchmarks/bench_batch.py [--copies 20] [--jobs 1 2] [--dask] [--pipeline FILE]``

Builds a library of ``copies`` x (every asset under ``../shared/assets/gltf`` and the sample
humanoid), plus one corrupted file (``--no-corrupt`` leaves it out), and runs
``animtool batch`` on it once per ``--jobs`` value, each in a fresh process (so pool start-up,
imports and JIT loading are in the time), and with ``--dask`` on a local two-worker Dask cluster
(processes, one thread each). Prints wall time, the files' own times added up, files per
second, the speed-up over the first ``--jobs`` value, whether every mode wrote byte-identical
outputs, and the load average (the machine may be shared: other work slows the parallel modes
most).

Measured (2 cores, load average 0.7 before, 201 files): jobs 1 51.3 s (3.92 files/s), jobs 2
26.6 s (7.56 files/s, 1.93x), Dask 2 workers x 1 thread 30.2 s (6.65 files/s, 1.70x); outputs
byte-identical in all three modes.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import machine_line

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "assets" / "gltf"
SAMPLE = REPO / "sample_assets" / "humanoid.glb"


def build_library(root: Path, copies: int, corrupt: bool) -> int:
    sources = sorted(p for p in SHARED.rglob("*") if p.suffix in (".glb", ".gltf")) \
        if SHARED.is_dir() else []
    sources.append(SAMPLE)
    count = 0
    for i in range(copies):
        folder = root / f"set{i:03d}"
        for src in sources:
            dst = folder / (src.relative_to(SHARED) if SHARED in src.parents else src.name)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(src, dst)
            if src.suffix == ".gltf":  # with its buffer
                for extra in src.parent.glob(src.stem + ".bin"):
                    shutil.copy(extra, dst.parent / extra.name)
            count += 1
    if corrupt:
        (root / "corrupt.glb").write_bytes(SAMPLE.read_bytes()[:4096])
        count += 1
    return count


def child(argv: list[str]) -> None:
    """Run ``animtool batch`` in this process."""
    from animtool.cli.main import main

    main(argv)


def run_mode(args: list[str], report: Path) -> tuple[float, dict]:
    """Wall seconds and the JSON report."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, __file__, "--child", *args, "--format", "json",
                           "--report", str(report), "-q"], capture_output=True, text=True,
                          timeout=3600)
    wall = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        raise SystemExit(f"batch failed ({proc.returncode}): {proc.stderr}")
    return wall, json.loads(report.read_text())


def digest(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


def main() -> None:
    if sys.argv[1:2] == ["--child"]:
        child(sys.argv[2:])
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=20)
    parser.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--dask", action="store_true", help="also run on a local Dask cluster")
    parser.add_argument("--pipeline", type=Path, help="pipeline TOML (default: compress)")
    parser.add_argument("--no-corrupt", action="store_true")
    opts = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        tmp_path = Path(tmp)
        lib = tmp_path / "lib"
        files = build_library(lib, opts.copies, not opts.no_corrupt)
        toml = opts.pipeline or tmp_path / "compress.toml"
        if opts.pipeline is None:
            toml.write_text('[[pass]]\nname = "compress"\n')
        print(f"{machine_line()}; {files} files ({opts.copies} copies of "
              f"{'the shared assets + ' if SHARED.is_dir() else ''}the sample humanoid"
              f"{', 1 corrupt' if not opts.no_corrupt else ''}); pipeline {toml.name}")
        print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} (the "
              "machine is shared: other work on it slows the parallel modes most)")
        print(f"{'mode':<12} {'files':>6} {'ok':>5} {'failed':>6} {'wall s':>8} {'file s':>8} "
              f"{'files/s':>8} {'speed-up':>8}  outputs")
        modes: list[tuple[str, list[str]]] = [(f"jobs {j}", ["--jobs", str(j)])
                                              for j in opts.jobs]
        cluster = None
        if opts.dask:
            from distributed import LocalCluster

            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            modes.append(("dask 2x1", ["--scheduler", cluster.scheduler_address]))
        base_wall, base_digest = None, None
        try:
            for i, (name, extra) in enumerate(modes):
                out = tmp_path / f"out{i}"
                wall, data = run_mode(["batch", str(toml), str(lib), "--out-dir", str(out),
                                       *extra], tmp_path / f"report{i}.json")
                s = data["summary"]
                d = digest(out)
                base_wall = base_wall or wall
                base_digest = base_digest or d
                same = "identical" if d == base_digest else "DIFFERENT"
                file_s = sum(f["seconds"] for f in data["files"])
                print(f"{name:<12} {s['files']:>6} {s['ok']:>5} {s['failed']:>6} {wall:8.2f} "
                      f"{file_s:8.2f} {s['files'] / wall:8.2f} {base_wall / wall:7.2f}x  {same}")
        finally:
            if cluster is not None:
                cluster.close()
        print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; file s: "
              "the files' own times added up (grows when workers compete for the cores)")


if __name__ == "__main__":
    main()
