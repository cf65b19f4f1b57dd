"""Shared helpers for the core tests: asset paths, a double-cover-aware quaternion comparison,
an independent glTF reader (JSON + buffers + FLOAT accessors, plain numpy, no animtool code), and
hypothesis strategies.

Import as ``from core.core_helpers import ...`` (pytest puts ``tests/`` on ``sys.path``).
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

# tests/core/x.py -> parents[0]=tests/core, [1]=tests, [2]=repo root; shared/ sits beside the repo
SHARED_ASSETS = Path(__file__).resolve().parents[2].parent / "shared" / "assets"
GLTF_DIR = SHARED_ASSETS / "gltf"

# Property-test budget: fast enough for the whole core suite to stay well under a minute.
PROP = settings(max_examples=150, deadline=None)
PROP_SLOW = settings(max_examples=100, deadline=None)


# --------------------------------------------------------------------------- assets
def gltf_files() -> list[Path]:
    """Every shared .glb / .gltf file (recursive), sorted; empty when the folder is missing."""
    if not GLTF_DIR.is_dir():
        return []
    return sorted(p for p in GLTF_DIR.rglob("*") if p.suffix.lower() in (".glb", ".gltf"))


def asset_params(paths: list[Path] | None = None) -> list[Any]:
    """pytest params over shared glTF files, or one visibly skipped param when there are none."""
    paths = gltf_files() if paths is None else paths
    if not paths:
        return [pytest.param(None, id="no-assets",
                             marks=pytest.mark.skip(reason=f"shared assets missing: {GLTF_DIR}"))]
    return [pytest.param(p, id=p.name) for p in paths]


def asset_path(relative: str) -> Path:
    """Path of a shared glTF asset; skips the test (with the reason) when it is missing."""
    p = GLTF_DIR / relative
    if not p.is_file():
        pytest.skip(f"shared asset missing: {p}")
    return p


# --------------------------------------------------------------------------- quaternions
def assert_quat_close(a: Any, b: Any, atol: float = 1e-9, msg: str = "") -> None:
    """Assert quaternions ``(..., 4)`` are equal up to sign (q and -q are one rotation)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a, b = np.broadcast_arrays(a, b)
    assert a.shape[-1:] == (4,), f"expected (..., 4), got {a.shape}"
    err = np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1))
    if not np.all(err <= atol):  # also catches NaN
        flat = np.nan_to_num(err, nan=np.inf).reshape(-1)
        k = int(np.argmax(flat))
        idx = np.unravel_index(k, err.shape) if err.shape else ()
        raise AssertionError(
            f"{msg + ': ' if msg else ''}quaternions differ by {flat[k]:.3g} > {atol:g} "
            f"(up to sign) at {idx}: {a[idx]} vs {b[idx]}"
        )


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# --------------------------------------------------------------------------- hypothesis
_unit_float = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


def _normalized(arr: np.ndarray) -> np.ndarray:
    return arr / np.linalg.norm(arr)


unit_quats = (
    hnp.arrays(np.float64, 4, elements=_unit_float)
    .filter(lambda q: np.linalg.norm(q) > 0.1)
    .map(_normalized)
)
unit_vectors = (
    hnp.arrays(np.float64, 3, elements=_unit_float)
    .filter(lambda v: np.linalg.norm(v) > 0.1)
    .map(_normalized)
)
vectors = hnp.arrays(np.float64, 3, elements=st.floats(-100.0, 100.0))
params01 = st.floats(0.0, 1.0)


def quat_batches(max_n: int = 8) -> st.SearchStrategy[np.ndarray]:
    return st.lists(unit_quats, min_size=1, max_size=max_n).map(np.stack)


@st.composite
def parent_arrays(draw: Any, min_bones: int = 1, max_bones: int = 12,
                  depth_first: bool = True) -> np.ndarray:
    """Parent arrays with ``parents[i] < i``.

    ``depth_first``: pre-order (every subtree contiguous): bone i's parent is an ancestor-or-self
    of bone i-1, or -1 (a new root). Otherwise any earlier bone (a topological order only).
    """
    n = draw(st.integers(min_bones, max_bones))
    parents = [-1]
    for i in range(1, n):
        if depth_first:
            options = [-1]
            k = i - 1
            while k != -1:
                options.append(k)
                k = parents[k]
            parents.append(draw(st.sampled_from(options)))
        else:
            parents.append(draw(st.integers(-1, i - 1)))
    return np.asarray(parents, dtype=np.int64)


