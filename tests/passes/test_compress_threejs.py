"""compress's error bound as three.js plays the files (issue 23: "the bound holds ... as
three.js renders it").

Each shared glTF asset is compressed with the CLI at its defaults, in core glTF, with
``--meshopt`` and with ``--meshopt --meshopt-extension khr`` (KHR_meshopt_compression, version-1
bitstream); three.js (``../shared/tools/peers/threejs_sample.mjs``: GLTFLoader, an
AnimationMixer, every node's ``matrixWorld``) plays the source and the output at the same times
(each clip's ends and 240 uniform times inside). The error is computed here from three.js's
matrices alone: per joint, three virtual vertices at the shell distance along its world axes
(the offsets fixed by the source's matrix, as the bound defines them), source against output,
over every skin joint (every node when there is no skin). It must stay within the bound,
1e-4 x rig height, plus 1% for three.js's float32 arithmetic. The rig height is the tests' own:
the +Y extent of the skin joints at rest (the bind pose when they are stacked at rest, every
node when that is stacked too; the largest extent for a scene laid out flat). Nothing here
reads compress's report.

Needs Node and three.js (``$PEERS_PREFIX``, default ``/opt/peers``); skipped with the reason
otherwise (CI installs both, and fails on the skip).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import threejs

import animtool
from animtool.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
GLTF = ROOT.parent / "shared" / "assets" / "gltf"
BOUND = 1e-4  # x rig height: compress's default --max-error
SHELL_MIN, SHELL_SHARE = 0.03, 0.0167  # scene units, of rig height: the default --shell
FLOAT32 = 1.01  # three.js computes its matrices in float32

pytestmark = threejs.needed

FILES = ["CesiumMan.glb", "Fox.glb", "Wizard.glb", "greenman.glb", "SimpleSkin.gltf",
         "rigged_simple.gltf", "InterpolationTest/interpolation_test.gltf"]


def _height(asset: animtool.Asset) -> float:
    """The +Y extent of the skin joints at rest (every node without a skin); for a scene laid
    out flat (Y under a tenth of the largest extent) the largest extent, as the bound says."""
    rest = asset.scene.rest_world_matrices()[:, :3, 3]
    skin = {int(sk.nodes[j]) for sk in asset.skeletons for s in sk.skins for j in s.joints}
    pos = rest[[asset.scene.bone_of_node(n) for n in sorted(skin)]] if skin else rest
    if skin and not np.ptp(pos, axis=0).any():  # joints stacked at rest: the bind pose
        pos = np.concatenate([np.linalg.inv(s.inverse_bind)[:, :3, 3] for sk in asset.skeletons
                              for s in sk.skins])
    if not np.ptp(pos, axis=0).any():  # and stacked in the bind pose too: every node
        pos = rest
    extent = np.ptp(pos, axis=0)
    return float(extent[1] if extent[1] >= 0.1 * extent.max() else extent.max())


def _matrices(entry: dict, count: int) -> np.ndarray:
    """``(F, N, 4, 4)`` row-major world matrices of one clip from three.js's column-major."""
    flat = np.asarray(entry["matrices"], dtype=np.float64)
    return flat.reshape(len(entry["times"]), count, 4, 4).transpose(0, 1, 3, 2)


def _vertices(world: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """``(F, N, 3, 3)`` virtual vertices: origin + each local axis column x its offset."""
    return world[..., None, :3, 3] + np.swapaxes(world[..., :3, :3], -1, -2) * offsets[..., None]


MODES = {"core": [], "meshopt": ["--meshopt"],
         "meshopt-khr": ["--meshopt", "--meshopt-extension", "khr"]}


@pytest.mark.parametrize("mode", list(MODES))
@pytest.mark.parametrize("name", FILES)
def test_the_bound_holds_as_three_js_plays_it(name: str, mode: str, tmp_path: Path) -> None:
    src = GLTF / name
    if not src.is_file():
        pytest.skip(f"asset not found: {src}")
    out = tmp_path / "out.glb"
    with pytest.raises(SystemExit) as done:
        main(["compress", str(src), "-o", str(out), *MODES[mode]])
    assert not done.value.code
    asset = animtool.load(src)
    height = _height(asset)
    shell = max(SHELL_MIN, SHELL_SHARE * height)
    before = threejs.play(src, tmp_path / "before.json", "--all-nodes", "--n", "240")
    after = threejs.play(out, tmp_path / "after.json", "--all-nodes", "--n", "240")
    nodes = [n["node"] for n in before["nodes"]]
    assert nodes == [n["node"] for n in after["nodes"]]
    skin = sorted({int(sk.nodes[j]) for sk in asset.skeletons for s in sk.skins
                   for j in s.joints})
    cols = [nodes.index(n) for n in skin] if skin else list(range(len(nodes)))
    worst = 0.0
    for a, b in zip(before["clips"], after["clips"], strict=True):
        assert a["name"] == b["name"] and a["times"] == b["times"]
        wa = _matrices(a, len(nodes))[:, cols]
        wb = _matrices(b, len(nodes))[:, cols]
        lengths = np.linalg.norm(wa[..., :3, :3], axis=-2)  # (F, J, 3)
        offsets = np.where(lengths > 1e-12, shell / np.where(lengths > 1e-12, lengths, 1), shell)
        err = np.linalg.norm(_vertices(wa, offsets) - _vertices(wb, offsets), axis=-1)
        worst = max(worst, float(err.max(initial=0.0)))
    assert worst <= FLOAT32 * BOUND * height, (worst / (BOUND * height))
