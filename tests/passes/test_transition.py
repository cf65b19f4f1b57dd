"""transition and blend passes: seams without pops, exact outside the window, rest-pose channels,
no overshoot, motion matching and phase sync, errors; on the synthetic humanoid (Walk travels
+Z at 1.4 m/s in 1 s cycles, Run at 3.5 m/s in 0.7 s cycles) and the shared Fox and Wizard.

"No pop" threshold: the velocity jump the pass reports at a seam is how far the new clip's
change of world joint velocity there is from what the sources themselves do at that frame. It
must stay below the *median* per-frame velocity change of the calmer source (Walk: 0.93 m/s,
the largest joint's change on a typical frame at 30 Hz): a seam then looks like an ordinary
frame of the source clips, where a hard cut jumps 10-20 m/s.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from passes import stance_measure as m

import animtool
from animtool.core import quat
from animtool.core.clip import Clip, Track, uniform_times
from animtool.core.skeleton import Skeleton
from animtool.errors import PassError, UsageError
from animtool.metrics import offset_overshoot, velocity_jumps
from animtool.passes import blend as bl
from animtool.passes import transition as tx
from animtool.synth import humanoid_asset

SHARED_GLTF = Path(__file__).resolve().parents[2].parent / "shared" / "assets" / "gltf"
EXACT = 1e-6  # x rig height: "samples as A / as B" in world space


@pytest.fixture(scope="module")
def asset() -> animtool.Asset:
    return humanoid_asset()


def _world(asset: animtool.Asset, clip: Clip, times: np.ndarray) -> np.ndarray:
    sk = asset.skeletons[0]
    pose = clip.sample(sk, times)
    return sk.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]


def _typical_jump(asset: animtool.Asset, name: str) -> float:
    """Median over frames of the largest joint's velocity change, at 30 Hz (m/s)."""
    clip = asset.clip(name)
    t = uniform_times(clip.start, clip.end, 30.0)
    jumps = velocity_jumps(_world(asset, clip, t)[:, asset.skeletons[0].joint_bones()], t)
    return float(np.median(jumps[1:-1].max(axis=1)))


def _align(report: tx.TransitionReport) -> tuple[np.ndarray, np.ndarray]:
    yaw = math.radians(report.alignment["yaw"])
    rot = quat.to_matrix(quat.from_axis_angle([0.0, 1.0, 0.0], yaw))
    return rot, np.asarray(report.alignment["translation"])


def _run(asset: animtool.Asset, **kw: object) -> tuple[animtool.Asset, tx.TransitionReport]:
    return tx.run(asset, tx.TransitionOptions(**kw))  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- no pop
@pytest.mark.parametrize("method,decay", [("crossfade", "quintic"), ("inertialize", "quintic"),
                                          ("dead-blend", "quintic")])
@pytest.mark.parametrize("timing", [{"at": "auto"}, {"at": 0.5, "sync": "phase"}])
def test_walk_to_run_has_no_pop(asset, method, decay, timing) -> None:
    _, rep = _run(asset, from_clip="Walk", to_clip="Run", method=method, decay=decay, **timing)
    q = rep.quality
    limit = min(_typical_jump(asset, "Walk"), _typical_jump(asset, "Run"))
    assert 0.5 < limit < 2.0  # m/s: the sources' own typical frame (sanity of the threshold)
    assert q.start_jump is not None and q.end_jump is not None
    if method != "dead-blend":  # dead blending fades from an extrapolation: larger end seam
        assert q.max_jump < limit, (q.start_jump, q.end_jump, limit)
    assert q.cut_jump > 8.0  # m/s: a hard cut at the same frames pops
    assert q.reduction is not None and q.reduction >= 0.9, q
    assert q.peak_acceleration <= q.source_peak_acceleration  # no harsher than the sources


@pytest.mark.parametrize("curve", tx.CURVES)
def test_crossfade_curves_all_beat_a_cut(asset, curve) -> None:
    _, rep = _run(asset, from_clip="Walk", to_clip="Run", at=0.5, sync="phase", curve=curve)
    if curve == "linear":  # the weight's slope jumps at the seams (by (B - A) / duration)
        assert rep.quality.reduction >= 0.5
        _, smooth = _run(asset, from_clip="Walk", to_clip="Run", at=0.5, sync="phase")
        assert smooth.quality.max_jump < 0.5 * rep.quality.max_jump
    else:  # zero slope at both ends
        assert rep.quality.reduction >= 0.9


