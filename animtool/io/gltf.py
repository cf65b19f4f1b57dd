"""Read glTF 2.0 (``.glb``, ``.gltf`` + ``.bin``, data URIs) into an Asset.

Reading fills an :class:`~animtool.core.asset.Asset`: one Skeleton per group of skins sharing a
root (joints plus every ancestor node), a scene-wide Skeleton of all nodes, and one Clip per
animation. Writing (:mod:`animtool.io.writer`) keeps the source JSON (every field, extension
and extra as it was) and rebuilds only the animations whose clips changed; accessors and buffer
views only they used are dropped, and every other byte range is copied unchanged. What both
need (the source handle, the allowed output formats) is in :mod:`animtool.io.source`.

pygltflib is not used to parse or serialise the document: its dataclass round trip drops
unknown fields and rewrites ``asset`` (DESIGN.md section 9), which a lossless writer cannot do.
"""

from __future__ import annotations

import copy
import logging
from pathlib import Path
from typing import Any

import numpy as np

from animtool.core import codec, quat, transform
from animtool.core.asset import Asset
from animtool.core.clip import (
    PATHS,
    Clip,
    OutputFormat,
    PassthroughChannel,
    StoredArray,
    Track,
)
from animtool.core.skeleton import Skeleton, build_skeleton
from animtool.errors import InputError
from animtool.io import container
from animtool.io.accessors import FLOAT, AccessorReader
from animtool.io.source import ALLOWED_OUTPUT, OUTPUT_TYPE, GltfSource

_log = logging.getLogger(__name__)


def load(path: str | Path) -> Asset:
    """Load a ``.glb`` or ``.gltf`` file. Raises :class:`InputError` on anything unreadable."""
    path = Path(path)
    data = container.read_file(path)
    return load_bytes(data, source_name=str(path), base_dir=path.parent, path=path)


def load_bytes(data: bytes, source_name: str = "<bytes>", base_dir: Path | None = None,
               path: Path | None = None) -> Asset:
    """Load glTF or GLB bytes. External buffers resolve inside ``base_dir`` only."""
    if data[:4] == container.GLB_MAGIC:
        document, bin_chunk = container.parse_glb(data, source_name)
        kind = "glb"
    else:
        document = container.parse_json(data, source_name)
        bin_chunk = None
        kind = "gltf"
    try:
        return _build_asset(document, bin_chunk, base_dir, path, kind)
    except InputError as exc:
        if not exc.message.startswith(source_name):
            exc.message = f"{source_name}: {exc.message}"
            exc.args = (exc.message,)
        raise


def _list(doc: dict[str, Any], key: str) -> list[Any]:
    value = doc.get(key, [])
    if not isinstance(value, list):
        raise InputError(f"Expected '{key}' to be an array, got {type(value).__name__}", f"/{key}")
    for i, item in enumerate(value):
        if not isinstance(item, dict):
            raise InputError(f"Expected an object, got {type(item).__name__}", f"/{key}/{i}")
    return value


def _build_asset(document: dict[str, Any], bin_chunk: bytes | None, base_dir: Path | None,
                 path: Path | None, kind: str) -> Asset:
    asset_info = document.get("asset")
    if not isinstance(asset_info, dict) or not str(asset_info.get("version", "")).startswith("2."):
        got = asset_info.get("version") if isinstance(asset_info, dict) else asset_info
        raise InputError(f"Expected glTF asset.version '2.x', got {got!r}", "/asset/version")
    for key in ("accessors", "bufferViews", "buffers", "nodes", "meshes", "skins", "animations",
                "scenes"):
        _list(document, key)
    req = document.get("extensionsRequired", [])
    if not isinstance(req, list) or not all(isinstance(e, str) for e in req):
        raise InputError("Expected extensionsRequired to be an array of strings",
                         "/extensionsRequired")
    required = set(req)
    buffers, buffer_files = _load_buffers(document, bin_chunk, base_dir, kind)
    reader = AccessorReader(document, buffers)
    names, parents, children, trs = _node_hierarchy(document)
    node_count = len(names)
    morph_counts, default_weights = _morph_info(document)
    skins = _read_skins(document, reader, parents, names)
    skeletons = _group_skeletons(skins, parents, children, names, trs)
    scene = build_skeleton(range(node_count), parents, children, names, trs)
    clips = tuple(_read_clips(document, reader, node_count, morph_counts, required))
    source = GltfSource(document, buffers, path, base_dir, kind, buffer_files)
    return Asset(
        skeletons=tuple(skeletons),
        clips=clips,
        scene=scene,
        node_names=tuple(names),
        morph_target_counts=tuple(morph_counts),
        default_weights=tuple(default_weights),
        source=source,
        source_clips=clips,
        skinned_mesh_nodes=tuple(i for i, nd in enumerate(document.get("nodes", []))
                                 if "skin" in nd and "mesh" in nd),
    )


