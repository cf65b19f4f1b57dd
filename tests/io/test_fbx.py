"""FBX import (ufbx): skeleton, clips, world positions against assimp (impasse), glTF out.

The rigs are Debian's ``assimp-testmodels`` (``/usr/share/assimp/models``); tests that need
them skip with a visible reason when the package is not installed. assimp is read through the
``impasse`` package (tests only). assimp keeps the file's unit (cm) and these files are +Y up,
so its world positions times the file's unit (0.01 m) are animtool's.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import khronos
import numpy as np
import pytest

import animtool
from animtool.core import quat, transform
from animtool.errors import InputError, UsageError
from animtool.io.anyformat import input_kind, load_any

ufbx = pytest.importorskip("ufbx", reason="ufbx not installed (pip install 'animtool[fbx]')")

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
