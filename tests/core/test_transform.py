"""animtool.core.transform: TRS <-> matrices and forward kinematics over parent arrays."""

from __future__ import annotations

import numpy as np
import pytest
from core.core_helpers import (
    PROP,
    PROP_SLOW,
    assert_quat_close,
    parent_arrays,
    quat_to_matrix_ref,
    random_trs,
    unit_quats,
    vectors,
)
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from animtool.core import _fk_kernel, quat, transform

positive_scales = hnp.arrays(np.float64, 3, elements=st.floats(0.01, 100.0))


def trs_reference(t, r, s) -> np.ndarray:
    """T @ R @ S from three explicit 4x4 matrices, one element at a time."""
    tm = np.eye(4)
    tm[:3, 3] = t
    rm = np.eye(4)
    rm[:3, :3] = quat_to_matrix_ref(r)
    return tm @ rm @ np.diag([*s, 1.0])


def fk_reference(parents, local) -> np.ndarray:
    """Naive FK: one matrix product per bone per frame."""
    world = np.zeros_like(local)
    for f in range(local.shape[0]):
        for i, p in enumerate(parents):
            world[f, i] = local[f, i] if p < 0 else world[f, p] @ local[f, i]
    return world


# ------------------------------------------------------------------------- TRS <-> matrix
@PROP
@given(vectors, unit_quats, positive_scales)
def test_trs_to_matrix_matches_reference(t, r, s):
    np.testing.assert_allclose(transform.trs_to_matrix(t, r, s), trs_reference(t, r, s),
                               rtol=0, atol=1e-12 * max(1.0, float(np.abs(s).max())))


@PROP
@given(vectors, unit_quats, positive_scales)
def test_trs_round_trip_positive_scale(t, r, s):
    m = transform.trs_to_matrix(t, r, s)
    t2, r2, s2 = transform.matrix_to_trs(m)
    np.testing.assert_allclose(t2, t, rtol=0, atol=0)  # the translation column is copied
    np.testing.assert_allclose(s2, s, rtol=1e-12)
    assert_quat_close(r2, r, atol=1e-11)
    assert r2[3] >= 0.0
    np.testing.assert_allclose(transform.trs_to_matrix(t2, r2, s2), m, rtol=1e-12, atol=1e-12)


@PROP
@given(vectors, unit_quats, positive_scales, st.integers(0, 2))
def test_trs_round_trip_one_negative_scale(t, r, s, axis):
    """A mirror is carried by a negative x scale; the matrix is reproduced exactly."""
    s = s.copy()
    s[axis] = -s[axis]
    m = transform.trs_to_matrix(t, r, s)
    t2, r2, s2 = transform.matrix_to_trs(m)
    assert s2[0] < 0 and s2[1] > 0 and s2[2] > 0
    np.testing.assert_allclose(np.abs(s2), np.abs(s), rtol=1e-12)
    assert np.linalg.norm(r2) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(transform.trs_to_matrix(t2, r2, s2), m, rtol=1e-11, atol=1e-11)
    if axis == 0:  # already in canonical form: the rotation itself comes back
        assert_quat_close(r2, r, atol=1e-11)


@pytest.mark.parametrize("zero_axes", [(0,), (1,), (2,), (0, 1), (1, 2), (0, 2), (0, 1, 2)])
def test_matrix_to_trs_zero_scale_recomposes(zero_axes):
    """glTF allows zero scale (a flattened or hidden node); the loader decomposes node matrices
    with matrix_to_trs, so T @ R @ S of the result must give the matrix back."""
    rng = np.random.default_rng(sum(zero_axes))
    for _ in range(20):
        t, r, s = random_trs(rng, ())
        s[list(zero_axes)] = 0.0
        m = transform.trs_to_matrix(t, r, s)
        t2, r2, s2 = transform.matrix_to_trs(m)
        assert np.all(np.isfinite(r2)) and np.linalg.norm(r2) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(s2[list(zero_axes)], 0.0, atol=0)
        np.testing.assert_allclose(transform.trs_to_matrix(t2, r2, s2), m, atol=1e-12,
                                   err_msg=f"scale {s}, rotation {r}")


def test_trs_batched_and_broadcast():
    rng = np.random.default_rng(0)
    t, r, s = random_trs(rng, (4, 5))
    m = transform.trs_to_matrix(t, r, s)
    assert m.shape == (4, 5, 4, 4)
    np.testing.assert_allclose(m[2, 3], trs_reference(t[2, 3], r[2, 3], s[2, 3]), atol=1e-14)
    np.testing.assert_array_equal(m[..., 3, :], np.broadcast_to([0, 0, 0, 1.0], (4, 5, 4)))
    # one rotation for many translations
    m1 = transform.trs_to_matrix(t[0], r[0, 0], np.ones(3))
    assert m1.shape == (5, 4, 4)
    t2, r2, s2 = transform.matrix_to_trs(m)
    assert t2.shape == (4, 5, 3) and r2.shape == (4, 5, 4) and s2.shape == (4, 5, 3)
    assert_quat_close(r2, r, atol=1e-12)