def _load_buffers(document: dict[str, Any], bin_chunk: bytes | None, base_dir: Path | None,
                  kind: str) -> tuple[list[bytes | None], list[Path]]:
    out: list[bytes | None] = []
    files: list[Path] = []
    placeholders = codec.placeholder_buffers(document)
    for i, buf in enumerate(document.get("buffers", [])):
        ptr = f"/buffers/{i}"
        length = buf.get("byteLength")
        if isinstance(length, bool) or not isinstance(length, int) or length < 1:
            raise InputError(f"Expected byteLength to be an integer >= 1, got {length!r}",
                             f"{ptr}/byteLength")
        uri = buf.get("uri")
        fallback = (codec.extension_of(buf.get("extensions")) or ("", {}))[1]
        flagged = isinstance(fallback, dict) and bool(fallback.get("fallback"))
        if uri is None and (flagged or (i in placeholders and (kind != "glb" or i != 0))):
            out.append(None)  # a meshopt fallback buffer: no data, views decode instead
            continue
        if uri is None:
            if kind != "glb" or i != 0:
                raise InputError("Expected a 'uri' (only the first buffer of a GLB may omit it)",
                                 ptr)
            if bin_chunk is None:
                raise InputError("Expected a GLB BIN chunk for buffer 0, the file has none", ptr)
            data = bin_chunk
        elif not isinstance(uri, str):
            raise InputError(f"Expected uri to be a string, got {uri!r}", f"{ptr}/uri")
        elif uri.startswith("data:"):
            data = container.decode_data_uri(uri, f"{ptr}/uri")
        else:
            target = container.resolve_local_uri(uri, base_dir, f"{ptr}/uri")
            if not target.is_file():
                raise InputError(f"Missing buffer file '{uri}' (expected {target})", f"{ptr}/uri")
            data = container.read_file(target)
            files.append(target)
        if len(data) < length:
            raise InputError(
                f"Expected buffer of byteLength {length} bytes, got {len(data)} bytes", ptr
            )
        out.append(data[:length] if len(data) > length + 3 else data)
    return out, files