def random_trs(rng: np.random.Generator, shape: tuple[int, ...],
               negative_scale: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random translations, unit rotations and scales of ``shape + (3|4|3,)``."""
    t = rng.uniform(-2.0, 2.0, (*shape, 3))
    r = unit(rng.normal(size=(*shape, 4)))
    s = rng.uniform(0.5, 2.0, (*shape, 3))
    if negative_scale:
        s[..., 0] *= -1.0
    return t, r, s


# --------------------------------------------------------------------------- independent reader
def read_document(path: Path) -> tuple[dict[str, Any], list[bytes]]:
    """Parse a .glb or .gltf into ``(json, buffers)`` without animtool."""
    data = path.read_bytes()
    bin_chunk = b""
    if data[:4] == b"glTF":
        (length,) = struct.unpack_from("<I", data, 8)
        off = 12
        doc = None
        while off + 8 <= length:
            clen, ctype = struct.unpack_from("<II", data, off)
            chunk = data[off + 8: off + 8 + clen]
            if ctype == 0x4E4F534A and doc is None:
                doc = json.loads(chunk.decode("utf-8"))
            elif ctype == 0x004E4942:
                bin_chunk = chunk
            off += 8 + clen
        assert doc is not None
    else:
        doc = json.loads(data.decode("utf-8-sig"))
    buffers = []
    for buf in doc.get("buffers", []):
        uri = buf.get("uri")
        if uri is None:
            buffers.append(bin_chunk)
        elif uri.startswith("data:"):
            buffers.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            buffers.append((path.parent / uri).read_bytes())
    return doc, buffers


_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def read_float_accessor(doc: dict[str, Any], buffers: list[bytes], index: int) -> np.ndarray:
    """A FLOAT accessor as float64 ``(count, components)`` (no sparse; byteStride honoured)."""
    acc = doc["accessors"][index]
    assert acc["componentType"] == 5126, "only FLOAT accessors are read here"
    assert "sparse" not in acc
    n = _COMPONENTS[acc["type"]]
    count = acc["count"]
    view = doc["bufferViews"][acc["bufferView"]]
    buf = buffers[view["buffer"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = view.get("byteStride", 4 * n)
    rows = [np.frombuffer(buf, dtype="<f4", count=n, offset=start + k * stride)
            for k in range(count)]
    return np.asarray(rows, dtype=np.float64).reshape(count, n)


def quat_to_matrix_ref(q: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix of one xyzw quaternion (textbook formula, independent of animtool)."""
    x, y, z, w = (float(c) for c in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def node_local_matrix(node: dict[str, Any]) -> np.ndarray:
    """A glTF node's local 4x4 matrix from its JSON (``matrix`` or T @ R @ S)."""
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
    t = np.eye(4)
    t[:3, 3] = node.get("translation", [0.0, 0.0, 0.0])
    r = np.eye(4)
    r[:3, :3] = quat_to_matrix_ref(np.asarray(node.get("rotation", [0.0, 0.0, 0.0, 1.0])))
    s = np.diag([*node.get("scale", [1.0, 1.0, 1.0]), 1.0])
    return t @ r @ s


def node_parents(doc: dict[str, Any]) -> list[int]:
    nodes = doc.get("nodes", [])
    parents = [-1] * len(nodes)
    for i, node in enumerate(nodes):
        for c in node.get("children", []):
            parents[c] = i
    return parents


def rig_scale(points: np.ndarray) -> float:
    """A length scale for tolerances: the largest extent of ``(N, 3)`` points (1 when flat)."""
    if len(points) == 0:
        return 1.0
    ext = float((points.max(axis=0) - points.min(axis=0)).max())
    return ext if ext > 0 else 1.0
