"""validate.outputs (stage 3a): each sampler's output accessor against the paths of the
channels that use it (format, count per key, morph weights), then its decoded values: finite,
unit and hemisphere-consistent rotations, constant tracks."""

from __future__ import annotations

import numpy as np

from animtool.core import quat
from animtool.validate.accessors import decode
from animtool.validate.common import ALLOWED_OUTPUT, fmt, plural, vec
from animtool.validate.rules import (
    CONSTANT_RELATIVE,
    ROTATION_UNIT_TOLERANCE,
    ROTATION_ZERO_LENGTH,
)
from animtool.validate.state import Sampler, State, node_label


def check(st: State) -> None:
    """Stage: every sound sampler, once per path its channels animate."""
    for (ai, si), info in st.samplers.items():
        for path in sorted(info.paths):
            _check_output(st, ai, si, info, path)


def _check_output(st: State, ai: int, si: int, info: Sampler, path: str) -> None:
    ptr = f"/animations/{ai}/samplers/{si}"
    if info.output is None:
        return
    oi = info.output
    acc = st.col["accessors"][oi]
    allowed, type_ = ALLOWED_OUTPUT[path]
    fmt = (acc["componentType"], bool(acc.get("normalized", False)))
    if acc["type"] != type_ or fmt not in allowed:
        st.add("ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT",
               f"Expected {path} output as {type_} "
               f"{'FLOAT' if len(allowed) == 1 else 'FLOAT or normalized integers'}, "
               f"got {acc['type']} of componentType {fmt[0]}"
               f"{' (normalized)' if fmt[1] else ''}", f"{ptr}/output")
        return
    if info.input is None or info.interpolation is None:
        return
    keys = st.col["accessors"][info.input]["count"]
    per_key = 3 if info.interpolation == "CUBICSPLINE" else 1
    count = acc["count"]
    width = 1
    if path == "weights":
        if count % (keys * per_key):
            _count_issue(st, info, keys, per_key, count, f"{ptr}/output",
                         "a multiple of ")
            return
        width = count // (keys * per_key)
        for _, node, p in info.channels:
            if p != "weights":
                continue
            mi = st.node_mesh[node]
            morphs = st.mesh_info[mi][0] if mi is not None else 0
            if not morphs:
                st.add("ANIMATION_CHANNEL_TARGET_NODE_WEIGHTS_NO_MORPHS",
                       f"Expected {node_label(st, node)} to hold a mesh with morph "
                       "targets", f"{ptr}/output")
            elif width != morphs:
                st.add("ANIMATION_WEIGHTS_COUNT", f"Expected {morphs} weights per key "
                                                  f"({node_label(st, node)}'s morph "
                                                  f"targets), got {width}", f"{ptr}/output")
    elif count != keys * per_key:
        _count_issue(st, info, keys, per_key, count, f"{ptr}/output", "")
        return
    if info.times is None:
        return
    flat = decode(st, oi, f"output of {ptr}")
    if flat is None:
        return
    finite = np.isfinite(flat).all(axis=1)
    if not finite.all():
        k = int(np.flatnonzero(~finite)[0])
        st.add("VALUE_NON_FINITE", f"Expected finite {path} values, element {k} is "
                                   f"{vec(flat[k])} "
                                   f"({int((~finite).sum())} such elements)",
               f"/accessors/{oi}")
        return
    values = flat.reshape(keys, per_key, -1) if path == "weights" else \
        flat.reshape(keys, per_key, flat.shape[1])
    points = values[:, 1 if per_key == 3 else 0]
    if path == "rotation":
        _check_rotations(st, ptr, info, points, oi)
    if keys > 1:
        _check_constant(st, ptr, info, path, points, width)


def _count_issue(st: State, info: Sampler, keys: int, per_key: int, count: int, ptr: str,
                 multiple: str) -> None:
    if per_key == 3:
        st.add("ANIMATION_CUBICSPLINE_KEYS", f"Expected {multiple}{keys * 3} output "
                                             f"elements (in-tangent, value, out-tangent "
                                             f"for {keys} keys), got {count}", ptr)
    else:
        st.add("ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT",
               f"Expected {multiple}{keys} output elements for {keys} "
               f"{info.interpolation} keys, got {count}", ptr)


def _check_rotations(st: State, ptr: str, info: Sampler, q: np.ndarray, oi: int) -> None:
    length = np.linalg.norm(q, axis=1)
    zero = length < ROTATION_ZERO_LENGTH
    if zero.any():
        k = int(np.flatnonzero(zero)[0])
        st.add("ANIMATION_ROTATION_ZERO", f"Expected unit quaternions, key {k} is "
                                          f"{vec(q[k])} "
                                          f"({int(zero.sum())} zero keys)", f"{ptr}/output")
    off = np.abs(length - 1.0) > ROTATION_UNIT_TOLERANCE
    off &= ~zero
    if off.any():
        k = int(np.flatnonzero(off)[0])
        st.add("ANIMATION_ROTATION_NON_UNIT",
               f"Expected unit quaternions (|length - 1| <= {ROTATION_UNIT_TOLERANCE}), key "
               f"{k} has length {fmt(length[k])} ({int(off.sum())} such keys)",
               f"{ptr}/output")
    if info.interpolation == "LINEAR" and len(q) > 1:
        dots = np.einsum("ij,ij->i", q[:-1], q[1:])
        flips = dots < 0
        if flips.any():
            k = int(np.flatnonzero(flips)[0])
            who = ", ".join(node_label(st, nd) for _, nd, p in info.channels
                            if p == "rotation")
            st.add("ANIMATION_ROTATION_HEMISPHERE_FLIP",
                   f"Expected consecutive keys in one hemisphere, keys {k} and {k + 1} have "
                   f"dot {fmt(dots[k])} ({plural(int(flips.sum()), 'flip')}; {who})",
                   f"{ptr}/output")


def _check_constant(st: State, ptr: str, info: Sampler, path: str, points: np.ndarray,
                    width: int) -> None:
    first = points[0]
    if path == "rotation":
        unit = quat.normalize(points)
        constant = bool(np.all(np.abs(unit @ unit[0]) >= 1.0 - 1e-12))
    else:
        tol = CONSTANT_RELATIVE * max(1.0, float(np.abs(points).max()))
        constant = bool(np.all(np.abs(points - first) <= tol))
    if not constant:
        return
    rest = ""
    if path != "weights":
        t, r, s = st.trs
        for _, node, p in info.channels:
            if p != path:
                continue
            ref = {"translation": t, "rotation": r, "scale": s}[path][node]
            same = (abs(float(np.dot(quat.normalize(first), ref))) >= 1 - 1e-12
                    if path == "rotation"
                    else bool(np.all(np.abs(first - ref) <= CONSTANT_RELATIVE
                                     * max(1.0, float(np.abs(ref).max())))))
            rest = " and equals the rest pose" if same else " (differs from the rest pose)"
            break
    st.add("ANIMATION_TRACK_CONSTANT", f"The {path} track holds "
                                       f"{vec(first)} at all "
                                       f"{len(points)} keys{rest}", f"{ptr}/output")