def test_report_timing_and_frames(asset) -> None:
    out, rep = _run(asset, from_clip="Walk", to_clip="Run", at=0.5, target_start=0.2,
                    duration=0.4)
    assert (rep.at, rep.target_start, rep.duration) == (0.5, 0.2, 0.4)
    assert rep.at_frame == pytest.approx(15.0) and rep.target_frame == pytest.approx(6.0)
    assert rep.window_frames == 13 and rep.rate == 30.0
    clip = out.clip("Walk_to_Run")
    assert clip.start == 0.0
    assert clip.end == pytest.approx(0.5 + (2.1 - 0.2))  # after the window: B at t - at + ts
    assert [c.name for c in out.clips] == ["Idle", "Walk", "Run", "TurnLeft", "Walk_to_Run"]
    assert all(tr.interpolation == "LINEAR" for tr in clip.tracks)
    steps = np.diff(clip.tracks[0].times)
    assert np.allclose(steps, 1 / 30)  # uniform at the sources' 30 Hz
    data = rep.as_dict()
    assert data["quality"]["reduction"] == rep.quality.reduction
    assert data["units"]["velocity"] == "scene units/s"
    assert clip.extras["animtool_transition"]["from"] == "Walk"


# ---------------------------------------------------------------------------- exact outside
@pytest.mark.parametrize("method", tx.METHODS)
def test_samples_as_a_before_and_aligned_b_after(asset, method) -> None:
    a, b = asset.clip("Walk"), asset.clip("Run")
    at, ts, dur = 0.9, 0.35, 0.3
    out, rep = _run(asset, from_clip="Walk", to_clip="Run", at=at, target_start=ts,
                    duration=dur, method=method)
    clip = out.clip("Walk_to_Run")
    h = asset.skeletons[0].rig_height()
    pre = np.concatenate([np.linspace(0.0, at, 47), a.key_times()[a.key_times() <= at]])
    assert np.abs(_world(asset, clip, pre) - _world(asset, a, pre)).max() <= EXACT * h
    post = np.linspace(ts + dur, b.end, 53)
    rot, move = _align(rep)
    expect = _world(asset, b, post)
    expect[:, 1:] = expect[:, 1:] @ rot.T + move  # Hips and below move; Armature stays
    got = _world(asset, clip, post + at - ts)
    assert np.abs(got - expect).max() <= EXACT * h
    assert rep.quality.max_deviation_before <= EXACT * h
    assert rep.quality.max_deviation_after <= EXACT * h
    assert rep.exact_outside and rep.carrier == "Hips"


def test_walk_to_run_does_not_teleport(asset) -> None:
    out, rep = _run(asset, from_clip="Walk", to_clip="Run", at="auto", method="inertialize")
    clip = out.clip("Walk_to_Run")
    t = uniform_times(clip.start, clip.end, 30.0)
    hips = _world(asset, clip, t)[:, 1]
    step = np.linalg.norm(np.diff(hips[:, [0, 2]], axis=0), axis=-1) * 30.0  # m/s
    run_t = uniform_times(0.0, 2.1, 30.0)
    run_hips = _world(asset, asset.clip("Run"), run_t)[:, 1]
    run_step = np.linalg.norm(np.diff(run_hips[:, [0, 2]], axis=0), axis=-1) * 30.0
    assert step.max() <= run_step.max() + 0.05  # never faster than the run itself
    assert hips[-1, 2] > hips[0, 2] + 2.0  # it keeps going forward (+Z)
    assert abs(rep.alignment["yaw"]) < 10.0  # both go straight along +Z


def test_turn_then_walk_continues_in_the_new_direction(asset) -> None:
    _, rep = _run(asset, from_clip="TurnLeft", to_clip="Walk", duration=0.3)
    assert rep.alignment["yaw"] == pytest.approx(90.0, abs=8.0)  # a left turn: +90 about +Y


# ---------------------------------------------------------------------------- rest channels
def _without(clip: Clip, node: int, path: str) -> Clip:
    return clip.with_tracks([t for t in clip.tracks if not (t.node == node and t.path == path)],
                            name=clip.name + "_no_" + path)


