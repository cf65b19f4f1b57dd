"""Writer: rest TRS of edited nodes and inverse bind matrices of edited skins
(``Asset.with_node_transforms`` / ``with_inverse_bind_matrices``), everything else kept.

Checked on the written JSON and bytes, read with plain numpy (``core_helpers``)."""

from __future__ import annotations

import copy
from pathlib import Path

import khronos
import numpy as np
from core.core_helpers import read_float_accessor
from core.rig_measure import document_of

from animtool.core import quat
from animtool.io import load_bytes, save, to_bytes
from animtool.io.gltf import load

GLTF = Path(__file__).resolve().parents[2].parent / "shared" / "assets" / "gltf"


def test_edited_node_gets_trs_and_nothing_else_changes() -> None:
    asset = load(GLTF / "Fox.glb")
    r = quat.from_axis_angle([0.0, 1.0, 0.0], 0.5)
    out = asset.with_node_transforms({0: (np.array([1.0, 2.0, 3.0]), r, np.full(3, 2.0))})
    before, bin_before = document_of(to_bytes(asset))
    after, bin_after = document_of(to_bytes(out))
    node = after["nodes"][0]
    assert node["translation"] == [1.0, 2.0, 3.0] and node["scale"] == [2.0, 2.0, 2.0]
    np.testing.assert_allclose(node["rotation"], r, atol=0)
    want = copy.deepcopy(before)
    want["nodes"][0] = {k: v for k, v in before["nodes"][0].items()
                        if k not in ("translation", "rotation", "scale")} | {
        "translation": node["translation"], "rotation": node["rotation"],
        "scale": node["scale"]}
    assert after == want
    assert bin_after == bin_before
    back = load_bytes(to_bytes(out))
    assert back.scene.rest_scale[back.scene.bone_of_node(0)].tolist() == [2.0] * 3


def test_matrix_node_becomes_trs_and_identity_parts_are_left_out() -> None:
    asset = load(GLTF / "CesiumMan.glb")
    assert "matrix" in asset.source.document["nodes"][0]
    out = asset.with_node_transforms({0: (np.zeros(3), quat.IDENTITY, np.ones(3))})
    doc, _ = document_of(to_bytes(out))
    assert {"matrix", "translation", "rotation", "scale"}.isdisjoint(doc["nodes"][0])


def test_edited_inverse_binds_get_a_new_accessor(tmp_path: Path) -> None:
    asset = load(GLTF / "CesiumMan.glb")
    skin = asset.skeletons[0].skins[0]
    g = np.diag([0.5, 0.5, 0.5, 1.0])
    out = asset.with_inverse_bind_matrices({skin.index: g @ skin.inverse_bind})
    doc, buffers = document_of(to_bytes(out))
    got = read_float_accessor(doc, buffers, doc["skins"][0]["inverseBindMatrices"])
    np.testing.assert_allclose(got.reshape(-1, 4, 4).transpose(0, 2, 1),
                               (g @ skin.inverse_bind).astype(np.float32), atol=0)
    before, old_buffers = document_of(to_bytes(asset))
    assert len(doc["accessors"]) == len(before["accessors"])  # the old one is dropped
    for m_old, m_new in zip(before["meshes"], doc["meshes"], strict=True):
        for p_old, p_new in zip(m_old["primitives"], m_new["primitives"], strict=True):
            for key in ("POSITION", "NORMAL", "WEIGHTS_0"):
                np.testing.assert_array_equal(
                    read_float_accessor(before, old_buffers, p_old["attributes"][key]),
                    read_float_accessor(doc, buffers, p_new["attributes"][key]))
    ok, _ = khronos.validator_available()
    if ok:
        src, dst = tmp_path / "in.glb", tmp_path / "out.glb"
        save(asset, src)
        save(out, dst)
        assert khronos.new_problems(khronos.validate(src), khronos.validate(dst)) == []
