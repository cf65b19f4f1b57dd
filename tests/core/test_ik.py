"""Properties of animtool.core.ik: CCD and two-bone reach, limits, poles, softening, continuity.

Random chains are 2-4 joints with offsets 0.05-1 units long in any direction; reachable targets
are the effector of another random pose, so they are reachable by construction.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from animtool.core import ik, quat
from animtool.synth import humanoid_skeleton, walk_clip

PROP = settings(max_examples=120, deadline=None)
FRAMES = 6  # frames per example: every property holds for a batch, vectorised
REACH = 1e-4  # of chain length: the bound on the residual of reachable targets


# ---------------------------------------------------------------------------- strategies
def _unit_rows(a: np.ndarray) -> np.ndarray:
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


coords = st.floats(-1.0, 1.0, allow_nan=False, width=64)


def _away_from_zero(a: np.ndarray, min_norm: float) -> np.ndarray:
    """Rows shorter than ``min_norm`` get 1 added to their last component (no filtering)."""
    short = np.linalg.norm(a, axis=-1) < min_norm
    a = a.copy()
    a[..., -1] += np.where(short, 1.0 + min_norm, 0.0)
    return a


@st.composite
def chains(draw, min_joints: int = 2, max_joints: int = 4):
    """``(offsets (n, 3), lengths (n,))`` with lengths in [0.05, 1]."""
    n = draw(st.integers(min_joints, max_joints))
    d = _away_from_zero(draw(hnp.arrays(np.float64, (n, 3), elements=coords)), 0.1)
    lengths = draw(hnp.arrays(np.float64, (n,), elements=st.floats(0.05, 1.0)))
    return _unit_rows(d) * lengths[:, None]


@st.composite
def poses(draw, n: int, frames: int = FRAMES):
    """``(frames, n, 4)`` unit quaternions (any rotation, including near-identity ones)."""
    q = draw(hnp.arrays(np.float64, (frames, n, 4), elements=coords))
    return _unit_rows(_away_from_zero(q, 0.1))


@st.composite
def vectors(draw, frames: int = FRAMES, min_norm: float = 0.1):
    v = draw(hnp.arrays(np.float64, (frames, 3), elements=coords))
    return _away_from_zero(v, min_norm)


def _effector(rot: np.ndarray, offsets: np.ndarray, root=None, parent=None) -> np.ndarray:
    return ik.forward(rot, offsets, np.zeros(3) if root is None else root, parent)[0][:, -1]


# ---------------------------------------------------------------------------- the half vector
@PROP
@given(a=vectors(min_norm=0.2), b=vectors(min_norm=0.2),
       angle=hnp.arrays(np.float64, (FRAMES,), elements=st.floats(0.0, np.pi)))
def test_half_vector_rotation_agrees_with_axis_angle(a, b, angle):
    """``from_two_vectors`` (half vector) equals the axis-angle rotation about ``a x b``,
    including the half turn, which the half-vector form cannot build (it is handled apart)."""
    a = _unit_rows(a)
    axis = np.cross(a, b)
    ok = np.linalg.norm(axis, axis=-1) > 1e-3
    assume(ok.any())
    a, axis, angle = a[ok], _unit_rows(axis[ok]), angle[ok]
    direct = quat.from_axis_angle(axis, angle)
    target = quat.rotate(direct, a)
    got = quat.from_two_vectors(a, target)
    np.testing.assert_allclose(quat.rotate(got, a), target, atol=1e-9)
    np.testing.assert_allclose(quat.angle(got), angle, atol=1e-7)
    generic = angle < np.pi - 1e-6  # below a half turn the shortest arc is unique
    np.testing.assert_allclose(quat.angle(got[generic], direct[generic]), 0.0, atol=1e-7)


def test_half_turn_between_opposite_vectors():
    a = _unit_rows(np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [1, 2, 3], [-0.3, 0.1, 0.9]]))
    q = quat.from_two_vectors(a, -a)
    np.testing.assert_allclose(quat.rotate(q, a), -a, atol=1e-12)
    np.testing.assert_allclose(quat.angle(q), np.pi, atol=1e-12)
    np.testing.assert_allclose(np.sum(q[:, :3] * a, axis=-1), 0.0, atol=1e-12)  # axis normal to a
    assert np.all(np.isfinite(q))


# ---------------------------------------------------------------------------- reaching
@PROP
@given(data=st.data(), offsets=chains())
def test_ccd_reaches_reachable_targets(data, offsets):
    n = len(offsets)
    goal = data.draw(poses(n))
    start = data.draw(poses(n))
    root = data.draw(hnp.arrays(np.float64, (3,), elements=coords))
    target = _effector(goal, offsets, root)
    res = ik.ccd(start, offsets, root, target)
    length = ik.chain_length(offsets)
    assert np.all(res.residual <= REACH * length), res.residual / length
    assert res.reached.all()
    assert res.iterations.max() <= 16
    np.testing.assert_allclose(_effector(res.rotations, offsets, root), target,
                               atol=REACH * length)
    np.testing.assert_allclose(np.linalg.norm(res.rotations, axis=-1), 1.0, atol=1e-12)


@PROP
@given(data=st.data(), offsets=chains(2, 2), use_pole=st.booleans())
def test_two_bone_reaches_reachable_targets(data, offsets, use_pole):
    goal = data.draw(poses(2))
    start = data.draw(poses(2))
    parent = data.draw(poses(1))[:, 0]
    pole = data.draw(vectors()) if use_pole else None
    target = _effector(goal, offsets, parent=parent)
    res = ik.two_bone(start, offsets, np.zeros(3), target, parent=parent, pole=pole)
    length = ik.chain_length(offsets)
    assert np.all(res.residual <= REACH * length), res.residual / length
    assert res.reached.all()
    np.testing.assert_allclose(_effector(res.rotations, offsets, parent=parent), target,
                               atol=REACH * length)


@PROP
@given(data=st.data(), offsets=chains(2, 2), axis=vectors(1, 0.2),
       bend=hnp.arrays(np.float64, (FRAMES,), elements=st.floats(-np.pi, np.pi)))
def test_two_bone_hinge_reaches_and_turns_only_about_the_hinge(data, offsets, axis, bend):
    """With ``mid_axis`` the middle joint turns only about that local axis (a knee)."""
    axis = _unit_rows(axis[0])
    start = data.draw(poses(2))
    goal = start.copy()
    goal[:, 0] = data.draw(poses(1))[:, 0]
    goal[:, 1] = quat.mul(start[:, 1], quat.from_axis_angle(np.broadcast_to(axis, (FRAMES, 3)),
                                                            bend))
    target = _effector(goal, offsets)
    res = ik.two_bone(start, offsets, np.zeros(3), target, mid_axis=axis)
    length = ik.chain_length(offsets)
    assert np.all(res.residual <= REACH * length), res.residual / length
    turn = quat.mul(quat.conj(start[:, 1]), res.rotations[:, 1])
    swing, _ = quat.swing_twist(turn, axis)
    np.testing.assert_allclose(quat.angle(swing), 0.0, atol=1e-6)


@PROP
@given(data=st.data(), offsets=chains(), direction=vectors(),
       factor=st.floats(1.001, 3.0), solver=st.sampled_from(["ccd", "two-bone"]))
def test_unreachable_targets_end_straight_and_pointing(data, offsets, direction, factor, solver):
    if solver == "two-bone":
        offsets = offsets[:2]
    n = len(offsets)
    start = data.draw(poses(n))
    length = ik.chain_length(offsets)
    target = _unit_rows(direction) * length * factor
    if solver == "ccd":
        res = ik.ccd(start, offsets, np.zeros(3), target)
    else:
        res = ik.two_bone(start, offsets, np.zeros(3), target)
    assert not res.reached.any()
    pos = ik.forward(res.rotations, offsets, np.zeros(3))[0]
    u = _unit_rows(direction)
    along = np.einsum("fkc,fc->fk", pos, u)
    off_line = np.linalg.norm(pos - along[..., None] * u[:, None], axis=-1)
    assert off_line.max() <= 1e-6 * length, off_line.max() / length  # every joint on the line
    np.testing.assert_allclose(along[:, -1], length, rtol=1e-9)  # fully extended, toward it
    assert np.all(np.diff(along, axis=1) >= -1e-9 * length)  # in order: straight, not folded
    np.testing.assert_allclose(res.residual, length * (factor - 1.0), rtol=1e-6)


@PROP
@given(data=st.data(), offsets=chains(2, 2), direction=vectors(), frac=st.floats(0.0, 0.9))
def test_two_bone_too_close_folds_toward_the_target(data, offsets, direction, frac):
    l1, l2 = np.linalg.norm(offsets, axis=-1)
    assume(abs(l1 - l2) > 0.05)
    start = data.draw(poses(2))
    target = _unit_rows(direction) * abs(l1 - l2) * frac
    res = ik.two_bone(start, offsets, np.zeros(3), target)
    eff = _effector(res.rotations, offsets)
    np.testing.assert_allclose(np.linalg.norm(eff, axis=-1), abs(l1 - l2), rtol=1e-7)
    if frac > 0.01:  # on the ray toward the target (the direction is defined)
        np.testing.assert_allclose(_unit_rows(eff), _unit_rows(direction), atol=1e-6)
    assert not res.reached.any()


# ---------------------------------------------------------------------------- limits
@st.composite
def limits(draw):
    kind = draw(st.sampled_from(["none", "angle", "hinge", "swing"]))
    if kind == "none":
        return None
    axis = draw(vectors(1, 0.2))[0]
    if kind == "angle":
        return ik.AngleLimit(draw(st.floats(0.0, np.pi)))
    lo = draw(st.floats(-np.pi, np.pi))
    hi = draw(st.floats(lo, np.pi))
    if kind == "hinge":
        return ik.HingeLimit(tuple(axis), lo, hi)
    return ik.SwingTwistLimit(tuple(axis), draw(st.floats(0.0, np.pi)), lo, hi)


@PROP
@given(data=st.data(), offsets=chains(1, 4), step=st.sampled_from(ik.STEPS),
       clamp=st.one_of(st.none(), st.floats(0.01, np.pi)))
def test_ccd_never_exceeds_limits(data, offsets, step, clamp):
    n = len(offsets)
    lims = [data.draw(limits()) for _ in range(n)]
    start = data.draw(poses(n))  # may violate the limits: the solver projects it first
    reference = data.draw(poses(n, 1))[0]
    target = data.draw(vectors(min_norm=0.0)) * 2.0
    res = ik.ccd(start, offsets, np.zeros(3), target, limits=lims, reference=reference,
                 step=step, max_step=clamp)
    assert ik.limit_excess(res.rotations, lims, reference).max() <= 1e-9
    assert np.all(np.isfinite(res.rotations)) and np.all(np.isfinite(res.residual))
    # the best pose is returned: never worse than the start projected onto the limits
    projected = ik.ccd(start, offsets, np.zeros(3), target, limits=lims, reference=reference,
                       max_iterations=0)
    assert np.all(res.residual <= projected.residual + 1e-12)


@PROP
@given(lim=limits(), q=poses(1, 8))
def test_limit_projection_is_idempotent_and_within(lim, q):
    assume(lim is not None)
    q = q[:, 0]
    p = lim.project(q)
    assert lim.excess(p).max() <= 1e-9
    np.testing.assert_allclose(quat.angle(lim.project(p), p), 0.0, atol=1e-7)
    inside = lim.excess(q) <= 0.0
    np.testing.assert_allclose(quat.angle(p[inside], q[inside]), 0.0, atol=1e-7)


def test_hinge_clamps_to_the_nearer_end_on_the_circle():
    lim = ik.HingeLimit((1.0, 0.0, 0.0), np.radians(-10.0), np.radians(150.0))
    q = quat.from_axis_angle(np.array([[1.0, 0, 0]] * 3), np.radians([-170.0, -40.0, 170.0]))
    got = np.degrees(ik.twist_angle(lim.project(q), np.array([1.0, 0, 0])))
    np.testing.assert_allclose(got, [150.0, -10.0, 150.0], atol=1e-9)


def test_ccd_with_knee_hinge_reaches_and_bends_one_way():
    """A leg: ball hip, knee hinge bending one way only (0..150 degrees), ankle cone."""
    offsets = np.array([[0.0, -0.43, 0.0], [0.0, -0.43, 0.0], [0.0, -0.05, 0.13]])
    lims = [ik.SwingTwistLimit((0.0, -1.0, 0.0), np.radians(100), np.radians(-30), np.radians(30)),
            ik.HingeLimit((1.0, 0.0, 0.0), 0.0, np.radians(150.0)),
            ik.AngleLimit(np.radians(30.0))]
    rng = np.random.default_rng(0)
    f = 400
    hip = quat.from_axis_angle(_unit_rows(rng.normal(size=(f, 3))), rng.uniform(0, 1.2, f))
    knee = quat.from_axis_angle(np.tile([1.0, 0, 0], (f, 1)), rng.uniform(0.1, 2.4, f))
    ankle = quat.from_axis_angle(_unit_rows(rng.normal(size=(f, 3))), rng.uniform(0, 0.5, f))
    goal = ik._project_all(np.stack([hip, knee, ankle], axis=1), lims,
                           np.broadcast_to(quat.IDENTITY, (f, 3, 4)))
    target = _effector(goal, offsets)
    res = ik.ccd(np.broadcast_to(quat.IDENTITY, (f, 3, 4)), offsets, np.zeros(3), target,
                 limits=lims)
    assert ik.limit_excess(res.rotations, lims).max() <= 1e-9
    assert res.reached.mean() >= 0.6  # limited CCD is local: measured 0.6-0.9 on such sets
    bend = ik.twist_angle(res.rotations[:, 1], np.array([1.0, 0, 0]))
    assert bend.min() >= -1e-9 and bend.max() <= np.radians(150.0) + 1e-9


# ---------------------------------------------------------------------------- pole
@PROP
@given(data=st.data(), offsets=chains(2, 2), pole=vectors(),
       frac=st.floats(0.15, 0.95))
def test_pole_vector_decides_the_knee_plane(data, offsets, pole, frac):
    l1, l2 = np.linalg.norm(offsets, axis=-1)
    start = data.draw(poses(2))
    direction = _unit_rows(data.draw(vectors()))
    lo, hi = abs(l1 - l2), l1 + l2
    target = direction * (lo + frac * (hi - lo))
    pole_perp = pole - np.sum(pole * direction, axis=-1, keepdims=True) * direction
    res = ik.two_bone(start, offsets, np.zeros(3), target, pole=pole)
    assert res.reached.all()
    knee = ik.forward(res.rotations, offsets, np.zeros(3))[0][:, 1]
    knee_perp = knee - np.sum(knee * direction, axis=-1, keepdims=True) * direction
    # where both are defined: the pole off the line to the target, the knee off it too
    ok = (np.linalg.norm(pole_perp, axis=-1) > 0.05) \
        & (np.linalg.norm(knee_perp, axis=-1) > 1e-3 * (l1 + l2))
    assume(ok.any())
    cos = np.sum(_unit_rows(knee_perp[ok]) * _unit_rows(pole_perp[ok]), axis=-1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-7)  # in the plane, on the pole's side


def test_without_a_pole_the_knee_keeps_its_side():
    """A bent leg (knee forward, +Z) reaching targets around its foot keeps the knee forward."""
    offsets = np.array([[0.0, -0.43, 0.0], [0.0, -0.43, 0.0]])
    bent = quat.from_axis_angle(np.array([1.0, 0, 0]), -0.4)  # hip flexed forward
    knee = quat.from_axis_angle(np.array([1.0, 0, 0]), 0.8)  # shin back
    start = np.broadcast_to(np.stack([bent, knee]), (50, 2, 4))
    foot = _effector(start[:1], offsets)[0]
    rng = np.random.default_rng(1)
    target = foot + rng.uniform(-0.15, 0.15, size=(50, 3))
    target *= np.minimum(1.0, 0.85 / np.linalg.norm(target, axis=-1))[:, None]  # within reach
    res = ik.two_bone(start, offsets, np.zeros(3), target)
    assert res.reached.all()
    knee_pos = ik.forward(res.rotations, offsets, np.zeros(3))[0][:, 1]
    assert np.all(knee_pos[:, 2] > 0.0)


# ---------------------------------------------------------------------------- continuity
def _max_step_change(rotations: np.ndarray) -> float:
    return float(quat.angle(rotations[1:], rotations[:-1]).max())


def _arm_path(frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    offsets = np.array([[0.12, 0.0, 0.0], [0.28, 0.0, 0.0], [0.26, 0.0, 0.0]])
    start = np.stack([quat.from_axis_angle(np.array([0.0, 0, 1]), -0.2),
                      quat.from_axis_angle(np.array([0.0, 0, 1]), -1.0),
                      quat.from_axis_angle(np.array([0.0, 1, 0]), 0.9)])
    hand = _effector(start[None], offsets)[0]
    s = np.linspace(0.0, 2.0 * np.pi, frames)
    target = hand + 0.1 * np.stack([np.cos(s) - 1.0, np.sin(2 * s), 0.5 * np.sin(s)], axis=-1)
    return offsets, np.broadcast_to(start, (frames, 3, 4)), target


@pytest.mark.parametrize("step", ["auto", "aim"])
def test_ccd_is_continuous_over_a_smoothly_moving_target(step):
    """An arm tracking a smooth loop near its hand: no jumps, and halving the target's step
    halves the joints' largest per-frame turn (Lipschitz: a jump or a kink would not halve)."""
    changes = []
    for frames in (1000, 2000):
        offsets, start, target = _arm_path(frames)
        res = ik.ccd(start, offsets, np.zeros(3), target, step=step)
        assert res.reached.all() or step == "aim"  # aim sweeps alone converge slowly
        changes.append(_max_step_change(res.rotations))
    assert changes[0] < 0.02  # rad per frame, for a target moving ~1 mm per frame
    assert changes[1] < 0.6 * changes[0], changes