def _node_hierarchy(document: dict[str, Any]) -> tuple[
    list[str], list[int], list[list[int]], tuple[np.ndarray, np.ndarray, np.ndarray]
]:
    nodes = document.get("nodes", [])
    n = len(nodes)
    parents = [-1] * n
    children: list[list[int]] = [[] for _ in range(n)]
    for i, node in enumerate(nodes):
        kids = node.get("children", [])
        if not isinstance(kids, list):
            raise InputError("Expected children to be an array", f"/nodes/{i}/children")
        for j, c in enumerate(kids):
            if isinstance(c, bool) or not isinstance(c, int) or not 0 <= c < n:
                raise InputError(f"Expected node index in 0..{n - 1}, got {c!r}",
                                 f"/nodes/{i}/children/{j}")
            if parents[c] != -1 or c == i:
                raise InputError(f"Node {c} has more than one parent (or is its own child)",
                                 f"/nodes/{i}/children/{j}")
            parents[c] = i
            children[i].append(c)
    # cycle check: walking up from any node must reach a root within n steps
    depth = [-1] * n
    for i in range(n):
        chain = []
        k = i
        while k != -1 and depth[k] < 0:
            if len(chain) > n:
                raise InputError("Node hierarchy has a cycle", f"/nodes/{i}")
            chain.append(k)
            k = parents[k]
        base = depth[k] if k != -1 else -1
        for step, node_index in enumerate(reversed(chain)):
            depth[node_index] = base + 1 + step
    names = _unique_names([nd.get("name") for nd in nodes], "node")
    t = np.zeros((n, 3))
    r = np.tile(quat.IDENTITY, (n, 1))
    s = np.ones((n, 3))
    for i, node in enumerate(nodes):
        if "matrix" in node:
            m = _number_array(node["matrix"], 16, f"/nodes/{i}/matrix")
            ti, ri, si = transform.matrix_to_trs(m.reshape(4, 4).T)
            t[i], r[i], s[i] = ti, ri, si
            continue
        if "translation" in node:
            t[i] = _number_array(node["translation"], 3, f"/nodes/{i}/translation")
        if "rotation" in node:
            r[i] = _number_array(node["rotation"], 4, f"/nodes/{i}/rotation")
        if "scale" in node:
            s[i] = _number_array(node["scale"], 3, f"/nodes/{i}/scale")
    return names, parents, children, (t, r, s)


def _number_array(value: Any, length: int, pointer: str) -> np.ndarray:
    if (not isinstance(value, list) or len(value) != length
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)):
        raise InputError(f"Expected an array of {length} numbers, got {value!r}", pointer)
    arr = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"Expected finite numbers, got {value!r}", pointer)
    return arr


def _unique_names(raw: list[Any], prefix: str) -> list[str]:
    names: list[str] = []
    seen: set[str] = set()
    for i, name in enumerate(raw):
        base = name if isinstance(name, str) and name else f"{prefix}_{i}"
        candidate = base if base not in seen else f"{base}_{i}"
        while candidate in seen:
            candidate += "_"
        seen.add(candidate)
        names.append(candidate)
    return names


def _morph_info(document: dict[str, Any]) -> tuple[list[int], list[tuple[float, ...] | None]]:
    meshes = document.get("meshes", [])
    counts: list[int] = []
    defaults: list[tuple[float, ...] | None] = []
    for i, node in enumerate(document.get("nodes", [])):
        mesh_index = node.get("mesh")
        if mesh_index is None:
            counts.append(0)
            defaults.append(None)
            continue
        if isinstance(mesh_index, bool) or not isinstance(mesh_index, int) or not (
            0 <= mesh_index < len(meshes)
        ):
            raise InputError(f"Expected mesh index in 0..{len(meshes) - 1}, got {mesh_index!r}",
                             f"/nodes/{i}/mesh")
        mesh = meshes[mesh_index]
        prims = mesh.get("primitives", [])
        if not isinstance(prims, list):
            raise InputError("Expected 'primitives' to be an array",
                             f"/meshes/{mesh_index}/primitives")
        k = 0
        for pi, p in enumerate(prims):
            targets = p.get("targets", []) if isinstance(p, dict) else []
            if not isinstance(targets, list):
                raise InputError("Expected 'targets' to be an array",
                                 f"/meshes/{mesh_index}/primitives/{pi}/targets")
            k = max(k, len(targets))
        counts.append(k)
        weights = node.get("weights", mesh.get("weights"))
        if k and isinstance(weights, list) and len(weights) == k and all(
                isinstance(w, int | float) and not isinstance(w, bool) for w in weights):
            defaults.append(tuple(float(w) for w in weights))
        else:
            defaults.append((0.0,) * k if k else None)
    return counts, defaults


