"""Retargeting: 1,000 frames of a 31-joint CMU BVH onto a 60-bone rig, time and peak memory.

Run: ``python benchmarks/bench_retarget.py [--frames 1000]``

Source: the first ``--frames`` frames of ``../shared/assets/bvh/131_03.bvh`` (CMU, 31 joints
with channels, 120 Hz). Target: the sample humanoid (``sample_assets/humanoid.glb``, 24 bones)
with three-bone fingers on both hands, a twist bone on each forearm and thigh and two eyes,
60 bones.
Timed: the whole pass (``animtool.passes.retarget.run``: both maps, references, the per-frame
retarget, baking the tracks, the error measure) and the core per-frame step alone
(``core.retarget.retarget_pose``), median of 3; peak memory of one pass run by ``tracemalloc``
(Python and numpy allocations). Results go to ``benchmarks/results/bench_retarget.txt`` with
the machine and the commit.
"""

from __future__ import annotations

import argparse
import subprocess
import tracemalloc
from pathlib import Path

import numpy as np
from _common import machine_line, median_time

from animtool.core import retarget as rt
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track
from animtool.core.humanoid_map import map_humanoid
from animtool.core.skeleton import Skeleton, build_skeleton
from animtool.io.anyformat import load_any
from animtool.passes import retarget as rp

ROOT = Path(__file__).resolve().parents[1]
BVH = ROOT.parent / "shared" / "assets" / "bvh" / "131_03.bvh"
SAMPLE = ROOT / "sample_assets" / "humanoid.glb"
OUT = ROOT / "benchmarks" / "results" / "bench_retarget.txt"


def sixty_bone_rig() -> Skeleton:
    """The sample humanoid with 5 x 3 finger bones per hand, 4 twist bones and 2 eyes: 60."""
    sk = load_any(SAMPLE).skeletons[0]
    names = list(sk.names)
    parent = [int(p) for p in sk.parents]
    t, r, s = (list(a) for a in (sk.rest_translation, sk.rest_rotation, sk.rest_scale))

    def add(name: str, p: int, offset: tuple[float, float, float]) -> int:
        names.append(name)
        parent.append(p)
        t.append(np.asarray(offset, float))
        r.append(np.array([0.0, 0.0, 0.0, 1.0]))
        s.append(np.ones(3))
        return len(names) - 1

    for side, x in (("Left", 1.0), ("Right", -1.0)):
        hand = names.index(f"{side}Hand")
        for k, finger in enumerate(("Thumb", "Index", "Middle", "Ring", "Pinky")):
            b = add(f"{side}Hand{finger}1", hand, (0.05 * x, 0.0, 0.03 - 0.015 * k))
            b = add(f"{side}Hand{finger}2", b, (0.03 * x, 0.0, 0.0))
            add(f"{side}Hand{finger}3", b, (0.025 * x, 0.0, 0.0))
        add(f"{side}ForeArmTwist", names.index(f"{side}ForeArm"), (0.13 * x, 0.0, 0.0))
        add(f"{side}UpLegTwist", names.index(f"{side}UpLeg"), (0.0, -0.2, 0.0))
        add(f"{side}Eye", names.index("Head"), (0.03 * x, 0.07, 0.09))
    n = len(names)
    children = [[c for c in range(n) if parent[c] == i] for i in range(n)]
    rig = build_skeleton(range(n), parent, children, names,
                         (np.array(t), np.array(r), np.array(s)))
    return rig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000)
    args = parser.parse_args()
    src = load_any(BVH)
    clip = src.clips[0]
    keep = clip.key_times()[: args.frames]
    short = Clip("mocap", tuple(Track(tr.node, tr.path, tr.times[: len(keep)],
                                      tr.values[: len(keep)], tr.interpolation)
                                for tr in clip.tracks))
    source = src.with_clips([short])
    rig = sixty_bone_rig()
    target = Asset(skeletons=(rig,), clips=(), scene=rig, node_names=rig.names)
    options = rp.RetargetOptions(target=target)
    src_sk = rp.rig_of(source)
    joints = sum(1 for n in src_sk.names if not n.endswith("_End") and n != "Armature")
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, text=True,
                            capture_output=True, check=False).stdout.strip() or "unknown"
    lines = [machine_line(numpy=True), f"commit: {commit}",
             f"source: {BVH.name}, {len(keep)} frames, {joints} joints with channels "
             f"({src_sk.bone_count} bones with end sites); target: {rig.bone_count} bones"]
    t_pass = median_time(lambda: rp.run(source, options))
    tracemalloc.start()
    _, report = rp.run(source, options)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    sb, db = rt.bind_world(src_sk), rt.bind_world(rig)
    sm, dm = map_humanoid(src_sk, sb[:, :3, 3]).roles, map_humanoid(rig, db[:, :3, 3]).roles
    sr, dr, pairing = rt.prepare(src_sk, sm, sb, rig, dm, db)
    pose = short.sample(src_sk, keep)
    world = src_sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    t_core = median_time(lambda: rt.retarget_pose(src_sk, world, sr, rig, dr, pairing, sm, dm))
    e = report.clips[0].error
    lines += [
        f"pass run (map, references, retarget, bake, measure): {t_pass * 1e3:8.1f} ms, "
        f"{len(keep) / t_pass:10,.0f} frames/s",
        f"core retarget_pose (per-frame step):               {t_core * 1e3:8.1f} ms, "
        f"{len(keep) / t_core:10,.0f} frames/s",
        f"peak memory of one pass run (tracemalloc):          {peak / 2**20:8.1f} MiB",
        f"direction error: limbs median {e['limbs']['median']:.3f} p99 {e['limbs']['p99']:.3f}"
        f" deg; spine median {e['spine']['median']:.3f} p99 {e['spine']['p99']:.3f} deg",
    ]
    text = "\n".join(lines)
    print(text)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text + "\n")


if __name__ == "__main__":
    main()
