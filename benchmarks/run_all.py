"""Run every benchmark and write each one's results file, stamped with what it was made at.

Run: ``python benchmarks/run_all.py [--quick] [--only NAME ...] [--list]``

Every ``benchmarks/*.py`` script but this one and ``_common.py`` is run as
``python benchmarks/NAME.py [ARGS]`` (``QUICK_ARGS`` below for ``--quick``: smaller clips and
fewer repeats, for a smoke run); its standard output becomes ``benchmarks/results/NAME.txt``
behind a header::

    # benchmarks/NAME.py ARGS
    # commit: <sha> (+ local changes when the tree is dirty)
    # date: 2026-12-23T23:10:00Z
    # machine: x86_64 cores=2 python 3.11.7 numpy 2.4.6
    # peers: gltfpack 1.3.0, gltf-transform 4.5.1, gltf-validator 2.0.0-dev.3.10, three 0.187.0
    # load average at the start: 0.52 0.61 0.80

A script that also writes the file itself (``bench_preview``) is overwritten by the stamped
copy of what it printed. Peers are looked up
where ``../shared/tools/install-peers.sh`` puts them (``$PEERS_PREFIX``, default ``/opt/peers``)
and put on ``PATH``; a missing peer is written as ``missing`` and the scripts that need it say
what they skipped. A script that fails keeps its old results file and is listed at the end
(exit 1). ``tests/test_benchmark_results.py`` checks that every figure the README quotes
appears in the results file it cites.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from _common import machine_line

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
RESULTS = HERE / "results"
SKIP = {"_common", "run_all"}
# smaller runs for --quick (a smoke run; the committed results are full runs)
QUICK_ARGS: dict[str, list[str]] = {
    "bench_batch": ["--copies", "4", "--jobs", "1", "2"],
    "bench_bvh": ["--frames", "600", "--repeat", "2"],
    "bench_compress": ["--bones", "30", "--frames", "2000"],
    "bench_core": ["--bones", "30", "--frames", "2000", "--repeat", "2"],
    "bench_foot_lock": ["--repeat", "1"],
    "bench_ik": ["--frames", "1000"],
    "bench_look_at": ["--frames", "1000"],
    "bench_preview": ["--repeat", "1"],
    "bench_validate": ["--repeat", "2"],
    "compress_vs_peers": ["--repeat", "1"],
    "compress_bound_sweep": ["--bounds", "1,2"],
}
FULL_ARGS: dict[str, list[str]] = {
    "compress_vs_peers": ["--out", str(RESULTS / "compress_vs_peers.json")],
}


def scripts() -> list[str]:
    """Names of the benchmark scripts, sorted."""
    return sorted(p.stem for p in HERE.glob("*.py") if p.stem not in SKIP)


def commit_line() -> str:
    """``<sha>`` of HEAD, with ``+ local changes`` when tracked files differ from it."""
    sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True,
                         text=True).stdout.strip() or "unknown"
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
                           capture_output=True, text=True).stdout.strip()
    return sha + (" + local changes" if dirty else "")


def load_average() -> str:
    """The 1, 5 and 15 minute load averages (how busy the machine was), or ``unknown``."""
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except (AttributeError, OSError):
        return "unknown"


def peers_prefix() -> Path:
    return Path(os.environ.get("PEERS_PREFIX") or "/opt/peers")


def peer_versions(prefix: Path) -> str:
    """``name version`` of each peer the comparisons use, ``missing`` where it is not there."""
    out = []
    for name, package in (("gltfpack", "gltfpack"), ("gltf-transform", "@gltf-transform/cli"),
                          ("gltf-validator", "gltf-validator"), ("three", "three")):
        manifest = prefix / "node_modules" / package / "package.json"
        try:
            out.append(f"{name} {json.loads(manifest.read_text())['version']}")
        except (OSError, ValueError, KeyError):
            out.append(f"{name} missing")
    return ", ".join(out)


def run_one(name: str, quick: bool, env: dict[str, str], header: list[str]
            ) -> tuple[bool, float]:
    """Run benchmark ``name``; write its results file; ``(ok, seconds)``."""
    args = list(QUICK_ARGS.get(name, [])) if quick else list(FULL_ARGS.get(name, []))
    target = RESULTS / f"{name}.txt"
    command = [sys.executable, str(HERE / f"{name}.py"), *args]
    t0 = time.perf_counter()
    proc = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.stderr.write(f"{name}: exit {proc.returncode}\n{proc.stderr[-2000:]}\n")
        return False, seconds
    stamp = [f"# benchmarks/{name}.py {' '.join(args)}".rstrip(), *header,
             f"# seconds: {seconds:.1f}", ""]
    body = proc.stdout
    tmp = target.with_suffix(".tmp")
    tmp.write_text("\n".join(stamp) + body)
    tmp.replace(target)
    return True, seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller runs (a smoke test)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run only these scripts")
    parser.add_argument("--list", action="store_true", help="list the scripts and exit")
    args = parser.parse_args()
    names = scripts()
    if args.list:
        print("\n".join(names))
        return 0
    if args.only:
        unknown = sorted(set(args.only) - set(names))
        if unknown:
            parser.error(f"unknown benchmark(s) {', '.join(unknown)}; expected "
                         f"{', '.join(names)}")
        names = [n for n in names if n in args.only]
    prefix = peers_prefix()
    env = {**os.environ, "PEERS_PREFIX": str(prefix),
           "PATH": f"{prefix / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO),
                                                       os.environ.get("PYTHONPATH")]))}
    date = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    header = [f"# commit: {commit_line()}", f"# date: {date}",
              f"# {machine_line(numpy=True)}", f"# peers: {peer_versions(prefix)}",
              f"# load average at the start: {load_average()}"]
    if args.quick:
        header.append("# quick run (benchmarks/run_all.py --quick): not for the README")
    RESULTS.mkdir(exist_ok=True)
    failed = []
    for name in names:
        ok, seconds = run_one(name, args.quick, env, header)
        print(f"{name:<28} {'ok' if ok else 'FAILED':<6} {seconds:8.1f} s", flush=True)
        if not ok:
            failed.append(name)
    if failed:
        print(f"failed: {', '.join(failed)} (their old results files are kept)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
