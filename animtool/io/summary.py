"""Facts about a loaded asset that need its glTF document: bytes per clip, meshes, morph targets.

Used by ``animtool info``. Mesh vertex and face counts and bounds are read through trimesh
(from the asset's own GLB bytes in memory, so trimesh opens no file and no URI).
"""

from __future__ import annotations

import io
import logging
from collections import Counter
from typing import Any

import numpy as np

from animtool.core.asset import Asset
from animtool.core.clip import Clip
from animtool.io.accessors import COMPONENT_DTYPES, element_layout


def accessor_bytes(document: dict[str, Any], index: int) -> int:
    """Bytes an accessor's elements occupy in the file (``count x element size``, plus sparse).

    In an EXT_meshopt_compression buffer view, the accessor's share of the compressed length.
    """
    acc = document["accessors"][index]
    layout = element_layout(acc["componentType"], acc["type"])
    n = acc["count"] * layout.element_size if "bufferView" in acc else 0
    if n:
        view = document["bufferViews"][acc["bufferView"]]
        ext = (view.get("extensions") or {}).get("EXT_meshopt_compression")
        if isinstance(ext, dict) and view.get("byteLength"):
            n = round(n * ext.get("byteLength", 0) / view["byteLength"])
    sparse = acc.get("sparse")
    if isinstance(sparse, dict):
        ctype = sparse.get("indices", {}).get("componentType", 5125)
        n += sparse["count"] * (COMPONENT_DTYPES[ctype].itemsize + layout.element_size)
    return n


def clip_bytes(asset: Asset, clip: Clip) -> int:
    """Bytes of animation data (input and output accessors) the clip takes in glTF.

    For a clip as loaded, measured on the file's accessors (shared time accessors counted
    once); for a new or changed clip, what the writer will store (FLOAT times, shared per clip).
    """
    src_index = asset.is_source_clip(clip)
    if src_index is not None and asset.source is not None:
        doc = asset.source.document
        used: set[int] = set()
        for sampler in doc["animations"][src_index].get("samplers", []):
            used.update((sampler["input"], sampler["output"]))
        return sum(accessor_bytes(doc, a) for a in used)
    total = 0
    seen: set[bytes] = set()
    for tr in clip.tracks:
        key = tr.times.astype(np.float32).tobytes()
        if key not in seen:
            seen.add(key)
            total += 4 * len(tr.times)
        size = COMPONENT_DTYPES[tr.output_format.component_type].itemsize
        if tr.path in ("translation", "scale"):
            size = 4
        total += tr.values.size * size
    return total


def clip_summary(asset: Asset, clip: Clip) -> dict[str, Any]:
    paths = Counter(tr.path for tr in clip.tracks)
    interps = Counter(tr.interpolation for tr in clip.tracks)
    keys = [tr.key_count for tr in clip.tracks]
    return {
        "name": clip.name,
        "start": clip.start,
        "end": clip.end,
        "duration": clip.duration,
        "channels": len(clip.tracks),
        "channels_by_path": dict(sorted(paths.items())),
        "interpolations": dict(sorted(interps.items())),
        "keys": int(sum(keys)),
        "max_keys": int(max(keys, default=0)),
        "bytes": clip_bytes(asset, clip),
    }


def mesh_summaries(asset: Asset) -> list[dict[str, Any]]:
    """Per glTF mesh: primitives, morph targets, whether skinned, and trimesh's geometry facts."""
    src = asset.source
    if src is None:
        return []
    doc = src.document
    meshes = doc.get("meshes", [])
    skinned = {n.get("mesh") for n in doc.get("nodes", []) if "skin" in n and "mesh" in n}
    geometry = _trimesh_geometry(asset)
    out = []
    for i, mesh in enumerate(meshes):
        name = mesh.get("name") or f"mesh_{i}"
        prims = mesh.get("primitives", [])
        entry: dict[str, Any] = {
            "index": i,
            "name": name,
            "primitives": len(prims),
            "morph_targets": max((len(p.get("targets", [])) for p in prims), default=0),
            "skinned": i in skinned,
        }
        geo = geometry.get(mesh.get("name", ""))
        if geo is not None:
            entry.update(geo)
        out.append(entry)
    return out


def _trimesh_geometry(asset: Asset) -> dict[str, dict[str, Any]]:
    from animtool.io.writer import to_bytes

    try:
        import trimesh
    except ImportError:  # pragma: no cover - trimesh is a base dependency
        return {}
    logging.getLogger("trimesh").setLevel(logging.ERROR)
    try:
        scene = trimesh.load(io.BytesIO(to_bytes(asset)), file_type="glb", force="scene")
    except Exception:
        return {}
    out: dict[str, dict[str, Any]] = {}
    for name, geom in scene.geometry.items():
        vertices = getattr(geom, "vertices", None)
        if vertices is None or len(vertices) == 0:
            continue
        faces = getattr(geom, "faces", None)
        out[str(name)] = {
            "vertices": len(vertices),
            "faces": 0 if faces is None else len(faces),
            "bounds": np.asarray(geom.bounds).round(6).tolist(),
        }
    return out


def skeleton_summary(asset: Asset, index: int) -> dict[str, Any]:
    sk = asset.skeletons[index]
    return {
        "index": index,
        "bones": sk.bone_count,
        "joints": len(sk.joint_bones()),
        "depth": sk.depth,
        "roots": [sk.names[r] for r in sk.roots],
        "skins": [{"index": s.index, "name": s.name, "joints": len(s.joints)} for s in sk.skins],
        "rig_height": round(sk.rig_height(), 6),
    }


def morph_summary(asset: Asset) -> list[dict[str, Any]]:
    return [
        {"node": i, "name": asset.node_names[i], "targets": n}
        for i, n in enumerate(asset.morph_target_counts) if n
    ]


def summarize(asset: Asset) -> dict[str, Any]:
    """Everything ``animtool info`` reports, as plain JSON-ready data."""
    src = asset.source
    doc = src.document if src is not None else {}
    info = doc.get("asset", {})
    return {
        "file": str(src.path) if src is not None and src.path else None,
        "container": src.container if src is not None else None,
        "generator": info.get("generator"),
        "version": info.get("version"),
        "nodes": len(asset.node_names),
        "skeletons": [skeleton_summary(asset, i) for i in range(len(asset.skeletons))],
        "clips": [clip_summary(asset, c) for c in asset.clips],
        "animation_bytes": sum(clip_bytes(asset, c) for c in asset.clips),
        "morph_targets": morph_summary(asset),
        "meshes": mesh_summaries(asset),
    }