@PROP
@given(data=st.data(), offsets=chains(2, 2), pole=vectors(1))
def test_two_bone_is_continuous_over_a_smoothly_moving_target(data, offsets, pole):
    l1, l2 = np.linalg.norm(offsets, axis=-1)
    lo, hi = abs(l1 - l2), l1 + l2
    start = data.draw(poses(2, 1))
    frames = 400
    s = np.linspace(0.0, 1.0, frames)
    u = _unit_rows(data.draw(vectors(1))[0])
    v = np.cross(u, pole[0])
    assume(np.linalg.norm(v) > 0.2)
    v = v / np.linalg.norm(v)
    angle = 0.8 * s  # rad: the target sweeps 0.8 rad about the root, away from the pole
    radius = lo + (0.2 + 0.6 * s) * (hi - lo)  # and from 20% to 80% of the reach range
    target = radius[:, None] * (np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * v)
    res = ik.two_bone(np.broadcast_to(start, (frames, 2, 4)), offsets, np.zeros(3), target,
                      pole=pole[0])
    assert res.reached.all()
    step = np.linalg.norm(np.diff(target, axis=0), axis=-1).max()
    # joint turns stay proportional to the target's step (bounded by the law of cosines' slope)
    slope = 2.0 / min(l1, l2) / np.sqrt(1.0 - 0.8**2) / np.sqrt(1.0 - (1.0 - 0.2)**2)
    assert _max_step_change(res.rotations) <= slope * step + 1e-9