@pytest.mark.parametrize("only_in", ["from", "to"])
def test_channel_animated_by_one_clip_blends_against_rest(asset, only_in) -> None:
    sk = asset.skeletons[0]
    bone = sk.find("LeftForeArm")
    node = int(sk.nodes[bone])
    walk = asset.clip("Walk")
    bare = _without(asset.clip("Run"), node, "rotation")
    two = asset.add_clip(bare)
    a, b = (walk, bare) if only_in == "from" else (bare, walk)
    at, ts, dur = 0.6, 0.3, 0.3
    out, _ = _run(two, from_clip=a.name, to_clip=b.name, at=at, target_start=ts, duration=dur)
    clip = out.clip(f"{a.name}_to_{b.name}")
    s = np.linspace(0.0, dur, 10)
    got = clip.sample(sk, at + s).rotation[:, bone]
    qa = a.sample(sk, at + s).rotation[:, bone]
    qb = b.sample(sk, ts + s).rotation[:, bone]
    rest = sk.rest_rotation[bone]
    assert np.allclose(qa if only_in == "to" else qb, rest)  # the bare side is the rest pose
    want = quat.slerp(qa, qb, tx.curve_weight(tx.TransitionOptions().curve, s / dur))
    assert np.max(quat.angle(got, want)) < 1e-6  # rad
    # no T-pose flash: halfway it is half-way to the rest pose, not at it
    mid = quat.angle(got[5], rest)
    assert 0.2 * quat.angle(qa[5] if only_in == "from" else qb[5], rest) < mid


# ---------------------------------------------------------------------------- overshoot
def _offsets(sk, a, b, clip, rep, bones):
    """Independently of the pass: per bone, the result's rotation offset from B at the baked
    window keys, and A's offset from B at the window's start and its rate over the first frame
    (A and B each a frame ahead)."""
    keys = clip.tracks[0].times
    s = keys[(keys >= rep.at - 1e-9) & (keys <= rep.at + rep.duration + 1e-9)] - rep.at
    dt = 1.0 / rep.rate
    got = clip.sample(sk, rep.at + s).rotation[:, bones]
    ref = b.sample(sk, rep.target_start + s).rotation[:, bones]
    offset = tx.rotation_log(quat.mul(got, quat.conj(ref)))
    ra = a.sample(sk, rep.at + np.array([0.0, dt])).rotation[:, bones]
    rb = b.sample(sk, rep.target_start + np.array([0.0, dt])).rotation[:, bones]
    x = tx.rotation_log(quat.mul(ra, quat.conj(rb)))
    return s, offset, x[0], (x[1] - x[0]) / dt


@pytest.mark.parametrize("pair,timing", [(("Walk", "Run"), {"at": "auto"}),
                                         (("Walk", "Run"), {"at": 0.5, "sync": "phase"}),
                                         (("Walk", "Run"), {"at": 1.0}),
                                         (("Idle", "Run"), {"at": 0.5})])
def test_inertialized_offsets_never_pass_b(asset, pair, timing) -> None:
    """No overshoot (Bollo): no component of any bone's offset from B changes sign, so the
    result never passes B's pose; it starts at A's offset and ends at zero."""
    sk = asset.skeletons[0]
    a, b = asset.clip(pair[0]), asset.clip(pair[1])
    out, rep = _run(asset, from_clip=pair[0], to_clip=pair[1], method="inertialize", **timing)
    clip = out.clip(f"{pair[0]}_to_{pair[1]}")
    bones = list(range(2, sk.bone_count))  # the hips move in the character frame
    s, offset, x0, v0 = _offsets(sk, a, b, clip, rep, bones)
    assert len(s) == rep.window_frames
    assert offset_overshoot(offset, x0, v0).max() < 1e-6, timing  # rad: float32 storage
    assert np.abs(offset[-1]).max() < 1e-6  # zero at the window's end
    assert np.abs(offset[0] - x0).max() < 1e-6  # A's offset at the start
    q = rep.quality
    assert q.offset_overshoot_rotation < 1e-4 and q.offset_overshoot_translation < 1e-9
    if pair[0] == "Idle":  # Run's knee swings through Idle's pose: the offset settles on B
        assert "LeftLeg rotation" in q.crossing_channels
        assert any("heading through B's pose" in n for n in rep.notes)
        knee = bones.index(sk.find("LeftLeg"))
        heading = x0[knee] * (x0[knee] + v0[knee] * rep.duration) < 0  # would have crossed
        assert heading.any()
        assert np.all(offset[:, knee, heading] * x0[knee, heading] >= -1e-6)  # it did not
    assert q.overshoot <= 0.06 * rep.rig_height  # world: the box of A, A carried on and B