def test_matrix_to_trs_does_not_alias_input():
    m = transform.trs_to_matrix([1.0, 2.0, 3.0], quat.IDENTITY, [1.0, 1.0, 1.0])
    t, _, _ = transform.matrix_to_trs(m)
    t[0] = 99.0
    assert m[0, 3] == 1.0


def test_invert_affine():
    rng = np.random.default_rng(1)
    m = transform.trs_to_matrix(*random_trs(rng, (6,), negative_scale=True))
    np.testing.assert_allclose(transform.invert_affine(m) @ m, np.broadcast_to(np.eye(4), m.shape),
                               atol=1e-12)


# ------------------------------------------------------------------------- depth levels
@PROP
@given(parent_arrays(depth_first=False, max_bones=20))
def test_depth_levels(parents):
    levels = transform.depth_levels(parents)
    assert sorted(np.concatenate(levels).tolist()) == list(range(len(parents)))
    np.testing.assert_array_equal(levels[0], np.flatnonzero(parents < 0))
    for d in range(1, len(levels)):
        assert np.all(np.isin(parents[levels[d]], levels[d - 1]))


def test_depth_levels_empty():
    assert transform.depth_levels(np.zeros(0, dtype=np.int64)) == []


# ------------------------------------------------------------------------- forward kinematics
@st.composite
def rigs(draw, max_bones=10, max_frames=4):
    parents = draw(parent_arrays(depth_first=False, max_bones=max_bones))
    frames = draw(st.integers(1, max_frames))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    t, r, s = random_trs(rng, (frames, len(parents)), negative_scale=draw(st.booleans()))
    return parents, t, r, s


@PROP_SLOW
@given(rigs())
def test_fk_matches_naive_loop(rig):
    parents, t, r, s = rig
    local = transform.trs_to_matrix(t, r, s)
    world = transform.forward_kinematics(parents, local)
    np.testing.assert_allclose(world, fk_reference(parents, local), rtol=1e-12, atol=1e-12)
    levels = transform.depth_levels(parents)
    np.testing.assert_array_equal(transform.forward_kinematics(parents, local, levels=levels),
                                  world)


# the compiled kernel (numba) and the numpy path, forced; by default the size picks one
FK_PATHS = [False] + ([True] if _fk_kernel.AVAILABLE else [])


@PROP_SLOW
@pytest.mark.parametrize("compiled", FK_PATHS)
@given(rig=rigs())
def test_fk_trs_equals_fk_of_matrices(compiled, rig):
    parents, t, r, s = rig
    world = transform.forward_kinematics(parents, transform.trs_to_matrix(t, r, s))
    np.testing.assert_allclose(transform.forward_kinematics_trs(parents, t, r, s,
                                                                compiled=compiled), world,
                               rtol=1e-12, atol=1e-12)


def test_fk_path_chosen_by_call_size():
    """Small calls run in numpy (no kernel load); large ones in the kernel; both agree."""
    rng = np.random.default_rng(7)
    parents = np.array([-1, 0, 1, 1, 3])
    frames = transform.KERNEL_MIN_BONE_FRAMES // len(parents) + 1
    t, r, s = random_trs(rng, (frames, len(parents)))
    default = transform.forward_kinematics_trs(parents, t, r, s)
    np.testing.assert_allclose(default, transform.forward_kinematics_trs(
        parents, t, r, s, compiled=False), rtol=1e-11, atol=1e-11)
    small = transform.forward_kinematics_trs(parents, t[:10], r[:10], s[:10])
    np.testing.assert_array_equal(small, transform.forward_kinematics_trs(
        parents, t[:10], r[:10], s[:10], compiled=False))


@PROP_SLOW
@given(rigs(max_frames=2), st.data())
def test_fk_world_is_product_along_chain(rig, data):
    parents, t, r, s = rig
    local = transform.trs_to_matrix(t, r, s)
    world = transform.forward_kinematics(parents, local)
    k = data.draw(st.integers(0, len(parents) - 1))
    chain = [k]
    while parents[chain[-1]] >= 0:
        chain.append(int(parents[chain[-1]]))
    for f in range(local.shape[0]):
        product = np.eye(4)
        for bone in reversed(chain):  # root first
            product = product @ local[f, bone]
        np.testing.assert_allclose(world[f, k], product, rtol=1e-12, atol=1e-12)


