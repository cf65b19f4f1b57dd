"""BVH import: structure, world positions against independent readers, units, errors, glTF out.

The reference (``_Ref``) is written here independently of ``animtool.io.bvh``: a recursive
descent over whitespace tokens, ``np.loadtxt`` for the motion block, rotations from
``scipy.spatial.transform.Rotation.from_euler`` with the joint's channel order (upper case:
intrinsic, as BVH defines), and a chain of 4x4 matrix products per joint. ``bvhio`` (float32,
its own conventions) is a second reference when installed.
"""

from __future__ import annotations

import io
import itertools
import json
import pickle
from pathlib import Path
from typing import Any

import khronos
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import animtool
from animtool.cli.main import main as cli_main
from animtool.core import quat
from animtool.core.skeleton import Skeleton, SkinBinding
from animtool.errors import InputError, UsageError
from animtool.io import bvh as bvhmod
from animtool.io.anyformat import input_kind, load_any
from animtool.io.bvh import UNITS, euler_to_quat, load_bvh, parse_bvh, read_bvh

BVH_DIR = Path(__file__).resolve().parents[2].parent / "shared" / "assets" / "bvh"
CMU_FILES = ("131_01.bvh", "131_03.bvh")
REL_TOL = 1e-6  # of the figure height: the issue's bound for world joint positions
F32_REL_TOL = 1e-6  # of the figure height, after float32 storage in glTF (measured ~1e-7)
Z_TO_Y = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # (x, y, z) -> (x, z, -y)


# ---------------------------------------------------------------------------- reference reader
class _Ref:
    """A tiny independent BVH reader: joints (End Sites as leaves) and per-frame world matrices."""

    def __init__(self, text: str) -> None:
        head, motion = text.split("MOTION", 1)
        self.tokens = head.split()[1:]  # drop HIERARCHY
        self.i = 0
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[list[float]] = []
        self.channels: list[list[str]] = []
        while self.i < len(self.tokens):
            assert self.tokens[self.i] == "ROOT"
            self._joint(-1)
        lines = motion.strip().splitlines()
        self.frames = int(lines[0].split(":")[1])
        self.frame_time = float(lines[1].split(":")[1])
        data = "\n".join(lines[2:]).strip()
        self.motion = (np.loadtxt(io.StringIO(data), ndmin=2).reshape(self.frames, -1) if data
                       else np.zeros((self.frames, 0)))

    def _take(self) -> str:
        self.i += 1
        return self.tokens[self.i - 1]

    def _joint(self, parent: int) -> None:
        kind = self._take()
        name = f"{self.names[parent]}_End" if kind == "End" else None
        if kind == "End":
            self._take()  # Site
        else:
            name = self._take()
        me = len(self.names)
        self.names.append(name)
        self.parents.append(parent)
        self.channels.append([])
        assert self._take() == "{"
        assert self._take() == "OFFSET"
        self.offsets.append([float(self._take()) for _ in range(3)])
        if self.tokens[self.i] == "CHANNELS":
            self._take()
            self.channels[me] = [self._take() for _ in range(int(self._take()))]
        while self.tokens[self.i] != "}":
            self._joint(me)
        self._take()

    def world(self, scale: float = 1.0, up: str = "y") -> np.ndarray:
        """``(F, B, 4, 4)`` world matrices, translations scaled, Y up (for a Z-up file, the
        change of basis ``C W C^-1``: positions ``C p``, orientations re-expressed)."""
        f, b = self.frames, len(self.names)
        col = 0
        world = np.zeros((f, b, 4, 4))
        for j in range(b):
            t = np.tile(np.asarray(self.offsets[j], dtype=float), (f, 1))
            order = ""
            angles = []
            for name in self.channels[j]:
                axis = "XYZ".index(name[0])
                if name.endswith("position"):
                    t[:, axis] = self.motion[:, col]
                else:
                    order += name[0]
                    angles.append(self.motion[:, col])
                col += 1
            local = np.tile(np.eye(4), (f, 1, 1))
            if order:
                local[:, :3, :3] = Rotation.from_euler(order, np.stack(angles, axis=1),
                                                       degrees=True).as_matrix()
            local[:, :3, 3] = t * scale
            p = self.parents[j]
            world[:, j] = local if p < 0 else world[:, p] @ local
        if up == "z":
            c = np.eye(4)
            c[:3, :3] = Z_TO_Y
            world = c @ world @ c.T
        return world