def test_offset_overshoot_measures_passing_b() -> None:
    x0 = np.array([[1.0, 0.0, 0.0]])
    v0 = np.array([[0.0, 2.0, 0.0]])  # y starts at B's pose, moving +
    assert offset_overshoot(np.array([[[0.5, 0.1, 0.0]]]), x0, v0).max() == 0.0
    assert offset_overshoot(np.array([[[-0.1, 0.0, 0.0]]]), x0, v0)[0, 0] == pytest.approx(0.1)
    assert offset_overshoot(np.array([[[0.2, -0.3, 0.0]]]), x0, v0)[0, 0] == pytest.approx(0.3)
    assert offset_overshoot(np.array([[[0.2, 0.0, 0.3]]]), x0, v0)[0, 0] == pytest.approx(0.3)
    # the offset heading through zero (x0 = 1, v0 = -8/s, crossing at 0.125 s of a 0.3 s window):
    # fading the carried-on offset passes B; the one-signed decay settles on it
    s = np.linspace(0.0, 0.3, 31)
    faded = (1.0 - tx.smootherstep(s / 0.3)) * (1.0 - 8.0 * s)
    one, minus8 = np.ones(1), -8.0 * np.ones(1)
    assert offset_overshoot(faded[:, None], one, minus8).max() > 0.1
    for v in (-8.0, -20.0, 3.0):
        decay = tx.quintic_offset(one, v * one, s, 0.3)
        assert offset_overshoot(decay, one, v * one).max() == 0.0


@settings(max_examples=60, deadline=None, phases=(Phase.explicit, Phase.reuse, Phase.generate))
@given(x0=st.floats(-2.0, 2.0), v0=st.floats(-30.0, 30.0), y0=st.floats(-2.0, 2.0),
       w0=st.floats(-30.0, 30.0), duration=st.floats(0.05, 1.0))
def test_quintic_and_damped_offsets_do_not_overshoot(x0, v0, y0, w0, duration) -> None:
    x = np.array([x0, y0])
    v = np.array([v0, w0])
    s = np.linspace(0.0, duration, 201)
    scale = 1.0 + np.abs(x).max() + np.abs(v).max() * duration
    for off in (tx.quintic_offset(x, v, s, duration),
                tx.damped_offset(x, v, s, 0.5 * duration, duration)):
        assert np.allclose(off[0], x, atol=1e-12)
        assert np.abs(off[-1]).max() < 1e-9  # gone at the end
        assert offset_overshoot(off, x, v).max() <= 1e-12 * scale  # never past B
        # moving away from B it carries A's momentum, and no more
        assert np.all(np.abs(off) <= np.abs(x) + 0.2 * np.abs(v) * duration + 1e-9)
    # the offset starts with A's rate (no velocity jump); a component rushing at B's pose
    # (n = -v T / x >= 2.5) slows down within about T / n, so look that closely
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.where(x != 0, -v * duration / np.where(x != 0, x, 1.0), 0.0)
    for j in np.flatnonzero(n < 1e6):
        h = 1e-6 * duration / max(1.0, n[j])
        rate = (tx.quintic_offset(x, v, np.array([h]), duration)[0, j] - x[j]) / h
        assert rate == pytest.approx(v[j], abs=1e-4 * scale)


MANUAL = 20  # evenly spaced manual window starts over A


@pytest.mark.parametrize("path,a,b", [(None, "Walk", "Run"), (None, "Idle", "Run"),
                                      ("Fox.glb", "Walk", "Run"), ("Wizard.glb", "Idle", "Walk")])
@pytest.mark.parametrize("method", ["crossfade", "dead-blend", "inertialize"])
def test_manual_times(asset, path, a, b, method) -> None:
    """A hand-picked ``--at`` (B from its start): crossfade and dead blending cut the pop by
    90% at every one of 20 times; inertialization never passes B's pose, so where A was
    heading through it (a knee swinging past) it stops there, which costs a velocity change;
    with --at auto (the other tests) it cuts the pop by 90% too."""
    if path is not None:
        if not (SHARED_GLTF / path).is_file():
            pytest.skip(f"shared asset {path} not found")
        asset = animtool.load(SHARED_GLTF / path)
    clip = asset.clip(a)
    hi = clip.end - (0.0 if method == "inertialize" else 0.3)
    reductions = []
    for at in np.linspace(clip.start, hi, MANUAL):
        _, rep = tx.run(asset, tx.TransitionOptions(a, b, at=float(at), method=method))
        q = rep.quality
        assert q.reduction is not None
        reductions.append(q.reduction)
        if method == "inertialize":
            assert q.offset_overshoot_rotation < 1e-4, (at, q)
            assert q.reduction >= 0.3 or q.crossing_channels, (at, q)
        else:
            assert q.reduction >= 0.9, (at, q)
    assert min(reductions) < 1.0


