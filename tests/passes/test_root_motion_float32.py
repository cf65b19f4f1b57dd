"""root-motion on top nodes whose transforms are float32 data (issue 21 item 6).

A top node that only rotates, with its quaternion stored as float32 (``0.70710688829422, 0, 0,
0.7071066498756409`` in KayKit's ``Rig_Medium``: not exactly unit), is a rotation, not a shear:
the pass must run on it and keep every joint where it was in world space (measured here with
the player's sampler, not the pass's report).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib
import pytest
from passes.root_motion_helpers import SAMPLES, check_times, world

import animtool
from animtool.core import transform
from animtool.passes import root_motion as rm

FLOAT32_QUARTER_TURN_X = [0.70710688829422, 0.0, 0.0, 0.7071066498756409]
KAYKIT = Path(__file__).resolve().parents[2].parent / "shared" / "assets" / "multi"


def _turned_humanoid(tmp_path: Path) -> Path:
    """The sample humanoid with its top node 'Armature' turned a quarter about X (float32)."""
    gltf = pygltflib.GLTF2().load(str(SAMPLES / "humanoid.glb"))
    top = next(n for n in gltf.nodes if n.name == "Armature")
    top.rotation = FLOAT32_QUARTER_TURN_X
    out = tmp_path / "turned.glb"
    gltf.save(str(out))
    return out


def _height(asset: animtool.Asset) -> float:
    """Extent of the first clip's joints over its first second (scene units)."""
    sk, clip = asset.skeletons[0], asset.clips[0]
    points = world(sk, clip, np.linspace(clip.start, min(clip.end, clip.start + 1), 8))
    return float(np.ptp(points[..., :3, 3].reshape(-1, 3), axis=0).max())


def _world_change(source: animtool.Asset, result: animtool.Asset, name: str) -> float:
    """Largest change of any skin joint's world position on ``name``, matched by name (the
    rig's top node is no joint: it carries the motion)."""
    sk0, sk1 = source.skeletons[0], result.skeletons[0]
    before, after = source.clip(name), result.clip(name)
    times = check_times(before, after)
    joints = [int(b) for b in sk0.joint_bones()]
    w0 = world(sk0, before, times)[:, joints][..., :3, 3]
    w1 = world(sk1, after, times)[:, [sk1.find(sk0.names[b]) for b in joints]][..., :3, 3]
    return float(np.linalg.norm(w1 - w0, axis=-1).max())


def test_shear_of_float32_rotations_is_within_the_tolerance() -> None:
    q = np.array(FLOAT32_QUARTER_TURN_X, dtype=np.float32).astype(np.float64)
    m = transform.trs_to_matrix(np.zeros(3), q, np.ones(3))[:3, :3]
    assert transform.shear(m) < transform.SIMILARITY_TOLERANCE
    sheared = m @ np.diag([1.0, 1.002, 1.0])
    assert transform.shear(sheared) > transform.SIMILARITY_TOLERANCE


def test_root_motion_runs_on_a_float32_turned_top_node_and_keeps_world(tmp_path: Path) -> None:
    source = animtool.load(_turned_humanoid(tmp_path))
    result, report = rm.run(source, rm.RootMotionOptions(clips=("Walk",)))
    assert report.clips[0].status == "extracted"
    assert _world_change(source, result, "Walk") <= 1e-6 * _height(source)


@pytest.mark.parametrize("name", ["kaykit_animations/Med_General.glb",
                                  "kaykit_animations/Med_MovementBasic.glb",
                                  "kaykit_adventurers/Knight.glb"])
def test_root_motion_runs_on_every_kaykit_file(name: str) -> None:
    path = KAYKIT / name
    if not path.exists():
        pytest.skip(f"shared asset missing: {path}")
    source = animtool.load(path)
    result, report = rm.run(source, rm.RootMotionOptions())
    moved = [c.name for c in report.clips if c.status == "extracted"]  # (the mannequin
    # file, manny_med_mod.gltf, has no clips)
    assert moved
    height = _height(source)
    for name in moved[:3]:
        assert _world_change(source, result, name) <= 1e-6 * height, name
