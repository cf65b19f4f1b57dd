"""BVH (Biovision Hierarchy) motion capture import.

A BVH file has a HIERARCHY (``ROOT``/``JOINT`` blocks with an ``OFFSET`` and ``CHANNELS``, and
``End Site`` leaves) and a MOTION block (``Frames:``, ``Frame Time:``, then one line of numbers
per frame, the channels of every joint in hierarchy order). :func:`load_bvh` reads one into an
:class:`~animtool.core.asset.Asset` that every pass can work on and :func:`animtool.io.save`
writes as glTF.

How the file maps onto the bone tree:

- Every ``ROOT``/``JOINT`` is a bone, in file order (depth-first, ``parents[i] < i``). An
  ``End Site`` becomes a leaf bone named ``<parent>_End``. Duplicate names get ``_2``, ``_3``.
- Rest pose: local translation = ``OFFSET``, identity rotation, unit scale.
- Rotation channels (degrees) compose as *intrinsic* rotations in the order listed, as BVH
  defines: ``CHANNELS 3 Zrotation Xrotation Yrotation`` is ``R = Rz @ Rx @ Ry`` (column vectors,
  ``p_parent = T @ R @ p_local``). Any order and any number of rotation channels is exact, per
  joint; the conversion is vectorised over frames (one loop step per channel slot, not per
  frame or bone).
- Position channels, on any joint, give that joint's local translation on their axes (they
  *replace* the ``OFFSET`` there, as Blender and bvhio read them; axes without a position
  channel keep the ``OFFSET``). CMU files have zero root offsets, where both readings agree.
- Units and up axis are baked into the data, not left as a scale or rotation on a node:
  translations are multiplied by the scale (metres per file unit) and, for ``up="z"``, every
  local transform is conjugated by the Z-up to Y-up rotation ``(x, y, z) -> (x, z, -y)``
  (rotation of -90 degrees about X), so world positions become ``C @ p``.
- The clip has one key per frame at ``k * frame_time`` seconds (LINEAR; rotation tracks for
  joints with rotation channels, translation tracks for joints with position channels), unless
  ``fps`` resamples it (lerp / slerp between frames).

Units: ``units="auto"`` (the default) picks, from the rest-pose joint extent ``h`` (file units,
along the up axis), the unit of :data:`AUTO_UNITS` that brings it closest in ratio to
:data:`REFERENCE_HEIGHT` (1.6 m, the joint extent of an adult ~1.7 m tall). That is ``cm`` for
``h`` in 100-506, ``in`` for 42-100, ``cmu`` for 6.7-42, ``m`` for 0.67-6.7 and ``mm`` above
506. CMU files use ``cmu``, 1/0.45 inch (0.05644 m; the ASF ``length 0.45`` convention): their
legs and standing hip height (~0.95 m) are those of an adult ~1.7 m tall, though the joint
extent is only ~1.4 m (CMU's head End Site sits low and the spine chain is short). Centimetre
files (Mixamo, MotionBuilder, ``h`` ~ 170) use ``cm``. ``auto`` assumes a human figure: for
anything else, or a child in centimetres (``h`` under 100), give ``units`` or ``scale``.

Parsing: the hierarchy (small) is tokenised line by line; the motion block is parsed as one
numeric array (``numpy.fromstring``), with the line structure (values per line, frame count)
checked by a vectorised scan of the bytes. Only when something is wrong does a slow pass look
for the exact line. Every error is an :class:`BvhError` (an :class:`InputError`, exit code 2)
whose one-line message names the file and the line.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat
from animtool.core.asset import Asset
from animtool.core.clip import Clip, Track, uniform_times
from animtool.core.skeleton import Skeleton
from animtool.errors import InputError, UsageError
from animtool.io import container
from animtool.io.accessors import FLOAT, UNSIGNED_BYTE, UNSIGNED_INT, UNSIGNED_SHORT

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    "AUTO_UNITS",
    "REFERENCE_HEIGHT",
    "UNITS",
    "BvhData",
    "BvhError",
    "euler_to_quat",
    "load_bvh",
    "parse_bvh",
    "read_bvh",
    "resolve_scale",
    "to_asset",
]

UNITS: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "in": 0.0254,
    "cmu": 0.0254 / 0.45,  # CMU mocap: 1/0.45 inch (ASF "length 0.45"), 0.05644 m per unit
}
"""Metres per file unit of each named unit."""

AUTO_UNITS: tuple[str, ...] = ("m", "cm", "mm", "in", "cmu")
"""The units ``units="auto"`` chooses among."""

REFERENCE_HEIGHT = 1.6  # m: joint extent units="auto" aims for (an adult ~1.7 m tall: the top
# joint sits below the top of the head and the lowest above the sole)
UP_AXES = ("y", "z")
MAX_BONES = 65535  # glTF JOINTS_0 as UNSIGNED_SHORT; far beyond any real rig

_CHANNELS = {
    "xposition": ("Xposition", 0, 0), "yposition": ("Yposition", 0, 1),
    "zposition": ("Zposition", 0, 2), "xrotation": ("Xrotation", 1, 0),
    "yrotation": ("Yrotation", 1, 1), "zrotation": ("Zrotation", 1, 2),
}  # lower-case name -> (canonical name, 0 position / 1 rotation, axis)
_CHANNEL_LIST = "Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation"
_TOKEN = re.compile(r"[{}]|[^\s{}]+")
_NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_MOTION = re.compile(rb"^[ \t]*MOTION[ \t]*\r?$", re.MULTILINE | re.IGNORECASE)
# every control byte (and space) is a separator in the motion block
_TO_SPACE = bytes(b if b > 32 else 32 for b in range(256))
# Z-up to Y-up: (x, y, z) -> (x, z, -y), a rotation of -90 degrees about X
_Z_TO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
_Z_TO_Y_QUAT = np.array([-math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)])


class BvhError(InputError):
    """A BVH file that cannot be read. ``line`` is the 1-based line number (0: the whole file).

    The message is one line: ``<file>: line <n>: <what was expected, what was found>``.
    """

    def __init__(self, message: str, line: int = 0) -> None:
        super().__init__(message)
        self.line = line


def _error(source: str, line: int, message: str) -> BvhError:
    where = f"{source}: line {line}: " if line else f"{source}: "
    return BvhError(where + message, line)


@dataclass(frozen=True, eq=False)
class BvhData:
    """A parsed BVH file, in file units and file axes (nothing converted yet).

    Attributes:
        names: ``B`` unique bone names (End Sites are ``<parent>_End``).
        parents: ``(B,)`` parent bone, ``-1`` for roots; depth-first, ``parents[i] < i``.
        offsets: ``(B, 3)`` ``OFFSET`` of each bone, file units.
        end_site: ``(B,)`` True for End Site bones.
        channels: per bone, its channel names in file order (canonical spelling).
        first_column: ``(B,)`` column of each bone's first channel in ``motion``.
        frame_time: seconds per frame.
        motion: ``(F, C)`` the motion block as read (degrees and file units).
        lines: ``(B,)`` line of each bone's ``ROOT``/``JOINT``/``End Site`` keyword.
        source: the file name used in messages.
    """

    names: tuple[str, ...]
    parents: IntArray
    offsets: FloatArray
    end_site: NDArray[np.bool_]
    channels: tuple[tuple[str, ...], ...]
    first_column: IntArray
    frame_time: float
    motion: FloatArray
    lines: IntArray
    source: str = "<bvh>"

    @property
    def bone_count(self) -> int:
        return len(self.names)

    @property
    def frame_count(self) -> int:
        return int(self.motion.shape[0])

    @property
    def channel_count(self) -> int:
        return int(self.motion.shape[1])

    @property
    def frame_rate(self) -> float:
        """Frames per second, ``1 / frame_time``."""
        return 1.0 / self.frame_time

    def rest_positions(self) -> FloatArray:
        """``(B, 3)`` rest-pose world positions (offsets accumulated), file units and axes."""
        world = np.zeros_like(self.offsets)
        for i, p in enumerate(self.parents):  # one step per bone, not per frame
            world[i] = self.offsets[i] + (world[p] if p >= 0 else 0.0)
        return world

    def rest_height(self, up: str = "y") -> float:
        """Figure height at rest in file units: the extent along ``up`` (or, for a figure lying
        down, with that extent under a tenth of the largest, the largest extent)."""
        pos = self.rest_positions()
        if len(pos) == 0:
            return 0.0
        ext = pos.max(axis=0) - pos.min(axis=0)
        along = float(ext[1 if up == "y" else 2])
        largest = float(ext.max())
        return along if along >= 0.1 * largest else largest

    def local_pose(self, scale: float = 1.0, up: str = "y") -> tuple[
        FloatArray, FloatArray, FloatArray
    ]:
        """Local pose of every frame, units and up axis baked in.

        Returns ``rest_translation (B, 3)`` (m), ``translation (F, B, 3)`` (m) and ``rotation
        (F, B, 4)`` (xyzw), Y up.
        """
        _check_up(up)
        f, b = self.frame_count, self.bone_count
        trans = np.repeat(self.offsets[None], f, axis=0)
        rot = np.zeros((f, b, 4))
        rot[..., 3] = 1.0
        pos_bone, pos_axis, pos_col, rot_groups = self._channel_tables()
        if len(pos_bone):
            trans[:, pos_bone, pos_axis] = self.motion[:, pos_col]
        for bones, axes, cols in rot_groups:
            rot[:, bones] = euler_to_quat(self.motion[:, cols], axes)
        rest = self.offsets * scale
        trans *= scale
        if up == "z":
            rest = rest @ _Z_TO_Y.T
            trans = trans @ _Z_TO_Y.T
            rot = quat.mul(quat.mul(_Z_TO_Y_QUAT, rot), quat.conj(_Z_TO_Y_QUAT))
        return rest, trans, rot

    def animated_bones(self) -> tuple[IntArray, IntArray]:
        """Bones with position channels, and bones with rotation channels."""
        pos = [i for i, ch in enumerate(self.channels) if any(c[1:] == "position" for c in ch)]
        rot = [i for i, ch in enumerate(self.channels) if any(c[1:] == "rotation" for c in ch)]
        return np.asarray(pos, dtype=np.int64), np.asarray(rot, dtype=np.int64)

    def _channel_tables(self) -> tuple[IntArray, IntArray, IntArray,
                                       list[tuple[IntArray, IntArray, IntArray]]]:
        """Position channels as (bone, axis, column) arrays; rotation channels grouped by how
        many each bone has: (bones (G,), axes (G, n), columns (G, n))."""
        pos_bone, pos_axis, pos_col = [], [], []
        by_count: dict[int, tuple[list[int], list[list[int]], list[list[int]]]] = {}
        for i, names in enumerate(self.channels):
            axes, cols = [], []
            for k, name in enumerate(names):
                _, kind, axis = _CHANNELS[name.lower()]
                col = int(self.first_column[i]) + k
                if kind == 0:
                    pos_bone.append(i)
                    pos_axis.append(axis)
                    pos_col.append(col)
                else:
                    axes.append(axis)
                    cols.append(col)
            if axes:
                group = by_count.setdefault(len(axes), ([], [], []))
                group[0].append(i)
                group[1].append(axes)
                group[2].append(cols)
        groups = [(np.asarray(g[0], dtype=np.int64), np.asarray(g[1], dtype=np.int64),
                   np.asarray(g[2], dtype=np.int64)) for _, g in sorted(by_count.items())]
        return (np.asarray(pos_bone, dtype=np.int64), np.asarray(pos_axis, dtype=np.int64),
                np.asarray(pos_col, dtype=np.int64), groups)


def euler_to_quat(degrees: FloatArray, axes: Any) -> FloatArray:
    """Quaternions (xyzw) of intrinsic Euler rotations ``R = R_a1 @ R_a2 @ ... @ R_an``.

    Args:
        degrees: ``(..., n)`` angles in degrees, or ``(F, G, n)`` for ``G`` joints.
        axes: the ``n`` axes (``"ZXY"``, or indices 0 x, 1 y, 2 z), or ``(G, n)`` indices, one
            row per joint.

    Returns ``(..., 4)``: the product ``q_a1 * q_a2 * ... * q_an`` (Hamilton, xyzw).
    """
    deg = np.asarray(degrees, dtype=np.float64)
    if isinstance(axes, str):
        axes = ["xyz".index(a) for a in axes.lower()]
    ax = np.asarray(axes, dtype=np.int64)
    n = deg.shape[-1]
    if ax.shape[-1] != n:
        raise ValueError(f"Expected {n} axes, got {ax.shape[-1]}")
    half = np.radians(deg) * 0.5
    s, c = np.sin(half), np.cos(half)
    out: FloatArray | None = None
    onehot = np.eye(3)[ax]  # (..., n, 3): the axis of each slot
    for k in range(n):  # one step per channel slot, vectorised over frames and joints
        qk = np.concatenate([onehot[..., k, :] * s[..., k, None], c[..., k, None]], axis=-1)
        out = qk if out is None else quat.mul(out, qk)
    if out is None:
        return np.broadcast_to(quat.IDENTITY, (*deg.shape[:-1], 4)).copy()
    return out


# ---------------------------------------------------------------------------- parsing
class _Tokens:
    """The hierarchy's tokens with their line numbers, and a cursor."""

    def __init__(self, text: str, source: str) -> None:
        self.source = source
        self.items: list[tuple[str, int]] = []
        for lineno, line in enumerate(text.split("\n"), 1):
            self.items.extend((tok, lineno) for tok in _TOKEN.findall(line))
        self.pos = 0
        self.last_line = self.items[-1][1] if self.items else 1  # last line with a token

    def error(self, line: int, message: str) -> BvhError:
        return _error(self.source, line, message)

    def peek(self) -> tuple[str, int] | None:
        return self.items[self.pos] if self.pos < len(self.items) else None

    def next(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.error(self.last_line, f"truncated hierarchy: expected {what}, "
                                             "got the end of the HIERARCHY section")
        item = self.items[self.pos]
        self.pos += 1
        return item

    def expect(self, word: str) -> int:
        tok, line = self.next(f"'{word}'")
        if tok.lower() != word.lower():
            raise self.error(line, f"expected '{word}', got '{tok}'")
        return line

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        try:
            value = float(tok)
        except ValueError:
            raise self.error(line, f"expected a number for {what}, got '{tok}'") from None
        if not math.isfinite(value):
            raise self.error(line, f"expected a finite number for {what}, got '{tok}'")
        return value

    def rest_of_line(self, line: int) -> list[str]:
        out = []
        while (item := self.peek()) is not None and item[1] == line and item[0] not in "{}":
            out.append(item[0])
            self.pos += 1
        return out


_KEYWORDS = {"root", "joint", "end", "offset", "channels", "{", "}", "hierarchy", "motion"}


def parse_bvh(data: bytes | str, source: str = "<bvh>") -> BvhData:
    """Parse BVH text or bytes. Raises :class:`BvhError` with the line number on bad input."""
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    match = _MOTION.search(raw)
    header_bytes = raw[: match.start()] if match else raw
    header = _decode(header_bytes)
    tokens = _Tokens(header, source)
    first = tokens.peek()
    if first is None or first[0].upper() != "HIERARCHY":
        got = f"'{first[0][:40]}'" if first else "an empty file"
        raise _error(source, first[1] if first else 1,
                     f"not a BVH file: expected 'HIERARCHY', got {got}")
    tokens.pos += 1
    bones = _parse_hierarchy(tokens)
    if match is None:
        raise _error(source, tokens.last_line,
                     "truncated file: expected a MOTION section after the hierarchy, got the "
                     "end of the file")
    motion_line = header_bytes.count(b"\n") + 1
    names, parents, offsets, end_site, channels, lines = bones
    first_column = np.zeros(len(names), dtype=np.int64)
    width = 0
    for i, ch in enumerate(channels):
        first_column[i] = width
        width += len(ch)
    frame_time, motion = _parse_motion(raw, match.end(), motion_line, width, source)
    return BvhData(
        names=tuple(names),
        parents=np.asarray(parents, dtype=np.int64),
        offsets=np.asarray(offsets, dtype=np.float64).reshape(-1, 3),
        end_site=np.asarray(end_site, dtype=bool),
        channels=tuple(channels),
        first_column=first_column,
        frame_time=frame_time,
        motion=motion,
        lines=np.asarray(lines, dtype=np.int64),
        source=source,
    )


def read_bvh(path: str | Path) -> BvhData:
    """Read and parse a ``.bvh`` file (see :func:`parse_bvh`)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > container.MAX_FILE_BYTES:
            raise InputError(f"{path}: file too large ({size} bytes, limit "
                             f"{container.MAX_FILE_BYTES})")
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a .bvh file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    return parse_bvh(data, source=str(path))


def _decode(data: bytes) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _parse_hierarchy(tokens: _Tokens) -> tuple[list[str], list[int], list[float], list[bool],
                                               list[tuple[str, ...]], list[int]]:
    """ROOT/JOINT/End Site blocks, iteratively (no recursion limit on deep trees)."""
    names: list[str] = []
    parents: list[int] = []
    offsets: list[float] = []
    end_site: list[bool] = []
    channels: list[tuple[str, ...]] = []
    lines: list[int] = []
    seen: dict[str, int] = {}
    stack: list[int] = []  # open ROOT/JOINT blocks

    def unique(name: str) -> str:
        if name not in seen:
            seen[name] = 1
            return name
        k = seen[name]
        while f"{name}_{k + 1}" in seen:
            k += 1
        seen[name] = k + 1
        seen[f"{name}_{k + 1}"] = 1
        return f"{name}_{k + 1}"

    def add(name: str, line: int, parent: int, is_end: bool) -> int:
        if len(names) >= MAX_BONES:
            raise tokens.error(line, f"too many joints: expected at most {MAX_BONES}")
        names.append(unique(name))
        parents.append(parent)
        end_site.append(is_end)
        lines.append(line)
        channels.append(())
        return len(names) - 1

    while True:
        item = tokens.peek()
        if item is None:
            if stack:
                j = stack[-1]
                raise tokens.error(tokens.last_line, f"truncated hierarchy: joint '{names[j]}' "
                                   f"(line {lines[j]}) has no closing '}}'")
            break
        tok, line = item
        word = tok.lower()
        tokens.pos += 1
        if word in ("root", "joint"):
            if word == "root" and stack:
                raise tokens.error(line, f"expected JOINT, End Site or '}}' inside joint "
                                   f"'{names[stack[-1]]}', got ROOT")
            if word == "joint" and not stack:
                raise tokens.error(line, "expected ROOT, got JOINT outside any ROOT block")
            name_parts = tokens.rest_of_line(line)
            if not name_parts:
                raise tokens.error(line, f"expected a joint name after {tok}")
            name = " ".join(name_parts)
            if name.lower() in _KEYWORDS:
                raise tokens.error(line, f"expected a joint name after {tok}, got '{name}'")
            bone = add(name, line, stack[-1] if stack else -1, False)
            tokens.expect("{")
            _parse_joint_header(tokens, bone, names[bone], line, offsets, channels)
            stack.append(bone)
        elif word == "end":
            if not stack:
                raise tokens.error(line, "expected ROOT, got End Site outside any joint")
            site, site_line = tokens.next("'Site'")
            if site.lower() != "site":
                raise tokens.error(site_line, f"expected 'End Site', got 'End {site}'")
            tokens.rest_of_line(site_line)  # some exporters name End Sites; the name is ours
            parent = stack[-1]
            bone = add(f"{names[parent]}_End", line, parent, True)
            tokens.expect("{")
            tokens.expect("OFFSET")
            offsets.extend(tokens.number("OFFSET") for _ in range(3))
            close, close_line = tokens.next("'}' closing the End Site")
            if close != "}":
                raise tokens.error(close_line, f"expected '}}' closing the End Site (line "
                                   f"{line}), got '{close}'")
        elif tok == "}":
            if not stack:
                raise tokens.error(line, "unexpected '}': no joint is open")
            stack.pop()
        elif word == "hierarchy":
            raise tokens.error(line, "unexpected second HIERARCHY")
        else:
            inside = f" inside joint '{names[stack[-1]]}'" if stack else ""
            want = "JOINT, End Site or '}'" if stack else "ROOT or MOTION"
            raise tokens.error(line, f"expected {want}{inside}, got '{tok[:40]}'")
    if not names:
        raise tokens.error(tokens.last_line, "empty hierarchy: expected at least one ROOT")
    return names, parents, offsets, end_site, channels, lines


def _parse_joint_header(tokens: _Tokens, bone: int, name: str, line: int, offsets: list[float],
                        channels: list[tuple[str, ...]]) -> None:
    """OFFSET (required) and CHANNELS (optional), in either order."""
    have_offset = have_channels = False
    while (item := tokens.peek()) is not None and item[0].lower() in ("offset", "channels"):
        tok, kw_line = item
        tokens.pos += 1
        if tok.lower() == "offset":
            if have_offset:
                raise tokens.error(kw_line, f"joint '{name}' has a second OFFSET")
            offsets.extend(tokens.number("OFFSET") for _ in range(3))
            have_offset = True
            continue
        if have_channels:
            raise tokens.error(kw_line, f"joint '{name}' has a second CHANNELS")
        count_tok, count_line = tokens.next("the channel count")
        if not count_tok.isdigit():
            raise tokens.error(count_line, f"expected a channel count (0 or more), got "
                               f"'{count_tok}'")
        count = int(count_tok)
        listed: list[str] = []
        seen_pos: set[str] = set()
        for k in range(count):
            item = tokens.peek()
            if item is None or item[0].lower() in _KEYWORDS:
                got = f"'{item[0]}'" if item else "the end of the hierarchy"
                raise tokens.error(item[1] if item else tokens.last_line,
                                   f"CHANNELS {count} of joint '{name}' lists {k} channel "
                                   f"names, then {got}")
            ch, ch_line = item
            tokens.pos += 1
            spec = _CHANNELS.get(ch.lower())
            if spec is None:
                raise tokens.error(ch_line, f"unknown channel name '{ch}' (expected "
                                   f"{_CHANNEL_LIST})")
            if spec[1] == 0:
                if spec[0] in seen_pos:
                    raise tokens.error(ch_line, f"channel {spec[0]} listed twice for joint "
                                       f"'{name}'")
                seen_pos.add(spec[0])
            listed.append(spec[0])
        channels[bone] = tuple(listed)
        have_channels = True
    if not have_offset:
        item = tokens.peek()
        got = f"'{item[0]}'" if item else "the end of the hierarchy"
        raise tokens.error(item[1] if item else tokens.last_line,
                           f"expected OFFSET in joint '{name}' (line {line}), got {got}")


def _parse_motion(raw: bytes, start: int, motion_line: int, width: int,
                  source: str) -> tuple[float, FloatArray]:
    """``Frames:``, ``Frame Time:`` and the data, parsed as one array ``(F, width)``."""
    pos = start + 1  # past the MOTION line's newline
    line = motion_line

    def header_line(label: str, pattern: str) -> tuple[str, int]:
        nonlocal pos, line
        while True:
            if pos >= len(raw):
                raise _error(source, line, f"truncated file: expected '{label} ...' after "
                             "MOTION, got the end of the file")
            end = raw.find(b"\n", pos)
            end = len(raw) if end < 0 else end
            text = _decode(raw[pos:end]).strip()
            pos = end + 1
            line += 1
            if text:
                break
        m = re.fullmatch(pattern, text, re.IGNORECASE)
        if not m:
            raise _error(source, line, f"expected '{label} <number>', got '{text[:60]}'")
        return m.group(1), line

    count_text, frames_line = header_line("Frames:", r"Frames\s*:\s*(\S+)")
    if not count_text.isdigit():
        raise _error(source, frames_line,
                     f"expected a frame count (0 or more) after 'Frames:', got '{count_text}'")
    frames = int(count_text)
    time_text, time_line = header_line("Frame Time:", r"Frame\s+Time\s*:\s*(\S+)")
    try:
        frame_time = float(time_text)
    except ValueError:
        frame_time = math.nan
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise _error(source, time_line,
                     f"expected a positive Frame Time in seconds, got '{time_text}'")
    body = raw[pos:] if pos < len(raw) else b""
    first_line = line + 1  # line number of body's first line
    return frame_time, _parse_frames(body, first_line, frames, frames_line, width, source)


def _parse_frames(body: bytes, first_line: int, frames: int, frames_line: int, width: int,
                  source: str) -> FloatArray:
    """The frame data as one ``(frames, width)`` array; line structure checked vectorised."""
    buf = np.frombuffer(body, dtype=np.uint8)
    space = buf <= 32
    # a token starts at a non-space byte after a space (or at byte 0)
    starts = np.flatnonzero(~space & np.concatenate(([True], space[:-1])))
    newlines = np.flatnonzero(buf == 10)
    token_line = np.searchsorted(newlines, starts)  # 0-based line within body
    n_lines = len(newlines) + 1
    per_line = np.bincount(token_line, minlength=n_lines)
    rows = np.flatnonzero(per_line)  # lines holding data
    declared = f"'Frames: {frames}' (line {frames_line})"
    if width == 0:  # no channels: frames are empty lines, and there must be no values
        if len(rows):
            raise _error(source, first_line + int(rows[0]),
                         f"expected no values (the HIERARCHY declares no channels), got "
                         f"{int(per_line[rows[0]])}")
        return np.zeros((frames, 0))
    wrong = rows[per_line[rows] != width]
    if len(wrong):
        at = int(wrong[0])
        got = int(per_line[at])
        index = int(np.searchsorted(rows, at))
        if at == rows[-1] and got < width and index < frames:
            raise _error(source, first_line + at,
                         f"truncated motion data: frame {index + 1} of {frames} has {got} of "
                         f"{width} values")
        raise _error(source, first_line + at,
                     f"expected {width} values per frame (the channels in HIERARCHY), got "
                     f"{got} in frame {index + 1}")
    if len(rows) < frames:
        last = first_line + (int(rows[-1]) if len(rows) else 0)
        raise _error(source, last, f"truncated motion data: {declared} declares {frames} "
                     f"frames, the file ends after {len(rows)}")
    if len(rows) > frames:
        raise _error(source, first_line + int(rows[frames]),
                     f"{declared} declares {frames} frames, but the data has {len(rows)} "
                     f"(frame {frames + 1} starts here)")
    if frames == 0:
        return np.zeros((0, width))
    text = body.translate(_TO_SPACE).decode("latin-1")
    try:
        values = np.fromstring(text, dtype=np.float64, sep=" ")
    except ValueError:
        values = None
    if values is None or values.size != len(starts):
        raise _bad_number(body, first_line, source)
    if not np.all(np.isfinite(values)):
        k = int(np.flatnonzero(~np.isfinite(values))[0])
        line = first_line + int(token_line[k])
        tok = body[starts[k]:starts[k] + 20].split()[0].decode("latin-1")
        raise _error(source, line, f"expected a finite number, got '{tok}'")
    return values.reshape(frames, width)


def _bad_number(body: bytes, first_line: int, source: str) -> BvhError:
    """The error path only: find the first token that is not a number, line by line."""
    for k, line in enumerate(body.split(b"\n")):
        for col, tok in enumerate(line.translate(_TO_SPACE).split(), 1):
            if not _NUMBER.fullmatch(tok) and tok.lower().lstrip(b"+-") not in (b"nan", b"inf"):
                shown = tok[:40].decode("latin-1")
                return _error(source, first_line + k,
                              f"expected a number, got '{shown}' (value {col} of the line)")
    return _error(source, 0, "could not parse the motion data as numbers")


# ---------------------------------------------------------------------------- to an Asset
def _check_up(up: str) -> None:
    if up not in UP_AXES:
        raise UsageError(f"Expected up in {UP_AXES}, got {up!r}")


def resolve_scale(bvh: BvhData, scale: float | None = None, units: str | None = None,
                  up: str = "y") -> tuple[float, str]:
    """Metres per file unit, and how it was chosen (``"scale"``, a unit name, ``"auto: cmu"``).

    ``scale`` and ``units`` are exclusive; with neither (or ``units="auto"``) the unit comes
    from the rest height (see the module docstring).
    """
    _check_up(up)
    if scale is not None and units not in (None, "auto"):
        raise UsageError("Give either scale or units, not both")
    if scale is not None:
        if isinstance(scale, bool) or not isinstance(scale, int | float) or not (
            math.isfinite(scale) and scale > 0
        ):
            raise UsageError(f"Expected scale > 0 (metres per file unit), got {scale!r}")
        return float(scale), "scale"
    if units not in (None, "auto"):
        if units not in UNITS:
            raise UsageError(f"Expected units in {('auto', *UNITS)}, got {units!r}")
        return UNITS[units], units
    height = bvh.rest_height(up)
    if not height > 0:
        return 1.0, "auto: m (the rest pose has no height)"
    best = min(AUTO_UNITS, key=lambda u: abs(math.log(height * UNITS[u] / REFERENCE_HEIGHT)))
    return UNITS[best], f"auto: {best}"


def to_asset(bvh: BvhData, *, scale: float | None = None, units: str | None = None,
             up: str = "y", fps: float | None = None, name: str | None = None,
             mesh: bool = True, log: Callable[[str], None] | None = None) -> Asset:
    """An Asset of a parsed BVH: the bone tree as nodes ``0..B-1`` with a skin, one clip.

    Args:
        scale: metres per file unit (exclusive with ``units``).
        units: a name in :data:`UNITS` or ``"auto"`` (the default when ``scale`` is ``None``).
        up: the file's up axis, ``"y"`` or ``"z"``; the result is always +Y up.
        fps: resample the clip at this rate (Hz); ``None`` keeps every frame of the file.
        name: the clip name (``"bvh"`` when ``None``).
        mesh: add a stick mesh skinned to the bones (one bipyramid per non-zero bone offset),
            so viewers show the figure.
        log: called once with a one-line summary (bones, frames, rate, the unit chosen and the
            resulting rest height), for a CLI to show on stderr.
    """
    if fps is not None and (isinstance(fps, bool) or not isinstance(fps, int | float)
                            or not (math.isfinite(fps) and fps > 0)):
        raise UsageError(f"Expected fps > 0 (Hz), got {fps!r}")
    factor, how = resolve_scale(bvh, scale, units, up)
    if log is not None:
        sites = int(bvh.end_site.sum())
        rate = f", resampled to {fps:g} Hz" if fps is not None else ""
        log(f"{bvh.source}: {bvh.bone_count} bones ({sites} End Sites), {bvh.frame_count} "
            f"frames at {bvh.frame_rate:.6g} Hz{rate}; units {how} ({factor:.6g} m per unit), "
            f"rest height {bvh.rest_height(up) * factor:.3f} m, {up.upper()} up in the file")
    rest, trans, rot = bvh.local_pose(factor, up)
    b = bvh.bone_count
    skeleton = Skeleton(
        names=bvh.names,
        parents=bvh.parents,
        nodes=np.arange(b),
        rest_translation=rest,
        rest_rotation=np.tile(quat.IDENTITY, (b, 1)),
        rest_scale=np.ones((b, 3)),
    )
    clips: list[Clip] = []
    if bvh.frame_count:
        times = np.arange(bvh.frame_count) * bvh.frame_time
        pos_bones, rot_bones = bvh.animated_bones()
        tracks = [Track(node=int(i), path="translation", times=times, values=trans[:, i])
                  for i in pos_bones]
        rot_cont = quat.make_continuous(rot[:, rot_bones], axis=0)  # lossless: q ~ -q
        tracks += [Track(node=int(i), path="rotation", times=times, values=rot_cont[:, k])
                   for k, i in enumerate(rot_bones)]
        if fps is not None and len(times) > 1:
            new_times = uniform_times(0.0, float(times[-1]), float(fps))
            tracks = [Track(node=t.node, path=t.path, times=new_times,
                            values=t.sample(new_times)) for t in tracks]
        clips.append(Clip(name or "bvh", tuple(tracks)))
    return _document(skeleton, clips, mesh)


def load_bvh(path: str | Path, *, scale: float | None = None, units: str | None = None,
             up: str = "y", fps: float | None = None, mesh: bool = True,
             log: Callable[[str], None] | None = None) -> Asset:
    """Load a ``.bvh`` file as an Asset (see :func:`to_asset`); the clip is named for the file.

    Raises :class:`BvhError` (an :class:`InputError`) with the line number for a bad file and
    :class:`UsageError` for bad options.
    """
    path = Path(path)
    _check_up(up)
    asset = to_asset(read_bvh(path), scale=scale, units=units, up=up, fps=fps,
                     name=path.stem, mesh=mesh, log=log)
    # the in-memory document remembers the file it came from (shown by info, and the writer
    # refuses to overwrite it)
    return dataclasses.replace(asset, source=dataclasses.replace(asset.source, path=path))


# ---------------------------------------------------------------------------- the document
def _document(skeleton: Skeleton, clips: list[Clip], mesh: bool) -> Asset:
    """``new_asset`` (nodes, skin) plus, when asked, a skinned stick mesh at the scene root."""
    from animtool.io.build import DataWriter, new_asset
    from animtool.io.gltf import load_bytes

    base = new_asset(skeleton, (), generator="animtool (BVH import)")
    doc = copy.deepcopy(base.source.document)
    binary = bytearray(base.source.buffers[0] or b"")
    # an "Armature" node (not a joint) above the joints, appended so node i stays bone i: the
    # place root motion goes, as in DCC and Mixamo exports
    doc["nodes"].append({"name": _unique_name("Armature", skeleton.names),
                         "children": [int(r) for r in skeleton.roots]})
    doc["scenes"][0]["nodes"] = [len(doc["nodes"]) - 1]
    geometry = _stick_mesh(skeleton) if mesh else None
    if geometry is None:
        asset = load_bytes(container.glb_bytes(doc, bytes(binary) or None),
                           source_name="<bvh import>")
        return asset.with_clips(clips) if clips else asset
    accessors = doc.setdefault("accessors", [])
    views = doc.setdefault("bufferViews", [])

    add = DataWriter(binary, views, accessors).add

    positions, normals, bones, indices = geometry
    joint_type, joint_dtype = ((UNSIGNED_BYTE, np.uint8) if skeleton.bone_count <= 256
                               else (UNSIGNED_SHORT, np.uint16))
    joints = np.zeros((len(positions), 4), dtype=joint_dtype)
    joints[:, 0] = bones
    weights = np.zeros((len(positions), 4), dtype=np.float32)
    weights[:, 0] = 1.0
    index_type, index_dtype = ((UNSIGNED_SHORT, np.uint16) if len(positions) < 65535
                               else (UNSIGNED_INT, np.uint32))
    attributes = {
        "POSITION": add(positions.astype("<f4"), FLOAT, "VEC3", 34962, bounds=True),
        "NORMAL": add(normals.astype("<f4"), FLOAT, "VEC3", 34962),
        "JOINTS_0": add(joints, joint_type, "VEC4", 34962),
        "WEIGHTS_0": add(weights, FLOAT, "VEC4", 34962),
    }
    idx = add(indices.astype(index_dtype), index_type, "SCALAR", 34963)
    binary.extend(b"\0" * (-len(binary) % 4))
    doc["buffers"] = [{"byteLength": len(binary)}]
    doc.setdefault("materials", []).append({
        "name": "Bones",
        "pbrMetallicRoughness": {"baseColorFactor": [0.75, 0.78, 0.85, 1.0],
                                 "metallicFactor": 0.0, "roughnessFactor": 0.7},
    })
    doc.setdefault("meshes", []).append({
        "name": "Bones",
        "primitives": [{"attributes": attributes, "indices": idx, "material": 0, "mode": 4}],
    })
    doc["nodes"].append({"name": "Bones", "mesh": 0, "skin": 0})
    doc["scenes"][0]["nodes"].append(len(doc["nodes"]) - 1)
    asset = load_bytes(container.glb_bytes(doc, bytes(binary)), source_name="<bvh import>")
    return asset.with_clips(clips) if clips else asset


def _unique_name(name: str, taken: tuple[str, ...]) -> str:
    while name in taken:
        name += "_"
    return name


def _stick_mesh(skeleton: Skeleton) -> tuple[FloatArray, FloatArray, IntArray,
                                             IntArray] | None:
    """One square bipyramid per bone segment (parent joint to child joint), in the rest pose.

    Each is rigid on the parent bone (whose rotation moves the child). Its widest point is 15%
    along the segment, half as wide as a tenth of its length. Zero-length segments are skipped.
    Returns positions ``(V, 3)`` (m), unit normals ``(V, 3)``, bone of each vertex ``(V,)`` and
    triangle indices ``(3T,)``, flat shaded and wound counter-clockwise seen from outside;
    ``None`` when there is no segment.
    """
    world = skeleton.rest_world_matrices()[:, :3, 3]
    child = np.flatnonzero(skeleton.parents >= 0)
    parent = skeleton.parents[child]
    d = world[child] - world[parent]
    length = np.linalg.norm(d, axis=1)
    keep = length > 1e-9 * max(1.0, float(np.abs(world).max(initial=0.0)))
    if not keep.any():
        return None
    child, parent, d, length = child[keep], parent[keep], d[keep], length[keep]
    head = world[parent]
    u = d / length[:, None]
    ref = np.eye(3)[np.argmin(np.abs(u), axis=1)]  # the world axis least along the segment
    a = np.cross(u, ref)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(u, a)
    w = 0.1 * length[:, None]
    mid = head + 0.15 * d
    ring = np.stack([mid + w * a, mid + w * b, mid - w * a, mid - w * b], axis=1)  # (S, 4, 3)
    tail = head + d
    tris = []
    for k in range(4):  # 8 triangles per segment, vectorised over segments
        r0, r1 = ring[:, k], ring[:, (k + 1) % 4]
        tris.append(np.stack([head, r1, r0], axis=1))
        tris.append(np.stack([tail, r0, r1], axis=1))
    tri = np.stack(tris, axis=1)  # (S, 8, 3, 3)
    n = np.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0])
    centre = (head + 0.5 * d)[:, None]
    outward = np.sum(n * (tri.mean(axis=2) - centre), axis=-1) > 0
    tri = np.where(outward[..., None, None], tri, tri[:, :, ::-1])
    n = np.where(outward[..., None], n, -n)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    positions = tri.reshape(-1, 3)
    normals = np.repeat(n.reshape(-1, 3), 3, axis=0)
    bones = np.repeat(parent, 24).astype(np.int64)
    indices = np.arange(len(positions), dtype=np.int64)
    return positions, normals, bones, indices
