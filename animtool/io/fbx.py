"""FBX import through the ``ufbx`` Python package (the optional extra ``animtool[fbx]``).

:func:`load_fbx` reads an ``.fbx`` file into the same Asset a BVH import makes: the skeleton
as glTF nodes ``0..B-1``, an "Armature" node above them, the file's skinned meshes and one
clip per animation stack.

- **Meshes**: every skinned mesh of the file, with its positions, normals, UVs, triangles,
  joints and weights (up to 4 per vertex, or 8 with ``max_influences=8``) and inverse bind
  matrices from the skin clusters, in the same units and axes as the skeleton, each with its
  own glTF skin over all the bones and one shared default material (see
  :mod:`animtool.io.fbx_mesh` for the conversion and its limits: meshes without a skin are
  skipped). A file without a skinned mesh gets a skinned stick mesh instead (built by
  :func:`animtool.io.bvh._document`) so viewers show the figure.
- **Skeleton**: every bone (or limb) node and every node a skin cluster binds, plus their
  ancestors up to (not including) ufbx's synthetic scene root, depth first with children in
  file order.
  Names are kept as written (Mixamo ``mixamorig:Hips`` stays ``mixamorig:Hips``); duplicate or
  empty names are made unique (``name_1``, ``node_<i>``). The rest pose is each node's local
  transform in the file (pivots and pre/post rotations folded in by ufbx).
- **Clips**: one per animation stack, sampled from the stack's start to its end at the scene
  frame rate (or ``fps``) with ufbx's evaluation of every node's local transform, stored as
  LINEAR tracks. Rotation and translation tracks are written for every bone that moves;
  scale tracks only where the scale changes.
- **Units and axes** are baked into the data, not left as a node scale: constant uniform node
  scales (Blender's scale-100 "Armature" in a cm file) are pushed into the translations
  below them, every translation is multiplied by the metres per file unit (the file's
  ``UnitScaleFactor``, or ``scale`` / ``units``), and the rotation from the file's axes to
  glTF's (+Y up, +Z front, right-handed) is applied to the root bones. ``up`` overrides the
  file's up axis (``"z"``: +Z up, -Y front). Left-handed files are refused.

Every ufbx object is copied into numpy inside the ``with ufbx.load_file(...)`` block: they
must not outlive the scene (nor, in ufbx 0.0.5, be freed while it is open: they are held in
:func:`_copy_scene`'s frame until it returns). Even so ufbx 0.0.5 can crash the interpreter,
so the file is read in a child process (:mod:`animtool.io.fbx_worker`, about 0.4 s): a crash
is one error line for that file.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.util
import math
import os
import pickle
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track
from animtool.core.skeleton import Skeleton
from animtool.errors import InputError, UsageError
from animtool.io import fbx_mesh

FloatArray = NDArray[np.float64]

UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
"""Metres per file unit for ``units=`` (``"auto"`` or ``None``: the file's own unit)."""
UP_AXES = ("y", "z")
MAX_SAMPLES = 10_000_000  # bones x frames: refuse absurd stacks rather than hang

# (right, up, front) of the target: glTF is right-handed, +Y up, +Z front
_UP_OVERRIDE = {"y": (0, 2, 4), "z": (0, 4, 3)}  # ufbx CoordinateAxis values


class FbxError(InputError):
    """An FBX file that cannot be read (one line, naming the file)."""


def _check_options(fps: float | None, scale: float | None, units: str | None,
                   up: str | None, max_influences: int = fbx_mesh.MAX_INFLUENCES) -> None:
    if isinstance(max_influences, bool) or max_influences not in fbx_mesh.INFLUENCE_LIMITS:
        raise UsageError(f"Expected max_influences in {fbx_mesh.INFLUENCE_LIMITS} (joints per "
                         f"vertex), got {max_influences!r}")
    for label, value in (("fps", fps), ("scale", scale)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)
                                  or not (math.isfinite(value) and value > 0)):
            unit = "Hz" if label == "fps" else "metres per file unit"
            raise UsageError(f"Expected {label} > 0 ({unit}), got {value!r}")
    if scale is not None and units not in (None, "auto"):
        raise UsageError("Give either scale or units, not both")
    if units not in (None, "auto") and units not in UNITS:
        raise UsageError(f"Expected units in {('auto', *UNITS)}, got {units!r}")
    if up is not None and up not in UP_AXES:
        raise UsageError(f"Expected up in {UP_AXES}, got {up!r}")


