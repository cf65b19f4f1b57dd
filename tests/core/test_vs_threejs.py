"""animtool's sampled node world transforms against an independent player, three.js.

``/work/shared/tools/peers/threejs_sample.mjs`` loads a file with three's GLTFLoader, plays each
clip with an AnimationMixer and records, at each time, every glTF node's world position and
``matrixWorld`` (column-major) plus morph weights (see the script's header). The same clips are
sampled here with ``clip.sample(asset.scene, times)`` and ``asset.scene.world_matrices(...)``;
three's node index maps to a bone through ``asset.scene.bone_of_node(node)``.

three.js computes in float32, so positions are compared within 1e-4 of the rig size (scene
units) and the 3x3 blocks within 1e-4 of their magnitude.

Needs Node, three.js under ``$PEERS_PREFIX/node_modules/three`` (default ``/opt/peers``) and the
shared script; skipped with the reason otherwise.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from core.core_helpers import SHARED_ASSETS, asset_path, rig_scale

import animtool

PEERS = Path(os.environ.get("PEERS_PREFIX") or "/opt/peers")
THREE = PEERS / "node_modules" / "three"
SCRIPT = SHARED_ASSETS.parent / "tools" / "peers" / "threejs_sample.mjs"
NODE = shutil.which("node")
TIMEOUT_S = 120
REL_TOL = 1e-4  # of the rig size: three.js works in float32

_missing = [what for what, ok in (
    ("node (not on PATH)", NODE is not None),
    (f"three.js ({THREE})", THREE.is_dir()),
    (f"sampling script ({SCRIPT})", SCRIPT.is_file()),
) if not ok]
pytestmark = pytest.mark.skipif(bool(_missing),
                                reason=f"three.js check needs {', '.join(_missing)}")

FILES = ["CesiumMan.glb", "Fox.glb", "rigged_simple.gltf",
         "InterpolationTest/interpolation_test.gltf"]
MORPH_FILES = ["AnimatedMorphCube.glb", "SimpleMorph.gltf"]


@pytest.fixture(scope="module")
def three_sample(tmp_path_factory):
    cache: dict[Path, dict] = {}
    out_dir = tmp_path_factory.mktemp("threejs")

    def run(path: Path) -> dict:
        if path not in cache:
            out = out_dir / f"{path.stem}.json"
            env = {**os.environ, "PEERS_PREFIX": str(PEERS)}
            proc = subprocess.run(
                [NODE, str(SCRIPT), str(path), "--all-nodes", "--n", "7", "--out", str(out)],
                capture_output=True, text=True, timeout=TIMEOUT_S, env=env, check=False,
            )
            assert proc.returncode == 0, f"threejs_sample.mjs failed on {path.name}:\n{proc.stderr}"
            cache[path] = json.loads(out.read_text())
        return cache[path]

    return run


@pytest.mark.parametrize("name", FILES)
def test_node_world_transforms_match_threejs(name, three_sample):
    path = asset_path(name)
    result = three_sample(path)
    asset = animtool.load(path)
    scene = asset.scene
    scale = rig_scale(scene.rest_world_matrices()[:, :3, 3])  # scene units
    nodes = [entry["node"] for entry in result["nodes"]]
    bones = [scene.bone_of_node(n) for n in nodes]
    assert None not in bones
    assert len(result["clips"]) == len(asset.clips)
    for entry in result["clips"]:
        clip = asset.clips[entry["index"]]
        assert entry["duration"] == pytest.approx(clip.end, abs=1e-6)
        times = np.asarray(entry["times"], dtype=np.float64)
        pose = clip.sample(scene, times)
        world = scene.world_matrices(pose.translation, pose.rotation, pose.scale)[:, bones]
        want_pos = np.asarray(entry["positions"], dtype=np.float64)  # (F, N, 3)
        want_mat = np.asarray(entry["matrices"], dtype=np.float64).reshape(
            len(times), len(nodes), 4, 4).transpose(0, 1, 3, 2)  # column-major -> rows
        err = np.abs(world[..., :3, 3] - want_pos).max(axis=-1)
        f, n = np.unravel_index(int(np.argmax(err)), err.shape)
        assert err[f, n] <= REL_TOL * scale, (
            f"{name} clip {clip.name!r}: node {nodes[n]} ({result['nodes'][n]['name']}) at "
            f"t={times[f]:.6g} s is {err[f, n]:.3g} away from three.js "
            f"(tolerance {REL_TOL * scale:.3g}): {world[f, n, :3, 3]} vs {want_pos[f, n]}"
        )
        lin = np.maximum(1.0, np.abs(want_mat[..., :3, :3]).max(axis=(-1, -2)))
        lin_err = np.abs(world[..., :3, :3] - want_mat[..., :3, :3]).max(axis=(-1, -2)) / lin
        f, n = np.unravel_index(int(np.argmax(lin_err)), lin_err.shape)
        assert lin_err[f, n] <= REL_TOL, (
            f"{name} clip {clip.name!r}: node {nodes[n]} at t={times[f]:.6g} s: rotation/scale "
            f"block differs by {lin_err[f, n]:.3g} (relative)"
        )


@pytest.mark.parametrize("name", MORPH_FILES)
def test_morph_weights_match_threejs(name, three_sample):
    """Weights tracks sampled with Track.sample (defaults where a clip does not animate them)."""
    path = asset_path(name)
    result = three_sample(path)
    asset = animtool.load(path)
    assert result["morph_nodes"], "three.js found no morph targets"
    for entry in result["clips"]:
        clip = asset.clips[entry["index"]]
        times = np.asarray(entry["times"], dtype=np.float64)
        want = entry["weights"]  # per time, per morph node, the weights
        for m, morph in enumerate(result["morph_nodes"]):
            node = morph["node"]
            track = clip.track(node, "weights")
            if track is None:
                got = np.tile(asset.default_weights[node], (len(times), 1))
            else:
                got = track.sample(times)
            w = np.asarray([want[f][m] for f in range(len(times))], dtype=np.float64)
            np.testing.assert_allclose(got, w, rtol=0, atol=1e-5,
                                       err_msg=f"{name} clip {clip.name!r} node {node}")
