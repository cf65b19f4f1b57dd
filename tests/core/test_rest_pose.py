"""core.rest_pose: re-expression keeps every bone's world rotation change from its rest pose
(property test on random chains with random rest poses), keeps the target's bone lengths, and
remapping is the identity on the same rig."""

from __future__ import annotations

import numpy as np
from core.core_helpers import PROP
from hypothesis import given
from hypothesis import strategies as st

from animtool.core import quat
from animtool.core.bonemap import match_bones
from animtool.core.clip import Clip, Track
from animtool.core.rest_pose import reexpress_clip, remap_clip, rest_frames, world_rotation_scale
from animtool.core.skeleton import Skeleton


def _random_rig(rng, parents, names):
    b = len(parents)
    return Skeleton(tuple(names), np.array(parents), np.arange(b) + 10,
                    rng.normal(size=(b, 3)), quat.normalize(rng.normal(size=(b, 4))),
                    np.ones((b, 3)))


@PROP
@given(seed=st.integers(0, 10_000), n=st.integers(2, 7))
def test_world_rotation_change_is_kept(seed, n):
    rng = np.random.default_rng(seed)
    parents = [-1]
    for i in range(1, n):  # depth-first: the parent is on the path from bone i - 1 to the root
        path = [i - 1]
        while parents[path[-1]] >= 0:
            path.append(parents[path[-1]])
        parents.append(int(rng.choice(path)))
    names = [f"b{i}" for i in range(n)]
    src = _random_rig(rng, parents, names)
    dst = _random_rig(rng, parents, names)
    times = np.linspace(0, 1, 5)
    tracks = tuple(Track(int(src.nodes[i]), "rotation", times,
                         quat.normalize(rng.normal(size=(5, 4)))) for i in range(n))
    clip = Clip("c", tracks)
    match = match_bones(src, dst)
    out = reexpress_clip(clip, src, dst, match).clip
    ps, pd = clip.sample(src, times), out.sample(dst, times)
    ws = src.world_matrices(ps.translation, ps.rotation, ps.scale)
    wd = dst.world_matrices(pd.translation, pd.rotation, pd.scale)
    qs, _ = world_rotation_scale(ws)
    qd, _ = world_rotation_scale(wd)
    rs, rd = rest_frames(src).rotation, rest_frames(dst).rotation
    change_s = quat.mul(qs, quat.conj(rs)[None])
    change_d = quat.mul(qd, quat.conj(rd)[None])
    assert float(quat.angle(change_s, change_d).max()) <= 1e-9
    # bone lengths: the target's
    pos = wd[..., :3, 3]
    lengths = np.linalg.norm(pos[:, 1:] - pos[:, np.array(parents[1:])], axis=-1)
    assert np.allclose(lengths, np.linalg.norm(dst.rest_translation[1:], axis=-1))


def test_remap_same_rig_is_identity():
    rng = np.random.default_rng(1)
    rig = _random_rig(rng, [-1, 0, 1], ["a", "b", "c"])
    t = np.linspace(0, 1, 4)
    clip = Clip("c", (Track(11, "rotation", t, quat.normalize(rng.normal(size=(4, 4)))),
                      Track(99, "translation", t, rng.normal(size=(4, 3)))))
    out = remap_clip(clip, rig, rig, match_bones(rig, rig))
    assert len(out.tracks) == 1 and np.array_equal(out.tracks[0].values, clip.tracks[0].values)
