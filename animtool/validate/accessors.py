"""validate.accessors (stage 2c): accessor headers, bounds in their buffer views, sparse
storage; and decoding accessors within the file's memory budget (used by later stages)."""

from __future__ import annotations

from typing import Any

import numpy as np

from animtool.core import codec
from animtool.errors import InputError
from animtool.io.accessors import (
    COMPONENT_DTYPES,
    MAX_ACCESSOR_COUNT,
    TYPE_SHAPES,
    UNSIGNED_BYTE,
    UNSIGNED_INT,
    UNSIGNED_SHORT,
    AccessorReader,
    element_layout,
)
from animtool.validate.common import is_int, show
from animtool.validate.state import State, int_prop, ref


def check(st: State) -> None:
    """Stage: ``st.acc_ok`` per accessor, and the reader that decodes the sound ones."""
    st.acc_ok = _check_accessors(st)
    st.reader = AccessorReader(
        {"accessors": [a if a is not None else {} for a in st.col["accessors"]],
         "bufferViews": [v if v is not None else {} for v in st.col["bufferViews"]]},
        st.buffers)


def _check_accessors(st: State) -> list[bool]:
    accessors = st.col["accessors"]
    ok = [False] * len(accessors)
    for i, acc in enumerate(accessors):
        if acc is None:
            continue
        ptr = f"/accessors/{i}"
        ctype = acc.get("componentType")
        type_ = acc.get("type")
        good = True
        if not is_int(ctype) or ctype not in COMPONENT_DTYPES:
            st.add("ACCESSOR_INVALID", f"Expected componentType in "
                                       f"{sorted(COMPONENT_DTYPES)}, got {show(ctype)}",
                   f"{ptr}/componentType")
            good = False
        if not isinstance(type_, str) or type_ not in TYPE_SHAPES:
            st.add("ACCESSOR_INVALID", f"Expected type in {list(TYPE_SHAPES)}, got "
                                       f"{show(type_)}", f"{ptr}/type")
            good = False
        count = int_prop(st, acc, "count", ptr, "ACCESSOR_INVALID", minimum=1)
        normalized = acc.get("normalized", False)
        if not isinstance(normalized, bool):
            st.add("TYPE_MISMATCH", f"Expected normalized to be a boolean, got "
                                    f"{show(normalized)}", f"{ptr}/normalized")
        offset = int_prop(st, acc, "byteOffset", ptr, "ACCESSOR_INVALID", default=0)
        if not good or count is None or offset is None:
            continue
        layout = element_layout(ctype, type_)
        if "bufferView" in acc:
            vi = ref(st, acc["bufferView"], "bufferViews", f"{ptr}/bufferView")
            if vi is None:
                continue
            if not st.view_ok[vi]:
                continue
            view = st.col["bufferViews"][vi]
            stride = view.get("byteStride") or layout.element_size
            if stride < layout.element_size:
                st.add("ACCESSOR_TOO_LONG", f"Expected the bufferView's byteStride >= "
                                            f"the element size {layout.element_size}, got "
                                            f"{stride}", ptr)
                continue
            needed = offset + (count - 1) * stride + layout.element_size
            if needed > view["byteLength"]:
                st.add("ACCESSOR_TOO_LONG",
                       f"Expected the data to fit in bufferView {vi} ({view['byteLength']} "
                       f"bytes), it needs {needed} (byteOffset {offset}, count {count}, "
                       f"stride {stride})", ptr)
                continue
            if (offset + view.get("byteOffset", 0)) % layout.component_size:
                st.add("ACCESSOR_TOTAL_OFFSET_ALIGNMENT",
                       f"Expected the data to start on a multiple of "
                       f"{layout.component_size} bytes, got byteOffset {offset} + "
                       f"bufferView offset {view.get('byteOffset', 0)}", ptr)
        sparse = acc.get("sparse")
        if sparse is not None and not _sparse_ok(st, sparse, count, f"{ptr}/sparse"):
            continue
        ok[i] = True
    return ok


def _sparse_ok(st: State, sparse: Any, count: int, ptr: str) -> bool:
    if not isinstance(sparse, dict):
        st.add("ACCESSOR_SPARSE_INVALID", f"Expected a sparse object, got {show(sparse)}",
               ptr)
        return False
    n = sparse.get("count")
    if not is_int(n) or not 1 <= n <= count:
        st.add("ACCESSOR_SPARSE_INVALID", f"Expected sparse count in 1..{count}, got "
                                          f"{show(n)}", f"{ptr}/count")
        return False
    for part in ("indices", "values"):
        obj = sparse.get(part)
        if not isinstance(obj, dict):
            st.add("ACCESSOR_SPARSE_INVALID", f"Expected a sparse '{part}' object",
                   f"{ptr}/{part}")
            return False
        vi = ref(st, obj.get("bufferView"), "bufferViews", f"{ptr}/{part}/bufferView")
        if vi is None or not st.view_ok[vi]:
            return False
        if not is_int(obj.get("byteOffset", 0)) or obj.get("byteOffset", 0) < 0:
            st.add("ACCESSOR_SPARSE_INVALID", "Expected byteOffset to be an integer >= 0",
                   f"{ptr}/{part}/byteOffset")
            return False
    if sparse["indices"].get("componentType") not in (UNSIGNED_BYTE, UNSIGNED_SHORT,
                                                      UNSIGNED_INT):
        st.add("ACCESSOR_SPARSE_INVALID",
               f"Expected sparse indices componentType 5121, 5123 or 5125, got "
               f"{show(sparse['indices'].get('componentType'))}",
               f"{ptr}/indices/componentType")
        return False
    return True

