"""viewer.data: what the page needs from animtool, as JSON-ready dicts (no file formats here).

The page samples the clips itself with three.js; from animtool it gets the node list (glTF
node index, name, parent, whether a skin joint), each clip's key times (the timeline marks), the
rig height, and for two files the times and shell distance of :func:`animtool.diff.diff`, so its
joint error is the same measure ``animtool diff`` reports. Times are seconds, lengths scene units.
"""

from __future__ import annotations

from typing import Any

from animtool.core.asset import Asset
from animtool.core.clip import Clip
from animtool.core.rig import rig_height
from animtool.diff import default_shell
from animtool.metrics import measure_times


def _floats(values: Any) -> list[float]:
    return [float(v) for v in values]


def clip_data(clip: Clip) -> dict[str, Any]:
    """A clip's name, key range (s) and sorted key times ``(K,)`` (s)."""
    return {"name": clip.name, "start": float(clip.start), "end": float(clip.end),
            "keys": _floats(clip.key_times())}


def file_data(asset: Asset, label: str) -> dict[str, Any]:
    """Nodes (every node of the document, depth first), clips and rig height of one file."""
    scene = asset.scene
    # skeleton bones index their own skeleton: map them to the scene through node indices
    joints: set[int] | None = None
    if any(sk.skins for sk in asset.skeletons):
        joints = set()
        for sk in asset.skeletons:
            if sk.skins:
                joints.update(int(sk.nodes[b]) for b in sk.joint_bones())
    nodes = []
    for b, name in enumerate(scene.names):
        parent = int(scene.parents[b])
        node = int(scene.nodes[b])
        nodes.append({"node": node, "name": name,
                      "parent": int(scene.nodes[parent]) if parent >= 0 else -1,
                      "joint": joints is None or node in joints})
    return {"label": label, "rigHeight": float(rig_height(asset)), "nodes": nodes,
            "clips": [clip_data(c) for c in asset.clips]}


def pair_data(a: Asset, b: Asset) -> dict[str, Any]:
    """For two files, what the page needs to measure B against A as ``animtool diff`` does.

    ``nodeMap`` pairs every node of A's tree with B's node of the same name (``-1`` when B has
    none); ``clips`` gives, per clip name found in both, the measurement times of
    :func:`animtool.metrics.measure_times` (keys of both clips and a 120 Hz grid over A's).
    """
    index_b = {name: int(b.scene.nodes[i]) for i, name in enumerate(b.scene.names)}
    node_map = [[int(a.scene.nodes[i]), index_b.get(name, -1)]
                for i, name in enumerate(a.scene.names)]
    by_name = {c.name: c for c in b.clips}
    clips = {c.name: {"times": _floats(measure_times(c, by_name[c.name]))}
             for c in a.clips if c.name in by_name}
    return {"shell": float(default_shell(a)), "rigHeight": float(rig_height(a)),
            "nodeMap": node_map, "clips": clips}