def test_softening_stops_the_knee_pop_near_full_extension():
    """A target moving straight out through full extension: without softening the knee snaps
    straight (its angular speed grows without bound); with it the knee eases out."""
    offsets = np.array([[0.0, -0.43, 0.0], [0.0, -0.43, 0.0]])
    length = 0.86
    frames = 2001
    reach = np.linspace(0.9, 1.1, frames) * length
    target = np.stack([np.zeros(frames), -reach, np.zeros(frames)], axis=-1)
    start = np.broadcast_to(np.stack([quat.IDENTITY,
                                      quat.from_axis_angle(np.array([1.0, 0, 0]), 0.5)]),
                            (frames, 2, 4))
    hard = ik.two_bone(start, offsets, np.zeros(3), target)
    soft = ik.two_bone(start, offsets, np.zeros(3), target, soften=0.97)
    step = np.diff(reach).max()
    hard_speed = quat.angle(hard.rotations[1:, 1], hard.rotations[:-1, 1]).max() / step
    soft_speed = quat.angle(soft.rotations[1:, 1], soft.rotations[:-1, 1]).max() / step
    assert hard_speed > 4.0 * soft_speed  # rad per unit of target travel
    assert soft_speed < 60.0
    inside = reach <= 0.97 * length
    assert soft.reached[inside].all()  # targets before the softening band are reached
    # in the band the effector falls short by at most (1 - soften) x L / e, on the line
    assert soft.residual.max() <= (0.03 * length) * np.exp(-1.0) + (reach.max() - length) + 1e-9
    gap = np.interp(0.97 * length + 0.03 * length, reach, soft.residual)
    assert gap == pytest.approx(0.03 * length * np.exp(-1.0), rel=1e-3)