def check_unused(st: State) -> None:
    """Stage: UNUSED_OBJECT (info) for accessors no mesh, skin, animation sampler or GPU
    instancing attribute references (the Khronos validator reports them the same way)."""
    refs: list[Any] = []
    for mesh in st.col["meshes"]:
        prims = mesh.get("primitives") if mesh is not None else None
        for prim in prims if isinstance(prims, list) else ():
            if not isinstance(prim, dict):
                continue
            refs += [*_values(prim.get("attributes")), prim.get("indices")]
            targets = prim.get("targets")
            for target in targets if isinstance(targets, list) else ():
                refs += _values(target)
    refs += [skin.get("inverseBindMatrices") for skin in st.col["skins"] if skin is not None]
    for anim in st.col["animations"]:
        samplers = anim.get("samplers") if anim is not None else None
        for sampler in samplers if isinstance(samplers, list) else ():
            if isinstance(sampler, dict):
                refs += [sampler.get("input"), sampler.get("output")]
    for node in st.col["nodes"]:
        ext = node.get("extensions") if node is not None else None
        inst = ext.get("EXT_mesh_gpu_instancing") if isinstance(ext, dict) else None
        refs += _values(inst.get("attributes") if isinstance(inst, dict) else None)
    used = {r for r in refs if is_int(r)}
    for i, acc in enumerate(st.col["accessors"]):
        if acc is not None and i not in used:
            st.add("UNUSED_OBJECT", f"Accessor {i} is not used by any mesh, skin or animation",
                   f"/accessors/{i}")


def _values(mapping: Any) -> list[Any]:
    """The values of a JSON object (attribute name -> accessor), or none."""
    return list(mapping.values()) if isinstance(mapping, dict) else []


# ---------------------------------------------------------------------------- decoding
def decode(st: State, index: int, purpose: str) -> np.ndarray | None:
    """Accessor ``index`` as float64 ``(count, components)``, or None (and an issue)."""
    if index in st.cache:
        return st.cache[index]
    result: np.ndarray | None = None
    acc = st.col["accessors"][index]
    if acc is not None and st.acc_ok[index]:
        result = _decode_within_budget(st, index, acc, purpose)
    st.cache[index] = result
    return result


def _decode_within_budget(st: State, index: int, acc: dict[str, Any],
                          purpose: str) -> np.ndarray | None:
    if acc["count"] > MAX_ACCESSOR_COUNT:  # valid glTF, but more than the loader reads
        st.add("ACCESSOR_INVALID", f"Expected count <= {MAX_ACCESSOR_COUNT} (what animtool "
                                   f"reads) for the {purpose}, got {acc['count']}",
               f"/accessors/{index}/count")
        return None
    ncomp = element_layout(acc["componentType"], acc["type"]).components
    size = acc["count"] * ncomp * 8
    views = {acc.get("bufferView")}
    sparse = acc.get("sparse") or {}
    views |= {sparse.get(p, {}).get("bufferView") for p in ("indices", "values")}
    fresh = {v for v in views if is_int(v) and 0 <= v < len(st.view_compressed)
             and st.view_compressed[v] and v not in st.meshopt_views}
    for v in fresh:  # decoded once per view, count x byteStride bytes
        ext = _meshopt_json(st, v)
        size += ext["count"] * ext["byteStride"]
    budget = st.limits.decode_budget + st.limits.decode_factor * st.total_read
    if st.decoded + size > budget:
        if not st.budget_hit:
            st.add("VALIDATION_LIMIT",
                   f"Decoding accessor {index} ({purpose}, {size} bytes as float64) would "
                   f"exceed the budget of {budget} bytes for this file",
                   f"/accessors/{index}")
            st.budget_hit = True
        return None
    st.meshopt_views |= fresh
    try:
        values = st.reader.read(index)
    except InputError as exc:
        if any(n in exc.pointer or n in exc.message for n in codec.EXTENSIONS):
            code = "MESHOPT_DECODE_FAILED"
        elif "/sparse" in exc.pointer:
            code = "ACCESSOR_SPARSE_INVALID"
        else:
            code = "ACCESSOR_INVALID"
        st.add(code, exc.message, exc.pointer or f"/accessors/{index}")
        return None
    st.decoded += values.nbytes + sum(
        ext["count"] * ext["byteStride"] for ext in
        (_meshopt_json(st, v) for v in fresh))
    return values


def _meshopt_json(st: State, view: int) -> Any:
    """The meshopt extension JSON of compressed buffer view ``view``."""
    return codec.extension_of(st.col["bufferViews"][view]["extensions"])[1]
