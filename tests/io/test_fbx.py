"""FBX import (ufbx): skeleton, clips, skinned meshes, against assimp (impasse) and ufbx, glTF out.

The rigs are Debian's ``assimp-testmodels`` (``/usr/share/assimp/models``); tests that need
them skip with a visible reason when the package is not installed. assimp is read through the
``impasse`` package (tests only). assimp keeps the file's unit (cm) and these files are +Y up,
so its world positions times the file's unit (0.01 m) are animtool's. Both rigs carry one
skinned mesh; animation_with_skeleton.fbx has vertices with 5 and 6 influences.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path
from typing import Any

import khronos
import numpy as np
import pytest

import animtool
from animtool.core import quat, transform
from animtool.core.skinning import joint_matrices, linear_blend_skinning
from animtool.errors import InputError, UsageError
from animtool.io.anyformat import input_kind, load_any
from animtool.io.meshes import read_meshes

ufbx = pytest.importorskip("ufbx", reason="ufbx not installed (pip install 'animtool[fbx]')")

from animtool.io import fbx_mesh  # noqa: E402
from animtool.io.fbx import FbxError, axes_matrix, load_fbx  # noqa: E402

MODELS = Path("/usr/share/assimp/models/FBX")
# Blender exports in the package: file unit cm, +Y up; (file, bones, frames of the stack)
RIGS = {"animation_with_skeleton.fbx": (17, 21), "huesitos.fbx": (12, 40)}
UNIT = 0.01  # m per file unit of both rigs
TOL = 1e-4  # of the rig's height (the issue's bound)


def _rig(name: str) -> Path:
    if not MODELS.is_dir():
        pytest.skip(f"{MODELS} is absent (install Debian's assimp-testmodels)")
    path = MODELS / name
    if not path.is_file():
        pytest.skip(f"{path} is absent from assimp-testmodels")
    return path


@pytest.fixture(params=sorted(RIGS))
def rig(request: pytest.FixtureRequest) -> Path:
    return _rig(request.param)


def _skeleton(asset: animtool.Asset) -> Any:
    return asset.skeletons[0]


def _height(asset: animtool.Asset) -> float:
    pos = _skeleton(asset).rest_world_matrices()[:, :3, 3]
    return float(np.ptp(pos, axis=0).max())


# ---------------------------------------------------------------------------- assimp
def _impasse_scene(path: Path) -> Any:
    try:
        import impasse
    except Exception as exc:  # ImportError, or the assimp library itself missing (OSError)
        pytest.skip(f"impasse (assimp) not usable: {type(exc).__name__}: {exc}")
    return impasse.load(str(path))


def _trs_matrix(t: Any, r_wxyz: Any, s: Any) -> np.ndarray:
    r = np.asarray(r_wxyz, dtype=np.float64)
    return transform.trs_to_matrix(np.asarray(t, dtype=np.float64),
                                   np.array([r[1], r[2], r[3], r[0]]),
                                   np.asarray(s, dtype=np.float64))


def _impasse_world(scene: Any, tick: float | None) -> dict[str, np.ndarray]:
    """World position of the assimp nodes, at rest (``None``) or at ``tick``.

    At a tick, only nodes whose every animated ancestor channel (and their own) has a key
    there, or is constant, are returned: assimp keeps the file's sparse curve keys, and its
    linear blend between them is not the FBX curve that ufbx evaluates.
    """
    local: dict[str, np.ndarray] = {}
    exact: dict[str, bool] = {}
    if tick is not None:
        for ch in scene.animations[0].channels:
            vals = []
            ok = True
            for ks in (ch.position_keys, ch.rotation_keys, ch.scaling_keys):
                hit = [k.value for k in ks if abs(k.time - tick) < 1e-6]
                constant = np.ptp(np.array([k.value for k in ks]), axis=0).max() == 0
                ok = ok and bool(hit or constant)
                vals.append(hit[0] if hit else ks[0].value)
            local[ch.node_name] = _trs_matrix(*vals)
            exact[ch.node_name] = ok
    out: dict[str, np.ndarray] = {}

    def walk(node: Any, parent: np.ndarray, ok: bool) -> None:
        m = local.get(node.name, np.asarray(node.transformation, dtype=np.float64))
        world = parent @ m
        ok = ok and exact.get(node.name, True)
        if ok:
            out[node.name] = world[:3, 3].copy()
        for child in node.children:
            walk(child, world, ok)

    walk(scene.root_node, np.eye(4), True)
    return out


def _animtool_world(asset: animtool.Asset, times: np.ndarray) -> tuple[tuple[str, ...],
                                                                      np.ndarray]:
    sk = _skeleton(asset)
    pose = asset.clips[0].sample(sk, times)
    world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    return sk.names, world[..., :3, 3]


# ---------------------------------------------------------------------------- tests
def test_rig_loads_with_skeleton_and_clip(rig: Path) -> None:
    bones, frames = RIGS[rig.name]
    logged: list[str] = []
    asset = load_fbx(rig, log=logged.append)
    sk = _skeleton(asset)
    # the skeleton as exported plus the "Armature_" node animtool puts above it
    assert sk.bone_count == bones + 1
    assert "Armature" in sk.names and "Bone" in sk.names
    assert sk.names[0] == "Armature_" and sk.parents[0] == -1
    assert len(asset.clips) == 1
    clip = asset.clips[0]
    assert clip.name.startswith("Armature|")
    assert clip.tracks and all(t.interpolation == "LINEAR" for t in clip.tracks)
    assert {len(t.times) for t in clip.tracks} == {frames}
    assert len(logged) == 1 and "0.01 m per unit" in logged[0]
    assert asset.source.path == rig


def test_rest_pose_matches_assimp(rig: Path) -> None:
    asset = load_fbx(rig)
    theirs = _impasse_world(_impasse_scene(rig), None)
    sk = _skeleton(asset)
    mine = sk.rest_world_matrices()[:, :3, 3]
    names = [n for n in sk.names if n in theirs]
    assert len(names) == sk.bone_count - 1  # all but animtool's "Armature_"
    got = np.array([mine[sk.names.index(n)] for n in names])
    want = UNIT * np.array([theirs[n] for n in names])
    err = np.abs(got - want).max()
    assert err <= TOL * _height(asset), f"rest error {err:.3g} m, height {_height(asset):.3g}"


def test_animation_matches_assimp(rig: Path) -> None:
    """Every frame of the stack; at each, every joint assimp has exact keys for."""
    asset = load_fbx(rig)
    scene = _impasse_scene(rig)
    tps = scene.animations[0].ticks_per_second or 25.0
    frames = RIGS[rig.name][1]
    ticks = np.arange(frames, dtype=np.float64)  # the stacks start at 0, a key every frame
    names, mine = _animtool_world(asset, ticks / tps)
    height = _height(asset)
    worst, compared = 0.0, 0
    for f, tick in enumerate(ticks):
        theirs = _impasse_world(scene, float(tick))
        common = [n for n in names if n in theirs]
        compared += len(common)
        got = np.array([mine[f, names.index(n)] for n in common])
        want = UNIT * np.array([theirs[n] for n in common])
        worst = max(worst, float(np.abs(got - want).max()))
    assert compared >= 2 * frames  # joint-frames compared (huesitos: 100 of 480)
    assert worst <= TOL * height, f"error {worst:.3g} m, height {height:.3g}"
    # the animation moves the joints (the comparison is not of the rest pose only)
    rest = _skeleton(asset).rest_world_matrices()[:, :3, 3]
    assert np.abs(mine - rest).max() > 1e-3 * height


def test_written_gltf_passes_khronos(rig: Path, tmp_path: Path) -> None:
    asset = load_fbx(rig)
    out = tmp_path / "rig.glb"
    animtool.save(asset, out)
    back = animtool.load(out)
    assert _skeleton(back).names == _skeleton(asset).names
    assert len(back.clips) == 1
    available, why = khronos.validator_available()
    if not available:
        pytest.skip(f"Khronos glTF-Validator unavailable: {why}")
    report = khronos.validate(out)
    assert report["issues"]["numErrors"] == 0, khronos.format_issues(report)


def test_load_any_reads_fbx(rig: Path) -> None:
    assert input_kind(rig) == "fbx"
    asset = load_any(rig, fps=10)
    assert len(asset.clips) == 1
    times = asset.clips[0].tracks[0].times
    # every 0.1 s from the stack's start, and its end always included
    assert np.allclose(np.diff(times)[:-1], 0.1) and 0 < np.diff(times)[-1] <= 0.1 + 1e-9


def test_units_and_up_options(tmp_path: Path) -> None:
    rig = _rig("huesitos.fbx")
    base = load_fbx(rig)
    rest = _skeleton(base).rest_world_matrices()[:, :3, 3]
    metres = _skeleton(load_fbx(rig, units="m")).rest_world_matrices()[:, :3, 3]
    assert np.allclose(metres, 100 * rest)
    scaled = _skeleton(load_fbx(rig, scale=0.02)).rest_world_matrices()[:, :3, 3]
    assert np.allclose(scaled, 2 * rest)
    # declaring the (Y-up) file Z-up turns it: (x, y, z) -> (x, z, -y)
    turned = _skeleton(load_fbx(rig, up="z")).rest_world_matrices()[:, :3, 3]
    assert np.allclose(turned, rest @ axes_matrix(0, 4, 3).T, atol=1e-9)
    with pytest.raises(UsageError):
        load_fbx(rig, scale=1.0, units="cm")
    with pytest.raises(UsageError):
        load_fbx(rig, up="x")
    with pytest.raises(UsageError):
        load_fbx(rig, fps=0)


def test_axes_matrix() -> None:
    assert np.array_equal(axes_matrix(0, 2, 4), np.eye(3))
    z_up = axes_matrix(0, 4, 3)  # right +X, up +Z, front -Y
    assert np.allclose(z_up @ [0, 0, 1], [0, 1, 0]) and np.allclose(z_up @ [0, -1, 0],
                                                                      [0, 0, 1])
    assert np.isclose(np.linalg.det(z_up), 1.0)
    assert np.allclose(quat.to_matrix(quat.from_matrix(z_up)), z_up)
    with pytest.raises(FbxError, match="left-handed"):
        axes_matrix(1, 2, 4)


@pytest.mark.parametrize("data", [b"", b"not an fbx at all\n" * 20,
                                  b"Kaydara FBX Binary  \x00\x1a\x00garbage"])
def test_broken_fbx_is_one_line_input_error(tmp_path: Path, data: bytes) -> None:
    bad = tmp_path / "broken.fbx"
    bad.write_bytes(data)
    with pytest.raises(InputError) as err:
        load_any(bad)
    message = str(err.value)
    assert "\n" not in message and str(bad) in message


def test_truncated_rig_is_input_error(tmp_path: Path) -> None:
    rig = _rig("huesitos.fbx")
    bad = tmp_path / "cut.fbx"
    bad.write_bytes(rig.read_bytes()[:5000])
    with pytest.raises(InputError) as err:
        load_fbx(bad)
    assert "\n" not in str(err.value)


def test_missing_file_and_no_skeleton(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_fbx(tmp_path / "absent.fbx")
    box = _rig("box.fbx")
    with pytest.raises(InputError, match="no skeleton"):
        load_fbx(box)


def test_every_packaged_fbx_loads_or_fails_cleanly() -> None:
    if not MODELS.is_dir():
        pytest.skip(f"{MODELS} is absent (install Debian's assimp-testmodels)")
    files = sorted(p for p in MODELS.rglob("*") if p.suffix.lower() == ".fbx")
    loaded = 0
    for path in files:
        try:
            asset = load_fbx(path, mesh=False)
        except InputError as exc:
            assert "\n" not in str(exc)
            continue
        loaded += 1
        assert asset.skeletons
    assert loaded >= len([n for n in RIGS if (MODELS / n).is_file()])


def test_armature_scale_is_baked() -> None:
    """The Blender export scales its "Armature" 100 (a cm file); animtool leaves no scale."""
    rig = _rig("animation_with_skeleton.fbx")
    asset = load_fbx(rig)
    sk = _skeleton(asset)
    assert np.allclose(sk.rest_scale, 1.0)
    world = sk.rest_world_matrices()
    assert np.allclose(np.linalg.det(world[:, :3, :3]), 1.0, atol=1e-5)
    assert not any(t.path == "scale" for t in asset.clips[0].tracks)


def test_generator_names_fbx_import() -> None:
    asset = load_fbx(_rig("huesitos.fbx"))
    assert asset.source.document["asset"]["generator"] == "animtool (FBX import)"


# ---------------------------------------------------------------------------- skinned meshes
def _saved(asset: animtool.Asset, tmp_path: Path, name: str = "rig.glb") -> animtool.Asset:
    out = tmp_path / name
    animtool.save(asset, out)
    return animtool.load(out)


def _ufbx_mesh(path: Path, times: np.ndarray) -> dict[str, np.ndarray]:
    """ufbx's own view of the file's (single) skinned mesh, file units (see
    ``ufbx_reference.py``, run in a child process: ufbx 0.0.5 can crash the interpreter)."""
    script = Path(__file__).with_name("ufbx_reference.py")
    proc = subprocess.run([sys.executable, str(script), str(path), *map(repr, map(float, times))],
                          capture_output=True, check=False, timeout=300)
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")[-2000:]
    return pickle.loads(proc.stdout)


def _gltf_skinned(asset: animtool.Asset, times: np.ndarray | None) -> tuple[Any, np.ndarray]:
    """The written mesh part and its glTF linear-blend-skinned positions ``(T, V, 3)`` (m)
    at ``times`` of the first clip (``None``: the rest pose)."""
    parts = read_meshes(asset)
    assert len(parts) == 1
    part = parts[0]
    sk = _skeleton(asset)
    skin = next(s for s in sk.skins if s.index == part.skin)
    if times is None:
        world = sk.rest_world_matrices()[None]
    else:
        pose = asset.clips[0].sample(sk, times)
        world = sk.world_matrices(pose.translation, pose.rotation, pose.scale)
    mats = joint_matrices(world[:, skin.joints], skin.inverse_bind)
    return part, linear_blend_skinning(part.positions, part.joints, part.weights, mats)


def _nearest(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each row of ``a`` (N, 3): the index of the nearest row of ``b`` and its distance."""
    d = np.linalg.norm(a[:, None] - b[None], axis=-1)
    k = d.argmin(axis=1)
    return k, d[np.arange(len(a)), k]