def joint_skeleton(asset: Any) -> Skeleton:
    """The imported joints alone: the asset's skeleton without the "Armature" node the importer
    puts above them (an identity transform, so world matrices are unchanged)."""
    sk = asset.skeletons[0]
    assert sk.names[0].startswith("Armature") and sk.parents[0] == -1
    assert np.array_equal(sk.rest_translation[0], [0, 0, 0])
    skins = tuple(SkinBinding(b.index, b.name, b.joints - 1, b.inverse_bind, b.skeleton_node)
                  for b in sk.skins)
    return Skeleton(names=sk.names[1:], parents=np.where(sk.parents[1:] > 0,
                                                         sk.parents[1:] - 1, -1),
                    nodes=sk.nodes[1:], rest_translation=sk.rest_translation[1:],
                    rest_rotation=sk.rest_rotation[1:], rest_scale=sk.rest_scale[1:],
                    skins=skins)



def _animtool_world(asset: animtool.Asset, times: np.ndarray | None = None) -> np.ndarray:
    sk = joint_skeleton(asset)
    clip = asset.clips[0]
    t = clip.key_times() if times is None else times
    pose = clip.sample(sk, t)
    return sk.world_matrices(pose.translation, pose.rotation, pose.scale)


def _height(points: np.ndarray) -> float:
    return float(np.ptp(points[..., 1]))


@pytest.fixture(params=CMU_FILES)
def cmu_path(request: pytest.FixtureRequest) -> Path:
    path = BVH_DIR / request.param
    if not path.is_file():
        pytest.skip(f"shared BVH asset missing: {path}")
    return path


# ---------------------------------------------------------------------------- real CMU files
def test_cmu_structure_parents_and_frame_times(cmu_path: Path) -> None:
    ref = _Ref(cmu_path.read_text())
    asset = load_bvh(cmu_path)
    sk = joint_skeleton(asset)
    assert sk.names == tuple(ref.names)
    assert [sk.names[p] if p >= 0 else None for p in sk.parents] == [
        ref.names[p] if p >= 0 else None for p in ref.parents]
    assert np.array_equal(sk.nodes, np.arange(len(ref.names)))  # node i is bone i
    assert len(ref.names) == 38 and sum(n.endswith("_End") for n in ref.names) == 7
    (clip,) = asset.clips
    assert clip.name == cmu_path.stem
    frame_time = ref.frame_time
    assert frame_time == pytest.approx(0.0083333, abs=0)
    for tr in clip.tracks:
        assert tr.key_count == ref.frames
        np.testing.assert_array_equal(tr.times, np.arange(ref.frames) * frame_time)
    # rotation tracks for the 31 joints with channels, translation only for Hips
    assert sorted((tr.path, sk.names[tr.node]) for tr in clip.tracks if tr.path == "translation"
                  ) == [("translation", "Hips")]
    assert sum(tr.path == "rotation" for tr in clip.tracks) == 31
    # rest pose is the OFFSETs, baked in metres, with identity rotation and unit scale
    scale = UNITS["cmu"]
    np.testing.assert_allclose(sk.rest_translation, np.asarray(ref.offsets) * scale, atol=0)
    assert np.all(sk.rest_rotation == [0, 0, 0, 1]) and np.all(sk.rest_scale == 1)


def test_cmu_world_positions_match_scipy_reference(cmu_path: Path) -> None:
    ref = _Ref(cmu_path.read_text())
    scale = UNITS["cmu"]  # what units="auto" picks for CMU (checked below)
    want = ref.world(scale)[..., :3, 3]
    got = _animtool_world(load_bvh(cmu_path))[..., :3, 3]
    height = _height(want[0])
    err = np.abs(got - want).max(axis=(1, 2))  # per frame
    print(f"{cmu_path.name}: max |animtool - scipy reference| {err.max():.3e} m, figure "
          f"{height:.3f} m, ratio {err.max() / height:.2e}")
    assert err.shape == (ref.frames,)
    assert np.all(err <= REL_TOL * height), f"worst frame {int(err.argmax())}: {err.max():.3e} m"


