"""loop pass: the seam meets in pose and velocity; --detect beats evenly spaced candidates.

Measured with core sampling + forward kinematics on the result, with a seam measure written
here (not the pass's report): joint gap between the last and first key with the travelling
bone's horizontal displacement removed from it and the bones below it, and the jump between
the one-sided joint velocities at the two ends.
"""

from __future__ import annotations

import numpy as np
import pytest
from passes.cliplib_helpers import BVH, GLTF, HUMANOID, joint_positions, load, need

from animtool.core import clip_edit
from animtool.errors import UsageError
from animtool.io.bvh import load_bvh
from animtool.passes import loop as loop_pass
from animtool.passes.loop import LoopOptions, run

VEL_WEIGHT = 0.1  # s, the test's own weighting of velocity against pose in a seam score


def _skeleton(asset, clip):
    return max(asset.skeletons, key=lambda s: sum(s.bone_of_node(t.node) is not None
                                                  for t in clip.tracks))


def _travel(sk, clip):
    """The topmost translated bone that ends at least 5% of the rig height away from where it
    started, horizontally (world space); None for an in-place clip."""
    moving = [sk.bone_of_node(t.node) for t in clip.tracks if t.path == "translation"
              and np.ptp(t.key_values, axis=0).max() > 1e-4 * sk.rig_height()]
    moving = sorted(b for b in moving if b is not None)
    ends = joint_positions(sk, clip, np.array([clip.start, clip.end]))
    for b in moving:
        gap = ends[1, b] - ends[0, b]
        if np.hypot(gap[0], gap[2]) >= 0.05 * sk.rig_height():
            return b
    return None


def _seam(p, t, a, b, sk, travel):
    gap = p[b] - p[a]
    if travel is not None:
        d = gap[travel].copy()
        d[1] = 0.0
        below = np.zeros(len(sk.names), bool)
        below[sk.subtree(travel)] = True
        gap[below] -= d
    va = (p[a + 1] - p[a]) / (t[a + 1] - t[a])
    vb = (p[b] - p[b - 1]) / (t[b] - t[b - 1])
    return np.linalg.norm(gap, axis=-1).max(), np.linalg.norm(vb - va, axis=-1).max()


def _max_key_velocity_change(p, t):
    v = np.diff(p, axis=0) / np.diff(t)[:, None, None]
    return np.linalg.norm(np.diff(v, axis=0), axis=-1).max()


def _cmu_walk():
    asset = load_bvh(need(BVH / "16_30.bvh"))
    clip = asset.clips[0]
    # one walking cycle of the take (before the turn), cut exactly
    return asset.replace_clip(clip.name, clip_edit.cut(clip, 0.25, 1.3, name=clip.name)), clip.name


@pytest.mark.parametrize("case", ["humanoid", "fox", "cmu"])
def test_loop_closes_the_seam(case):
    if case == "humanoid":
        asset, name = load(HUMANOID), "Walk"
    elif case == "fox":
        asset, name = load(GLTF / "Fox.glb"), "Walk"
    else:
        asset, name = _cmu_walk()
    src = asset.clip(name)
    out, rep = run(asset, LoopOptions(clip=name, blend=0.2))
    res = out.clip(name)
    sk = _skeleton(asset, src)
    h = sk.rig_height()
    travel = _travel(sk, src)
    t0 = src.key_times()
    p0 = joint_positions(sk, src, t0)
    limit = _max_key_velocity_change(p0, t0)
    t = res.key_times()
    p = joint_positions(sk, res, t)
    pose, vel = _seam(p, t, 0, len(t) - 1, sk, travel)
    pose0, vel0 = _seam(p0, t0, 0, len(t0) - 1, sk, travel)
    print(f"{case}: seam pose {pose0 / h:.3g} -> {pose / h:.3g} x h, velocity {vel0:.4g} -> "
          f"{vel:.4g} (largest key-to-key change {limit:.4g})")
    assert pose <= 1e-6 * h
    assert vel <= limit
    # the middle is untouched
    mid = (t0 > src.start + 0.2 + 1e-6) & (t0 < src.end - 0.2 - 1e-6)
    assert np.abs(joint_positions(sk, res, t0[mid]) - p0[mid]).max() <= 1e-9 * h
    assert loop_pass.report_lines(rep.as_dict())