def test_real_skinned_mesh_replaces_stick_mesh(rig: Path, tmp_path: Path) -> None:
    logged: list[str] = []
    asset = _saved(load_fbx(rig, log=logged.append), tmp_path)
    doc = asset.source.document
    assert [m["name"] for m in doc["meshes"]] == [{"huesitos.fbx": "Cylinder",
                                                   "animation_with_skeleton.fbx": "Cube.001"}
                                                  [rig.name]]
    prim = doc["meshes"][0]["primitives"][0]
    assert set(prim["attributes"]) == {"POSITION", "NORMAL", "TEXCOORD_0", "JOINTS_0",
                                       "WEIGHTS_0"}
    assert doc["accessors"][prim["attributes"]["JOINTS_0"]]["componentType"] == 5121
    assert len(doc["materials"]) == 1
    mesh_node = next(n for n in doc["nodes"] if "mesh" in n)
    assert doc["skins"][mesh_node["skin"]]["joints"] == list(range(_skeleton(asset).bone_count
                                                                   - 1))
    part = read_meshes(asset)[0]
    assert part.joints is not None and part.weights is not None
    assert np.allclose(part.weights.sum(axis=1), 1.0, atol=1e-6)
    assert part.joints.shape[1] == 4 and len(part.triangles) > 100
    assert "1 skinned mesh(es)" in logged[0]
    # the stick mesh is still there on request of a file without a mesh: mesh=False has none
    assert "meshes" not in load_fbx(rig, mesh=False).source.document


