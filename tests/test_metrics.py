"""``animtool.metrics``: the world-space shell error, checked against numbers derived by hand.

Two-bone chain: root at the origin, a child ``L`` up the root's +Y, three virtual vertices per
bone at distance ``s`` along the bone's axes. Rotating the root by ``a`` about a unit axis ``n``
moves a point ``p`` (relative to the root) by the chord ``2 sin(a/2) |p x n|``. So the root's
error is ``2 sin(a/2) s max_k |e_k x n|`` and the child's ``2 sin(a/2) max_k |(L e_y + s e_k)
x n|``; about Z that is ``2 s sin(a/2)`` and ``2 (L + s) sin(a/2)``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from animtool.core import quat
from animtool.core.clip import Clip, Track
from animtool.core.skeleton import Skeleton
from animtool.metrics import (
    DEFAULT_RATE,
    ShellReference,
    _distance_kernel,
    clip_error,
    measure_times,
    transform_points,
    weights_error,
)
from animtool.synth import chain_rig

PROPERTY = settings(max_examples=60, deadline=None)


def two_bone(length: float, armature_scale: float | None = None) -> Skeleton:
    """Root at the origin and a child ``length`` world units up; optionally under an
    ``Armature`` node scaled by ``armature_scale`` (the bones then in its local units)."""
    if armature_scale is None:
        return Skeleton(("root", "child"), np.array([-1, 0]), np.array([0, 1]),
                        np.array([[0.0, 0.0, 0.0], [0.0, length, 0.0]]),
                        np.tile(quat.IDENTITY, (2, 1)), np.ones((2, 3)))
    local = length / armature_scale
    scale = np.ones((3, 3))
    scale[0] = armature_scale
    return Skeleton(("Armature", "root", "child"), np.array([-1, 0, 1]), np.array([0, 1, 2]),
                    np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, local, 0.0]]),
                    np.tile(quat.IDENTITY, (3, 1)), scale)


def rotated(node: int, axis: np.ndarray, angle: float, duration: float = 1.0) -> Clip:
    q = quat.from_axis_angle(axis, angle)
    return Clip("cand", (Track(node, "rotation", [0.0, duration], np.stack([q, q])),))


def rest(node: int, duration: float = 1.0) -> Clip:
    return Clip("ref", (Track(node, "rotation", [0.0, duration], np.tile(quat.IDENTITY,
                                                                          (2, 1))),))


def chord_error(points: np.ndarray, axis: np.ndarray, angle: float) -> float:
    n = axis / np.linalg.norm(axis)
    return float(2.0 * np.sin(angle / 2.0) * np.linalg.norm(np.cross(points, n), axis=-1).max())


# ---------------------------------------------------------------------------- by hand
@pytest.mark.parametrize("angle", [1e-4, 1e-3, 0.01, 0.3])
def test_root_rotation_about_z_two_bone_chain(angle: float) -> None:
    length, shell = 0.5, 0.03
    err = clip_error(two_bone(length), rest(0), rotated(0, np.array([0.0, 0.0, 1.0]), angle),
                     shell=shell)
    root, child = err.vertex.max(axis=0)
    assert root == pytest.approx(2.0 * shell * np.sin(angle / 2.0), rel=1e-9)
    assert child == pytest.approx(2.0 * (length + shell) * np.sin(angle / 2.0), rel=1e-9)
    assert err.max == pytest.approx((length + shell) * angle, rel=angle ** 2 / 20 + 1e-9)
    assert err.worst()[1] == 1


@PROPERTY
@given(axis=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1),
       angle=st.floats(1e-5, 1.0), length=st.floats(0.01, 2.0), shell=st.floats(0.001, 0.1))
def test_root_rotation_any_axis(axis, angle: float, length: float, shell: float) -> None:
    n = np.asarray(axis, dtype=float)
    err = clip_error(two_bone(length), rest(0), rotated(0, n, angle), shell=shell)
    root, child = err.vertex.max(axis=0)
    eye = np.eye(3)
    assert root == pytest.approx(chord_error(shell * eye, n, angle), rel=1e-7, abs=1e-15)
    child_pts = np.array([0.0, length, 0.0]) + shell * eye
    assert child == pytest.approx(chord_error(child_pts, n, angle), rel=1e-7, abs=1e-15)


def test_child_rotation_does_not_move_the_root() -> None:
    err = clip_error(two_bone(0.5), rest(1), rotated(1, np.array([1.0, 0.0, 0.0]), 0.01),
                     shell=0.03)
    root, child = err.vertex.max(axis=0)
    assert root == 0.0
    assert child == pytest.approx(2 * 0.03 * np.sin(0.005), rel=1e-9)


def test_translation_error_is_the_offset() -> None:
    skel = two_bone(0.5)
    ref = Clip("ref", (Track(0, "translation", [0.0, 1.0], np.zeros((2, 3))),))
    cand = Clip("cand", (Track(0, "translation", [0.0, 1.0], np.tile([3e-4, 0.0, -4e-4],
                                                                       (2, 1))),))
    err = clip_error(skel, ref, cand, shell=0.03)
    assert np.allclose(err.vertex, 5e-4, rtol=1e-9)


@pytest.mark.parametrize("scale", [0.01, 100.0])
def test_armature_scale_does_not_change_world_error(scale: float) -> None:
    """Vertices sit at the shell distance in world units whatever the armature scale."""
    length, shell, angle = 0.5, 0.03, 0.002
    n = np.array([0.0, 0.0, 1.0])
    plain = clip_error(two_bone(length), rest(0), rotated(0, n, angle), shell=shell)
    scaled = clip_error(two_bone(length, scale), rest(1), rotated(1, n, angle), shell=shell)
    arm, root, child = scaled.vertex.max(axis=0)
    assert arm == 0.0
    assert root == pytest.approx(plain.vertex[:, 0].max(), rel=1e-9)
    assert child == pytest.approx(plain.vertex[:, 1].max(), rel=1e-9)
    assert child == pytest.approx(2 * (length + shell) * np.sin(angle / 2), rel=1e-9)


# ---------------------------------------------------------------------------- properties
def test_identical_clips_have_zero_error() -> None:
    skel, clip = chain_rig(8, 40, seed=3)
    err = clip_error(skel, clip, clip)
    assert err.max == 0.0 and err.max_weights == 0.0 and err.percentile(99) == 0.0
    same = clip.with_tracks(list(clip.tracks), name="copy")
    assert clip_error(skel, clip, same).max == 0.0


@PROPERTY
@given(bones=st.integers(1, 10), frames=st.integers(2, 40), seed=st.integers(0, 2**31 - 1),
       flip_seed=st.integers(0, 2**31 - 1))
def test_error_invariant_to_quaternion_signs(bones: int, frames: int, seed: int,
                                             flip_seed: int) -> None:
    skel, ref = chain_rig(bones, frames, seed)
    _, cand = chain_rig(bones, frames, seed + 1)  # a different clip on a same-sized rig
    rng = np.random.default_rng(flip_seed)

    def flipped(clip: Clip) -> Clip:
        tracks = []
        for tr in clip.tracks:
            if tr.path == "rotation":
                signs = np.where(rng.random(tr.key_count) < 0.5, -1.0, 1.0)
                tr = Track(tr.node, tr.path, tr.times, tr.values * signs[:, None])
            tracks.append(tr)
        return clip.with_tracks(tracks)

    assert clip_error(skel, ref, flipped(ref)).max <= 1e-12
    base = clip_error(skel, ref, cand)
    other = clip_error(skel, flipped(ref), flipped(cand))
    assert other.max == pytest.approx(base.max, rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(other.vertex, base.vertex, rtol=1e-9, atol=1e-12)


def test_measured_at_every_key_and_a_120_hz_grid() -> None:
    ref = Clip("ref", (Track(0, "rotation", [0.0, 0.013, 0.5], np.tile(quat.IDENTITY,
                                                                         (3, 1))),))
    cand = Clip("cand", (Track(0, "rotation", [0.0, 0.2567, 0.5], np.tile(quat.IDENTITY,
                                                                            (3, 1))),))
    t = measure_times(ref, cand)
    assert DEFAULT_RATE == 120.0
    assert {0.0, 0.013, 0.2567, 0.5} <= set(t.tolist())
    assert np.all(np.isin(np.round(np.arange(61) / 120.0, 12), np.round(t, 12)))
    assert np.all(np.diff(t) > 0)
    err = clip_error(two_bone(0.5), ref, cand)
    assert set(err.times.tolist()) == set(t.tolist())


def test_error_between_keys_is_seen() -> None:
    """Same keys, different interpolation: the 120 Hz grid sees the mid-segment error."""
    q = quat.from_axis_angle([0.0, 0.0, 1.0], np.array([0.0, 1.0]))
    lin = Clip("lin", (Track(0, "rotation", [0.0, 1.0], q, "LINEAR"),))
    step = Clip("step", (Track(0, "rotation", [0.0, 1.0], q, "STEP"),))
    err = clip_error(two_bone(0.5), lin, step, shell=0.03)
    assert err.max == pytest.approx(2 * 0.53 * np.sin(0.5 * (1.0 - 1 / 120) / 1.0), rel=1e-6)


def test_weights_error_against_default_weights() -> None:
    times = np.array([0.0, 1.0])
    ref = Clip("ref", (Track(2, "weights", times, np.array([[0.5, 0.0], [1.0, 0.25]])),))
    empty = Clip("empty", ())
    defaults = (None, None, (0.25, 0.25))
    err = weights_error(ref, empty, times, defaults)
    assert err.tolist() == [0.25, 0.75]
    assert weights_error(ref, empty, times).tolist() == [0.5, 1.0]  # zeros without defaults
    assert weights_error(ref, ref, times).tolist() == [0.0, 0.0]


def test_bones_restriction() -> None:
    err = clip_error(two_bone(0.5), rest(0), rotated(0, np.array([0.0, 0.0, 1.0]), 0.01),
                     bones=np.array([0]))
    assert err.vertex.shape[1] == 1
    assert err.max == pytest.approx(2 * 0.03 * np.sin(0.005), rel=1e-9)


def test_trial_measure_matches_exact() -> None:
    skel, ref = chain_rig(6, 30, seed=9)
    _, cand = chain_rig(6, 30, seed=10)
    times = measure_times(ref, cand)
    shell = ShellReference(skel, ref, 0.03, times)
    exact = shell.error(cand)
    trial1 = shell.error(cand, exact=False)
    trial2 = shell.error(cand, exact=False)  # from the float32 cache
    assert exact.max == pytest.approx(clip_error(skel, ref, cand).max, rel=1e-12)
    np.testing.assert_allclose(trial2.vertex, exact.vertex, atol=1e-6)
    np.testing.assert_allclose(trial1.vertex, exact.vertex, atol=1e-6)


def test_trial_measurements_of_candidates_sharing_tracks() -> None:
    """Trials keep each candidate track's samples: a second candidate that shares some tracks
    with the first and replaces others is measured as if from scratch."""
    skel, ref = chain_rig(6, 30, seed=9)
    _, cand = chain_rig(6, 30, seed=10)
    mixed = cand.with_tracks([*ref.tracks[:3], *cand.tracks[3:]])
    times = measure_times(ref, cand)
    shell = ShellReference(skel, ref, 0.03, times)
    for clip in (cand, mixed, cand, ref):
        trial = shell.error(clip, exact=False)
        np.testing.assert_allclose(trial.vertex, clip_error(skel, ref, clip, times=times).vertex,
                                   atol=1e-6)


needs_numba = pytest.mark.skipif(not _distance_kernel.AVAILABLE, reason="numba not installed")


@needs_numba
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), frames=st.integers(1, 5), bones=st.integers(1, 6),
       single=st.booleans())
def test_compiled_distance_equals_numpy_bit_for_bit(seed: int, frames: int, bones: int,
                                                    single: bool) -> None:
    """The fused kernel gives the numpy form's values exactly, with float64 references and
    with the float32 ones a trial cache keeps; a NaN anywhere in a bone's vertices stays NaN."""
    rng = np.random.default_rng(seed)
    world = rng.normal(size=(frames, bones, 4, 4)) * 10.0 ** rng.integers(-3, 3)
    offsets = rng.normal(size=(frames, bones, 3))
    ref = rng.normal(size=(frames, bones, 3, 3))
    if single:
        offsets, ref = offsets.astype(np.float32), ref.astype(np.float32)
    if rng.random() < 0.3:
        world[rng.integers(frames), rng.integers(bones), rng.integers(3), 3] = np.nan
    expected = np.linalg.norm(transform_points(world, offsets) - ref, axis=-1).max(axis=-1)
    np.testing.assert_array_equal(_distance_kernel.largest_distance(world, offsets, ref),
                                  expected)
    some = np.flatnonzero(rng.random(bones) < 0.5)
    out = np.full((frames, bones), -1.0)
    _distance_kernel.largest_distance(world, offsets, ref, some, out=out)
    np.testing.assert_array_equal(out[:, some], expected[:, some])
    assert (np.delete(out, some, axis=1) == -1.0).all()


@needs_numba
def test_compiled_incremental_trials_equal_fresh_ones() -> None:
    """On the compiled kernels, a trial after others (only the changed bones recomputed in
    place) measures bit for bit what a fresh reference's first trial does; and the compiled
    measure agrees with the numpy one to rounding."""
    skel, ref = chain_rig(6, 30, seed=9)
    _, cand = chain_rig(6, 30, seed=10)
    mixed = cand.with_tracks([*ref.tracks[:3], *cand.tracks[3:]])
    times = measure_times(ref, cand)
    fast = ShellReference(skel, ref, 0.03, times, compiled=True)
    for clip in (cand, mixed, cand, ref, mixed):
        fresh = ShellReference(skel, ref, 0.03, times, compiled=True)
        fresh._cache = dict(fast._cache)  # the float32 reference later trials measure against
        np.testing.assert_array_equal(fast.error(clip, exact=False).vertex,
                                      fresh.error(clip, exact=False).vertex)
        plain = clip_error(skel, ref, clip, times=times)
        np.testing.assert_allclose(fast.error(clip).vertex, plain.vertex, rtol=0, atol=1e-12)