# ---------------------------------------------------------------------------- timing
def test_at_auto_picks_matching_phases(asset) -> None:
    _, rep = _run(asset, from_clip="Walk", to_clip="Run", at="auto")
    assert rep.at_auto and rep.target_start_auto
    diff = (rep.phase_to - rep.phase_from + 0.5) % 1.0 - 0.5
    assert abs(diff) < 0.1, (rep.phase_from, rep.phase_to)
    assert rep.period_from == pytest.approx(1.0) and rep.period_to == pytest.approx(0.7)


def test_phases_follow_the_left_foot(asset) -> None:
    walk = tx.locomotion_phase(asset, "Walk")
    run = tx.locomotion_phase(asset, "Run")
    assert walk.method == run.method == "contacts"
    # synth: the left foot strikes at whole cycles (walk 1 s, run 0.7 s)
    assert float(walk.at(1.0)) == pytest.approx(0.0, abs=0.05) or walk.at(1.0) > 0.95
    assert float(run.at(0.7)) == pytest.approx(0.0, abs=0.05) or run.at(0.7) > 0.95
    assert tx.locomotion_phase(asset, "Idle").method == "normalised"


def test_sync_phase_matches_phase_exactly(asset) -> None:
    _, rep = _run(asset, from_clip="Walk", to_clip="Run", at=1.25, sync="phase")
    assert rep.phase_to == pytest.approx(rep.phase_from, abs=1e-6)
    assert 0.0 <= rep.target_start <= 2.1 - rep.duration


def test_at_auto_is_no_worse_than_20_manual_choices(asset) -> None:
    opts = tx.TransitionOptions("Walk", "Run", at="auto")
    _, rep = tx.run(asset, opts)
    at = np.linspace(0.0, 2.0 - 0.3, 20)
    ts = np.linspace(0.0, 2.1 - 0.3, 20)
    grid_a, grid_b = (g.ravel() for g in np.meshgrid(at, ts))
    manual = tx.pose_cost(asset, opts, grid_a, grid_b)
    assert rep.cost <= manual.min() + 1e-12
    assert rep.cost == pytest.approx(float(tx.pose_cost(asset, opts, rep.at,
                                                        rep.target_start)[0]))


# ---------------------------------------------------------------------------- identity
# derandomized: the generated cases are the same on every run (a case found at random,
# at=0 with duration 0.2334 s, is kept below as a known failure instead of turning CI red by
# chance)
@settings(max_examples=12, deadline=None, phases=(Phase.explicit, Phase.reuse, Phase.generate),
          suppress_health_check=[HealthCheck.function_scoped_fixture], derandomize=True)
@given(at=st.floats(0.0, 1.4), duration=st.floats(0.05, 0.6), curve=st.sampled_from(tx.CURVES),
       root=st.sampled_from(tx.ROOT_MODES), name=st.sampled_from(["Walk", "TurnLeft"]))
def test_crossfade_of_a_clip_with_itself_is_the_clip(asset, at, duration, curve, root,
                                                     name) -> None:
    _check_self_crossfade(asset, at, duration, curve, root, name)


def test_crossfade_of_a_clip_with_itself_from_its_start(asset) -> None:
    """Found by hypothesis: a window grid time 1e-5 s beside a source key cut its corner."""
    _check_self_crossfade(asset, 0.0, 0.2334, "linear", "none", "Walk")


def _check_self_crossfade(asset, at: float, duration: float, curve: str, root: str,
                          name: str) -> None:
    clip = asset.clip(name)
    at = min(at, clip.duration - duration)
    out, _ = tx.run(asset, tx.TransitionOptions(name, name, at=at, target_start=at,
                                                duration=duration, curve=curve, root=root,
                                                verify=False))
    new = out.clip(f"{name}_to_{name}")
    assert new.start == clip.start and new.end == pytest.approx(clip.end)
    t = np.concatenate([np.linspace(clip.start, clip.end, 41), at + duration * np.array(
        [0.0, 0.13, 0.5, 0.77, 1.0])])
    h = asset.skeletons[0].rig_height()
    assert np.abs(_world(asset, new, t) - _world(asset, clip, t)).max() <= EXACT * h


# ---------------------------------------------------------------------------- shared assets
@pytest.mark.parametrize("path,a,b", [("Fox.glb", "Walk", "Run"), ("Wizard.glb", "Idle", "Walk")])
@pytest.mark.parametrize("method", ["crossfade", "inertialize"])
def test_shared_assets_cut_the_pop_by_90_percent(path, a, b, method) -> None:
    if not (SHARED_GLTF / path).is_file():
        pytest.skip(f"shared asset {path} not found")
    asset = animtool.load(SHARED_GLTF / path)
    _, rep = tx.run(asset, tx.TransitionOptions(a, b, at="auto", method=method))
    q = rep.quality
    assert q.reduction >= 0.9, q
    assert q.max_deviation_before <= EXACT * rep.rig_height
    assert q.max_deviation_after <= EXACT * rep.rig_height
    assert rep.carrier is None  # in-place clips stay in place
    assert any("in place" in n for n in rep.notes)


