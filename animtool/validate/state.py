"""validate.state: the explicit state the stages share, and the queries over it.

One :class:`State` per validated file. Each stage reads what earlier stages learnt and adds
its own findings; the field comments say which stage fills each field. Issues are appended
with :meth:`State.add` (the rule's default severity; :class:`~animtool.validate.config.Config`
applies user overrides afterwards).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from animtool.io.accessors import AccessorReader
from animtool.validate.common import SINGULAR, clean, is_int, show
from animtool.validate.config import Limits
from animtool.validate.rules import RULES, Issue

Objects = list[dict[str, Any] | None]  # a top-level array; None where an item is not an object


@dataclass
class Sampler:
    """What the animation stage learnt about one animation sampler."""

    interpolation: str | None = None
    input: int | None = None  # accessor index when structurally sound
    output: int | None = None
    times: np.ndarray | None = None  # (K,) s, decoded and sound key times
    paths: set[str] = field(default_factory=set)
    channels: list[tuple[int, int, str]] = field(default_factory=list)  # (channel, node, path)


@dataclass
class SkinInfo:
    """A structurally sound skin (skins stage)."""

    index: int
    joints: list[int]  # node indices
    ibm: np.ndarray | None  # (J, 4, 4) inverse bind matrices (row-major), None when unusable
    skeleton: int | None  # node index of skin.skeleton when sound


@dataclass
class State:
    """Everything one validation knows. Stages run in :data:`~animtool.validate.stages.STAGES`
    order; a stage that finds the file unusable sets ``stop``."""

    source: str
    base_dir: Path | None
    limits: Limits
    issues: list[Issue] = field(default_factory=list)
    stop: bool = False
    total_read: int = 0  # bytes read from disk or given (the decode budget grows with it)
    decoded: int = 0  # bytes decoded so far (float64)
    budget_hit: bool = False
    # input: a path (validate_file), bytes (validate_bytes) or a parsed document
    path: Path | None = None
    data: bytes | None = None  # container stage: the file's bytes
    preloaded: list[bytes | None] | None = None  # validate_asset: the loader's buffers
    # container stage
    doc: dict[str, Any] | None = None
    kind: str = "gltf"  # "glb" or "gltf"
    bin_chunk: memoryview | bytes | None = None
    # document stage
    col: dict[str, Objects] = field(default_factory=dict)  # top-level arrays by key
    # buffers stage
    buffers: list[Any] = field(default_factory=list)  # bytes per buffer, None when unusable
    view_ok: list[bool] = field(default_factory=list)
    view_compressed: list[bool] = field(default_factory=list)  # EXT_/KHR_meshopt_compression
    # accessors stage
    acc_ok: list[bool] = field(default_factory=list)
    reader: AccessorReader | None = None
    cache: dict[int, np.ndarray | None] = field(default_factory=dict)  # decoded accessors
    meshopt_views: set[int] = field(default_factory=set)  # decoded (counted) meshopt views
    # meshes stage: per mesh (morph target count, has JOINTS_0 and WEIGHTS_0)
    mesh_info: list[tuple[int, bool]] = field(default_factory=list)
    # nodes stages
    parents: list[int] = field(default_factory=list)  # -1 for roots; loops broken
    children: list[list[int]] = field(default_factory=list)
    node_ok: list[bool] = field(default_factory=list)
    has_matrix: list[bool] = field(default_factory=list)
    trs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (N, 3), (N, 4) xyzw, (N, 3)
    node_mesh: list[int | None] = field(default_factory=list)
    node_names: list[str] = field(default_factory=list)
    # skins stage
    tin: list[int] = field(default_factory=list)  # depth-first entry/exit clocks
    tout: list[int] = field(default_factory=list)
    skins: list[SkinInfo] = field(default_factory=list)
    # animations stage
    samplers: dict[tuple[int, int], Sampler] = field(default_factory=dict)  # (anim, sampler)

    def add(self, code: str, message: str, pointer: str = "") -> None:
        self.issues.append(Issue(code, RULES[code].severity, clean(message), pointer))

    def internal_error(self, exc: BaseException) -> None:
        import traceback

        frames = traceback.extract_tb(exc.__traceback__)
        where = f" at {Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else ""
        self.add("INTERNAL_ERROR", f"{type(exc).__name__}: {exc}{where}")


def ref(st: State, value: Any, key: str, pointer: str, required: bool = True) -> int | None:
    """``value`` as a valid index into collection ``key``, or None (and an issue)."""
    items = st.col.get(key, [])
    what = SINGULAR[key]
    if value is None:
        if required:
            st.add("TYPE_MISMATCH", f"Expected a {what} index, the property is "
                                    f"missing", pointer)
        return None
    if not is_int(value):
        st.add("TYPE_MISMATCH", f"Expected a {what} index (integer), got "
                                f"{show(value)}", pointer)
        return None
    if not 0 <= value < len(items):
        st.add("UNRESOLVED_REFERENCE",
               f"Expected a {what} index in 0..{len(items) - 1}, got {value}"
               if items else f"Expected a {what} index, but the file has no {key} "
                             f"(got {value})", pointer)
        return None
    if items[value] is None:
        return None  # the object itself is broken (reported already)
    return value


def int_prop(st: State, obj: dict[str, Any], key: str, pointer: str, code: str,
             default: int | None = None, minimum: int = 0) -> int | None:
    """``obj[key]`` (or ``default``) as an integer >= ``minimum``, or None (and issue ``code``)."""
    value = obj.get(key, default)
    if value is None:
        st.add(code, f"Expected required property '{key}'", pointer)
        return None
    if not is_int(value) or value < minimum:
        st.add(code, f"Expected '{key}' to be an integer >= {minimum}, got {show(value)}",
               f"{pointer}/{key}")
        return None
    return value


def node_label(st: State, i: int) -> str:
    """``node 3 ('hip')``: a node for messages."""
    return f"node {i} ({show(st.node_names[i], 40)})"


def has_stride(st: State, acc: dict[str, Any]) -> bool:
    """The accessor's bufferView has a byteStride."""
    vi = acc.get("bufferView")
    if not is_int(vi) or not 0 <= vi < len(st.col["bufferViews"]):
        return False
    view = st.col["bufferViews"][vi]
    return view is not None and view.get("byteStride") is not None
