"""ragdoll: a 2 s fall of a 65-bone rig baked at 60 Hz, time and peak memory.

Run: ``python benchmarks/bench_ragdoll.py [--bones 65] [--duration 2] [--rate 60]``
(writes ``benchmarks/results/bench_ragdoll.txt``; needs ``animtool[physics]``).

The rig is :func:`animtool.synth.chain_rig` (a random branching tree, every bone a skin-less
joint, so every bone is a body) with its 4 s clip; the hand-off is at 1 s. Times the whole pass
(``animtool.passes.ragdoll.run``: the body model and joint ranges from the clip, the MJCF
build, MuJoCo stepping at 600 Hz, the bake, the new clip); the simulation alone is the
``simulate`` step. Memory: the Python heap peak (tracemalloc) during one run, and the process
resident set at the end (MuJoCo's own buffers are outside the Python heap).
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import tracemalloc
from pathlib import Path

from _common import machine_line, median_time

from animtool import synth
from animtool.core.asset import Asset
from animtool.core.ragdoll import build_model
from animtool.core.ragdoll_sim import simulate
from animtool.passes import ragdoll as rd

RESULTS = Path(__file__).resolve().parent / "results" / "bench_ragdoll.txt"


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True, cwd=Path(__file__).parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bones", type=int, default=65)
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--rate", type=float, default=60.0)
    args = parser.parse_args()
    lines = [machine_line(numpy=True), f"commit: {_commit()}"]
    sk, clip = synth.chain_rig(args.bones, 121, seed=1)
    asset = Asset((sk,), (clip,), sk, sk.names)
    options = rd.RagdollOptions(clip=clip.name, at=1.0, duration=args.duration, rate=args.rate)
    rd.run(asset, options)  # warm-up (imports, FK kernel compile)
    seconds = median_time(lambda: rd.run(asset, options))
    tracemalloc.start()
    _, report = rd.run(asset, options)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    model = build_model(sk, clip, 1.0, [clip])
    pose = clip.sample(sk, [1.0 - 1.0 / args.rate, 1.0])
    world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    sim = median_time(lambda: simulate(model, world[0], world[1], 1.0, args.rate,
                                       args.duration))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    steps = report.frames - 1
    lines += [
        f"rig: {sk.bone_count} bones, {len(report.bodies)} bodies, {report.total_mass:.3g} kg; "
        f"fall {report.simulated:.3g} s baked at {report.rate:g} Hz ({report.frames} frames), "
        f"step {1000 * report.timestep:.3g} ms x {report.substeps} per frame",
        f"whole pass: {seconds:.2f} s (median of 3), {report.frames / seconds:,.0f} baked frames/s",
        f"simulation alone: {sim:.2f} s, {steps * report.substeps / sim:,.0f} MuJoCo steps/s",
        f"peak memory: {peak / 2**20:.1f} MiB Python heap (tracemalloc), {rss:.0f} MiB "
        "process resident",
        f"load average at the end: {_load()} (the machine is shared: times scale with it)",
    ]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    RESULTS.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