# ---------------------------------------------------------------------------- humanoid
@pytest.fixture(scope="module")
def walk_world():
    sk = humanoid_skeleton()
    clip = walk_clip(sk)
    times = np.linspace(clip.start, clip.end, 61)
    pose = clip.sample(sk, times)
    return sk, pose, sk.world_matrices(pose.translation, pose.rotation, pose.scale)


def _solve_on_rig(sk, pose, world, joints, effector, target, solver, **kw):
    """Solve a humanoid chain in world space and put the result back into the full pose."""
    bones = [sk.find(b) for b in joints]
    eff = sk.find(effector)
    parent = int(sk.parents[bones[0]])
    offsets = np.stack([sk.rest_translation[b] for b in [*bones[1:], eff]])  # unit scale
    rot = pose.rotation[:, bones]
    root = world[:, bones[0], :3, 3]
    par = quat.from_matrix(world[:, parent, :3, :3])
    fn = ik.two_bone if solver == "two-bone" else ik.ccd
    res = fn(rot, offsets, root, target, parent=par, **kw)
    r = pose.rotation.copy()
    r[:, bones] = res.rotations
    moved = sk.world_matrices(pose.translation, r, pose.scale)
    return res, moved[:, eff, :3, 3], float(ik.chain_length(offsets))