def test_fk_single_pose_shape():
    rng = np.random.default_rng(2)
    parents = np.array([-1, 0, 1, 1, -1, 4])
    local = transform.trs_to_matrix(*random_trs(rng, (6,)))
    world = transform.forward_kinematics(parents, local)
    assert world.shape == (6, 4, 4)
    np.testing.assert_allclose(world, fk_reference(parents, local[None])[0], atol=1e-12)


def test_fk_chain_known_values():
    """Three bones 1 m apart along +X, each turning 90 degrees about +Z."""
    parents = np.array([-1, 0, 1])
    t = np.array([[[0.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]]])
    r = np.tile(quat.from_axis_angle([0, 0, 1], np.pi / 2), (1, 3, 1))
    s = np.ones((1, 3, 3))
    world = transform.forward_kinematics_trs(parents, t, r, s)
    np.testing.assert_allclose(world[0, :, :3, 3], [[0, 0, 0], [0, 1, 0], [-1, 1, 0]],
                               atol=1e-15)


@pytest.mark.parametrize("per_frame", [False, True])
def test_root_world_applied(per_frame):
    rng = np.random.default_rng(3)
    parents = np.array([-1, 0, 0, 2, -1, 4])
    t, r, s = random_trs(rng, (3, 6))
    local = transform.trs_to_matrix(t, r, s)
    if per_frame:
        root = transform.trs_to_matrix(*random_trs(rng, (3,), negative_scale=True))
        expected = root[:, None] @ transform.forward_kinematics(parents, local)
    else:
        root = transform.trs_to_matrix(*random_trs(rng, ()))
        expected = root @ transform.forward_kinematics(parents, local)
    np.testing.assert_allclose(transform.forward_kinematics(parents, local, root_world=root),
                               expected, rtol=1e-12, atol=1e-12)
    for compiled in FK_PATHS:
        np.testing.assert_allclose(transform.forward_kinematics_trs(
            parents, t, r, s, root_world=root, compiled=compiled), expected, rtol=1e-12,
            atol=1e-12)


def test_root_world_single_pose():
    rng = np.random.default_rng(4)
    parents = np.array([-1, 0, 1])
    local = transform.trs_to_matrix(*random_trs(rng, (3,)))
    root = transform.trs_to_matrix(*random_trs(rng, ()))
    world = transform.forward_kinematics(parents, local, root_world=root)
    assert world.shape == (3, 4, 4)
    np.testing.assert_allclose(world, root @ transform.forward_kinematics(parents, local),
                               atol=1e-12)


def test_fk_bone_count_mismatch_message():
    with pytest.raises(ValueError, match=r"Expected 3 bones in local, got 2"):
        transform.forward_kinematics([-1, 0, 1], np.tile(np.eye(4), (1, 2, 1, 1)))


def test_fk_does_not_modify_input():
    rng = np.random.default_rng(5)
    parents = np.array([-1, 0, 1])
    t, r, s = random_trs(rng, (2, 3))
    local = transform.trs_to_matrix(t, r, s)
    before = local.copy()
    transform.forward_kinematics(parents, local)
    transform.forward_kinematics_trs(parents, t, r, s)
    np.testing.assert_array_equal(local, before)


@pytest.mark.skipif(not _fk_kernel.AVAILABLE, reason="numba not installed")
@PROP_SLOW
@given(rig=rigs(), data=st.data())
def test_recompute_of_changed_bones_equals_a_full_compiled_fk(rig, data):
    """After new local TRS on some bones, recomputing them and their descendants in place
    gives exactly (bit for bit) what a full compiled FK call of the new pose gives."""
    parents, t, r, s = rig
    world = transform.forward_kinematics_trs(parents, t, r, s, compiled=True)
    changed = np.array(data.draw(st.lists(st.booleans(), min_size=len(parents),
                                          max_size=len(parents))))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    t2, r2, s2 = random_trs(rng, t.shape[:2])
    t2, r2, s2 = (np.where(changed[None, :, None], new, old)
                  for new, old in ((t2, t), (r2, r), (s2, s)))
    dirty = changed.copy()
    for bone in range(len(parents)):  # parents come first
        if parents[bone] >= 0 and dirty[parents[bone]]:
            dirty[bone] = True
    transform.recompute_world_compiled(parents, t2, r2, s2, dirty, world)
    np.testing.assert_array_equal(world, transform.forward_kinematics_trs(parents, t2, r2, s2,
                                                                          compiled=True))