def test_loop_keeps_travel():
    asset = load(HUMANOID)
    src = asset.clip("Walk")
    out, _ = run(asset, LoopOptions(clip="Walk"))
    sk = asset.skeletons[0]
    hips = sk.find("Hips")
    ends = np.array([src.start, src.end])
    a = joint_positions(sk, src, ends)[:, hips]
    b = joint_positions(sk, out.clip("Walk"), ends)[:, hips]
    travel_a, travel_b = a[1] - a[0], b[1] - b[0]
    assert np.linalg.norm(travel_a[[0, 2]]) > 0.5
    assert np.allclose(travel_a[[0, 2]], travel_b[[0, 2]], atol=1e-9)


@pytest.mark.parametrize("take", ["131_01", "16_30"])
def test_detect_beats_evenly_spaced_candidates(take):
    asset = load_bvh(need(BVH / f"{take}.bvh"))
    clip = asset.clips[0]
    lo, hi = 0.6, 1.5
    out, rep = run(asset, LoopOptions(clip=clip.name, detect=True, blend=0.2, min_length=lo,
                                      max_length=hi))
    sk = _skeleton(asset, clip)
    travel = _travel(sk, clip)
    t = clip.key_times()
    p = joint_positions(sk, clip, t)
    a = int(np.argmin(np.abs(t - rep.start)))
    b = int(np.argmin(np.abs(t - rep.end)))
    assert lo - 1e-6 <= t[b] - t[a] <= hi + 1e-6
    pose, vel = _seam(p, t, a, b, sk, travel)
    found = pose + VEL_WEIGHT * vel
    scores = []
    for k, length in enumerate(np.linspace(lo, hi, 50)):
        start = t[0] + (t[-1] - t[0] - length) * k / 49
        ca = int(np.argmin(np.abs(t - start)))
        cb = int(np.argmin(np.abs(t - (t[ca] + length))))
        cb = min(max(cb, ca + 2), len(t) - 1)
        cp, cv = _seam(p, t, ca, cb, sk, travel)
        scores.append(cp + VEL_WEIGHT * cv)
    print(f"{take}: detected {rep.start:.3f}:{rep.end:.3f} s score {found:.4g}, best of 50 "
          f"{min(scores):.4g}")
    assert found <= min(scores) + 1e-12
    # the output is the cut range made to loop
    res = out.clip(clip.name)
    assert res.duration == pytest.approx(rep.end - rep.start)


@pytest.mark.parametrize("opts,match", [
    ({"clip": "Walk", "blend": 5.0}, "shorter than its blend"),
    ({"clip": "Nope"}, "no clip named"),
    ({}, "--clip NAME is required"),
    ({"clip": "Walk", "blend": -1.0}, "--blend > 0"),
    ({"clip": "Walk", "detect": True, "blend": 0.8, "min_length": 0.5}, "longer than"),
])
def test_bad_input_one_line(opts, match):
    with pytest.raises(UsageError, match=match) as exc:
        run(load(HUMANOID), LoopOptions(**opts))
    assert "\n" not in str(exc.value) and str(exc.value).startswith("loop: ")


def test_plot_is_a_png():
    pytest.importorskip("matplotlib")
    from animtool.before_after import loop_png

    asset = load(HUMANOID)
    out, rep = run(asset, LoopOptions(clip="Walk"))
    data = loop_png(asset, out, rep)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert loop_pass.PLOT == "animtool.before_after:loop_png"


def test_written_loop_passes_the_validator(tmp_path):
    import khronos

    import animtool

    if not khronos.validator_available()[0]:
        pytest.skip(khronos.validator_available()[1])
    asset = load(GLTF / "Fox.glb")
    out, _ = run(asset, LoopOptions(clip="Walk"))
    path = tmp_path / "fox_loop.glb"
    animtool.save(out, path)
    assert not khronos.new_problems(khronos.validate(GLTF / "Fox.glb"), khronos.validate(path))
    back = animtool.load(path).clip("Walk")
    sk = _skeleton(asset, back)
    t = back.key_times()
    p = joint_positions(sk, back, t)
    assert _seam(p, t, 0, len(t) - 1, sk, None)[0] <= 1e-6 * sk.rig_height()