@pytest.mark.parametrize("solver", ["two-bone", "ccd"])
def test_humanoid_leg_lifts_its_foot(walk_world, solver):
    sk, pose, world = walk_world
    foot = world[:, sk.find("LeftFoot"), :3, 3]
    target = foot + np.array([0.0, 0.12, 0.05])  # 12 cm up, 5 cm forward
    res, got, length = _solve_on_rig(sk, pose, world, ["LeftUpLeg", "LeftLeg"], "LeftFoot",
                                     target, solver)
    assert res.reached.all()
    np.testing.assert_allclose(got, target, atol=REACH * length)


def test_humanoid_arm_reaches_with_ccd(walk_world):
    sk, pose, world = walk_world
    hand = world[:, sk.find("LeftHand"), :3, 3]
    target = hand + np.array([-0.1, 0.2, 0.25])
    res, got, length = _solve_on_rig(sk, pose, world, ["LeftShoulder", "LeftArm", "LeftForeArm"],
                                     "LeftHand", target, "ccd")
    assert res.reached.all() and res.iterations.max() <= 16
    np.testing.assert_allclose(got, target, atol=REACH * length)


# ---------------------------------------------------------------------------- API details
def test_blend_weights():
    rng = np.random.default_rng(3)
    a = _unit_rows(rng.normal(size=(5, 2, 4)))
    b = _unit_rows(rng.normal(size=(5, 2, 4)))
    w = np.array([0.0, 0.25, 0.5, 1.0, 1.0])
    out = ik.blend(a, b, w)
    np.testing.assert_allclose(quat.angle(out[0], a[0]), 0.0, atol=1e-12)
    np.testing.assert_allclose(quat.angle(out[3:], b[3:]), 0.0, atol=1e-12)
    np.testing.assert_allclose(quat.angle(out[2], a[2]), 0.5 * quat.angle(a[2], b[2]), atol=1e-9)