def test_cmu_world_positions_match_bvhio(cmu_path: Path) -> None:
    bvhio = pytest.importorskip("bvhio", reason="bvhio not installed (pip install bvhio==1.5.4)")
    root = bvhio.readAsHierarchy(str(cmu_path))
    joints = [j for j, _, _ in root.layout()]  # bvhio has no End Site joints
    asset = load_bvh(cmu_path, scale=1.0)
    sk = joint_skeleton(asset)
    cols = [sk.find(j.Name) for j in joints]
    got = _animtool_world(asset)[..., :3, 3][:, cols]
    height = sk.rig_height()
    worst = 0.0
    for f in range(got.shape[0]):  # every frame
        root.loadPose(f)
        want = np.array([tuple(j.PositionWorld) for j in joints], dtype=float)
        worst = max(worst, float(np.abs(got[f] - want).max()))
    print(f"{cmu_path.name}: max |animtool - bvhio| {worst:.3e} units (bvhio is float32), "
          f"figure {height:.3f} units, ratio {worst / height:.2e}")
    assert worst <= REL_TOL * height


def test_cmu_default_units_make_a_human(cmu_path: Path) -> None:
    """CMU's unit is 1/0.45 inch: legs and standing hip height match an adult ~1.7 m tall.

    The joint extent itself is shorter (CMU's head End Site sits below the top of the head, the
    spine chain is short): ~1.37 m at rest, ~1.43 m standing.
    """
    data = read_bvh(cmu_path)
    assert bvhmod.resolve_scale(data) == (pytest.approx(0.0254 / 0.45), "auto: cmu")
    asset = load_bvh(cmu_path)
    sk = joint_skeleton(asset)
    assert 1.3 < sk.rig_height() < 1.5
    world = _animtool_world(asset)[..., :3, 3]
    hips = world[0, sk.find("Hips")]
    feet_floor = world[0, :, 1].min()
    assert 0.85 < hips[1] - feet_floor < 1.05  # hip height of a ~1.7 m adult
    shin = np.linalg.norm(sk.rest_translation[sk.find("LeftAnkle")])
    assert 0.35 < shin < 0.45


def test_cmu_written_gltf_passes_khronos_and_round_trips(cmu_path: Path,
                                                          tmp_path: Path) -> None:
    asset = load_bvh(cmu_path)
    out = tmp_path / "cmu.glb"
    animtool.save(asset, out)
    back = animtool.load(out)
    sk = joint_skeleton(back)
    assert sk.names == joint_skeleton(asset).names
    assert np.array_equal(sk.parents, joint_skeleton(asset).parents)
    want = _animtool_world(asset)[..., :3, 3]
    got = _animtool_world(back)[..., :3, 3]
    assert np.abs(got - want).max() <= F32_REL_TOL * sk.rig_height()
    # animtool convert keeps the animation exactly (glb -> gltf -> glb)
    for src, dst in ((out, tmp_path / "cmu.gltf"), (tmp_path / "cmu.gltf", tmp_path / "b.glb")):
        with pytest.raises(SystemExit) as stop:
            cli_main(["convert", str(src), "-o", str(dst), "--quiet"])
        assert stop.value.code == 0
    again = animtool.load(tmp_path / "b.glb")
    for ta, tb in zip(back.clips[0].tracks, again.clips[0].tracks, strict=True):
        assert (ta.node, ta.path) == (tb.node, tb.path)
        assert np.array_equal(ta.times, tb.times) and np.array_equal(ta.values, tb.values)
    if not khronos.validator_available()[0]:
        pytest.skip(f"Khronos glTF-Validator unavailable: {khronos.validator_available()[1]}")
    report = khronos.validate(out)
    assert report["issues"]["numErrors"] == 0, khronos.format_issues(report)
    assert report["issues"]["numWarnings"] == 0, khronos.format_issues(report)


