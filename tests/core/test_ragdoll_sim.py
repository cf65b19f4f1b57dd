"""core.ragdoll_sim: the MuJoCo fall against hand-computed physics, determinism, the splice."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from animtool.core import quat
from animtool.core.clip import Clip, Pose, Track
from animtool.core.ragdoll import GRAVITY, build_model
from animtool.core.ragdoll_sim import (
    INSTALL_HINT,
    PhysicsUnavailable,
    fall_pose,
    require_mujoco,
    simulate,
    splice_clip,
)
from animtool.core.skeleton import Skeleton

pytest.importorskip("mujoco")


def _thrown() -> tuple[Skeleton, Clip]:
    """One bone (a sphere) thrown: the clip lifts it from 0.1 m to 2.1 m over 1 s and moves it
    0.5 m along +X, so at 1 s it flies at (0.5, 2.0, 0) m/s."""
    sk = Skeleton(("ball",), np.array([-1]), np.array([0]), np.zeros((1, 3)),
                  np.array([[0.0, 0.0, 0.0, 1.0]]), np.ones((1, 3)))
    times = np.array([0.0, 1.0])
    tr = Track(0, "translation", times, np.array([[0.0, 0.1, 0.0], [0.5, 2.1, 0.0]]))
    return sk, Clip("Throw", (tr,))


def _fly(sk: Skeleton, clip: Clip, rate: float = 60.0, duration: float = 0.5):
    model = build_model(sk, clip, 1.0, [clip], total_mass=2.0)
    pose = clip.sample(sk, [1.0 - 1.0 / rate, 1.0])
    w = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    return model, simulate(model, w[0], w[1], 1.0, rate, duration), pose, w


def test_a_thrown_body_follows_the_parabola() -> None:
    sk, clip = _thrown()
    model, fall, _, _ = _fly(sk, clip)
    t = fall.times - 1.0
    expect_y = 2.1 + 2.0 * t - 0.5 * GRAVITY * t * t
    expect_x = 0.5 + 0.5 * t
    i = model.body_of_bone(0)
    # semi-implicit Euler: the height lags the parabola by g dt t / 2 (dt the step)
    lag = 0.5 * GRAVITY * fall.timestep * t
    assert np.abs(fall.positions[:, i, 1] - (expect_y - lag)).max() < 1e-6
    assert np.abs(fall.positions[:, i, 0] - expect_x).max() < 1e-6
    ke = 0.5 * 2.0 * ((0.5 ** 2) + (2.0 - GRAVITY * t) ** 2)
    assert np.allclose(fall.kinetic, ke, rtol=2e-3)
    assert fall.contacts.max() == 0 and fall.rest_time is None


def test_it_lands_on_the_ground_and_rests() -> None:
    sk, clip = _thrown()
    model = build_model(sk, clip, 1.0, [clip], total_mass=2.0)
    pose = clip.sample(sk, [1.0 - 1 / 60, 1.0])
    w = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    fall = simulate(model, w[0], w[1], 1.0, 60.0)
    r = model.bodies[0].radius
    assert math.isclose(model.ground, 0.1 - r, abs_tol=1e-12)
    bottom = fall.positions[:, 0, 1] - r
    assert bottom.min() >= model.ground - 0.01 * model.rig_height - 1e-3
    assert fall.rest_time is not None and fall.first_contact
    assert fall.kinetic[-1] < 0.01 * fall.kinetic.max()


def test_deterministic() -> None:
    sk, clip = _thrown()
    a = _fly(sk, clip)[1]
    b = _fly(sk, clip)[1]
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.rotations,
                                                                      b.rotations)
    assert a.model_xml == b.model_xml


def test_bake_and_splice_keep_the_source_before_the_hand_off() -> None:
    sk, clip = _thrown()
    model, fall, pose, w = _fly(sk, clip, duration=0.2)
    handoff = Pose(pose.translation[1:], pose.rotation[1:], pose.scale[1:])
    baked = fall_pose(model, fall, handoff, w[1])
    assert np.array_equal(baked.translation[0], handoff.translation[0])
    new = splice_clip(clip, sk, 1.0, fall.times, baked, "Fly", 60.0)
    tr = new.track(0, "translation")
    assert tr is not None and tr.interpolation == "LINEAR"
    assert np.array_equal(tr.times[:2], [0.0, 1.0])
    assert np.array_equal(tr.values[:2], clip.tracks[0].values)
    assert np.allclose(tr.values[2:], fall.positions[1:, 0])


def test_splice_resamples_step_tracks_and_stops_other_nodes() -> None:
    sk, clip = _thrown()
    step = Track(0, "rotation", np.array([0.0, 0.5]),
                 quat.from_axis_angle(np.array([[0.0, 1, 0], [0, 1, 0]]), np.array([0, 1.0])),
                 "STEP")
    prop = Track(7, "translation", np.array([0.0, 2.0]), np.array([[0.0, 0, 0], [2, 0, 0]]))
    src = Clip("Mixed", (*clip.tracks, step, prop))
    f = 4
    times = 1.0 + np.arange(f) / 60.0
    pose = src.sample(sk, np.full(f, 1.0))
    new = splice_clip(src, sk, 1.0, times, pose, "Out", 60.0)
    rot = new.track(0, "rotation")
    t = np.linspace(0, 0.99, 50)
    assert rot.interpolation == "LINEAR"
    assert np.allclose(np.abs(np.sum(rot.sample(t[t < 0.5 - 1 / 60]) * step.sample(
        t[t < 0.5 - 1 / 60]), axis=1)), 1.0)
    moved = new.track(7, "translation")
    assert moved.end == 1.0 and np.allclose(moved.values[-1], [1.0, 0, 0])


def test_require_mujoco_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    assert require_mujoco().__name__ == "mujoco"
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(PhysicsUnavailable, match=r"physics extra"):
        require_mujoco()
    assert INSTALL_HINT == "install the physics extra: pip install 'animtool[physics]'"