@pytest.mark.parametrize("influences", [4, 8])
def test_skinned_mesh_matches_ufbx_evaluation(rig: Path, tmp_path: Path,
                                              influences: int) -> None:
    """glTF skinning of the written file against ufbx's, at 5 frames and at rest.

    With 8 influences every vertex must match; with the default 4 the vertices with at most
    4 influences must (the others lose their smallest weights: measured, not bounded here).
    """
    asset = _saved(load_fbx(rig, max_influences=influences), tmp_path)
    times = np.unique(np.concatenate([t.times for t in asset.clips[0].tracks]))
    times = times[np.linspace(0, len(times) - 1, 5).astype(int)]
    theirs = _ufbx_mesh(rig, times)
    part, mine = _gltf_skinned(asset, times)
    cp, dist = _nearest(part.positions, UNIT * theirs["bind"])  # glTF vertex -> control point
    height = _skeleton(asset).rig_height()
    assert dist.max() <= TOL * height
    exact = theirs["influences"][cp] <= influences
    err = np.linalg.norm(mine - UNIT * theirs["posed"][:, cp], axis=-1)
    assert err[:, exact].max() <= TOL * height, f"{err[:, exact].max():.3g} m of {height:.3g}"
    moved = np.linalg.norm(theirs["posed"] - theirs["posed"][:1], axis=-1).max() * UNIT
    assert moved > 0.05 * height  # the frames pose the mesh (not only the rest pose compared)
    _, rest = _gltf_skinned(asset, None)
    rest_err = np.abs(rest[0] - UNIT * theirs["rest"][cp])[exact].max()
    assert rest_err <= TOL * height
    if influences == 8:
        assert exact.all()
    elif rig.name == "animation_with_skeleton.fbx":
        assert not exact.all()  # vertices with 5-6 influences exist, and lose the smallest