def test_cmu_stick_mesh_is_skinned_to_the_bones(cmu_path: Path, tmp_path: Path) -> None:
    asset = load_bvh(cmu_path)
    out = tmp_path / "m.gltf"
    animtool.save(asset, out)
    doc = json.loads(out.read_text())
    (mesh_node,) = [n for n in doc["nodes"] if "mesh" in n]
    assert mesh_node["skin"] == 0 and "translation" not in mesh_node
    assert doc["nodes"].index(mesh_node) in doc["scenes"][0]["nodes"]  # at the scene root
    prim = doc["meshes"][0]["primitives"][0]
    assert {"POSITION", "NORMAL", "JOINTS_0", "WEIGHTS_0"} <= set(prim["attributes"])
    positions = doc["accessors"][prim["attributes"]["POSITION"]]
    assert positions["count"] % 24 == 0 and positions["count"] >= 24 * 25
    no_mesh = load_bvh(cmu_path, mesh=False)
    assert joint_skeleton(no_mesh).names == joint_skeleton(asset).names


def test_cmu_fps_resamples_on_the_frames(cmu_path: Path) -> None:
    ref = _Ref(cmu_path.read_text())
    fps = 1.0 / (4 * ref.frame_time)  # every 4th frame: sample times land on frames
    asset = load_bvh(cmu_path, fps=fps)
    times = asset.clips[0].key_times()
    last = ref.frame_time * (ref.frames - 1)
    assert times[0] == 0 and times[-1] == pytest.approx(last, abs=1e-12)
    assert len(times) in (len(range(0, ref.frames, 4)), len(range(0, ref.frames, 4)) + 1)
    frames = np.arange(0, ref.frames, 4)
    want = ref.world(UNITS["cmu"])[frames, :, :3, 3]
    got = _animtool_world(asset, times[: len(frames)])[..., :3, 3]
    assert np.abs(got - want).max() <= REL_TOL * _height(want[0])


# ---------------------------------------------------------------------------- synthetic BVH
_AXES = "XYZ"


def _bvh_text(parents: list[int], offsets: np.ndarray, channels: list[list[str]],
              motion: np.ndarray, frame_time: float = 1 / 30, end_sites: tuple[int, ...] = (),
              crlf: bool = False) -> str:
    """BVH text of a depth-first tree (``parents[i] < i``, subtrees contiguous)."""
    out = ["HIERARCHY"]
    depth: list[int] = []
    open_stack: list[int] = []

    def close_until(parent: int) -> None:
        while open_stack and open_stack[-1] != parent:
            j = open_stack.pop()
            if j in end_sites:
                pad = "\t" * (depth[j] + 1)
                out.extend([f"{pad}End Site", f"{pad}{{",
                            f"{pad}\tOFFSET 0.5 -1.25 {j + 1}", f"{pad}}}"])
            out.append("\t" * depth[j] + "}")

    for j, p in enumerate(parents):
        close_until(p)
        depth.append(0 if p < 0 else depth[p] + 1)
        pad = "\t" * depth[j]
        out.append(f"{pad}{'ROOT' if p < 0 else 'JOINT'} j{j}")
        out.append(f"{pad}{{")
        out.append(f"{pad}\tOFFSET " + " ".join(repr(float(v)) for v in offsets[j]))
        out.append(f"{pad}\tCHANNELS {len(channels[j])} " + " ".join(channels[j]))
        open_stack.append(j)
    close_until(-2)
    out += ["MOTION", f"Frames: {len(motion)}", f"Frame Time: {frame_time!r}"]
    out += [" ".join(repr(float(v)) for v in row) for row in motion]
    return ("\r\n" if crlf else "\n").join(out) + "\n"


