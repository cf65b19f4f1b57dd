"""core/rig_bake: wrappers baked into the skeleton and a similarity applied to the rig, on every
shared rig and on built ones, measured with the independent sampler of ``rig_measure`` on the
files written and read back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from core.rig_measure import compare

from animtool.core import quat
from animtool.core.rig_bake import apply_similarity, bake_wrappers, wrapper_nodes
from animtool.io import load_bytes, to_bytes
from animtool.io.gltf import load

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "assets"
RIGS = sorted([*SHARED.glob("gltf/**/*.gl*"), *SHARED.glob("multi/*/*.gl*"),
               *SHARED.glob("rigs/*/*.glb")])
TOL = 1e-6


def _height(asset) -> float:
    return max((sk.rig_height() for sk in asset.skeletons), default=1.0) or 1.0


@pytest.mark.parametrize("path", RIGS, ids=[p.name for p in RIGS])
def test_bake_wrappers_moves_nothing(path: Path) -> None:
    asset = load(path)
    src = to_bytes(asset)
    baked, _, kept = bake_wrappers(asset)
    out = to_bytes(baked)
    result = load_bytes(out)
    h = _height(asset)
    err = compare(asset, src, result, out)
    assert err.position <= TOL * h and err.rotation <= TOL and err.vertex <= TOL * h, err
    kept_nodes = {k.node for k in kept}
    for n in wrapper_nodes(result):
        if n in kept_nodes:
            continue
        b = result.scene.bone_of_node(n)
        assert np.abs(result.scene.rest_translation[b]).max() <= 1e-12
        assert quat.angle(result.scene.rest_rotation[b]) <= 1e-12
        assert np.abs(result.scene.rest_scale[b] - 1).max() <= 1e-12


def test_kaykit_turns_cancel() -> None:
    asset = load(SHARED / "multi" / "kaykit_animations" / "Med_General.glb")
    result = load_bytes(to_bytes(bake_wrappers(asset)[0]))
    sk = result.skeletons[0]
    root = sk.find("root")
    assert float(quat.angle(sk.rest_rotation[root])) <= 1e-6
    top = sk.find("Rig_Medium")
    assert float(quat.angle(sk.rest_rotation[top])) == 0.0


def test_normal_file_is_unchanged() -> None:
    asset = load(SHARED / "gltf" / "Fox.glb")
    baked, done, kept = bake_wrappers(asset)
    assert done == [] and kept == []
    assert to_bytes(baked) == to_bytes(asset)


@pytest.mark.parametrize("path", [SHARED / "gltf" / "CesiumMan.glb",
                                  SHARED / "multi" / "kaykit_adventurers" / "Knight.glb",
                                  SHARED / "gltf" / "Fox.glb"], ids=lambda p: p.name)
@pytest.mark.parametrize("k, turn", [(0.01, 0.0), (2.5, -90.0), (1.0, 180.0)])
def test_similarity_moves_everything_by_g(path: Path, k: float, turn: float) -> None:
    asset = load(path)
    q = quat.from_axis_angle([1.0, 0.0, 0.0], np.radians(turn))
    out = to_bytes(apply_similarity(asset, k, q))
    g = np.eye(4)
    g[:3, :3] = k * quat.to_matrix(q)
    err = compare(asset, to_bytes(asset), load_bytes(out), out, g=g)
    h = _height(asset)
    assert err.position <= TOL * h and err.rotation <= TOL and err.vertex <= TOL * h, err


def test_absorbed_root_scale_keeps_joints_and_vertices() -> None:
    from animtool.core.rig_bake import absorb_root_scales, top_joints
    asset = load(SHARED / "gltf" / "CesiumMan.glb")
    top = top_joints(asset)[0]
    b = asset.scene.bone_of_node(top)
    big = asset.with_node_transforms({top: (asset.scene.rest_translation[b] * 100,
                                            asset.scene.rest_rotation[b], np.full(3, 100.0))})
    big = load_bytes(to_bytes(big))
    out, done = absorb_root_scales(big)
    assert [d.scale for d in done] == [100.0]
    data = to_bytes(out)
    result = load_bytes(data)
    assert result.scene.rest_scale[result.scene.bone_of_node(top)].tolist() == [1.0] * 3
    err = compare(big, to_bytes(big), result, data)
    h = _height(big)
    assert err.position <= TOL * h and err.rotation <= TOL and err.vertex <= TOL * h, err
