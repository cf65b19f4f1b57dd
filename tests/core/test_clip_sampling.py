"""Sampling tracks and clips exactly as the glTF 2.0 spec defines.

The InterpolationTest part reads the key arrays straight from the file (JSON + .bin, numpy) and
evaluates the spec's equations here, one time at a time in plain Python, independently of
animtool's vectorised sampler. The equations (glTF 2.0, "Animations" and Appendix C):

- ``t_k <= t < t_{k+1}``, ``td = t_{k+1} - t_k``, ``u = (t - t_k) / td``; before the first key
  and after the last the key's value is held;
- STEP: ``v_k``;
- LINEAR (translation, scale, weights): ``(1 - u) v_k + u v_{k+1}``;
- LINEAR rotation (spherical): ``d = v_k . v_{k+1}``, ``a = acos(|d|)``, ``s = d / |d|``,
  ``v = sin(a (1 - u)) / sin(a) v_k + s sin(a u) / sin(a) v_{k+1}``;
- CUBICSPLINE: ``(2u^3 - 3u^2 + 1) v_k + td (u^3 - 2u^2 + u) b_k + (-2u^3 + 3u^2) v_{k+1}
  + td (u^3 - u^2) a_{k+1}`` with ``a`` the in-tangents and ``b`` the out-tangents; rotations
  are normalised afterwards.

animtool also normalises LINEAR rotations (its documented choice; the spec assumes unit keys,
and the file's float32 keys are unit to ~1e-7), so the spec's slerp result is normalised here
before comparing, strictly between keys (at a key both give the stored value).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from core.core_helpers import (
    PROP,
    assert_quat_close,
    asset_path,
    read_document,
    read_float_accessor,
    unit,
)
from hypothesis import given, settings
from hypothesis import strategies as st

import animtool
from animtool.core import quat
from animtool.core.clip import (
    Clip,
    Track,
    bake_tracks,
    sample_track,
    sample_tracks,
    uniform_times,
)
from animtool.core.skeleton import Skeleton

INTERPOLATION_TEST = "InterpolationTest/interpolation_test.gltf"

# the 9 animations, in file order: (name, declared sampler interpolation, path). The shared copy
# declares CUBICSPLINE (with zero tangents) for "Linear Scale"; the test follows the declaration.
ANIMATIONS = [
    ("Step Scale", "STEP", "scale"),
    ("Linear Scale", "CUBICSPLINE", "scale"),
    ("CubicSpline Scale", "CUBICSPLINE", "scale"),
    ("Step Rotation", "STEP", "rotation"),
    ("CubicSpline Rotation", "CUBICSPLINE", "rotation"),
    ("Linear Rotation", "LINEAR", "rotation"),
    ("Step Translation", "STEP", "translation"),
    ("CubicSpline Translation", "CUBICSPLINE", "translation"),
    ("Linear Translation", "LINEAR", "translation"),
]


# ------------------------------------------------------------------------- the spec, by hand
def spec_slerp(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    d = float(np.dot(a, b))
    ang = math.acos(min(abs(d), 1.0))
    s = 1.0 if d >= 0 else -1.0
    if math.sin(ang) < 1e-12:  # identical keys (up to sign): the limit of the formula
        return (1.0 - u) * a + s * u * b
    return math.sin(ang * (1.0 - u)) / math.sin(ang) * a + s * math.sin(ang * u) / math.sin(ang) * b


def spec_sample(keys: np.ndarray, raw: np.ndarray, interpolation: str, path: str,
                t: float) -> np.ndarray:
    """One time. ``raw`` is the output accessor as stored: (K, C), or (3K, C) for CUBICSPLINE."""
    n = len(keys)
    if interpolation == "CUBICSPLINE":
        a_in, v, b_out = raw[0::3], raw[1::3], raw[2::3]
    else:
        v = raw
    if t <= keys[0] or n == 1:
        out = v[0].copy()
    elif t >= keys[-1]:
        out = v[-1].copy()
    else:
        k = max(j for j in range(n) if keys[j] <= t)
        td = keys[k + 1] - keys[k]
        u = (t - keys[k]) / td
        if interpolation == "STEP":
            out = v[k].copy()
        elif interpolation == "LINEAR":
            if path == "rotation":
                out = spec_slerp(v[k], v[k + 1], u)
                if u > 0.0:  # at u = 0 the formula gives the stored key, and so does animtool
                    out = out / np.linalg.norm(out)
            else:
                out = (1.0 - u) * v[k] + u * v[k + 1]
        else:
            u2, u3 = u * u, u * u * u
            out = ((2 * u3 - 3 * u2 + 1) * v[k] + td * (u3 - 2 * u2 + u) * b_out[k]
                   + (-2 * u3 + 3 * u2) * v[k + 1] + td * (u3 - u2) * a_in[k + 1])
    if interpolation == "CUBICSPLINE" and path == "rotation":
        out = out / np.linalg.norm(out)
    return out


def probe_times(keys: np.ndarray) -> np.ndarray:
    """Key times, midpoints, quarter points, before the first key and after the last."""
    a, b = keys[:-1], keys[1:]
    inner = [a + f * (b - a) for f in (0.25, 0.5, 0.75)]
    outside = [keys[0] - 1.0, keys[0] - 1e-3, keys[-1] + 1e-3, keys[-1] + 10.0]
    return np.concatenate([keys, *inner, outside])


@pytest.fixture(scope="module")
def interpolation_test():
    path = asset_path(INTERPOLATION_TEST)
    doc, buffers = read_document(path)
    return doc, buffers, animtool.load(path)


def test_interpolation_test_layout(interpolation_test):
    doc, _, asset = interpolation_test
    assert [c.name for c in asset.clips] == [name for name, _, _ in ANIMATIONS]
    for (name, interp, path), anim in zip(ANIMATIONS, doc["animations"], strict=True):
        assert anim["name"] == name
        assert anim["samplers"][0].get("interpolation", "LINEAR") == interp
        assert anim["channels"][0]["target"]["path"] == path


@pytest.mark.parametrize("index", range(len(ANIMATIONS)), ids=[a[0] for a in ANIMATIONS])
def test_interpolation_test_matches_the_spec(interpolation_test, index):
    doc, buffers, asset = interpolation_test
    name, interp, path = ANIMATIONS[index]
    anim = doc["animations"][index]
    sampler = anim["samplers"][anim["channels"][0]["sampler"]]
    keys = read_float_accessor(doc, buffers, sampler["input"])[:, 0]
    raw = read_float_accessor(doc, buffers, sampler["output"])
    (track,) = asset.clips[index].tracks
    assert track.node == anim["channels"][0]["target"]["node"]
    assert (track.path, track.interpolation) == (path, interp)
    np.testing.assert_array_equal(track.times, keys)

    times = probe_times(keys)
    expected = np.stack([spec_sample(keys, raw, interp, path, float(t)) for t in times])
    got = track.sample(times)
    assert got.shape == expected.shape
    scale = float(np.abs(raw).max())
    if interp == "STEP":
        np.testing.assert_array_equal(got, expected)
    elif interp == "LINEAR" and path == "rotation":
        assert_quat_close(got, expected, atol=1e-9, msg=name)
    else:  # lerp and the Hermite spline: a few roundings apart at most
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * scale, err_msg=name)
    # at the key times the stored key values come back bit for bit
    k = len(keys)
    key_values = raw[1::3] if interp == "CUBICSPLINE" else raw
    if interp == "CUBICSPLINE" and path == "rotation":
        key_values = quat.normalize(key_values)
    np.testing.assert_array_equal(got[:k], key_values)


def test_interpolation_test_clip_sample_on_the_scene(interpolation_test):
    """Clip.sample over the whole node tree: the animated channel from the track, every other
    channel of every node at its rest value."""
    _, _, asset = interpolation_test
    scene = asset.scene
    for clip in asset.clips:
        (track,) = clip.tracks
        times = probe_times(track.times)
        pose = clip.sample(scene, times)
        bone = scene.bone_of_node(track.node)
        arrays = {"translation": pose.translation, "rotation": pose.rotation,
                  "scale": pose.scale}
        rest = {"translation": scene.rest_translation, "rotation": scene.rest_rotation,
                "scale": scene.rest_scale}
        for p, arr in arrays.items():
            want = np.repeat(rest[p][None], len(times), axis=0)
            if p == track.path:
                want[:, bone] = track.sample(times)
            np.testing.assert_array_equal(arr, want, err_msg=f"{clip.name} {p}")


# ------------------------------------------------------------------------- synthetic tracks
def make_track(path="translation", interpolation="LINEAR", times=(0.0, 1.0, 3.0), seed=0,
               width=None) -> Track:
    rng = np.random.default_rng(seed)
    c = width or {"translation": 3, "rotation": 4, "scale": 3, "weights": 2}[path]
    k = len(times)
    shape = (k, 3, c) if interpolation == "CUBICSPLINE" else (k, c)
    values = rng.normal(size=shape)
    if path == "rotation":
        if interpolation == "CUBICSPLINE":
            values[:, 1] = unit(values[:, 1])
        else:
            values = unit(values)
    return Track(node=0, path=path, times=np.asarray(times, float), values=values,
                 interpolation=interpolation)


INTERPS = ["STEP", "LINEAR", "CUBICSPLINE"]
PATHS = ["translation", "rotation", "scale", "weights"]


@pytest.mark.parametrize("interp", INTERPS)
@pytest.mark.parametrize("path", PATHS)
def test_clamped_outside_the_key_range(interp, path):
    tr = make_track(path, interp, times=(0.5, 1.0, 2.0))
    got = tr.sample([-10.0, 0.0, 0.5 - 1e-12, 0.5, 2.0, 2.0 + 1e-12, 100.0])
    first, last = tr.key_values[0], tr.key_values[-1]
    if interp == "CUBICSPLINE" and path == "rotation":
        first, last = quat.normalize(first), quat.normalize(last)
    np.testing.assert_array_equal(got[:4], np.tile(first, (4, 1)))
    np.testing.assert_array_equal(got[4:], np.tile(last, (3, 1)))


@pytest.mark.parametrize("interp", INTERPS)
@pytest.mark.parametrize("path", PATHS)
def test_single_key_holds_everywhere(interp, path):
    tr = make_track(path, interp, times=(0.7,))
    got = tr.sample([-1.0, 0.0, 0.7, 5.0])
    want = tr.key_values[0]
    if interp == "CUBICSPLINE" and path == "rotation":
        want = quat.normalize(want)
    np.testing.assert_array_equal(got, np.tile(want, (4, 1)))
    assert tr.start == tr.end == 0.7


@st.composite
def tracks(draw):
    k = draw(st.integers(2, 8))
    times = np.sort(np.asarray(draw(st.lists(st.floats(-10, 10), min_size=k, max_size=k,
                                             unique=True))))
    path = draw(st.sampled_from(PATHS))
    interp = draw(st.sampled_from(INTERPS))
    width = draw(st.integers(1, 5)) if path == "weights" else None
    return make_track(path, interp, times=tuple(times), seed=draw(st.integers(0, 2**32 - 1)),
                      width=width)


@PROP
@given(tracks())
def test_key_times_return_the_exact_key_values(tr):
    got = tr.sample(tr.times)
    want = tr.key_values
    if tr.interpolation == "CUBICSPLINE" and tr.path == "rotation":
        want = quat.normalize(want)
    np.testing.assert_array_equal(got, want)  # bit for bit, not approximately


@PROP
@given(tracks(), st.lists(st.floats(-20, 20), min_size=1, max_size=10))
def test_sample_matches_the_spec_anywhere(tr, times):
    raw = tr.values.reshape(-1, tr.width)  # CUBICSPLINE (K, 3, C) -> the accessor's (3K, C)
    expected = np.stack([spec_sample(tr.times, raw, tr.interpolation, tr.path, t)
                         for t in times])
    got = tr.sample(times)
    if tr.path == "rotation" and tr.interpolation == "LINEAR":
        assert_quat_close(got, expected, atol=1e-9)
    else:
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10)


def test_weights_tracks_sample_per_component():
    times = np.array([0.0, 1.0, 2.0])
    values = np.array([[0.0, 1.0, 0.5], [1.0, 0.0, 0.5], [0.0, 0.0, 1.0]])
    lin = Track(node=3, path="weights", times=times, values=values)
    assert lin.width == 3 and lin.key_count == 3
    np.testing.assert_allclose(lin.sample([0.25, 1.5]), [[0.25, 0.75, 0.5], [0.5, 0.0, 0.75]],
                               atol=1e-15)
    step = Track(node=3, path="weights", times=times, values=values, interpolation="STEP")
    np.testing.assert_array_equal(step.sample([0.99, 1.0, 1.01]), values[[0, 1, 1]])
    cubic_values = np.stack([np.zeros_like(values), values, np.zeros_like(values)], axis=1)
    cubic = Track(node=3, path="weights", times=times, values=cubic_values,
                  interpolation="CUBICSPLINE")
    np.testing.assert_allclose(cubic.sample([0.5]), [[0.5, 0.5, 0.5]], atol=1e-15)
    np.testing.assert_array_equal(cubic.key_values, values)


def test_linear_rotation_takes_the_short_way():
    a = quat.IDENTITY
    b = -quat.from_axis_angle([0, 0, 1], math.pi / 2)  # same rotation as +b, far hemisphere
    tr = Track(node=0, path="rotation", times=[0.0, 1.0], values=np.stack([a, b]))
    assert_quat_close(tr.sample([0.5])[0], quat.from_axis_angle([0, 0, 1], math.pi / 4),
                      atol=1e-15)


@pytest.mark.parametrize("interp", INTERPS)
@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("times", [(0.0, 1.0, 1.0, 2.0), (0.0, 0.0, 1.0), (0.0, 1.0, 1.0),
                                   (1.0, 1.0, 1.0)])
def test_duplicate_key_times_do_not_produce_nan(interp, path, times):
    tr = make_track(path, interp, times=times, seed=3)
    probe = np.concatenate([np.linspace(-1.0, 3.0, 41), [1.0 - 1e-12, 1.0 + 1e-12]])
    with np.errstate(divide="raise", invalid="raise"):
        got = tr.sample(probe)
    assert np.all(np.isfinite(got))
    vals = tr.key_values
    if interp == "CUBICSPLINE" and path == "rotation":
        vals = quat.normalize(vals)
    if times == (0.0, 1.0, 1.0, 2.0):
        # a jump at t = 1: left of it the first segment ends at key 1, from t = 1 on key 2 holds
        at_one = tr.sample([1.0])[0]
        assert np.array_equal(at_one, vals[2]) or np.array_equal(at_one, vals[1])
        close = assert_quat_close if path == "rotation" else np.testing.assert_allclose
        if interp != "STEP":
            close(tr.sample([1.0 - 1e-9])[0], vals[1], atol=1e-7)
        close(tr.sample([1.0 + 1e-9])[0], vals[2], atol=1e-7)


# ------------------------------------------------------------------------- validation
def test_track_validation_messages():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"Expected values of shape \(4, 3, C\) for CUBICSPLINE, "
                                         r"got \(4, 3\)"):
        Track(node=0, path="translation", times=t, values=np.zeros((4, 3)),
              interpolation="CUBICSPLINE")
    with pytest.raises(ValueError, match=r"Expected CUBICSPLINE values of shape \(4, 3, C\), "
                                         r"got \(4, 2, 3\)"):
        Track(node=0, path="translation", times=t, values=np.zeros((4, 2, 3)),
              interpolation="CUBICSPLINE")
    with pytest.raises(ValueError, match=r"Expected values of shape \(4, 3, C\) for CUBICSPLINE, "
                                         r"got \(12, 3\)"):  # the flat accessor layout
        Track(node=0, path="translation", times=t, values=np.zeros((12, 3)),
              interpolation="CUBICSPLINE")
    with pytest.raises(ValueError, match=r"Expected values of shape \(4, C\) for LINEAR, "
                                         r"got \(4, 3, 3\)"):
        Track(node=0, path="translation", times=t, values=np.zeros((4, 3, 3)))
    with pytest.raises(ValueError, match=r"Expected values of shape \(4, C\) for STEP, "
                                         r"got \(3, 3\)"):
        Track(node=0, path="scale", times=t, values=np.zeros((3, 3)), interpolation="STEP")
    with pytest.raises(ValueError, match=r"Expected 4 components for rotation, got 3"):
        Track(node=0, path="rotation", times=t, values=np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"Expected 3 components for scale, got 4"):
        Track(node=0, path="scale", times=t, values=np.zeros((4, 3, 4)),
              interpolation="CUBICSPLINE")
    with pytest.raises(ValueError, match=r"Expected path in .*got 'position'"):
        Track(node=0, path="position", times=t, values=np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"Expected interpolation in .*got 'linear'"):
        Track(node=0, path="scale", times=t, values=np.zeros((4, 3)), interpolation="linear")
    with pytest.raises(ValueError, match=r"Expected at least one key, got 0"):
        Track(node=0, path="scale", times=[], values=np.zeros((0, 3)))


@pytest.mark.parametrize("times", [[0.0, 2.0, 1.0], [0.0, np.nan, 2.0], [0.0, 1.0, np.inf]],
                         ids=["decreasing", "nan", "inf"])
def test_track_rejects_unusable_key_times(times):
    """The docstring requires increasing key times and the sampler relies on it (searchsorted):
    a Track built with decreasing or non-finite times must be refused (DESIGN 6: messages say
    what was expected and what was found), not sampled into silently wrong values. The glTF
    reader checks this for files, but passes build Tracks directly."""
    with pytest.raises(ValueError, match=r"Expected .*key times"):
        Track(node=0, path="translation", times=times, values=np.zeros((3, 3)))


def test_track_arrays_are_read_only_copies():
    times = np.array([0.0, 1.0])
    values = np.zeros((2, 3))
    tr = Track(node=0, path="translation", times=times, values=values)
    times[0] = 5.0
    values[0, 0] = 5.0
    assert tr.times[0] == 0.0 and tr.values[0, 0] == 0.0
    with pytest.raises(ValueError):
        tr.values[0, 0] = 1.0
    with pytest.raises(ValueError):
        tr.times[0] = 1.0


def test_sample_track_function_and_output_shape():
    tr = make_track("translation", "LINEAR")
    np.testing.assert_array_equal(
        sample_track(tr.times, tr.values, "LINEAR", "translation", [0.5, 2.0]),
        tr.sample([0.5, 2.0]))
    assert tr.sample(0.5).shape == (1, 3)
    assert tr.sample(np.zeros((2, 3))).shape == (6, 3)


# ------------------------------------------------------------------------- clips
def small_skeleton() -> Skeleton:
    rng = np.random.default_rng(9)
    return Skeleton(
        names=("root", "spine", "head"),
        parents=np.array([-1, 0, 1]),
        nodes=np.array([10, 11, 12]),
        rest_translation=rng.normal(size=(3, 3)),
        rest_rotation=unit(rng.normal(size=(3, 4))),
        rest_scale=rng.uniform(0.5, 2.0, (3, 3)),
    )


def test_clip_sample_rest_values_for_unanimated_channels():
    sk = small_skeleton()
    move = Track(node=11, path="translation", times=[0.0, 1.0], values=[[0, 0, 0], [2, 4, 6.0]])
    turn = make_track("rotation", "LINEAR", times=(0.0, 2.0))
    turn = Track(node=12, path="rotation", times=turn.times, values=turn.values)
    morph = Track(node=10, path="weights", times=[0.0, 1.0], values=[[0.0], [1.0]])
    elsewhere = Track(node=99, path="scale", times=[0.0, 1.0], values=[[1, 1, 1], [2, 2, 2.0]])
    clip = Clip("test", (move, turn, morph, elsewhere))
    times = np.array([-1.0, 0.0, 0.5, 1.5, 3.0])
    pose = clip.sample(sk, times)
    assert pose.frame_count == 5
    assert pose.translation.shape == (5, 3, 3)
    assert pose.rotation.shape == (5, 3, 4)
    assert pose.scale.shape == (5, 3, 3)
    np.testing.assert_array_equal(pose.translation[:, 1], move.sample(times))
    np.testing.assert_array_equal(pose.rotation[:, 2], turn.sample(times))
    for bone in (0, 2):
        np.testing.assert_array_equal(pose.translation[:, bone],
                                      np.tile(sk.rest_translation[bone], (5, 1)))
    for bone in (0, 1):
        np.testing.assert_array_equal(pose.rotation[:, bone],
                                      np.tile(sk.rest_rotation[bone], (5, 1)))
    np.testing.assert_array_equal(pose.scale, np.tile(sk.rest_scale, (5, 1, 1)))
    pose.translation[0, 0, 0] = 123.0  # the pose is the caller's own array
    assert sk.rest_translation[0, 0] != 123.0


def test_empty_clip_samples_the_rest_pose():
    sk = small_skeleton()
    clip = Clip("empty", ())
    pose = clip.sample(sk, [0.0, 1.0])
    np.testing.assert_array_equal(pose.rotation, np.tile(sk.rest_rotation, (2, 1, 1)))
    assert clip.start == clip.end == clip.duration == 0.0
    assert clip.key_times().shape == (0,)


def test_clip_queries():
    a = Track(node=1, path="translation", times=[0.5, 1.0], values=np.zeros((2, 3)))
    b = Track(node=2, path="rotation", times=[0.0, 1.0, 2.5], values=np.tile(quat.IDENTITY, (3, 1)))
    clip = Clip("c", [a, b])
    assert isinstance(clip.tracks, tuple)
    assert (clip.start, clip.end, clip.duration) == (0.0, 2.5, 2.5)
    np.testing.assert_array_equal(clip.key_times(), [0.0, 0.5, 1.0, 2.5])
    assert clip.track(2, "rotation") is b
    assert clip.track(2, "translation") is None
    assert clip.nodes() == {1, 2}
    renamed = clip.with_tracks([a], name="d")
    assert renamed.name == "d" and renamed.tracks == (a,)
    assert clip.with_tracks([b]).name == "c"


def test_uniform_times():
    t = uniform_times(0.0, 1.0, 30.0)
    assert len(t) == 31 and t[0] == 0.0 and t[-1] == pytest.approx(1.0, abs=1e-12)
    t = uniform_times(0.25, 1.0, 4.0)
    np.testing.assert_allclose(t, [0.25, 0.5, 0.75, 1.0])
    t = uniform_times(0.0, 1.1, 2.0)  # end off the grid is appended
    np.testing.assert_allclose(t, [0.0, 0.5, 1.0, 1.1])
    np.testing.assert_array_equal(uniform_times(2.0, 2.0, 30.0), [2.0])


def test_bake_tracks_round_trips_at_the_bake_times():
    sk = small_skeleton()
    turn = make_track("rotation", "LINEAR", times=(0.0, 0.5, 2.0), seed=4)
    clip = Clip("c", (Track(node=12, path="rotation", times=turn.times, values=turn.values),))
    times = uniform_times(0.0, 2.0, 10.0)
    pose = clip.sample(sk, times)
    baked = Clip("baked", tuple(bake_tracks(sk, times, pose)))
    assert len(baked.tracks) == 9
    again = baked.sample(sk, times)
    np.testing.assert_array_equal(again.translation, pose.translation)
    np.testing.assert_array_equal(again.scale, pose.scale)
    assert_quat_close(again.rotation, pose.rotation, atol=0.0)
    for tr in baked.tracks:
        if tr.path == "rotation":
            assert np.all(np.sum(tr.values[1:] * tr.values[:-1], axis=-1) >= 0)


def test_real_clip_sample_agrees_with_its_tracks():
    path = asset_path("Fox.glb")
    asset = animtool.load(path)
    sk = asset.skeletons[0]
    for clip in asset.clips:
        times = np.concatenate([clip.key_times(), uniform_times(clip.start, clip.end, 37.0)])
        pose = clip.sample(sk, times)
        arrays = {"translation": pose.translation, "rotation": pose.rotation,
                  "scale": pose.scale}
        for tr in clip.tracks:
            bone = sk.bone_of_node(tr.node)
            assert bone is not None
            np.testing.assert_array_equal(arrays[tr.path][:, bone], tr.sample(times))
        assert np.all(np.isfinite(pose.rotation))


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6))
@settings(max_examples=60, deadline=None)
def test_sample_tracks_equals_each_track_sampled(seed: int, n: int) -> None:
    """The batched sampler gives each track's own samples bit for bit: LINEAR rotations and
    translations of 1-30 keys (with repeated key times), STEP and CUBICSPLINE among them,
    at times before, between, on and after the keys."""
    rng = np.random.default_rng(seed)
    tracks = []
    for j in range(n):
        k = int(rng.integers(1, 30))
        times = np.sort(np.round(rng.uniform(0, 2, k), 1 if j % 2 else 6))
        path = ("rotation", "translation")[int(rng.integers(0, 2))]
        interp = ("LINEAR", "LINEAR", "STEP", "CUBICSPLINE")[int(rng.integers(0, 4))]
        width = 4 if path == "rotation" else 3
        shape = (k, 3, width) if interp == "CUBICSPLINE" else (k, width)
        values = rng.normal(size=shape)
        if path == "rotation":
            values = values / np.linalg.norm(values, axis=-1, keepdims=True)
        tracks.append(Track(j, path, times, values, interp))
    at = np.concatenate([rng.uniform(-0.5, 2.5, 40), tracks[0].times])
    for tr, got in zip(tracks, sample_tracks(tracks, at), strict=True):
        np.testing.assert_array_equal(got, tr.sample(at))
