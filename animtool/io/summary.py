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
from animtool.core.storage import clip_bytes
from animtool.io.source import accessor_bytes

__all__ = ["accessor_bytes", "clip_bytes", "clip_summary", "mesh_summaries", "morph_summary",
           "skeleton_summary", "summarize"]


def clip_summary(asset: Asset, clip: Clip) -> dict[str, Any]:
    paths = Counter([tr.path for tr in clip.tracks] + [pt.path for pt in clip.passthrough])
    interps = Counter(tr.interpolation for tr in clip.tracks)
    keys = [tr.key_count for tr in clip.tracks]
    return {
        "name": clip.name,
        "start": clip.start,
        "end": clip.end,
        "duration": clip.duration,
        "channels": len(clip.tracks) + len(clip.passthrough),
        "channels_by_path": dict(sorted(paths.items())),
        "interpolations": dict(sorted(interps.items())),
        "keys": int(sum(keys)),
        "max_keys": int(max(keys, default=0)),
        "bytes": clip_bytes(asset, clip),
        "other_channels": [
            {"target": pt.label, "path": pt.path, "interpolation": pt.interpolation,
             "keys": pt.key_count} for pt in clip.passthrough
        ],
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
        "extensions_used": [e for e in doc.get("extensionsUsed", []) if isinstance(e, str)],
        "extensions_required": [e for e in doc.get("extensionsRequired", [])
                                if isinstance(e, str)],
        "nodes": len(asset.node_names),
        "skeletons": [skeleton_summary(asset, i) for i in range(len(asset.skeletons))],
        "clips": [clip_summary(asset, c) for c in asset.clips],
        "animation_bytes": sum(clip_bytes(asset, c) for c in asset.clips),
        "morph_targets": morph_summary(asset),
        "meshes": mesh_summaries(asset),
    }