def _read_skins(document: dict[str, Any], reader: AccessorReader, parents: list[int],
                names: list[str]) -> list[tuple[int, str, list[int], np.ndarray, int | None]]:
    out = []
    n = len(parents)
    for si, skin in enumerate(document.get("skins", [])):
        ptr = f"/skins/{si}"
        joints = skin.get("joints")
        if not isinstance(joints, list) or not joints:
            raise InputError("Expected a non-empty 'joints' array", f"{ptr}/joints")
        for j, node in enumerate(joints):
            if isinstance(node, bool) or not isinstance(node, int) or not 0 <= node < n:
                raise InputError(f"Expected node index in 0..{n - 1}, got {node!r}",
                                 f"{ptr}/joints/{j}")
        if len(set(joints)) != len(joints):
            raise InputError("Expected unique joints", f"{ptr}/joints")
        if "inverseBindMatrices" in skin:
            ai = reader.check_index(skin["inverseBindMatrices"], f"{ptr}/inverseBindMatrices")
            ctype, type_, count, _ = reader.header(ai)
            if type_ != "MAT4" or ctype != FLOAT or count < len(joints):
                raise InputError(
                    f"Expected inverseBindMatrices: a FLOAT MAT4 accessor with >= {len(joints)} "
                    f"elements, got {type_} of componentType {ctype} with {count}",
                    f"{ptr}/inverseBindMatrices",
                )
            ibm = reader.read_matrices(ai)[: len(joints)]
        else:
            ibm = np.tile(np.eye(4), (len(joints), 1, 1))
        skel_node = skin.get("skeleton")
        if skel_node is not None and (not isinstance(skel_node, int) or not 0 <= skel_node < n):
            raise InputError(f"Expected node index in 0..{n - 1}, got {skel_node!r}",
                             f"{ptr}/skeleton")
        out.append((si, skin.get("name") or f"skin_{si}", list(joints), ibm, skel_node))
    return out


def _top(node: int, parents: list[int]) -> int:
    while parents[node] != -1:
        node = parents[node]
    return node


def _group_skeletons(skins: list[tuple[int, str, list[int], np.ndarray, int | None]],
                     parents: list[int], children: list[list[int]], names: list[str],
                     trs: tuple[np.ndarray, np.ndarray, np.ndarray]) -> list[Skeleton]:
    """One skeleton per set of skins whose joints hang under the same top node.

    A skin whose joints sit under several top nodes joins them (union-find over top nodes).
    """
    link: dict[int, int] = {}

    def find(t: int) -> int:
        while link.setdefault(t, t) != t:
            t = link[t]
        return t

    skin_top = []
    for _, _, joints, _, _ in skins:
        tops = sorted({_top(j, parents) for j in joints})
        for t in tops[1:]:
            link[find(t)] = find(tops[0])
        skin_top.append(tops[0])
    groups: dict[int, list[int]] = {}
    for k, t in enumerate(skin_top):
        groups.setdefault(find(t), []).append(k)
    out = []
    for members in sorted(groups.values()):
        nodes: set[int] = set()
        for k in members:
            for j in skins[k][2]:
                while j != -1 and j not in nodes:
                    nodes.add(j)
                    j = parents[j]
        out.append(build_skeleton(sorted(nodes), parents, children, names, trs,
                                  [skins[k] for k in members]))
    return out