# ---------------------------------------------------------------------------- errors
@pytest.mark.parametrize("kw,message", [
    ({"from_clip": "Nope", "to_clip": "Run"}, "from: no clip named 'Nope'"),
    ({"from_clip": "Walk", "to_clip": "Run", "duration": 2.5}, "longer than clip 'Run'"),
    ({"from_clip": "Walk", "to_clip": "Run", "at": 1.9}, "at: expected 0-1.7 s"),
    ({"from_clip": "Walk", "to_clip": "Run", "at": -0.1}, "at: expected a time >= 0 s"),
    ({"from_clip": "Walk", "to_clip": "Run", "duration": -0.3}, "duration: expected a positive"),
    ({"from_clip": "Walk", "to_clip": "Run", "target_start": 1.95}, "target_start: expected"),
    ({"from_clip": "Walk", "to_clip": "Run", "half_life": 0.0}, "half_life: expected"),
    ({"from_clip": "Walk", "to_clip": "Run", "method": "morph"}, "method: expected one of"),
    ({"from_clip": "Walk", "to_clip": "Run", "name": "Idle"}, "already has a clip named 'Idle'"),
    ({"from_clip": "Walk", "to_clip": "Run", "sync": "phase", "target_start": 0.1},
     "sync 'phase' chooses B's start"),
    ({"from_clip": "Walk", "to_clip": "Run", "hips": "Pelvis"}, "hips: no bone named 'Pelvis'"),
])
def test_bad_input_is_one_usage_error(asset, kw, message) -> None:
    with pytest.raises(UsageError) as err:
        tx.run(asset, tx.TransitionOptions(**kw))
    assert message in str(err.value) and str(err.value).startswith("transition: ")
    assert "\n" not in str(err.value)


def test_every_problem_is_listed_at_once(asset) -> None:
    with pytest.raises(UsageError) as err:
        tx.run(asset, tx.TransitionOptions("Nope", "Never", duration=-1, curve="sharp"))
    text = str(err.value)
    for part in ("no clip named 'Nope'", "no clip named 'Never'", "duration:", "curve:"):
        assert part in text


def _two_skeletons(asset: animtool.Asset) -> animtool.Asset:
    b = 3
    other = Skeleton(names=("p0", "p1", "p2"), parents=np.array([-1, 0, 1]),
                     nodes=np.arange(100, 100 + b), rest_translation=np.zeros((b, 3)),
                     rest_rotation=np.tile(quat.IDENTITY, (b, 1)), rest_scale=np.ones((b, 3)))
    t = np.linspace(0.0, 1.0, 11)
    prop = Clip("Prop", (Track(101, "rotation", t, quat.from_axis_angle(
        np.tile([0.0, 0.0, 1.0], (11, 1)), t)),))
    return dataclasses.replace(asset, skeletons=(*asset.skeletons, other),
                               clips=(*asset.clips, prop))


def test_clips_on_different_skeletons_fail(asset) -> None:
    with pytest.raises(PassError, match="different skeletons"):
        tx.run(_two_skeletons(asset), tx.TransitionOptions("Walk", "Prop", duration=0.2))
    with pytest.raises(PassError, match=r"^blend: the clips animate different skeletons"):
        bl.run(_two_skeletons(asset), bl.BlendOptions(("Walk", "Prop"), (1.0, 1.0)))


def test_the_input_asset_is_not_changed(asset) -> None:
    before = list(asset.clips)
    out = tx.transition(asset, tx.TransitionOptions("Walk", "Run", at=0.5))
    assert asset.clips == tuple(before) and len(out.clips) == len(before) + 1
    assert all(x is y for x, y in zip(out.clips, before, strict=False))


# ---------------------------------------------------------------------------- blend
def test_blend_with_all_weight_on_one_clip_is_that_clip(asset) -> None:
    out, rep = bl.run(asset, bl.BlendOptions(("Walk", "Run"), (1.0, 0.0)))
    clip = out.clip("Walk_Run_blend")
    walk = asset.clip("Walk")
    t = np.linspace(0.0, 2.0, 37)
    h = asset.skeletons[0].rig_height()
    assert np.abs(_world(asset, clip, t) - _world(asset, walk, t)).max() <= EXACT * h
    assert rep.leader == "Walk" and rep.weights == [1.0, 0.0]