def test_degenerate_inputs_never_give_nan():
    offsets = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    start = np.broadcast_to(quat.IDENTITY, (4, 2, 4))  # straight chain
    targets = np.array([[0.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, -1.0, 0.0], [0.0, 1.0, 1.0]])
    for res in (ik.ccd(start, offsets, np.zeros(3), targets),
                ik.two_bone(start, offsets, np.zeros(3), targets),
                ik.two_bone(start, offsets, np.zeros(3), targets, pole=[0.0, 1.0, 0.0])):
        assert np.all(np.isfinite(res.rotations)) and np.all(np.isfinite(res.residual))
        assert res.reached[1:].all()  # on the chain's own line, behind it, and bent sideways


@pytest.mark.parametrize(("call", "message"), [
    (lambda: ik.ccd(np.zeros((2, 3, 3)), np.ones((3, 3)), np.zeros(3), np.zeros(3)),
     r"rotations of shape \(F, n, 4\)"),
    (lambda: ik.ccd(np.tile(quat.IDENTITY, (2, 3, 1)), np.ones((2, 3)), np.zeros(3),
                    np.zeros(3)), r"offsets of shape \(3, 3\)"),
    (lambda: ik.ccd(np.tile(quat.IDENTITY, (1, 2, 1)), np.ones((2, 3)), np.zeros(3),
                    np.zeros((1, 2))), r"target of shape"),
    (lambda: ik.ccd(np.tile(quat.IDENTITY, (1, 2, 1)), np.ones((2, 3)), np.zeros(3),
                    np.zeros(3), limits=[None]), r"Expected 2 limits"),
    (lambda: ik.ccd(np.tile(quat.IDENTITY, (1, 2, 1)), np.ones((2, 3)), np.zeros(3),
                    np.zeros(3), step="jump"), r"step in"),
    (lambda: ik.two_bone(np.tile(quat.IDENTITY, (1, 3, 1)), np.ones((3, 3)), np.zeros(3),
                         np.zeros(3)), r"Expected 2 joints"),
    (lambda: ik.two_bone(np.tile(quat.IDENTITY, (1, 2, 1)), np.ones((2, 3)), np.zeros(3),
                         np.zeros(3), soften=0.0), r"0 < soften <= 1"),
    (lambda: ik.AngleLimit(4.0), r"0 <= max_angle <= pi"),
    (lambda: ik.HingeLimit((0.0, 0.0, 0.0)), r"non-zero 3-vector"),
    (lambda: ik.HingeLimit((1.0, 0.0, 0.0), 1.0, 0.5), r"min <= max"),
])
def test_bad_arguments_raise_clear_errors(call, message):
    with pytest.raises(ValueError, match=message):
        call()