def _read_clips(document: dict[str, Any], reader: AccessorReader, node_count: int,
                morph_counts: list[int], required: set[str]) -> list[Clip]:
    animations = document.get("animations", [])
    names = _unique_names([a.get("name") for a in animations], "animation")
    clips = []
    # key times by input accessor, decoded and checked once: exporters share one input
    # accessor among a clip's samplers (Knight: 8,712 samplers on 55 inputs)
    times_by_accessor: dict[int, np.ndarray] = {}
    for ai, anim in enumerate(animations):
        ptr = f"/animations/{ai}"
        samplers = anim.get("samplers", [])
        channels = anim.get("channels", [])
        if not isinstance(samplers, list) or not isinstance(channels, list):
            raise InputError("Expected 'samplers' and 'channels' arrays", ptr)
        decoded: dict[int, tuple[np.ndarray, np.ndarray, str, OutputFormat]] = {}
        tracks = []
        passthrough = []
        for ci, channel in enumerate(channels):
            cptr = f"{ptr}/channels/{ci}"
            target = channel.get("target") if isinstance(channel, dict) else None
            if not isinstance(target, dict):
                raise InputError("Expected a 'target' object", cptr)
            path = target.get("path")
            if not isinstance(path, str):
                raise InputError(f"Expected target.path to be a string (one of {list(PATHS)}, "
                                 f"or an extension's), got {path!r}", f"{cptr}/target/path")
            node = target.get("node")
            if node is not None and (isinstance(node, bool) or not isinstance(node, int)
                                     or not 0 <= node < node_count):
                raise InputError(f"Expected node index in 0..{node_count - 1}, got {node!r}",
                                 f"{cptr}/target/node")
            si = channel.get("sampler")
            if isinstance(si, bool) or not isinstance(si, int) or not 0 <= si < len(samplers):
                raise InputError(f"Expected sampler index in 0..{len(samplers) - 1}, got {si!r}",
                                 f"{cptr}/sampler")
            if path not in PATHS or node is None:
                # KHR_animation_pointer, targets an extension supplies, unknown paths: carried
                # with the clip as stored, written back unchanged (players ignore an unknown
                # path: say so)
                if path not in PATHS and path != "pointer" and "extensions" not in target:
                    _log.warning("not sampled: %s: target.path %r is not one of %s", cptr,
                                 path[:60], ", ".join(PATHS))
                passthrough.append(_read_passthrough(channel, samplers[si], reader,
                                                     f"{ptr}/samplers/{si}"))
                continue
            if si not in decoded:
                decoded[si] = _read_sampler(samplers[si], reader, f"{ptr}/samplers/{si}",
                                            times_by_accessor)
            times, flat, interp, fmt = decoded[si]
            values = _shape_values(flat, times, interp, path, node, morph_counts,
                                   f"{ptr}/samplers/{si}", fmt)
            tracks.append(Track(node=node, path=path, times=times, values=values,
                                interpolation=interp, output_format=fmt))
        clips.append(Clip(names[ai], tuple(tracks), passthrough=tuple(passthrough)))
    return clips


def _read_passthrough(channel: dict[str, Any], sampler: Any, reader: AccessorReader,
                      ptr: str) -> PassthroughChannel:
    """A channel the tracks do not model, with its sampler's accessors as stored."""
    if not isinstance(sampler, dict):
        raise InputError("Expected a sampler object", ptr)
    interp = sampler.get("interpolation", "LINEAR")
    if interp not in ("STEP", "LINEAR", "CUBICSPLINE"):
        raise InputError(f"Expected interpolation STEP, LINEAR or CUBICSPLINE, got {interp!r}",
                         f"{ptr}/interpolation")
    stored = []
    for key in ("input", "output"):
        index = reader.check_index(sampler.get(key), f"{ptr}/{key}")
        ctype, type_, _, normalized = reader.header(index)
        if type_.startswith("MAT"):
            raise InputError(f"Expected animation {key} data of a SCALAR or VECn type, got "
                             f"{type_}", f"/accessors/{index}/type")
        stored.append(StoredArray(reader.read_raw(index), ctype, type_, normalized))
    times = stored[0]
    if times.component_type != FLOAT or times.type != "SCALAR":
        raise InputError(f"Expected input times as FLOAT SCALAR, got componentType "
                         f"{times.component_type} {times.type}", f"{ptr}/input")
    return PassthroughChannel(
        target=copy.deepcopy(channel["target"]), interpolation=interp, input=times,
        output=stored[1],
        channel_fields={k: copy.deepcopy(v) for k, v in channel.items()
                        if k not in ("sampler", "target")},
        sampler_fields={k: copy.deepcopy(v) for k, v in sampler.items()
                        if k not in ("input", "output", "interpolation")},
    )


