"""Morph weights: compress output no larger than gltfpack ``-af 0`` (keys kept, 8-bit weights).

On every shared file with weights animation, and on a morph-stress file built here (8 targets,
426 keys of smooth facial-style curves): the bytes of the written weights data (accessor sizes
read from the written JSON) are at most gltfpack's, and the weights played by an independent
sampler (the file's bytes decoded with numpy, ``np.interp`` per target, as LINEAR is defined
for weights) stay within the weights tolerance of the source on every source key and a 120 Hz
grid.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from passes.compress_helpers import SHARED_GLTF, read_document, roundtrip, tree_asset

import animtool
from animtool.core import codec
from animtool.core.clip import Clip, Track
from animtool.passes.compress import DEFAULT_WEIGHTS_TOLERANCE, CompressOptions, run
from animtool.synth import chain_rig

PEERS_BIN = Path(os.environ.get("PEERS_PREFIX", "/opt/peers")) / "bin"
GLTFPACK = shutil.which("gltfpack") or (str(PEERS_BIN / "gltfpack")
                                        if (PEERS_BIN / "gltfpack").exists() else None)
requires_gltfpack = pytest.mark.skipif(GLTFPACK is None, reason="gltfpack not installed")

_COMPONENT = {5120: (np.int8, 127.0), 5121: (np.uint8, 255.0), 5122: (np.int16, 32767.0),
              5123: (np.uint16, 65535.0), 5126: (np.float32, None)}


def morph_stress(path: Path, noise: float = 0.0) -> Path:
    """8 morph targets, 426 keys at 30 Hz of smooth curves in [0, 1] (a face rig's shape),
    with gaussian ``noise`` (sigma, clipped to [0, 1]) like a capture's."""
    skeleton, _ = chain_rig(2, 2, 0)
    base = tree_asset(skeleton, [], morph_targets=8)
    rng = np.random.default_rng(1)
    t = np.arange(426) / 30.0
    w = np.zeros((len(t), 8))
    for j in range(8):
        f, ph = rng.uniform(0.2, 2.0, 3), rng.uniform(0, 6, 3)
        w[:, j] = 0.5 + 0.5 * np.sin(np.outer(t, f) + ph).mean(axis=1)
    if noise:
        w = np.clip(w + rng.normal(0.0, noise, w.shape), 0.0, 1.0)
    clip = Clip("Face", (Track(skeleton.bone_count, "weights", t, w),))
    animtool.save(roundtrip(base.with_clips([clip])), path)
    return path


def _view_bytes(doc: dict[str, Any], buffers: list[bytes], index: int) -> bytes:
    """A buffer view's plain bytes; an EXT_meshopt_compression stream decoded by
    meshoptimizer's own decoder (the ``meshopt`` package), not animtool's reader."""
    view = doc["bufferViews"][index]
    ext = view.get("extensions", {}).get("EXT_meshopt_compression")
    if ext is None:
        start = view.get("byteOffset", 0)
        return buffers[view.get("buffer", 0)][start:start + view["byteLength"]]
    import meshopt
    start = ext.get("byteOffset", 0)
    stream = buffers[ext["buffer"]][start:start + ext["byteLength"]]
    filt = ext.get("filter", "NONE")
    out = meshopt.decode_gltf_buffer(stream, ext["count"], ext["byteStride"],
                                     ext.get("mode", "ATTRIBUTES"),
                                     None if filt == "NONE" else filt)
    return np.ascontiguousarray(out).tobytes()


def _accessor(doc: dict[str, Any], buffers: list[bytes], index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    dtype, divisor = _COMPONENT[acc["componentType"]]
    data = _view_bytes(doc, buffers, acc["bufferView"])
    n = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc["type"]] * acc["count"]
    raw = np.frombuffer(data, dtype, n, acc.get("byteOffset", 0)).astype(np.float64)
    if acc.get("normalized"):
        raw = np.maximum(raw / divisor, -1.0)
    return raw


def weights_channels(path: Path) -> dict[tuple[str, int], tuple[np.ndarray, np.ndarray, int]]:
    """(clip name, node) -> (times, (K, N) LINEAR weights, bytes) read from the file."""
    doc, buffers = read_document(path)
    out = {}
    for k, anim in enumerate(doc.get("animations", [])):
        for ch in anim["channels"]:
            if ch["target"].get("path") != "weights":
                continue
            s = anim["samplers"][ch["sampler"]]
            assert s.get("interpolation", "LINEAR") == "LINEAR"  # what _play samples
            times = _accessor(doc, buffers, s["input"])
            values = _accessor(doc, buffers, s["output"]).reshape(len(times), -1)
            size = sum(doc["accessors"][s[r]]["count"] * np.dtype(_COMPONENT[
                doc["accessors"][s[r]]["componentType"]][0]).itemsize for r in ("input", "output"))
            out[(anim.get("name", f"animation_{k}"), ch["target"]["node"])] = (times, values, size)
    return out


def _play(times: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(at, times, values[:, j]) for j in range(values.shape[1])], axis=1)


