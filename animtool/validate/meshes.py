"""validate.meshes (stage 2d): primitives' accessor references, morph target counts, skinning
attributes, default weights."""

from __future__ import annotations

from typing import Any

from animtool.validate.common import esc, is_num, show
from animtool.validate.state import State, ref


def check(st: State) -> None:
    """Stage: ``st.mesh_info`` per mesh: (morph target count, has JOINTS_0 and WEIGHTS_0)."""
    st.mesh_info = _check_meshes(st)


def _check_meshes(st: State) -> list[tuple[int, bool]]:
    """Per mesh: ``(morph target count, has JOINTS_0 and WEIGHTS_0)``."""
    info: list[tuple[int, bool]] = []
    for mi, mesh in enumerate(st.col["meshes"]):
        targets = 0
        skinned = False
        if mesh is None:
            info.append((0, False))
            continue
        ptr = f"/meshes/{mi}"
        prims = mesh.get("primitives")
        if not isinstance(prims, list):
            st.add("TYPE_MISMATCH", f"Expected 'primitives' to be an array, got "
                                    f"{show(prims)}", f"{ptr}/primitives")
            prims = []
        for pi, prim in enumerate(prims):
            pptr = f"{ptr}/primitives/{pi}"
            if not isinstance(prim, dict):
                st.add("TYPE_MISMATCH", f"Expected an object, got {type(prim).__name__}",
                       pptr)
                continue
            attrs = prim.get("attributes")
            if not isinstance(attrs, dict):
                st.add("TYPE_MISMATCH", "Expected an 'attributes' object",
                       f"{pptr}/attributes")
                attrs = {}
            for name, ai in attrs.items():
                ref(st, ai, "accessors", f"{pptr}/attributes/{esc(name)}")
            if "JOINTS_0" in attrs and "WEIGHTS_0" in attrs:
                skinned = True
            if "indices" in prim:
                ref(st, prim["indices"], "accessors", f"{pptr}/indices")
            tg = prim.get("targets", [])
            if not isinstance(tg, list):
                st.add("TYPE_MISMATCH", f"Expected 'targets' to be an array, got "
                                        f"{show(tg)}", f"{pptr}/targets")
                tg = []
            targets = max(targets, len(tg))
        weights = mesh.get("weights")
        if weights is not None:
            weights_ok(st, weights, targets, f"{ptr}/weights")
        info.append((targets, skinned))
    return info


def weights_ok(st: State, weights: Any, targets: int, ptr: str) -> None:
    """Morph weights are numbers, one per morph target (``targets``)."""
    if not isinstance(weights, list) or not all(is_num(w) for w in weights):
        st.add("TYPE_MISMATCH", f"Expected an array of numbers, got {show(weights)}", ptr)
    elif len(weights) != targets:
        st.add("NODE_WEIGHTS_INVALID", f"Expected {targets} weights (one per morph "
                                       f"target), got {len(weights)}", ptr)