def test_blend_weights_are_normalised_and_mixed(asset) -> None:
    out1, rep = bl.run(asset, bl.BlendOptions(("Walk", "Run"), (0.7, 0.3)))
    out2, _ = bl.run(asset, bl.BlendOptions(("Walk", "Run"), (7.0, 3.0), name="b"))
    sk = asset.skeletons[0]
    t = np.linspace(0.0, 2.0, 21)
    p1, p2 = out1.clip("Walk_Run_blend").sample(sk, t), out2.clip("b").sample(sk, t)
    assert np.allclose(p1.translation, p2.translation) and np.allclose(p1.rotation, p2.rotation)
    walk = asset.clip("Walk").sample(sk, t)
    run = asset.clip("Run").sample(sk, t / 2.0 * 2.1)  # time-warped to the leader's length
    assert np.allclose(p1.translation[:, 1], 0.7 * walk.translation[:, 1]
                       + 0.3 * run.translation[:, 1])
    want = quat.slerp(walk.rotation, run.rotation, 0.3)
    assert np.max(quat.angle(p1.rotation, want)) < 1e-6
    assert rep.time_scales == pytest.approx([1.0, 1.05])
    # the hips travel at the mixed speed: 0.7 x 1.4 + 0.3 x 3.5 m/s
    hips = _world(asset, out1.clip("Walk_Run_blend"), np.array([0.0, 2.0]))[:, 1]
    assert (hips[1, 2] - hips[0, 2]) / 2.0 == pytest.approx(0.7 * 1.4 + 0.3 * 3.5 * 1.05,
                                                            rel=0.02)


def test_blend_mask_limits_the_mix_to_subtrees(asset) -> None:
    sk = asset.skeletons[0]
    out, rep = bl.run(asset, bl.BlendOptions(("Walk", "Idle"), (0.0, 1.0), mask=("Spine",)))
    clip = out.clip("Walk_Idle_blend")
    t = np.linspace(0.0, 2.0, 25)
    got = clip.sample(sk, t)
    walk, idle = asset.clip("Walk").sample(sk, t), asset.clip("Idle").sample(sk, t)
    upper = sk.subtree(sk.find("Spine"))
    lower = [sk.find(n) for n in ("Hips", "LeftUpLeg", "LeftLeg", "RightFoot")]
    assert np.max(quat.angle(got.rotation[:, upper], idle.rotation[:, upper])) < 1e-6
    assert np.max(quat.angle(got.rotation[:, lower], walk.rotation[:, lower])) < 1e-6
    assert np.allclose(got.translation[:, lower], walk.translation[:, lower])
    assert rep.masked_bones == upper.stop - upper.start


def test_blend_phase_sync_keeps_the_feet_on_the_ground(asset) -> None:
    """Out of step, a walk's planted foot averages with a run's swinging one and the blended
    legs push the feet through the floor; in step they stay near it. Measured on the written
    clips' foot and toe joints (the tests' own sampling), against the sources' lowest point."""
    feet = ("LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase")
    ground = np.min([m.positions(asset, asset.clip(c), feet, m.times_of(asset.clip(c)))[..., 1]
                     .min(axis=0) for c in ("Walk", "Run")], axis=0)
    sink = {}
    for sync in ("none", "phase"):
        out, _ = bl.run(asset, bl.BlendOptions(("Walk", "Run"), (0.5, 0.5), sync=sync))
        clip = out.clip("Walk_Run_blend")
        y = m.positions(out, clip, feet, m.times_of(clip))[..., 1] - ground
        sink[sync] = float(-y.min()) / m.rig_height(asset)
    assert sink["phase"] < 0.5 * sink["none"], sink  # measured: 1.4% against 4.4% of height


@pytest.mark.parametrize("kw,message", [
    ({"clips": ("Walk",), "weights": (1.0,)}, "at least 2 clips"),
    ({"clips": ("Walk", "Nope"), "weights": (1.0, 1.0)}, "no clip named 'Nope'"),
    ({"clips": ("Walk", "Run"), "weights": (1.0,)}, "expected 2 weights"),
    ({"clips": ("Walk", "Run"), "weights": (1.0, -0.5)}, "weights >= 0"),
    ({"clips": ("Walk", "Run"), "weights": (0.0, 0.0)}, "at least one weight above 0"),
    ({"clips": ("Walk", "Run"), "weights": (1.0, 1.0), "mask": ("Spin",)},
     "no bone named 'Spin' (similar: Spine"),
    ({"clips": ("Walk", "Run"), "weights": (1.0, 1.0), "name": "Run"}, "already has a clip"),
])
def test_blend_bad_input(asset, kw, message) -> None:
    with pytest.raises(UsageError) as err:
        bl.run(asset, bl.BlendOptions(**kw))
    assert message in str(err.value) and str(err.value).startswith("blend: ")