def test_bind_mesh_matches_assimp(rig: Path, tmp_path: Path) -> None:
    """The written bind-pose vertices and assimp's mesh (node world times its vertices)."""
    asset = _saved(load_fbx(rig), tmp_path)
    scene = _impasse_scene(rig)
    found: list[np.ndarray] = []

    def walk(node: Any, parent: np.ndarray) -> None:
        world = parent @ np.asarray(node.transformation, dtype=np.float64)
        for mesh in node.meshes:
            v = np.asarray(mesh.vertices, dtype=np.float64)
            found.append(v @ world[:3, :3].T + world[:3, 3])
        for child in node.children:
            walk(child, world)

    walk(scene.root_node, np.eye(4))
    assert len(found) == 1
    theirs = UNIT * found[0]
    mine = read_meshes(asset)[0].positions
    height = _skeleton(asset).rig_height()
    _, there = _nearest(mine, theirs)
    _, back = _nearest(theirs, mine)
    assert max(there.max(), back.max()) <= TOL * height


def test_mesh_glb_passes_khronos_without_new_warnings(rig: Path, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    real = tmp_path / "real.glb"
    animtool.save(load_fbx(rig, max_influences=8), real)
    monkeypatch.setattr(fbx_mesh, "skinned_primitive", lambda *args: None)
    stick = tmp_path / "stick.glb"
    animtool.save(load_fbx(rig), stick)
    monkeypatch.undo()
    assert animtool.load(stick).source.document["meshes"][0]["name"] == "Bones"
    available, why = khronos.validator_available()
    if not available:
        pytest.skip(f"Khronos glTF-Validator unavailable: {why}")
    before, after = khronos.validate(stick), khronos.validate(real)
    assert after["issues"]["numErrors"] == 0, khronos.format_issues(after)
    assert khronos.new_problems(before, after) == [], khronos.format_issues(after)


def test_eight_influences_add_joints_1_only_when_needed(tmp_path: Path) -> None:
    wide = _saved(load_fbx(_rig("animation_with_skeleton.fbx"), max_influences=8), tmp_path)
    attrs = wide.source.document["meshes"][0]["primitives"][0]["attributes"]
    assert {"JOINTS_1", "WEIGHTS_1"} <= set(attrs)
    narrow = _saved(load_fbx(_rig("huesitos.fbx"), max_influences=8), tmp_path, "h.glb")
    attrs = narrow.source.document["meshes"][0]["primitives"][0]["attributes"]
    assert "JOINTS_1" not in attrs  # no vertex has more than 4
    with pytest.raises(UsageError, match="max_influences"):
        load_fbx(_rig("huesitos.fbx"), max_influences=5)


def test_every_packaged_fbx_loads_with_meshes_or_fails_cleanly() -> None:
    if not MODELS.is_dir():
        pytest.skip(f"{MODELS} is absent (install Debian's assimp-testmodels)")
    skinned = 0
    for path in sorted(p for p in MODELS.rglob("*") if p.suffix.lower() == ".fbx"):
        try:
            asset = load_fbx(path)
        except InputError as exc:
            assert "\n" not in str(exc)
            continue
        skinned += any(m["name"] != "Bones" for m in asset.source.document.get("meshes", []))
    assert skinned >= len([n for n in RIGS if (MODELS / n).is_file()])


def test_fan_triangles_and_top_influences() -> None:
    faces = np.array([[0, 3], [3, 4], [7, 2], [9, 5]])
    tris = fbx_mesh.fan_triangles(faces)
    assert tris.tolist() == [[0, 1, 2], [3, 4, 5], [3, 5, 6],
                             [9, 10, 11], [9, 11, 12], [9, 12, 13]]
    # vertex 0: 6 weights on clusters 0..5 (cluster 5 binds no bone, clusters 3 and 4 share a
    # bone); vertex 1: none
    data = fbx_mesh.MeshData(
        name="m", positions=np.zeros((2, 3)), corner_vertex=np.zeros(0, dtype=np.int64),
        faces=np.zeros((0, 2), dtype=np.int64), normals=None, uvs=None,
        reversed_winding=False, cluster_bones=np.array([7, 2, 5, 9, 9, -1]),
        geometry_to_bone=np.zeros((6, 4, 4)), bind_to_world=np.zeros((6, 4, 4)),
        bone_to_world=np.zeros((6, 4, 4)), weight_begin=np.array([0, 6]),
        weight_count=np.array([6, 0]), weight_cluster=np.arange(6),
        weight_value=np.array([0.4, 0.1, 0.3, 0.2, 0.15, 0.5]))
    joints, weights = fbx_mesh.top_influences(data, data.cluster_bones, 4)
    assert joints[0].tolist() == [7, 9, 5, 2]  # 0.4, 0.2 + 0.15, 0.3, 0.1
    assert np.allclose(weights[0], np.array([0.4, 0.35, 0.3, 0.1]) / 1.15)
    assert weights[1].tolist() == [0, 0, 0, 0] and joints[1].tolist() == [0, 0, 0, 0]


def test_a_reader_crash_on_the_meshes_falls_back_to_the_stick_mesh(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """ufbx 0.0.5 can crash on mesh objects: the reading child dies, the file is read again
    without geometry, and the import goes on with a stick mesh and says why."""
    import animtool.io.fbx as fbx_module

    real_run = subprocess.run

    def crash_with_geometry(cmd: list[str], **kw: Any) -> Any:
        if cmd[-1] == "1":  # the child asked for the meshes: it "segfaults"
            return subprocess.CompletedProcess(cmd, -11, b"", b"")
        return real_run(cmd, **kw)

    monkeypatch.setattr(fbx_module.subprocess, "run", crash_with_geometry)
    logged: list[str] = []
    asset = load_fbx(_rig("huesitos.fbx"), log=logged.append)
    assert len(asset.clips) == 1 and _skeleton(asset).bone_count > 10
    assert "the meshes could not be read (ufbx failed: signal 11)" in logged[0]
    assert [m["name"] for m in asset.source.document["meshes"]] == ["Bones"]
