"""validate.animations (stage 2g): animations, their samplers (interpolation, input and output
accessors, decoded key times) and channels (targets, duplicates, nodes they may not animate).

The output accessors are checked against their channels' paths by the outputs stage, which
runs next on what this stage leaves in ``st.samplers``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from animtool.io.accessors import FLOAT
from animtool.validate.accessors import decode
from animtool.validate.common import ALLOWED_OUTPUT, f32_equal, fmt, is_int, is_num, show
from animtool.validate.state import Sampler, State, has_stride, node_label, ref


def check(st: State) -> None:
    """Stage: ``st.samplers``, what each sound sampler is and which channels use it."""
    st.samplers = {}
    for ai, anim in enumerate(st.col["animations"]):
        if anim is not None:
            _check_animation(st, ai, anim)


def _check_animation(st: State, ai: int, anim: dict[str, Any]) -> None:
    ptr = f"/animations/{ai}"
    name = anim.get("name")
    if name is not None and not isinstance(name, str):
        st.add("TYPE_MISMATCH", f"Expected name to be a string, got {show(name)}",
               f"{ptr}/name")
    elif not name:
        st.add("ANIMATION_UNNAMED", f"Animation {ai} has no name (tools call it "
                                    f"'animation_{ai}')", ptr)
    samplers = anim.get("samplers", [])
    channels = anim.get("channels", [])
    lists_ok = True
    for key, value in (("samplers", samplers), ("channels", channels)):
        if not isinstance(value, list):
            st.add("TYPE_MISMATCH", f"Expected '{key}' to be an array, got "
                                    f"{show(value)}", f"{ptr}/{key}")
            lists_ok = False
    if not lists_ok:
        return
    if not samplers or not channels:
        st.add("ANIMATION_EMPTY", f"Expected at least one channel and one sampler, got "
                                  f"{len(channels)} channels and {len(samplers)} "
                                  "samplers", ptr)
    infos = [_check_sampler(st, ai, si, s) for si, s in enumerate(samplers)]
    for si, info in enumerate(infos):
        if info is not None:
            st.samplers[(ai, si)] = info
    targets: dict[tuple[int, str], int] = {}  # (node, path) -> first channel
    for ci, channel in enumerate(channels):
        _check_channel(st, f"{ptr}/channels/{ci}", ci, channel, infos, targets)


def _check_channel(st: State, cptr: str, ci: int, channel: Any, infos: list[Sampler | None],
                   targets: dict[tuple[int, str], int]) -> None:
    if not isinstance(channel, dict):
        st.add("TYPE_MISMATCH", f"Expected an object, got {type(channel).__name__}", cptr)
        return
    si = channel.get("sampler")
    info = None
    if not is_int(si):
        st.add("TYPE_MISMATCH", f"Expected a sampler index, got {show(si)}", f"{cptr}/sampler")
    elif not 0 <= si < len(infos):
        st.add("UNRESOLVED_REFERENCE", f"Expected a sampler index in 0..{len(infos) - 1}, got "
                                       f"{si}", f"{cptr}/sampler")
    else:
        info = infos[si]
    target = channel.get("target")
    if not isinstance(target, dict):
        st.add("TYPE_MISMATCH", "Expected a 'target' object", f"{cptr}/target")
        return
    path = target.get("path")
    if not isinstance(path, str):
        st.add("TYPE_MISMATCH", f"Expected target.path to be a string, got {show(path)}"
               if path is not None else "Expected required property 'path'",
               f"{cptr}/target/path" if path is not None else f"{cptr}/target")
        return
    if path not in ALLOWED_OUTPUT:
        if path == "pointer" or "extensions" in target:
            return  # KHR_animation_pointer and friends: not checked here
        # the schema admits any string (paths may grow): players ignore the channel
        st.add("ANIMATION_PATH_INVALID", f"Expected target.path in {list(ALLOWED_OUTPUT)}, got "
                                         f"{show(path)}; the channel is ignored",
               f"{cptr}/target/path")
        return
    node = target.get("node")
    if node is None:
        st.add("ANIMATION_CHANNEL_NO_NODE", f"Channel {ci} ({path}) has no target node and is "
                                            "ignored", f"{cptr}/target")
        return
    if ref(st, node, "nodes", f"{cptr}/target/node") is None:
        return
    _check_target(st, cptr, ci, node, path, targets)
    if info is not None:
        info.paths.add(path)
        info.channels.append((ci, node, path))


def _check_target(st: State, cptr: str, ci: int, node: int, path: str,
                  targets: dict[tuple[int, str], int]) -> None:
    """The node a channel animates: once per animation and path, TRS not on a matrix node or
    a skinned mesh's node."""
    key = (node, path)
    if key in targets:
        st.add("ANIMATION_DUPLICATE_TARGETS",
               f"Channel {ci} animates {path} of {node_label(st, node)}, like "
               f"channel {targets[key]}", cptr)
    else:
        targets[key] = ci
    if path != "weights" and st.has_matrix[node]:
        st.add("ANIMATION_CHANNEL_TARGET_NODE_MATRIX",
               f"Channel {ci} animates {path} of {node_label(st, node)}, which "
               "has a matrix", cptr)
    nd = st.col["nodes"][node]
    if path != "weights" and nd is not None and "skin" in nd and st.node_mesh[node] is not None:
        st.add("ANIMATION_CHANNEL_TARGET_NODE_SKIN",
               f"Channel {ci} animates {path} of {node_label(st, node)}, which "
               "holds a skinned mesh", cptr)