def axes_matrix(right: int, up: int, front: int) -> FloatArray:
    """The rotation taking file coordinates with these ufbx ``CoordinateAxis`` values to glTF.

    Raises :class:`FbxError` for unknown, repeated or left-handed axes (a mirror is not a
    rotation of the root bones).
    """
    m = np.zeros((3, 3))
    for target, axis in enumerate((right, up, front)):
        if not 0 <= int(axis) <= 5:
            raise FbxError(f"unknown coordinate axis {int(axis)}")
        m[target, int(axis) // 2] = -1.0 if int(axis) % 2 else 1.0
    det = float(np.linalg.det(m))
    if abs(det) < 0.5:
        raise FbxError("the file's coordinate axes repeat an axis")
    if det < 0:
        raise FbxError("left-handed coordinate axes are not supported")
    return m


def _unique(names: list[str]) -> tuple[str, ...]:
    taken: set[str] = set()
    out = []
    for i, name in enumerate(names):
        base = name or f"node_{i}"
        candidate, k = base, 0
        while candidate in taken:
            k += 1
            candidate = f"{base}_{k}"
        taken.add(candidate)
        out.append(candidate)
    return tuple(out)


@dataclasses.dataclass
class _Stack:
    name: str
    times: FloatArray  # (F,)
    translation: FloatArray  # (F, B, 3) file units, file axes
    rotation: FloatArray  # (F, B, 4) xyzw
    scale: FloatArray  # (F, B, 3)


@dataclasses.dataclass
class _Read:
    names: list[str]
    parents: NDArray[np.int64]
    translation: FloatArray  # (B, 3)
    rotation: FloatArray  # (B, 4)
    scale: FloatArray  # (B, 3)
    unit_meters: float
    axes: tuple[int, int, int]
    frame_rate: float
    stacks: list[_Stack]
    meshes: list[fbx_mesh.MeshData] = dataclasses.field(default_factory=list)
    mesh_note: str = ""  # why some meshes were not carried ("" when none were left out)


def _trs(t: Any) -> tuple[tuple[float, float, float], tuple[float, float, float, float],
                          tuple[float, float, float]]:
    tr, r, s = t.translation, t.rotation, t.scale
    return ((tr.x, tr.y, tr.z), (r.x, r.y, r.z, r.w), (s.x, s.y, s.z))


READ_TIMEOUT_S = 600.0  # a reading child that takes longer is stopped


def _read(path: Path, fps: float | None, geometry: bool = False) -> _Read:
    """Everything load_fbx needs (:func:`read_here`), read in a child process.

    ufbx 0.0.5's Python binding can crash the interpreter (freeing objects in the wrong
    order, many meshes alive at once); in a child, a crash is one error line for this file,
    not the end of the caller (a batch of thousands, a test run). The child sends the numpy
    copies back pickled; it is our own process running our own code.
    """
    if importlib.util.find_spec("ufbx") is None:
        raise UsageError("FBX input needs the ufbx package: pip install 'animtool[fbx]'")
    if not path.is_file():
        raise FbxError(f"{path}: no such file")
    cmd = [sys.executable, "-m", "animtool.io.fbx_worker", str(path),
           "" if fps is None else repr(float(fps)), "1" if geometry else "0"]
    # the child imports the same animtool as this process, installed or not
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    try:
        proc = subprocess.run(cmd, capture_output=True, timeout=READ_TIMEOUT_S, check=False,
                              env=env)
    except subprocess.TimeoutExpired:
        raise FbxError(f"{path}: reading took over {READ_TIMEOUT_S:g} s; stopped") from None
    if proc.returncode != 0 or not proc.stdout:
        detail = proc.stderr.decode("utf-8", "replace").strip().splitlines()
        why = (f"signal {-proc.returncode}" if proc.returncode < 0 else
               detail[-1] if detail else f"exit {proc.returncode}")
        if geometry:  # ufbx's crashes come from its mesh objects: the rest may still read
            data = _read(path, fps, geometry=False)
            data.mesh_note = (f"the meshes could not be read (ufbx failed: {why}); a stick "
                              "mesh stands in")
            return data
        raise FbxError(f"{path}: the FBX reader (ufbx) failed on this file ({why})")
    status, payload = pickle.loads(proc.stdout)
    if status == "ok":
        return payload
    kind, message = payload
    raise (UsageError if kind == "usage" else FbxError)(message)


def read_here(path: Path, fps: float | None, geometry: bool = False) -> _Read:
    """Everything load_fbx needs, copied out of the ufbx scene while it is alive (the
    skinned meshes too when ``geometry``), in this process (see :func:`_read`)."""
    try:
        import ufbx
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise UsageError("FBX input needs the ufbx package: pip install 'animtool[fbx]'") \
            from exc
    if not path.is_file():
        raise FbxError(f"{path}: no such file")
    try:
        scene_cm = ufbx.load_file(str(path), ignore_geometry=not geometry,
                                  inherit_mode_handling=ufbx.InheritModeHandling.COMPENSATE)
    except ufbx.UfbxError as exc:
        message = " ".join(str(exc).split()) or type(exc).__name__
        raise FbxError(f"{path}: not a readable FBX file ({message})") from None
    # every ufbx object lives in _copy_scene's frame, freed before the scene closes (a raised
    # error's traceback would keep that frame alive: it is dropped inside the block)
    failure = ""
    with scene_cm as scene:
        try:
            return _copy_scene(ufbx, scene, path, fps, geometry)
        except FbxError as exc:
            failure = str(exc)
    raise FbxError(failure)


def _copy_scene(ufbx: Any, scene: Any, path: Path, fps: float | None,
                geometry: bool = False) -> _Read:
    """The skeleton, rest pose, sampled stacks (and with ``geometry`` the skinned meshes)
    of an open ufbx scene, as numpy."""
    nodes = list(scene.nodes)
    index = {node.element_id: i for i, node in enumerate(nodes)}
    root_id = scene.root_node.element_id
    parent_of = []
    for node in nodes:
        parent = node.parent
        parent_of.append(-1 if parent is None or parent.element_id == root_id
                         else index[parent.element_id])
    wanted = {index[n.element_id] for n in nodes
              if n.bone is not None and n.element_id != root_id}
    # every node a skin cluster binds is a bone too (all nodes are materialised above: ufbx
    # 0.0.5 lists must not hand out an element twice, see fbx_mesh)
    skinned, mesh_note = fbx_mesh.collect_skins(scene, nodes, index)
    root_index = index[root_id]
    wanted |= {b for *_, bones in skinned for b in bones if b >= 0 and b != root_index}
    for i in list(wanted):
        p = parent_of[i]
        while p >= 0 and p not in wanted:
            wanted.add(p)
            p = parent_of[p]
    # depth first (every subtree contiguous), children in file order
    kids: dict[int, list[int]] = {}
    for i in sorted(wanted):
        kids.setdefault(parent_of[i], []).append(i)
    order: list[int] = []
    todo = list(reversed(kids.get(-1, [])))
    while todo:
        i = todo.pop()
        order.append(i)
        todo.extend(reversed(kids.get(i, [])))
    slot = {n: k for k, n in enumerate(order)}
    bone_nodes = [nodes[i] for i in order]
    names = [nodes[i].name for i in order]
    parents = np.array([slot[parent_of[i]] if parent_of[i] >= 0 else -1 for i in order],
                       dtype=np.int64)
    rest = [_trs(n.local_transform) for n in bone_nodes]
    settings = scene.settings
    axes = settings.axes
    axes_t = (int(axes.right), int(axes.up), int(axes.front))
    unit = float(settings.unit_meters)
    rate = float(fps) if fps is not None else float(settings.frames_per_second)
    if not (math.isfinite(rate) and rate > 0):
        rate = 30.0
    meshes = []
    for i, mesh, skin, clusters, bones in skinned if geometry else ():
        got = fbx_mesh.read_mesh(nodes[i], mesh, skin, clusters,
                                 [slot.get(b, -1) for b in bones])
        if got is not None:
            meshes.append(got)
    stacks = []
    for stack in scene.anim_stacks if bone_nodes else ():
        begin, end = float(stack.time_begin), float(stack.time_end)
        if not (math.isfinite(begin) and math.isfinite(end)):
            raise FbxError(f"{path}: animation stack {stack.name!r} has a non-finite range")
        n = math.floor(max(end - begin, 0.0) * rate + 1e-6) + 1
        if n * len(bone_nodes) > MAX_SAMPLES:
            raise FbxError(f"{path}: animation stack {stack.name!r} is too long "
                           f"({n} frames at {rate:g} Hz)")
        times = begin + np.arange(n) / rate
        if times[-1] < end - 1e-9:
            times = np.append(times, end)
        anim = stack.anim
        samples = [[_trs(ufbx.evaluate_transform(anim, node, float(t)))
                    for node in bone_nodes] for t in times]
        stacks.append(_Stack(
            name=stack.name,
            times=times,
            translation=np.array([[s[0] for s in f] for f in samples], dtype=np.float64),
            rotation=np.array([[s[1] for s in f] for f in samples], dtype=np.float64),
            scale=np.array([[s[2] for s in f] for f in samples], dtype=np.float64),
        ))
    return _Read(
        names=names, parents=parents,
        translation=np.array([r[0] for r in rest], dtype=np.float64).reshape(-1, 3),
        rotation=np.array([r[1] for r in rest], dtype=np.float64).reshape(-1, 4),
        scale=np.array([r[2] for r in rest], dtype=np.float64).reshape(-1, 3),
        unit_meters=unit, axes=axes_t, frame_rate=rate, stacks=stacks,
        meshes=meshes, mesh_note=mesh_note,
    )


def _convert(t: FloatArray, r: FloatArray, roots: NDArray[np.bool_], factor: float,
             axes: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Translations in metres and rotations with the axis change on the root bones."""
    t = t * factor
    r = quat.normalize(r)
    if not np.allclose(axes, np.eye(3)):
        q = quat.from_matrix(axes)
        t[..., roots, :] = t[..., roots, :] @ axes.T
        r[..., roots, :] = quat.mul(q, r[..., roots, :])
    return t, r


def _bake_uniform_scales(data: _Read) -> None:
    """Move every constant uniform node scale into its descendants' translations, in place.

    A uniform scale ``s`` commutes with every linear map, so ``S(s) @ child`` equals
    ``child' @ S(s)`` with the child's translation times ``s``: pushed down the subtree it
    leaves every joint's world position as it was. Blender writes its unit conversion this way
    (a cm file whose "Armature" node is scaled 100); baked, the glTF has no scaled armature.
    Scales that are not uniform, or that any stack animates, stay where they are.
    """
    s = data.scale
    mean = s.mean(axis=1)
    uniform = (np.ptp(s, axis=1) <= 1e-6 * np.abs(mean)) & (np.abs(mean) > 0)
    for stack in data.stacks:
        uniform &= np.all(np.abs(stack.scale - s) <= 1e-6 * np.abs(mean)[:, None], axis=(0, 2))
    if not np.any(uniform & (np.abs(mean - 1.0) > 1e-9)):
        return
    k = np.ones(len(s))  # product of the baked scales of each node's strict ancestors
    for i, p in enumerate(data.parents):  # depth first: parents come first
        if p >= 0:
            k[i] = k[p] * (mean[p] if uniform[p] else 1.0)
    data.translation = data.translation * k[:, None]
    data.scale = np.where(uniform[:, None], 1.0, s)
    for stack in data.stacks:
        stack.translation = stack.translation * k[None, :, None]
        stack.scale = np.where(uniform[None, :, None], 1.0, stack.scale)


def load_fbx(path: str | Path, *, fps: float | None = None, scale: float | None = None,
             units: str | None = None, up: str | None = None, mesh: bool = True,
             max_influences: int = fbx_mesh.MAX_INFLUENCES,
             log: Callable[[str], None] | None = None) -> Asset:
    """Load an ``.fbx`` file as an Asset (see the module docstring).

    Args:
        fps: sample every animation stack at this rate (Hz) instead of the scene frame rate.
        scale: metres per file unit (exclusive with ``units``); default: the file's unit.
        units: ``m``, ``cm``, ``mm``, ``in`` or ``auto`` (the file's unit).
        up: ``"y"`` or ``"z"``: the file's up axis, overriding its axis settings.
        mesh: carry the file's skinned meshes (see :mod:`animtool.io.fbx_mesh`), or a skinned
            stick mesh when it has none; ``False``: no mesh.
        max_influences: joints kept per mesh vertex, 4 (JOINTS_0, every viewer) or 8
            (JOINTS_1 too, when some vertex has more than 4).
        log: called once with a one-line summary.

    Raises :class:`FbxError` (an :class:`InputError`) for an unreadable file and
    :class:`UsageError` for bad options.
    """
    _check_options(fps, scale, units, up, max_influences)
    path = Path(path)
    data = _read(path, fps, geometry=mesh)
    if not data.names:
        raise FbxError(f"{path}: no skeleton (no bone, limb or skinned node)")
    if scale is not None:
        factor, how = float(scale), "scale"
    elif units not in (None, "auto"):
        factor, how = UNITS[str(units)], str(units)
    else:
        factor, how = data.unit_meters, "file"
    if not (math.isfinite(factor) and factor > 0):
        raise FbxError(f"{path}: bad unit scale {factor!r}")
    try:
        axes = axes_matrix(*(_UP_OVERRIDE[up] if up is not None else data.axes))
    except FbxError as exc:
        raise FbxError(f"{path}: {exc}") from None
    _bake_uniform_scales(data)
    roots = data.parents < 0
    rest_t, rest_r = _convert(data.translation, data.rotation, roots, factor, axes)
    b = len(data.names)
    names = _unique(data.names)
    skeleton = Skeleton(names=names, parents=data.parents, nodes=np.arange(b),
                        rest_translation=rest_t, rest_rotation=rest_r,
                        rest_scale=data.scale)
    clips: list[Clip] = []
    used: set[str] = set()
    for k, stack in enumerate(data.stacks):
        t, r = _convert(stack.translation, stack.rotation, roots, factor, axes)
        r = quat.make_continuous(r, axis=0)
        tol = 1e-9 * max(1.0, float(np.abs(rest_t).max(initial=0.0)))
        tracks: list[Track] = []
        for i in range(b):
            if not np.allclose(t[:, i], rest_t[i], rtol=0.0, atol=tol):
                tracks.append(Track(node=i, path="translation", times=stack.times,
                                    values=t[:, i]))
            if not np.allclose(quat.dot(r[:, i], rest_r[i]) ** 2, 1.0, rtol=0.0, atol=1e-12):
                tracks.append(Track(node=i, path="rotation", times=stack.times,
                                    values=r[:, i]))
            if not np.allclose(stack.scale[:, i], data.scale[i], rtol=0.0, atol=1e-12):
                tracks.append(Track(node=i, path="scale", times=stack.times,
                                    values=stack.scale[:, i]))
        name = stack.name or f"{path.stem}_{k}"
        while name in used:
            name += "_"
        used.add(name)
        clips.append(Clip(name, tuple(tracks)))
    primitives: list[fbx_mesh.Primitive] = []
    if mesh and data.meshes:
        world = skeleton.rest_world_matrices()
        conversion = fbx_mesh.conversion_matrix(factor, axes)
        for m in data.meshes:
            prim = fbx_mesh.skinned_primitive(m, world, conversion, max_influences)
            if prim is not None:
                primitives.append(prim)
    if log is not None:
        frames = ", ".join(f"{len(s.times)}" for s in data.stacks) or "no"
        shown = (f"; {len(primitives)} skinned mesh(es), "
                 f"{sum(len(p.positions) for p in primitives)} vertices" if primitives
                 else "; stick mesh" if mesh else "")
        note = f" ({data.mesh_note})" if mesh and data.mesh_note else ""
        over = sum(int(np.sum(m.weight_count > max_influences)) for m in data.meshes) \
            if primitives else 0
        if over:
            note += (f"; {over} vertices have more than {max_influences} influences: the "
                     f"{max_influences} largest are kept"
                     + ("; --max-influences 8 keeps up to 8 (JOINTS_1)"
                        if max_influences < max(fbx_mesh.INFLUENCE_LIMITS) else ""))
        log(f"{path}: {b} bones, {len(clips)} clip(s) ({frames} frames at "
            f"{data.frame_rate:.6g} Hz); units {how} ({factor:.6g} m per unit){shown}{note}")
    from animtool.io import container
    from animtool.io.bvh import _document
    from animtool.io.gltf import load_bytes

    if primitives:
        asset = fbx_mesh.mesh_document(skeleton, primitives, "animtool (FBX import)")
    else:
        built = _document(skeleton, [], mesh)
        doc = copy.deepcopy(built.source.document)
        doc["asset"]["generator"] = "animtool (FBX import)"
        asset = load_bytes(container.glb_bytes(doc, built.source.buffers[0]),
                           source_name="<fbx import>")
    asset = asset.with_clips(clips) if clips else asset
    return dataclasses.replace(asset, source=dataclasses.replace(asset.source, path=path))
