"""Helpers for the compress tests: tiny GLB rigs, random clips, and the guarantee check.

Imported as ``from passes.compress_helpers import ...`` (pytest has ``pythonpath = ["tests"]``).

Everything that builds data is deterministic for its arguments. Originals are always taken
from decoded GLB bytes (``roundtrip``), so they hold float32 values and times, as a file does;
the compressed result is then written and decoded again, and the guarantee is checked on that
decoded file, never on the in-memory result.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import numpy as np

import animtool
from animtool.core import quat
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track
from animtool.core.skeleton import Skeleton
from animtool.io.accessors import BYTE, FLOAT, SHORT, UNSIGNED_BYTE, UNSIGNED_SHORT
from animtool.io.container import glb_bytes, parse_glb
from animtool.metrics import ClipError, clip_error
from animtool.passes.compress import CompressReport

REPO = Path(__file__).resolve().parents[2]
SHARED_GLTF = REPO.parent / "shared" / "assets" / "gltf"

ROTATION_FORMATS = {(FLOAT, False), (SHORT, True), (BYTE, True)}
BOUND_SLACK = 1e-9  # relative; the bound is checked as err <= bound * (1 + 1e-9)


def shared_assets() -> list[Path]:
    """Every .glb/.gltf under the shared assets folder (empty when it is missing)."""
    if not SHARED_GLTF.is_dir():
        return []
    return sorted(p for p in SHARED_GLTF.rglob("*") if p.suffix.lower() in (".glb", ".gltf"))


def asset_id(path: Path) -> str:
    return path.relative_to(SHARED_GLTF).as_posix()


# ---------------------------------------------------------------------------- documents
def node_tree_glb(skeleton: Skeleton, *, morph_targets: int = 0) -> bytes:
    """GLB bytes of a node tree matching ``skeleton`` (node ``i`` = bone ``i``).

    With ``morph_targets`` > 0, a last extra node carries a one-triangle mesh with that many
    morph targets (and default weights 0.25 each), so weights tracks have something to drive.
    """
    b = skeleton.bone_count
    nodes: list[dict[str, Any]] = []
    for i in range(b):
        node: dict[str, Any] = {"name": skeleton.names[i]}
        for key, arr, neutral in (("translation", skeleton.rest_translation, 0.0),
                                  ("rotation", skeleton.rest_rotation, None),
                                  ("scale", skeleton.rest_scale, 1.0)):
            value = arr[i]
            same = np.array_equal(value, quat.IDENTITY) if neutral is None else \
                np.all(value == neutral)
            if not same:
                node[key] = [float(v) for v in value]
        kids = [int(j) for j in np.flatnonzero(skeleton.parents == i)]
        if kids:
            node["children"] = kids
        nodes.append(node)
    roots = [int(r) for r in skeleton.roots]
    doc: dict[str, Any] = {"asset": {"version": "2.0", "generator": "animtool tests"},
                           "scene": 0, "scenes": [{"nodes": roots}], "nodes": nodes}
    binary = None
    if morph_targets:
        pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
        blobs = [pos.tobytes()]
        targets = []
        rng = np.random.default_rng(morph_targets)
        for _ in range(morph_targets):
            blobs.append((rng.normal(size=(3, 3)) * 0.1).astype(np.float32).tobytes())
        offset = 0
        views, accessors = [], []
        for k, blob in enumerate(blobs):
            views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(blob)})
            arr = np.frombuffer(blob, np.float32).reshape(3, 3)
            accessors.append({"bufferView": k, "componentType": FLOAT, "count": 3,
                              "type": "VEC3", "min": [float(v) for v in arr.min(axis=0)],
                              "max": [float(v) for v in arr.max(axis=0)]})
            offset += len(blob)
            if k:
                targets.append({"POSITION": k})
        binary = b"".join(blobs)
        doc.update(
            buffers=[{"byteLength": len(binary)}], bufferViews=views, accessors=accessors,
            meshes=[{"primitives": [{"attributes": {"POSITION": 0}, "targets": targets}],
                     "weights": [0.25] * morph_targets}],
        )
        nodes.append({"name": "morph", "mesh": 0})
        doc["scenes"][0]["nodes"].append(len(nodes) - 1)
    return glb_bytes(doc, binary)


def tree_asset(skeleton: Skeleton, clips: list[Clip], *, morph_targets: int = 0) -> Asset:
    """An Asset (from GLB bytes) whose node tree is ``skeleton``, carrying ``clips``."""
    base = animtool.load_bytes(node_tree_glb(skeleton, morph_targets=morph_targets),
                               source_name="<tree>")
    assert list(base.scene.nodes[:skeleton.bone_count]) == list(range(skeleton.bone_count))
    return base.with_clips(clips)


def roundtrip(asset: Asset) -> Asset:
    """``asset`` written to GLB bytes and decoded again (what a file holds)."""
    return animtool.load_bytes(animtool.to_bytes(asset), source_name="<roundtrip>")


def chain_asset(bones: int, frames: int, seed: int, armature_scale: float | None = None) -> Asset:
    """``synth.chain_rig`` as a decoded GLB (float32 like a file).

    With ``armature_scale``, the chain hangs under an ``Armature`` node of that scale (node 0)
    and its lengths are divided by it, as Mixamo exports do (0.01 and centimetres): the world
    pose is the same rig.
    """
    from animtool.synth import chain_rig

    skeleton, clip = chain_rig(bones, frames, seed)
    if armature_scale is not None:
        k = 1.0 / armature_scale
        parents = np.concatenate([[-1], np.where(skeleton.parents < 0, 0, skeleton.parents + 1)])
        scale = np.ones((bones + 1, 3))
        scale[0] = armature_scale
        skeleton = Skeleton(("Armature", *skeleton.names), parents, np.arange(bones + 1),
                            np.concatenate([np.zeros((1, 3)), skeleton.rest_translation * k]),
                            np.concatenate([quat.IDENTITY[None], skeleton.rest_rotation]),
                            scale)
        clip = clip.with_tracks([
            Track(tr.node + 1, tr.path, tr.times,
                  tr.values * k if tr.path == "translation" else tr.values)
            for tr in clip.tracks])
    return roundtrip(tree_asset(skeleton, [clip]))


# ---------------------------------------------------------------------------- random clips
@dataclass(frozen=True)
class TrackSpec:
    """One random track: which node, what it does, how its keys are laid out."""

    node: int
    path: str  # translation | rotation | scale | weights
    interpolation: str  # LINEAR | STEP | CUBICSPLINE
    keys: int
    times: str  # uniform | random | late (starts after the others)
    pattern: str  # walk | constant | segments | flips | noise | rest | sine
    seed: int


@dataclass(frozen=True)
class ClipSpec:
    tracks: tuple[TrackSpec, ...]
    name: str = "random"


def _key_times(spec: TrackSpec, rng: np.random.Generator) -> np.ndarray:
    k = spec.keys
    if spec.times == "uniform":
        t = np.arange(k) / 30.0
    elif spec.times == "late":
        t = 0.25 + np.arange(k) / 24.0
    else:
        gaps = rng.uniform(0.004, 0.2, size=k)
        t = np.concatenate([[0.0], np.cumsum(gaps[:-1])]) + rng.uniform(0.0, 0.05)
    return np.unique(t.astype(np.float32).astype(np.float64))[:k]


def _segments(rng: np.random.Generator, k: int, width: int, scale: float) -> np.ndarray:
    """Piecewise constant values: runs of equal keys with random jumps between them."""
    n_runs = int(rng.integers(1, max(2, k // 3) + 1))
    cuts = np.sort(rng.choice(np.arange(1, max(k, 2)), size=min(n_runs - 1, max(k - 1, 0)),
                              replace=False)) if k > 1 else np.array([], int)
    levels = rng.normal(size=(len(cuts) + 1, width)) * scale
    run = np.searchsorted(cuts, np.arange(k), side="right")
    return levels[run]


def _values(spec: TrackSpec, rest: np.ndarray, width: int, rng: np.random.Generator,
            t: np.ndarray) -> np.ndarray:
    k = len(t)
    p = spec.pattern
    if spec.path == "rotation":
        if p == "rest":
            q = np.repeat(rest[None], k, axis=0)
        elif p == "constant":
            q = np.repeat(quat.normalize(rng.normal(size=(1, 4))), k, axis=0)
        elif p == "noise":
            q = quat.normalize(rng.normal(size=(k, 4)))
        elif p == "segments":
            axis = rng.normal(size=3)
            q = quat.from_axis_angle(axis[None], _segments(rng, k, 1, 0.6)[:, 0])
        else:  # walk, sine, flips: a smooth-ish path of rotations
            axes = rng.normal(size=(k, 3))
            steps = rng.normal(scale=0.08, size=k) if p == "walk" else \
                0.05 * np.ones(k) * np.sin(2 * np.pi * t * rng.uniform(0.2, 2.0))
            inc = quat.from_axis_angle(axes, steps)
            q = np.zeros((k, 4))
            acc = quat.normalize(rng.normal(size=4))
            for i in range(k):  # a loop over keys of a test track
                acc = quat.normalize(quat.mul(acc, inc[i]))
                q[i] = acc
        if p in ("flips", "noise", "segments", "walk"):
            signs = np.where(rng.random(k) < 0.5, -1.0, 1.0)
            q = q * signs[:, None]  # hemisphere flips: the same rotations
        return q
    scale = {"translation": 0.1, "scale": 0.2, "weights": 0.4}[spec.path]
    if p == "rest":
        v = np.repeat(rest[None], k, axis=0)
    elif p == "constant":
        v = np.repeat(rest[None] + rng.normal(size=(1, width)) * scale, k, axis=0)
    elif p == "segments":
        v = rest[None] + _segments(rng, k, width, scale)
    elif p == "noise":
        v = rest[None] + rng.normal(size=(k, width)) * scale
    elif p == "sine":
        f = rng.uniform(0.2, 2.0, size=width)
        v = rest[None] + scale * np.sin(2 * np.pi * t[:, None] * f[None])
    else:
        v = rest[None] + np.cumsum(rng.normal(size=(k, width)) * scale * 0.2, axis=0)
    if spec.path == "weights":
        v = np.clip(v, 0.0, 1.0) if spec.seed % 3 else v  # mostly in [0, 1], sometimes not
    if spec.path == "scale":
        v = np.abs(v) + 0.05
    return v


def build_track(spec: TrackSpec, asset: Asset, morph_width: int = 0) -> Track:
    rng = np.random.default_rng(spec.seed)
    t = _key_times(spec, rng)
    tree = asset.scene
    b = tree.bone_of_node(spec.node)
    if spec.path == "weights":
        width = morph_width
        default = asset.default_weights[spec.node] if spec.node < len(
            asset.default_weights) else None
        rest = np.asarray(default if default is not None else np.zeros(width), float)
    else:
        width = {"translation": 3, "rotation": 4, "scale": 3}[spec.path]
        rest = {"translation": tree.rest_translation, "rotation": tree.rest_rotation,
                "scale": tree.rest_scale}[spec.path][b]
    values = _values(spec, np.asarray(rest, float), width, rng, t)
    if spec.interpolation == "CUBICSPLINE":
        tangents = rng.normal(size=(2, len(t), width)) * (0.3 if spec.pattern != "rest" else 0)
        values = np.stack([tangents[0], values, tangents[1]], axis=1)
    return Track(spec.node, spec.path, t, values, spec.interpolation)


def build_clip(spec: ClipSpec, asset: Asset, morph_width: int = 0) -> Clip:
    tracks = []
    seen = set()
    for ts in spec.tracks:
        if (ts.node, ts.path) in seen:
            continue
        seen.add((ts.node, ts.path))
        tracks.append(build_track(ts, asset, morph_width))
    return Clip(spec.name, tuple(tracks))


def white_noise_clip(asset: Asset, nodes: list[int], keys: int, seed: int,
                     name: str = "noise") -> Clip:
    """Independent random rotations at every key (and random translations on the first node)."""
    rng = np.random.default_rng(seed)
    t = np.arange(keys) / 30.0
    tracks = [Track(n, "rotation", t, quat.normalize(rng.normal(size=(keys, 4)))) for n in nodes]
    tracks.append(Track(nodes[0], "translation", t, rng.normal(size=(keys, 3))))
    return Clip(name, tuple(tracks))


# ---------------------------------------------------------------------------- the guarantee
def errors(original: Asset, loaded: Asset, shell: float) -> list[ClipError]:
    """World-space shell error of every decoded clip against the original, in clip order."""
    out = []
    for oc, lc in zip(original.clips, loaded.clips, strict=True):
        out.append(clip_error(original.scene, oc, lc, shell=shell,
                              default_weights=original.default_weights))
    return out


def check_guarantee(original: Asset, loaded: Asset, report: CompressReport,
                    weights_tolerance: float = 1e-3, label: str = "") -> list[ClipError]:
    """Assert what compress promises, on the decoded written file ``loaded``.

    Error within the bound (every key + 120 Hz), weights within tolerance, start/end/duration
    unchanged, interpolation meaning kept, storage types allowed, bytes never grow.
    """
    assert [c.name for c in loaded.clips] == [c.name for c in original.clips], label
    assert len(report.clips) == len(original.clips), label
    errs = errors(original, loaded, report.shell)
    for oc, lc, cr, err in zip(original.clips, loaded.clips, report.clips, errs, strict=True):
        where = f"{label} clip {oc.name!r}"
        t, bone = err.worst()
        assert err.max <= report.max_error * (1 + BOUND_SLACK), (
            f"{where}: vertex error {err.max:.6g} > bound {report.max_error:.6g} "
            f"(x{err.max / report.max_error:.4g}) at t={t:.6g}s on "
            f"{original.scene.names[bone] if bone >= 0 else '-'}; report said {cr.max_error:.6g}")
        assert err.max_weights <= weights_tolerance * (1 + BOUND_SLACK), (
            f"{where}: weights error {err.max_weights:.6g} > {weights_tolerance}")
        assert lc.start == oc.start and lc.end == oc.end, (
            f"{where}: range {oc.start!r}..{oc.end!r} became {lc.start!r}..{lc.end!r}")
        assert lc.duration == oc.duration, where
        assert cr.bytes_after <= cr.bytes_before, (
            f"{where}: bytes grew {cr.bytes_before} -> {cr.bytes_after}")
        check_interpolation(oc, lc, where)
        if cr.kept_original:
            assert [tr.output_format for tr in lc.tracks] == \
                [tr.output_format for tr in oc.tracks], where
        else:
            check_storage(lc, where)
    return errs


def check_interpolation(original: Clip, loaded: Clip, where: str = "") -> None:
    """STEP stays STEP; LINEAR stays LINEAR; CUBICSPLINE stays or becomes LINEAR.

    A CUBICSPLINE track that stays keeps its key times, and its values (tangents included):
    identical when stored as floats, within one step of the grid when stored as normalized
    integers (rotations and weights).
    """
    for tr in loaded.tracks:
        src = original.track(tr.node, tr.path)
        assert src is not None, f"{where}: new track on node {tr.node} {tr.path}"
        msg = (f"{where}: node {tr.node} {tr.path} was {src.interpolation} "
               f"({src.key_count} keys), became {tr.interpolation} ({tr.key_count} keys)")
        if src.interpolation == "CUBICSPLINE":
            assert tr.interpolation in ("CUBICSPLINE", "LINEAR"), msg
            if tr.interpolation == "CUBICSPLINE":
                assert np.array_equal(tr.times, src.times), msg
                fmt = tr.output_format
                if fmt.component_type == FLOAT:
                    assert np.array_equal(tr.values, src.values), msg + ": values changed"
                else:
                    assert tr.path in ("rotation", "weights") and fmt.normalized, msg
                    step = 1.0 / {BYTE: 127, SHORT: 32767, UNSIGNED_BYTE: 255,
                                  UNSIGNED_SHORT: 65535}[fmt.component_type]
                    assert np.abs(tr.values - src.values).max() <= step * 1.0001, (
                        msg + ": values moved by more than one quantization step")
        else:
            assert tr.interpolation == src.interpolation, msg


def check_storage(clip: Clip, where: str = "") -> None:
    """Translations/scales FLOAT; rotations FLOAT or normalized SHORT/BYTE."""
    for tr in clip.tracks:
        fmt = (tr.output_format.component_type, tr.output_format.normalized)
        if tr.path in ("translation", "scale"):
            assert fmt == (FLOAT, False), f"{where}: node {tr.node} {tr.path} stored as {fmt}"
        elif tr.path == "rotation":
            assert fmt in ROTATION_FORMATS, f"{where}: node {tr.node} rotation stored as {fmt}"


# ---------------------------------------------------------------------------- raw GLB/glTF
def read_document(path: Path) -> tuple[dict[str, Any], list[bytes]]:
    """JSON and buffer bytes of a .glb, or a .gltf with buffers beside it (or data URIs)."""
    data = path.read_bytes()
    if data[:4] == b"glTF":
        doc, binary = parse_glb(data, str(path))
        return doc, [binary or b""]
    doc = json.loads(data)
    buffers = []
    for buf in doc.get("buffers", []):
        uri = buf.get("uri", "")
        if uri.startswith("data:"):
            buffers.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            buffers.append((path.parent / unquote(uri)).read_bytes())
    return doc, buffers


def glb_document(data: bytes) -> tuple[dict[str, Any], bytes]:
    doc, binary = parse_glb(data, "<glb>")
    return doc, binary or b""


def accessor_raw(doc: dict[str, Any], buffers: list[bytes], index: int) -> tuple[Any, bytes]:
    """An accessor's JSON (without placement fields) and its element bytes."""
    acc = dict(doc["accessors"][index])
    view = doc["bufferViews"][acc["bufferView"]]
    comp = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}[acc["componentType"]]
    n = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    elem = comp * n
    stride = view.get("byteStride", elem)
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    buf = buffers[view.get("buffer", 0)]
    raw = b"".join(buf[start + i * stride:start + i * stride + elem] for i in range(acc["count"]))
    for key in ("bufferView", "byteOffset"):
        acc.pop(key, None)
    return acc, raw


def animation_fingerprint(doc: dict[str, Any], buffers: list[bytes], index: int) -> Any:
    """An animation as data: channels, samplers with their accessors' JSON and bytes inlined."""
    anim = doc["animations"][index]
    samplers = []
    for s in anim["samplers"]:
        samplers.append({
            "interpolation": s.get("interpolation", "LINEAR"),
            "input": accessor_raw(doc, buffers, s["input"]),
            "output": accessor_raw(doc, buffers, s["output"]),
        })
    return {"name": anim.get("name"), "channels": anim["channels"], "samplers": samplers,
            "extras": anim.get("extras"), "extensions": anim.get("extensions")}
