"""ufbx's own evaluation of an FBX file's skinned mesh, for tests/io/test_fbx.py.

Run as a script (``python ufbx_reference.py PATH T0 T1 ...``) so that a crash of ufbx 0.0.5's
Python binding ends this child, not the test run; it writes the pickled result to stdout.
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np
import ufbx

from animtool.io import fbx_mesh


def _ufbx_mesh(path: Path, times: np.ndarray) -> dict[str, np.ndarray]:
    """ufbx's own view of the file's (single) skinned mesh, file units.

    ``bind``: control points ``(V, 3)`` placed by the mesh node at rest; ``posed``: ufbx's
    skinned positions ``(T, V, 3)`` at ``times`` of the first stack (``evaluate_scene`` with
    ``evaluate_skinning``); ``rest``: the mesh skinned in the unanimated scene by ufbx's cluster
    matrices (``geometry_to_world``) with all weights normalised; ``influences``: ``(V,)``.
    Every ufbx object lives in a function frame that returns before its scene is freed, and
    is held there until it returns (ufbx 0.0.5 can crash otherwise).
    """
    def skinned(evaluated: Any) -> np.ndarray:
        with evaluated as ev:
            return skinned_in(ev)

    def skinned_in(ev: Any) -> np.ndarray:
        nodes = list(ev.nodes)  # held: a ufbx object freed while its scene is open may crash
        node = next(n for n in nodes if n.mesh is not None)
        mesh = node.mesh
        got = np.array(mesh.skinned_position.values, dtype=np.float64)
        if mesh.skinned_is_local:
            g = fbx_mesh.matrix(node.geometry_to_world)
            got = got @ g[:3, :3].T + g[:3, 3]
        return got

    def inner(scene: Any) -> dict[str, np.ndarray]:
        nodes = list(scene.nodes)
        node = next(n for n in nodes if n.mesh is not None)
        mesh = node.mesh
        skins = list(mesh.skin_deformers)
        skin = skins[0]
        clusters = list(skin.clusters)
        cps = np.array(mesh.vertices, dtype=np.float64)
        g = fbx_mesh.matrix(node.geometry_to_world)
        sv = np.array(skin.vertices)
        sw = np.array(skin.weights)
        begin, count = sv[:, 0].astype(int), sv[:, 1].astype(int)
        col = np.arange(count.max())
        rows = np.minimum(begin[:, None] + col, len(sw) - 1)
        valid = col < count[:, None]
        cluster = np.where(valid, sw[rows, 0], 0).astype(int)
        weight = np.where(valid, sw[rows, 1], 0.0)
        weight /= weight.sum(axis=1, keepdims=True)
        now = np.stack([fbx_mesh.matrix(c.geometry_to_world) for c in clusters])
        blend = (weight[:, :, None, None] * now[cluster]).sum(axis=1)
        rest = np.einsum("vij,vj->vi", blend[:, :3, :3], cps) + blend[:, :3, 3]
        stacks = list(scene.anim_stacks)
        anim = stacks[0].anim
        posed = np.array([skinned(ufbx.evaluate_scene(scene, anim, float(t),
                                                      evaluate_skinning=True)) for t in times])
        return {"bind": cps @ g[:3, :3].T + g[:3, 3], "posed": posed, "rest": rest,
                "influences": count}

    with ufbx.load_file(str(path),
                        inherit_mode_handling=ufbx.InheritModeHandling.COMPENSATE) as scene:
        return inner(scene)


if __name__ == "__main__":
    result = _ufbx_mesh(Path(sys.argv[1]), np.array([float(t) for t in sys.argv[2:]]))
    sys.stdout.buffer.write(pickle.dumps(result))