def test_blend_mixes_root_velocity_so_wrapped_cycles_do_not_snap_back(asset) -> None:
    """Run leads (2.1 s); phase-synced Walk wraps its 2 cycles: the hips keep going forward at
    the mixed speed instead of jumping back with Walk's position."""
    out, rep = bl.run(asset, bl.BlendOptions(("Walk", "Run"), (0.4, 0.6), sync="phase"))
    clip = out.clip("Walk_Run_blend")
    t = uniform_times(clip.start, clip.end, 30.0)
    hips = _world(asset, clip, t)[:, 1]
    speed = np.diff(hips[:, 2]) * 30.0  # m/s along +Z
    # Walk plays at its 1 s cycle over Run's 0.7 s: 1.4 / 0.7 m/s; Run at 3.5 m/s
    want = 0.4 * 1.4 / 0.7 + 0.6 * 3.5
    assert speed.min() > 0.9 * want and speed.max() < 1.02 * want, (speed.min(), speed.max())
    assert any("ground velocities" in n for n in rep.notes)
    assert abs(hips[-1, 0] - hips[0, 0]) < 0.01  # straight along +Z (a little sway)


def test_blend_of_a_walk_and_a_turn_walks_where_it_faces(asset) -> None:
    """Steps are mixed in each clip's facing frame and laid along the blend's facing: Walk
    (straight +Z) half-and-half with TurnLeft (+90 degrees on the spot) walks a left curve,
    not straight on while the body turns (a crab walk)."""
    out, rep = bl.run(asset, bl.BlendOptions(("Walk", "TurnLeft"), (0.5, 0.5)))
    clip = out.clip("Walk_TurnLeft_blend")
    sk = asset.skeletons[0]
    t = np.linspace(clip.start, clip.end, 61)
    pose = clip.sample(sk, t)
    hips = sk.world_matrices(pose.translation, pose.rotation, pose.scale)[:, sk.find("Hips")]
    step = np.diff(hips[:, :3, 3], axis=0)
    heading = np.degrees(np.arctan2(step[:, 0], step[:, 2]))
    facing = np.degrees(np.arctan2(hips[1:, 0, 2], hips[1:, 2, 2]))
    late = slice(40, None)
    assert facing[-1] == pytest.approx(45.0, abs=6.0)  # half of TurnLeft's quarter turn
    assert np.abs(np.median(heading[late]) - np.median(facing[late])) < 12.0
    assert np.median(heading[late]) > 30.0  # the path turned left with the body
    assert any("facing frames" in n for n in rep.notes)


# ---------------------------------------------------------------------------- window keys
@pytest.mark.parametrize("method", ["inertialize", "dead-blend"])
def test_no_window_step_moves_the_offset_more_than_a_tenth_of_the_jump(method) -> None:
    """Fox Walk -> Run at a manual 0.3 s, 0.25 s window (issue 21 item 5): between any two
    keys of the written window, each joint's offset from B (hips-relative, sampled from the
    result as a player would) changes by at most 10% of the hard cut's jump."""
    path = SHARED_GLTF / "Fox.glb"
    if not path.is_file():
        pytest.skip(f"shared asset {path} not found")
    asset = animtool.load(path)
    out, rep = tx.run(asset, tx.TransitionOptions("Walk", "Run", at=0.3, duration=0.25,
                                                  method=method))
    sk = max(asset.skeletons, key=lambda s: s.bone_count)
    hips = sk.find("b_Hip_01")

    def rel(clip: Clip, t: np.ndarray) -> np.ndarray:
        pose = clip.sample(sk, t)
        w = sk.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]
        return w - w[:, hips:hips + 1]

    result = out.clip("Walk_to_Run")
    keys = np.unique(np.concatenate([t.times for t in result.tracks]))
    k = keys[(keys >= rep.at - 1e-6) & (keys <= rep.at + 0.25 + 1e-6)]
    offset = rel(result, k) - rel(asset.clip("Run"), rep.target_start + (k - rep.at))
    jump = np.linalg.norm(offset[0], axis=-1).max()
    steps = np.linalg.norm(np.diff(offset, axis=0), axis=-1).max(axis=1)
    assert steps.max() <= 0.1 * jump, steps.max() / jump
