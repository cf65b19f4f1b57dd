"""``animtool preview --mesh``: skinned meshes posed by linear blend skinning, drawn as a
silhouette behind the skeleton; checked numerically (against a per-vertex reference and
trimesh) and in the picture. Shared assets skip visibly when ../shared/assets is missing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pictures import (
    figure_pixels,
    glb_without_meshes,
    needs_matplotlib,
    pixel_of,
    pixels,
    png_size,
    run_cli,
    shared_gltf,
)

from animtool.core.skinning import joint_matrices, linear_blend_skinning, rigid_transform
from animtool.core.transform import trs_to_matrix
from animtool.errors import UsageError
from animtool.io.anyformat import load_any
from animtool.io.meshes import read_meshes
from animtool.preview import SILHOUETTE, build_sheet, pose_mesh, preview_png, project

SAMPLE = Path(__file__).resolve().parents[1] / "sample_assets" / "humanoid.glb"
TOL = 1e-9  # scene units: float64 LBS against a per-vertex loop
SILHOUETTE_RGB = np.array([int(SILHOUETTE[i:i + 2], 16) / 255.0 for i in (1, 3, 5)])


def _asset(which: str):
    if which == "humanoid":
        return load_any(SAMPLE), "Walk"
    path = shared_gltf(which)
    asset = load_any(path)
    return asset, asset.clips[0].name if which != "Fox.glb" else "Walk"


CASES = ["humanoid", "CesiumMan.glb", "Fox.glb"]


def _reference_vertex(asset, clip, t: float, part, v: int) -> np.ndarray:
    """One vertex by the glTF rule, written out: world matrices by walking each joint's node
    chain up to the root (one matrix product per node), times its inverse bind matrix."""
    scene = asset.scene
    pose = clip.sample(scene, [t])
    binding = next(b for sk in asset.skeletons for b in sk.skins if b.index == part.skin)
    sk = next(sk for sk in asset.skeletons if binding in sk.skins)
    out = np.zeros(3)
    for k in range(part.joints.shape[1]):
        w = part.weights[v, k]
        if w == 0:
            continue
        j = int(part.joints[v, k])
        bone = scene.bone_of_node(int(sk.nodes[binding.joints[j]]))
        m = np.eye(4)
        while bone >= 0:
            local = trs_to_matrix(pose.translation[0, bone], pose.rotation[0, bone],
                                  pose.scale[0, bone])
            m = local @ m
            bone = int(scene.parents[bone])
        out += w * (m @ binding.inverse_bind[j] @ np.append(part.positions[v], 1.0))[:3]
    return out


@pytest.mark.parametrize("which", CASES)
def test_posed_mesh_matches_reference_lbs(which: str) -> None:
    asset, clip_name = _asset(which)
    clip = asset.clip(clip_name)
    times = np.linspace(clip.start, clip.end, 3)
    posed = pose_mesh(asset, clip, times)
    part = next(p for p in read_meshes(asset) if p.skin is not None)
    assert posed.skinned >= 1 and posed.parts[0] == part.name
    assert posed.vertices.shape[:2] == (3, sum(len(p.positions) for p in read_meshes(asset)
                                               if p.name in posed.parts))
    rng = np.random.default_rng(7)
    for v in rng.choice(len(part.positions), 6, replace=False):
        for f, t in enumerate(times):
            ref = _reference_vertex(asset, clip, float(t), part, int(v))
            scale = max(1.0, float(np.abs(ref).max()))
            assert np.allclose(posed.vertices[f, v], ref, atol=TOL * scale), (which, v, t)
    # the mesh moves with the clip: poses differ by a visible fraction of the mesh's size
    size = np.ptp(posed.vertices[0], axis=0).max()
    assert np.abs(posed.vertices[1] - posed.vertices[0]).max() > 0.02 * size


@pytest.mark.parametrize("which", ["humanoid", "CesiumMan.glb"])
def test_mesh_reader_agrees_with_trimesh(which: str) -> None:
    import trimesh

    asset, _ = _asset(which)
    path = SAMPLE if which == "humanoid" else shared_gltf(which)
    geometry = list(trimesh.load(path, force="scene", process=False).geometry.values())
    parts = read_meshes(asset)
    assert len(parts) == len(geometry) == 1
    assert np.allclose(parts[0].positions, geometry[0].vertices, atol=1e-6)
    assert np.array_equal(parts[0].triangles, geometry[0].faces)
    assert np.allclose(parts[0].weights.sum(axis=1), 1.0)


def test_skinning_math() -> None:
    rng = np.random.default_rng(3)
    p = rng.normal(size=(50, 3))
    joints = rng.integers(0, 4, size=(50, 4))
    w = rng.random((50, 4))
    w /= w.sum(axis=1, keepdims=True)
    bind = trs_to_matrix(rng.normal(size=(4, 3)), rng.normal(size=(4, 4)) / 2 + [0, 0, 0, 1],
                         np.ones((4, 3)))
    inverse_bind = np.linalg.inv(bind)
    # joints at their bind pose: every vertex stays where it is
    rest = linear_blend_skinning(p, joints, w, joint_matrices(bind[None], inverse_bind))
    assert np.allclose(rest[0], p, atol=1e-12)
    # every joint moved by the same rigid motion: the mesh moves rigidly
    move = trs_to_matrix([0.5, -1.0, 2.0], [0.0, np.sin(0.4), 0.0, np.cos(0.4)], [1, 1, 1])
    moved = linear_blend_skinning(p, joints, w, joint_matrices((move @ bind)[None],
                                                               inverse_bind))
    assert np.allclose(moved[0], rigid_transform(p, move[None])[0], atol=1e-12)
    # one joint turned half way: a vertex bound half to it lies half way (linear blend)
    turned = bind.copy()
    turned[1] = trs_to_matrix([0, 0, 0], [0, 0, 1, 0], [1, 1, 1]) @ bind[1]
    half = linear_blend_skinning(p[:1], np.array([[0, 1, 0, 0]]), np.array([[0.5, 0.5, 0, 0]]),
                                 joint_matrices(turned[None], inverse_bind))
    flipped = (turned[1] @ inverse_bind[1] @ np.append(p[0], 1))[:3]
    assert np.allclose(half[0, 0], (p[0] + flipped) / 2, atol=1e-12)


def _inside(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """``(N,)`` whether 2D points lie in any of the ``(T, 3, 2)`` triangles."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]

    def cross(o: np.ndarray, d: np.ndarray, q: np.ndarray) -> np.ndarray:
        return ((d[None, :, 0] - o[None, :, 0]) * (q[:, None, 1] - o[None, :, 1])
                - (d[None, :, 1] - o[None, :, 1]) * (q[:, None, 0] - o[None, :, 0]))

    s1, s2, s3 = cross(a, b, points), cross(b, c, points), cross(c, a, points)
    inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
    return inside.any(axis=1)


