"""Make a new glTF document for a skeleton and clips that did not come from a file.

Used for synthetic rigs (benchmarks, tests) and importers (BVH): node ``i`` is bone ``i``, so
tracks address bones by index. The skeleton gets a skin whose inverse bind matrices are the
inverse rest-pose world matrices; no mesh is made.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from animtool.core.asset import Asset
from animtool.core.clip import Clip
from animtool.core.skeleton import Skeleton
from animtool.io.accessors import FLOAT
from animtool.io.container import glb_bytes
from animtool.io.gltf import load_bytes


def new_asset(skeleton: Skeleton, clips: Sequence[Clip] = (), generator: str = "animtool",
              skin: bool = True) -> Asset:
    """An Asset whose document holds ``skeleton`` as nodes ``0..B-1`` and ``clips``.

    Clip tracks must target node indices equal to bone indices.
    """
    b = skeleton.bone_count
    nodes: list[dict[str, Any]] = []
    for i in range(b):
        node: dict[str, Any] = {"name": skeleton.names[i]}
        t, r, s = (skeleton.rest_translation[i], skeleton.rest_rotation[i],
                   skeleton.rest_scale[i])
        if np.any(t != 0):
            node["translation"] = [float(v) for v in t]
        if np.any(r != np.array([0.0, 0.0, 0.0, 1.0])):
            node["rotation"] = [float(v) for v in r]
        if np.any(s != 1):
            node["scale"] = [float(v) for v in s]
        kids = [int(c) for c in skeleton.children(i)]
        if kids:
            node["children"] = kids
        nodes.append(node)
    doc: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": generator},
        "scene": 0,
        "scenes": [{"nodes": [int(r) for r in skeleton.roots]}],
        "nodes": nodes,
    }
    binary = b""
    if skin and b:
        ibm = np.linalg.inv(skeleton.rest_world_matrices()).transpose(0, 2, 1)  # column-major
        binary = ibm.astype("<f4").tobytes()
        doc["buffers"] = [{"byteLength": len(binary)}]
        doc["bufferViews"] = [{"buffer": 0, "byteLength": len(binary)}]
        doc["accessors"] = [{"bufferView": 0, "componentType": FLOAT, "count": b,
                             "type": "MAT4"}]
        doc["skins"] = [{"joints": list(range(b)), "inverseBindMatrices": 0}]
    asset = load_bytes(glb_bytes(doc, binary or None), source_name="<new asset>")
    return asset.with_clips(clips) if clips else asset


class DataWriter:
    """Appends arrays to one binary buffer as buffer views and accessors (4-byte aligned).

    ``binary``, ``views`` and ``accessors`` are the growing buffer and the document's lists;
    pass the document's own lists to extend them in place.
    """

    def __init__(self, binary: bytearray, views: list[dict[str, Any]],
                 accessors: list[dict[str, Any]]) -> None:
        self.binary = binary
        self.views = views
        self.accessors = accessors

    def add(self, array: np.ndarray, ctype: int, type_: str, target: int | None,
            bounds: bool = False) -> int:
        """Index of a new accessor over ``array`` ``(N, C)`` (already in the stored dtype);
        ``target``: the view's ARRAY_BUFFER / ELEMENT_ARRAY_BUFFER, or None; ``bounds``: write
        ``min``/``max`` (required for POSITION)."""
        self.binary.extend(b"\0" * (-len(self.binary) % 4))
        raw = np.ascontiguousarray(array)
        view: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.binary),
                                "byteLength": raw.nbytes}
        if target is not None:
            view["target"] = target
        self.binary.extend(raw.tobytes())
        self.views.append(view)
        acc: dict[str, Any] = {"bufferView": len(self.views) - 1, "componentType": ctype,
                               "count": len(raw), "type": type_}
        if bounds:
            acc["min"] = [float(v) for v in raw.min(axis=0)]
            acc["max"] = [float(v) for v in raw.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