def _cases(tmp: Path) -> list[Path]:
    shared = [SHARED_GLTF / n for n in ("AnimatedMorphCube.glb", "SimpleMorph.gltf")]
    return [p for p in shared if p.exists()] + [morph_stress(tmp / "morph_stress.glb")]


@requires_gltfpack
def test_weights_no_larger_than_gltfpack_and_within_tolerance(tmp_path: Path) -> None:
    for src in _cases(tmp_path):
        ours = tmp_path / f"{src.stem}.animtool.glb"
        result, _ = run(animtool.load(src), CompressOptions())
        animtool.save(result, ours)
        peer = tmp_path / f"{src.stem}.gltfpack.glb"
        subprocess.run([GLTFPACK, "-i", str(src), "-o", str(peer), "-af", "0"], check=True,
                       capture_output=True, timeout=120)
        before, after = weights_channels(src), weights_channels(ours)
        ours_bytes = sum(v[2] for v in after.values())
        peer_bytes = sum(v[2] for v in weights_channels(peer).values())
        assert before and ours_bytes <= peer_bytes, (src.name, ours_bytes, peer_bytes)
        for key, (times, values, _) in before.items():
            at = np.unique(np.concatenate([times, np.arange(times[0], times[-1], 1 / 120)]))
            t2, v2, _ = after[key]
            err = np.abs(_play(t2, v2, at) - _play(times, values, at)).max()
            assert err <= DEFAULT_WEIGHTS_TOLERANCE * (1 + 1e-9), (src.name, key, err)


def _stored_bytes(path: Path) -> int:
    """Bytes the file stores for its animations' buffer views, each view once (a meshopt view
    by its compressed stream): the files here animate weights only."""
    doc, _ = read_document(path)
    views = {doc["accessors"][s[r]]["bufferView"] for a in doc.get("animations", [])
             for s in a["samplers"] for r in ("input", "output")}
    total = 0
    for v in views:
        view = doc["bufferViews"][v]
        ext = view.get("extensions", {}).get("EXT_meshopt_compression")
        total += ext["byteLength"] if ext is not None else view["byteLength"]
    return total


@requires_gltfpack
@pytest.mark.skipif(not codec.AVAILABLE, reason="meshopt not installed")
def test_meshopt_weights_no_larger_than_gltfpack_and_within_tolerance(tmp_path: Path) -> None:
    """With --meshopt, also on noisy capture-style weights (sigma 0.002, where gltfpack's 8-bit
    weights miss the 1e-3 tolerance twice over and 16-bit core glTF takes 8,520 B against its
    5,112 B): the stored animation bytes are at most gltfpack -af 0's, and the weights decoded
    by meshoptimizer's decoder stay within the tolerance on every key and a 120 Hz grid."""
    cases = [*_cases(tmp_path), morph_stress(tmp_path / "morph_noisy.glb", noise=0.002)]
    for src in cases:
        ours = tmp_path / f"{src.stem}.animtool.glb"
        result, _ = run(animtool.load(src), CompressOptions(meshopt=True))
        ours.write_bytes(animtool.to_bytes(result, meshopt="required"))
        peer = tmp_path / f"{src.stem}.gltfpack.glb"
        subprocess.run([GLTFPACK, "-i", str(src), "-o", str(peer), "-af", "0"], check=True,
                       capture_output=True, timeout=120)
        assert _stored_bytes(ours) <= _stored_bytes(peer), (src.name, _stored_bytes(ours),
                                                             _stored_bytes(peer))
        before, after = weights_channels(src), weights_channels(ours)
        assert before.keys() == after.keys()
        for key, (times, values, _) in before.items():
            at = np.unique(np.concatenate([times, np.arange(times[0], times[-1], 1 / 120)]))
            t2, v2, _ = after[key]
            err = np.abs(_play(t2, v2, at) - _play(times, values, at)).max()
            assert err <= DEFAULT_WEIGHTS_TOLERANCE * (1 + 1e-9), (src.name, key, err)
