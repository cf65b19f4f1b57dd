"""Transition quality at hand-picked times: the seam velocity jump, cut against a hard cut.

Run: ``python benchmarks/transition_manual_times.py [--methods crossfade,inertialize,dead-blend]``

For the sample humanoid (Walk->Run, Idle->Run), Fox Walk->Run and Wizard Idle->Walk (when
``../shared/assets`` is there): the reduction at ``--at auto`` and at 20 evenly spaced manual
``--at`` times (B from its start), the world-space box overshoot (of rig height), and how many
manual times stay under 90%. Inertialization never passes B's pose, so where A is heading
through it (Run's knee swinging past Idle's) it must stop there: that is the gap it shows.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import animtool
from animtool.passes import transition as tx

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "assets" / "gltf"
CASES = [(ROOT / "sample_assets" / "humanoid.glb", "Walk", "Run"),
         (ROOT / "sample_assets" / "humanoid.glb", "Idle", "Run"),
         (SHARED / "Fox.glb", "Walk", "Run"), (SHARED / "Wizard.glb", "Idle", "Walk")]
MANUAL = 20


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--methods", default="crossfade,inertialize,dead-blend")
    methods = parser.parse_args().methods.split(",")
    for path, a, b in CASES:
        if not path.is_file():
            print(f"{path}: missing, skipped")
            continue
        asset = animtool.load(path)
        clip = asset.clip(a)
        for method in methods:
            hi = clip.end - (0.0 if method == "inertialize" else 0.3)
            reds, boxes = [], []
            for at in np.linspace(clip.start, hi, MANUAL):
                _, rep = tx.run(asset, tx.TransitionOptions(a, b, at=float(at), method=method))
                reds.append(rep.quality.reduction)
                boxes.append(rep.quality.overshoot / rep.rig_height)
            _, rep = tx.run(asset, tx.TransitionOptions(a, b, at="auto", method=method))
            q = rep.quality
            print(f"{path.stem} {a}->{b} {method:<12} auto {q.reduction:.1%} box "
                  f"{q.overshoot / rep.rig_height:.2%} | manual min {min(reds):.1%} median "
                  f"{np.median(reds):.1%} under 90%: {sum(r < 0.9 for r in reds)}/{MANUAL} "
                  f"box max {max(boxes):.2%}")


if __name__ == "__main__":
    main()