def _weighted_joints(asset, sheet) -> np.ndarray:
    """Sheet bone indices of the joints that carry some vertex (weight > 0.25)."""
    part = next(p for p in read_meshes(asset) if p.skin is not None)
    sk = max(asset.skeletons, key=lambda s: s.bone_count)
    binding = next(b for b in sk.skins if b.index == part.skin)
    heavy = np.unique(part.joints[part.weights > 0.25])
    return np.asarray(binding.joints[heavy])


@needs_matplotlib
@pytest.mark.parametrize("which", ["humanoid", "CesiumMan.glb", "Fox.glb"])
def test_silhouette_covers_the_joints(which: str) -> None:
    from animtool.plot import require_matplotlib
    from animtool.preview import render_sheet

    asset, clip_name = _asset(which)
    sheet = build_sheet(asset, clip_name, frames=3, mesh=True)
    joints = _weighted_joints(asset, sheet)
    assert len(joints) >= 10
    # numerically: each joint that carries vertices lies inside its posed mesh's projection
    for f in range(3):
        tri = project(sheet.mesh.vertices[f], "front")[sheet.mesh.triangles]
        inside = _inside(project(sheet.joints[f, joints], "front"), tri)
        assert inside.mean() >= 0.9, (which, f, inside.mean())
    # in the picture: the silhouette alone is painted at those joints' pixels ...
    plt = require_matplotlib()
    fig, panels = render_sheet(sheet, "front", (900, 500), skeleton=False)
    try:
        img = figure_pixels(fig)
        covered = []
        for panel in panels:
            rc = pixel_of(fig, panel.ax, project(sheet.joints[panel.frame, joints], "front"))
            covered.append(np.abs(img[rc[:, 0], rc[:, 1]] - SILHOUETTE_RGB).max(axis=1) < 0.03)
        assert np.concatenate(covered).mean() >= 0.85, which
    finally:
        plt.close(fig)
    # ... and with the skeleton, the joint dots are drawn over it (the silhouette is behind)
    fig, panels = render_sheet(sheet, "front", (900, 500))
    try:
        img = figure_pixels(fig)
        panel = panels[0]
        rc = pixel_of(fig, panel.ax, project(sheet.joints[0, joints], "front"))
        on_dot = np.abs(img[rc[:, 0], rc[:, 1]] - SILHOUETTE_RGB).max(axis=1) > 0.1
        assert on_dot.mean() >= 0.9
        sil = (np.abs(img - SILHOUETTE_RGB).max(axis=-1) < 0.03).sum()
        assert sil > 2000  # a filled body, not an outline
    finally:
        plt.close(fig)


@needs_matplotlib
def test_preview_mesh_command(capsys, tmp_path: Path) -> None:
    plain, meshed = tmp_path / "plain.png", tmp_path / "mesh.png"
    code, _, err = run_cli(capsys, "preview", SAMPLE, "-o", plain, "--clip", "Walk",
                           "--frames", "4", "--size", "800x400")
    assert code == 0, err
    code, out, err = run_cli(capsys, "preview", SAMPLE, "-o", meshed, "--clip", "Walk",
                             "--frames", "4", "--size", "800x400", "--mesh")
    assert code == 0 and f"wrote {meshed}" in out, err
    assert png_size(meshed.read_bytes()) == (800, 400)

    def silhouette(path: Path) -> int:
        img = pixels(path.read_bytes())[..., :3]
        return int((np.abs(img - SILHOUETTE_RGB).max(axis=-1) < 0.03).sum())

    assert silhouette(plain) < 50 and silhouette(meshed) > 3000  # a few antialiased edges


@needs_matplotlib
def test_preview_mesh_without_a_skinned_mesh_exits_2(capsys, tmp_path: Path) -> None:
    bare = tmp_path / "bare.glb"
    glb_without_meshes(SAMPLE, bare)
    out = tmp_path / "x.png"
    code, _, err = run_cli(capsys, "preview", bare, "-o", out, "--clip", "Walk", "--mesh")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "--mesh" in err and "no skinned mesh" in err
    assert not out.exists()
    code, _, err = run_cli(capsys, "preview", bare, "-o", out, "--clip", "Walk")
    assert code == 0, err  # the skeleton alone still draws
    with pytest.raises(UsageError, match="no skinned mesh"):
        preview_png(load_any(bare), "Walk", frames=2, mesh=True)