@st.composite
def _random_bvh(draw: st.DrawFn) -> tuple[str, int]:
    b = draw(st.integers(1, 6))
    parents = [-1]
    chain = [0]  # ancestors of the last joint, root first: a new joint hangs from one of them
    for j in range(1, b):
        k = draw(st.integers(0, len(chain) - 1))
        parents.append(chain[k])
        chain = [*chain[: k + 1], j]
    channels = []
    for _ in range(b):
        rot = draw(st.permutations(_AXES))[: draw(st.integers(0, 3))]
        pos = draw(st.permutations(_AXES))[: draw(st.integers(0, 3))]
        names = [f"{a}rotation" for a in rot] + [f"{a}position" for a in pos]
        channels.append(draw(st.permutations(names)))  # any interleaving, any order
    width = sum(len(c) for c in channels)
    frames = draw(st.integers(1, 4))
    floats = st.floats(-400, 400, allow_nan=False, width=64)
    motion = np.array(draw(st.lists(floats, min_size=frames * width, max_size=frames * width)),
                      dtype=float).reshape(frames, width)
    offsets = np.array(draw(st.lists(st.floats(-20, 20, width=64), min_size=3 * b,
                                     max_size=3 * b))).reshape(b, 3)
    leaves = tuple(j for j in range(b) if j not in parents)
    sites = tuple(j for j in leaves if draw(st.booleans()))
    crlf = draw(st.booleans())
    return _bvh_text(parents, offsets, channels, motion, end_sites=sites, crlf=crlf), frames


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=_random_bvh(), up=st.sampled_from(["y", "z"]))
def test_random_channel_orders_match_scipy(case: tuple[str, int], up: str) -> None:
    text, frames = case
    data = parse_bvh(text)
    assert data.frame_count == frames
    ref = _Ref(text.replace("\r\n", "\n"))
    assert data.names == tuple(ref.names) and list(data.parents) == ref.parents
    rest, t, r = data.local_pose(1.0, up)
    world = animtool.Skeleton(names=data.names, parents=data.parents,
                              nodes=np.arange(data.bone_count), rest_translation=rest,
                              rest_rotation=np.tile([0.0, 0, 0, 1], (data.bone_count, 1)),
                              rest_scale=np.ones((data.bone_count, 3))
                              ).world_matrices(t, r, np.ones_like(t))
    want = ref.world(1.0, up)
    scale = max(1.0, float(np.abs(want[..., :3, 3]).max()))
    np.testing.assert_allclose(world[..., :3, 3], want[..., :3, 3], rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(world[..., :3, :3], want[..., :3, :3], rtol=0, atol=1e-9)


@pytest.mark.parametrize("order", ["".join(p) for p in itertools.permutations("XYZ")]
                         + ["ZXZ", "XYX", "YZY", "ZY", "X"])
def test_euler_to_quat_matches_scipy_intrinsic(order: str) -> None:
    rng = np.random.default_rng(len(order) * 7 + ord(order[0]))
    deg = rng.uniform(-720, 720, (500, len(order)))
    deg[:10] = np.array([90.0, -90.0, 180.0])[: len(order)]  # gimbal-lock and half turns
    q = euler_to_quat(deg, order)
    want = Rotation.from_euler(order, deg, degrees=True).as_matrix()
    np.testing.assert_allclose(quat.to_matrix(q), want, rtol=0, atol=1e-12)


def test_position_channels_on_a_child_joint_replace_its_offset() -> None:
    text = _bvh_text([-1, 0], np.array([[1.0, 2, 3], [4.0, 5, 6]]),
                     [["Zrotation"], ["Yposition", "Xrotation"]],
                     np.array([[90.0, 7.0, 0.0]]))
    rest, t, _ = parse_bvh(text).local_pose()
    np.testing.assert_array_equal(rest[1], [4, 5, 6])
    np.testing.assert_array_equal(t[0, 1], [4, 7, 6])  # Y from the channel, X and Z the OFFSET


def test_units_scale_and_up_are_baked_into_the_data(tmp_path: Path) -> None:
    text = _bvh_text([-1, 0, 1], np.array([[0.0, 0, 90], [0, 0, 70], [0, 10, 80]]),
                     [["Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation",
                       "Xrotation"], ["Xrotation", "Yrotation", "Zrotation"], []],
                     np.array([[1.0, 2, 90, 10, 20, 30, 40, 50, 60],
                               [3.0, 4, 91, 15, 25, 35, 45, 55, 65]]))
    path = tmp_path / "zup.bvh"
    path.write_text(text)
    ref = _Ref(text)
    for kwargs, factor in (({"units": "cm"}, 0.01), ({"scale": 0.5}, 0.5),
                           ({"units": "in"}, 0.0254), ({}, 0.01)):  # auto: 150 units -> cm
        asset = load_bvh(path, up="z", **kwargs)
        want = ref.world(factor, "z")[..., :3, 3]
        got = _animtool_world(asset)[..., :3, 3]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        written = tmp_path / "zup.gltf"
        animtool.save(asset, written)
        nodes = json.loads(written.read_text())["nodes"]
        assert all("rotation" not in n and "scale" not in n and "matrix" not in n for n in nodes)
    # Z up in the file is +Y up in glTF: the figure stands along +Y
    sk = joint_skeleton(load_bvh(path, up="z", units="m"))
    assert sk.rest_world_matrices()[:, 1, 3].max() == pytest.approx(240.0)
    with pytest.raises(UsageError, match="either scale or units"):
        load_bvh(path, scale=1.0, units="cm")
    for bad in ({"scale": 0.0}, {"scale": float("nan")}, {"units": "furlong"}, {"up": "x"},
                {"fps": -1.0}):
        with pytest.raises(UsageError):
            load_bvh(path, **bad)


def test_auto_units_pick_the_unit_that_makes_a_human() -> None:
    def figure(height: float) -> bvhmod.BvhData:
        return parse_bvh(_bvh_text([-1, 0], np.array([[0.0, 0, 0], [0, height, 0]]),
                                   [["Xrotation"], []], np.zeros((1, 1))))

    cases = [(1.8, "m"), (175.0, "cm"), (110.0, "cm"), (1750.0, "mm"), (67.0, "in"),
             (24.3, "cmu"), (30.0, "cmu")]
    for height, unit in cases:
        assert bvhmod.resolve_scale(figure(height))[1] == f"auto: {unit}"
    assert bvhmod.resolve_scale(figure(30.0), units="m") == (1.0, "m")


def test_zero_frames_and_no_channels() -> None:
    text = _bvh_text([-1, 0], np.zeros((2, 3)), [[], []], np.zeros((0, 0)))
    data = parse_bvh(text)
    assert data.frame_count == 0 and data.channel_count == 0
    asset = bvhmod.to_asset(data, units="m")
    assert asset.clips == () and joint_skeleton(asset).bone_count == 2


def test_duplicate_names_and_multiple_roots() -> None:
    text = ("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\nJOINT A\n{\nOFFSET 0 1 0\n"
            "End Site\n{\nOFFSET 0 1 0\n}\n}\n}\nROOT Other Root\n{\nOFFSET 1 0 0\n"
            "CHANNELS 1 Yrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.5\n10 20\n")
    data = parse_bvh(text)
    assert data.names == ("A", "A_2", "A_2_End", "Other Root")
    assert list(data.parents) == [-1, 0, 1, -1]
    asset = bvhmod.to_asset(data, units="m")
    assert len(joint_skeleton(asset).roots) == 2


# ---------------------------------------------------------------------------- bad files
_GOOD = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 4 5 6 7 8 9
1 2 3 4 5 6 7 8 9
"""


def _edit(old: str, new: str) -> str:
    assert old in _GOOD
    return _GOOD.replace(old, new, 1)


BAD_FILES = [
    ("unknown channel", _edit("3 Zrotation Xrotation", "3 Zrotation Wrotation"),
     9, "unknown channel name 'Wrotation'"),
    ("fewer frames than declared", _edit("Frames: 2", "Frames: 3"), 20,
     "truncated motion data: 'Frames: 3' (line 17) declares 3 frames, the file ends after 2"),
    ("more frames than declared", _edit("Frames: 2", "Frames: 1"), 20,
     "declares 1 frames, but the data has 2"),
    ("non-numeric value", _edit("1 2 3 4 5 6 7 8 9\n1", "1 2 3 4 5 6 7 8 9\nx"), 20,
     "expected a number, got 'x'"),
    ("non-numeric value glued", _edit("4 5 6 7 8 9\n1", "4 5 6 7 8 9e\n1"), 19,
     "expected a number, got '9e'"),
    ("nan value", _edit("4 5 6 7 8 9\n1", "4 5 6 nan 8 9\n1"), 19,
     "expected a finite number, got 'nan'"),
    ("short frame line", _edit("4 5 6 7 8 9\n1", "4 5 6 7 8\n1"), 19,
     "expected 9 values per frame (the channels in HIERARCHY), got 8 in frame 1"),
    ("truncated mid-frame", _GOOD[: _GOOD.rindex("7 8 9")], 20,
     "truncated motion data: frame 2 of 2 has 6 of 9 values"),
    ("truncated in the hierarchy", _GOOD[: _GOOD.index("    End Site")], 9,
     "truncated"),
    ("no MOTION", _GOOD[: _GOOD.index("MOTION")], 15, "expected a MOTION section"),
    ("truncated after MOTION", _GOOD[: _GOOD.index("Frame Time")], 17,
     "expected 'Frame Time: ...' after MOTION"),
    ("empty hierarchy", "HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 0.1\n", 1,
     "empty hierarchy"),
    ("not a BVH file", "glTF\x02\x00\x00\x00", 1, "not a BVH file: expected 'HIERARCHY'"),
    ("bad frame count", _edit("Frames: 2", "Frames: two"), 17,
     "expected a frame count (0 or more) after 'Frames:', got 'two'"),
    ("zero frame time", _edit("Frame Time: 0.0333333", "Frame Time: 0"), 18,
     "expected a positive Frame Time"),
    ("bad OFFSET", _edit("OFFSET 0 10 0", "OFFSET 0 ten 0"), 8,
     "expected a number for OFFSET, got 'ten'"),
    ("missing OFFSET", _edit("    OFFSET 0 10 0\n", ""), 9, "expected OFFSET in joint 'Spine'"),
    ("channel count short", _edit("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 4 "
                                  "Zrotation Xrotation Yrotation"), 10,
     "CHANNELS 4 of joint 'Spine' lists 3 channel names, then 'End'"),
    ("JOINT outside ROOT", _GOOD.replace("ROOT Hips", "JOINT Hips"), 2,
     "expected ROOT, got JOINT outside any ROOT block"),
    ("stray closing brace", _edit("MOTION", "}\nMOTION"), 16, "unexpected '}'"),
    ("duplicate position channel", _edit("Xposition Yposition", "Xposition Xposition"), 5,
     "channel Xposition listed twice"),
]


@pytest.mark.parametrize(("text", "line", "message"), [c[1:] for c in BAD_FILES],
                         ids=[c[0] for c in BAD_FILES])
def test_bad_files_name_the_line(tmp_path: Path, text: str, line: int, message: str) -> None:
    path = tmp_path / "bad.bvh"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_bvh(path, units="m")
    text_of = str(err.value)
    assert err.value.exit_code == 2
    assert "\n" not in text_of
    assert text_of.startswith(f"{path}: line {line}: "), text_of
    assert message in text_of
    assert err.value.line == line
    again = pickle.loads(pickle.dumps(err.value))  # crosses process pools (batch) intact
    assert (str(again), again.line, type(again)) == (text_of, line, type(err.value))


def test_good_file_parses_and_crlf_is_the_same() -> None:
    a = parse_bvh(_GOOD)
    b = parse_bvh(_GOOD.replace("\n", "\r\n").encode())
    assert a.names == ("Hips", "Spine", "Spine_End")
    assert np.array_equal(a.motion, b.motion) and a.motion.shape == (2, 9)


def test_missing_file_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_bvh(tmp_path / "nope.bvh")


# ---------------------------------------------------------------------------- load_any
def test_load_any_dispatches_by_extension(tmp_path: Path) -> None:
    bvh_path = tmp_path / "walk.bvh"
    bvh_path.write_text(_GOOD)
    notes: list[str] = []
    asset = load_any(bvh_path, units="cm", up="y", fps=None, scale=None, log=notes.append)
    assert asset.clips[0].name == "walk" and joint_skeleton(asset).bone_count == 3
    assert len(notes) == 1 and "units cm" in notes[0] and "3 bones" in notes[0]
    glb = tmp_path / "walk.glb"
    animtool.save(asset, glb)
    again = load_any(glb, scale=None, units=None, up=None, fps=None)
    assert joint_skeleton(again).names == joint_skeleton(asset).names
    with pytest.raises(UsageError, match="apply to BVH input only"):
        load_any(glb, scale=2.0, up="z")
    with pytest.raises(UsageError, match="Unknown load option"):
        load_any(bvh_path, speed=2)
    sniffed = tmp_path / "walk.txt"
    sniffed.write_text(_GOOD)
    assert input_kind(sniffed) == "bvh" and input_kind(tmp_path / "x.fbx") == "fbx"
    assert joint_skeleton(load_any(sniffed, units="m")).bone_count == 3
    (tmp_path / "x.fbx").write_bytes(b"not an fbx")
    with pytest.raises(InputError):  # goes to the FBX reader, which names the problem
        load_any(tmp_path / "x.fbx")


# ---------------------------------------------------------------------------- the CLI
def _cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    capsys.readouterr()
    try:
        cli_main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_convert_bvh(cmu_path: Path, tmp_path: Path,
                         capsys: pytest.CaptureFixture[str]) -> None:
    from animtool.cli.convert import convert

    if "units" not in {p.name for p in convert.params}:
        pytest.skip("animtool convert has no BVH options yet (the issue 9 CLI diff is not "
                    "applied)")
    out = tmp_path / "cmu.glb"
    code, _, err = _cli(capsys, "convert", cmu_path, "-o", out)
    assert code == 0, err
    assert "units auto: cmu" in err and f"{read_bvh(cmu_path).frame_count} frames" in err
    want = _animtool_world(load_bvh(cmu_path))[..., :3, 3]
    got = _animtool_world(animtool.load(out))[..., :3, 3]
    assert np.abs(got - want).max() <= F32_REL_TOL * _height(want[0])
    code, _, err = _cli(capsys, "convert", cmu_path, "-o", tmp_path / "z.gltf", "--fps", "30",
                        "--units", "cm", "--up", "z", "--quiet")
    assert code == 0 and err == ""
    assert animtool.load(tmp_path / "z.gltf").clips[0].key_times()[1] == pytest.approx(1 / 30)
    code, _, err = _cli(capsys, "convert", out, "-o", tmp_path / "g.glb", "--scale", "2")
    assert code == 2 and "applies to BVH input only" in err
    code, _, err = _cli(capsys, "convert", cmu_path, "-o", tmp_path / "s.glb", "--scale", "2",
                        "--units", "cm")
    assert code == 2 and "exclusive" in err
    bad = tmp_path / "bad.bvh"
    bad.write_text(_edit("Frames: 2", "Frames: 3"))
    code, _, err = _cli(capsys, "convert", bad, "-o", tmp_path / "bad.glb")
    assert code == 2 and len(err.strip().splitlines()) == 1 and ": line 20: " in err
    assert not (tmp_path / "bad.glb").exists()


def test_imported_figure_gets_a_root_for_root_motion(cmu_path: Path) -> None:
    """The importer puts a non-joint "Armature" node above the hips, so root motion has a
    node to carry the travel (as in DCC and Mixamo exports), and nothing moves in world space."""
    from animtool.passes import root_motion as rm

    asset = load_bvh(cmu_path)
    sk = asset.skeletons[0]
    armature = sk.find("Armature")
    assert sk.parents[armature] == -1
    assert armature not in {int(j) for j in sk.skins[0].joints}
    out, report = rm.run(asset, rm.RootMotionOptions())
    entry = report.clips[0]
    assert entry.max_world_error is not None
    assert entry.max_world_error < 1e-6 * report.rig_height
    assert out.clips[0].track(int(sk.nodes[armature]), "translation") is not None