def _check_sampler(st: State, ai: int, si: int, sampler: Any) -> Sampler | None:
    ptr = f"/animations/{ai}/samplers/{si}"
    if not isinstance(sampler, dict):
        st.add("TYPE_MISMATCH", f"Expected an object, got {type(sampler).__name__}", ptr)
        return None
    info = Sampler()
    interp = sampler.get("interpolation", "LINEAR")
    if interp not in ("STEP", "LINEAR", "CUBICSPLINE"):
        st.add("ANIMATION_INTERPOLATION_INVALID", f"Expected STEP, LINEAR or CUBICSPLINE, "
                                                  f"got {show(interp)}",
               f"{ptr}/interpolation")
    else:
        info.interpolation = interp
    ii = ref(st, sampler.get("input"), "accessors", f"{ptr}/input")
    oi = ref(st, sampler.get("output"), "accessors", f"{ptr}/output")
    if ii is not None and st.acc_ok[ii]:
        acc = st.col["accessors"][ii]
        if acc["componentType"] != FLOAT or acc["type"] != "SCALAR" \
                or acc.get("normalized", False):
            st.add("ANIMATION_SAMPLER_INPUT_ACCESSOR_INVALID_FORMAT",
                   f"Expected input as FLOAT SCALAR, got {acc['type']} of componentType "
                   f"{acc['componentType']}", f"{ptr}/input")
        else:
            if has_stride(st, acc):
                st.add("ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE", "Expected the input's "
                                                                     "bufferView without "
                                                                     "byteStride",
                       f"{ptr}/input")
            info.input = ii
            info.times = _check_times(st, ii, f"key times of {ptr}")
            if info.interpolation == "CUBICSPLINE" and acc["count"] < 2:
                st.add("ANIMATION_CUBICSPLINE_KEYS", f"Expected at least 2 keys for "
                                                     f"CUBICSPLINE, got {acc['count']}",
                       f"{ptr}/input")
    if oi is not None and st.acc_ok[oi]:
        info.output = oi
        if has_stride(st, st.col["accessors"][oi]):
            st.add("ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE", "Expected the output's "
                                                                 "bufferView without "
                                                                 "byteStride",
                   f"{ptr}/output")
    return info


def _check_times(st: State, ii: int, purpose: str) -> np.ndarray | None:
    """Decoded key times when they are usable (finite, sorted); issues once per accessor."""
    first = ii not in st.cache
    flat = decode(st, ii, purpose)
    if flat is None:
        return None
    times = flat[:, 0]
    ptr = f"/accessors/{ii}"
    finite = np.isfinite(times)
    if not finite.all():
        if first:
            k = int(np.flatnonzero(~finite)[0])
            st.add("VALUE_NON_FINITE", f"Expected finite key times, key {k} is "
                                       f"{times[k]} ({int((~finite).sum())} such keys)", ptr)
        return None
    usable = True
    if first:
        acc = st.col["accessors"][ii]
        lo, hi = acc.get("min"), acc.get("max")
        if lo is None or hi is None:
            st.add("ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS",
                   f"Expected min and max on the input accessor (here "
                   f"[{fmt(times.min())}] and [{fmt(times.max())}])", ptr)
        else:
            for key, declared, actual in (("min", lo, times.min()), ("max", hi, times.max())):
                if not (isinstance(declared, list) and len(declared) == 1
                        and is_num(declared[0])):
                    st.add("TYPE_MISMATCH", f"Expected {key} to be an array of 1 number, "
                                            f"got {show(declared)}", f"{ptr}/{key}")
                elif not f32_equal(declared[0], actual):
                    st.add("ANIMATION_SAMPLER_INPUT_BOUNDS_MISMATCH",
                           f"Expected {key} [{fmt(actual)}] (the key times), got "
                           f"[{fmt(declared[0])}]", f"{ptr}/{key}")
        if times[0] < 0:
            neg = int((times < 0).sum())
            st.add("ANIMATION_INPUT_NEGATIVE", f"Expected key times >= 0, key 0 is "
                                               f"{fmt(times[0])} s ({neg} negative keys)",
                   ptr)
        if len(times) > 1:
            bad = np.diff(times) <= 0
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                st.add("ANIMATION_INPUT_NON_INCREASING",
                       f"Expected strictly increasing key times, key {k + 1} is "
                       f"{fmt(times[k + 1])} s after {fmt(times[k])} s "
                       f"({int(bad.sum())} such steps)", ptr)
    if len(times) > 1 and np.any(np.diff(times) < 0):
        usable = False
    return times if usable else None
