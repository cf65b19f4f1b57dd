"""IK solvers: frames per second over 10,000 frames (vectorised over frames).

Run: ``python benchmarks/bench_ik.py [--frames 10000]``

The analytic two-bone solver (a 2 x 0.45 m leg, targets within reach) and CCD on a 4-joint
chain (0.25 m bones, random reachable targets), both from random start poses. Median of 3.
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import machine_line, median_time

from animtool.core import ik, quat


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10_000)
    args = parser.parse_args()
    f = args.frames
    print(machine_line())
    rng = np.random.default_rng(0)
    leg = np.array([[0.0, -0.45, 0.0], [0.0, -0.45, 0.0]])
    start = quat.normalize(rng.normal(size=(f, 2, 4)) * 0.1 + [0, 0, 0, 1])
    direction = quat.normalize(rng.normal(size=(f, 4)))[:, :3]
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    target = direction * rng.uniform(0.2, 0.85, size=(f, 1))
    t = median_time(lambda: ik.two_bone(start, leg, np.zeros(3), target))
    print(f"two-bone, {f} frames: {t * 1e3:7.1f} ms, {f / t:12,.0f} frames/s")
    offsets = rng.normal(size=(4, 3))
    offsets = offsets / np.linalg.norm(offsets, axis=1, keepdims=True) * 0.25
    chain_start = quat.normalize(rng.normal(size=(f, 4, 4)))
    goal = quat.normalize(chain_start + 0.3 * rng.normal(size=chain_start.shape))
    target = ik.forward(goal, offsets, np.zeros(3))[0][:, -1]  # the effector, reachable
    t = median_time(lambda: ik.ccd(chain_start, offsets, np.zeros(3), target))
    print(f"CCD 4 joints, {f} frames: {t * 1e3:7.1f} ms, {f / t:12,.0f} frames/s")


if __name__ == "__main__":
    main()