def _read_sampler(sampler: Any, reader: AccessorReader, ptr: str,
                  times_by_accessor: dict[int, np.ndarray]) -> tuple[
    np.ndarray, np.ndarray, str, OutputFormat
]:
    """A sampler's key times, flat output values, interpolation and output format; times
    already read from the same input accessor (``times_by_accessor``) are reused."""
    if not isinstance(sampler, dict):
        raise InputError("Expected a sampler object", ptr)
    interp = sampler.get("interpolation", "LINEAR")
    if interp not in ("STEP", "LINEAR", "CUBICSPLINE"):
        raise InputError(f"Expected interpolation STEP, LINEAR or CUBICSPLINE, got {interp!r}",
                         f"{ptr}/interpolation")
    ii = reader.check_index(sampler.get("input"), f"{ptr}/input")
    times = times_by_accessor.get(ii)
    if times is None:
        times = times_by_accessor[ii] = _read_times(reader, ii)
    oi = reader.check_index(sampler.get("output"), f"{ptr}/output")
    octype, _, _, onorm = reader.header(oi)
    flat = reader.read(oi)
    return times, flat, interp, OutputFormat(octype, onorm and octype != FLOAT)


def _read_times(reader: AccessorReader, ii: int) -> np.ndarray:
    """Key times ``(K,)`` of input accessor ``ii``: FLOAT SCALAR, finite, non-decreasing."""
    ctype, type_, _, _ = reader.header(ii)
    if ctype != FLOAT or type_ != "SCALAR":
        raise InputError(f"Expected input times as FLOAT SCALAR, got componentType {ctype} {type_}",
                         f"/accessors/{ii}")
    times = reader.read(ii)[:, 0]
    if not np.all(np.isfinite(times)):
        raise InputError("Expected finite key times, got NaN or infinity", f"/accessors/{ii}")
    if len(times) > 1 and np.any(np.diff(times) < 0):
        k = int(np.flatnonzero(np.diff(times) < 0)[0])
        raise InputError(
            f"Expected non-decreasing key times, got {times[k]:.6g} then {times[k + 1]:.6g} at "
            f"key {k + 1}", f"/accessors/{ii}",
        )
    return times


def _shape_values(flat: np.ndarray, times: np.ndarray, interp: str, path: str, node: int,
                  morph_counts: list[int], ptr: str, fmt: OutputFormat) -> np.ndarray:
    if (fmt.component_type, fmt.normalized) not in ALLOWED_OUTPUT[path]:
        raise InputError(
            f"Expected {path} output as one of "
            f"{sorted(ALLOWED_OUTPUT[path])} (componentType, normalized), got "
            f"({fmt.component_type}, {fmt.normalized})", f"{ptr}/output",
        )
    k = len(times)
    per_key = 3 if interp == "CUBICSPLINE" else 1
    if path == "weights":
        total = flat.shape[0]
        if total % (k * per_key):
            raise InputError(
                f"Expected weights output count a multiple of {k * per_key} "
                f"({k} keys{' x 3' if per_key == 3 else ''}), got {total}", f"{ptr}/output"
            )
        width = total // (k * per_key)
        if morph_counts[node] and width != morph_counts[node]:
            raise InputError(
                f"Expected {morph_counts[node]} weights per key (node {node}'s morph targets), "
                f"got {width}", f"{ptr}/output",
            )
        values = flat.reshape(k * per_key, width)
    else:
        if flat.shape[1] != {"translation": 3, "rotation": 4, "scale": 3}[path]:
            raise InputError(f"Expected {path} output of type {OUTPUT_TYPE[path]}",
                             f"{ptr}/output")
        if flat.shape[0] != k * per_key:
            raise InputError(
                f"Expected {k * per_key} output elements for {k} {interp} keys, "
                f"got {flat.shape[0]}", f"{ptr}/output",
            )
        values = flat
    if not np.all(np.isfinite(values)):
        raise InputError("Expected finite output values, got NaN or infinity", f"{ptr}/output")
    if per_key == 3:
        return values.reshape(k, 3, -1)
    return values


__all__ = ["ALLOWED_OUTPUT", "OUTPUT_TYPE", "GltfSource", "load", "load_bytes"]
