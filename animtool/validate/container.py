"""validate.container (stage 1): the file is a regular readable file of bounded size, its GLB
framing is sound and its JSON parses to an object of bounded size and depth.

Never raises on bad input: each problem is an issue, and an unusable file sets ``st.stop``.
"""

from __future__ import annotations

import json
import os
import stat
import struct
from pathlib import Path
from typing import Any

from animtool.io import container
from animtool.validate.common import reject_constant, show
from animtool.validate.state import State


def read(st: State) -> None:
    """Stage: read ``st.path`` into ``st.data`` (nothing to do when bytes were given)."""
    if st.path is None or st.data is not None or st.doc is not None:
        return
    st.data = _read_main(st, st.path)
    if st.data is None:
        st.stop = True


def parse(st: State) -> None:
    """Stage: ``st.data`` -> ``st.doc``, ``st.kind`` and ``st.bin_chunk``."""
    if st.doc is not None:
        return
    data, st.data = st.data or b"", None
    if data[:4] == container.GLB_MAGIC:
        parsed = _parse_glb(st, data)
        if parsed is not None:
            st.doc, st.bin_chunk = parsed
            st.kind = "glb"
    else:
        st.doc = _parse_json(st, data)
        st.kind = "gltf"
    if st.doc is None:
        st.stop = True


def _read_main(st: State, path: Path) -> bytes | None:
    try:
        info = path.stat()
    except FileNotFoundError:
        st.add("IO_ERROR", f"No such file: {path}")
        return None
    except OSError as exc:
        st.add("IO_ERROR", f"Cannot stat {path}: {exc.strerror or exc}")
        return None
    if not stat.S_ISREG(info.st_mode):
        kind = "a directory" if stat.S_ISDIR(info.st_mode) else "a special file"
        st.add("IO_ERROR", f"Expected a regular file, got {kind}")
        return None
    if info.st_size > st.limits.max_file_bytes:
        st.add("FILE_TOO_LARGE", f"Expected at most {st.limits.max_file_bytes} bytes, "
                                 f"got {info.st_size}")
        return None
    data = read_regular(path, info.st_size)
    if data is None:
        st.add("IO_ERROR", f"Cannot read {path}")
        return None
    st.total_read += len(data)
    return data


def read_regular(path: Path, limit: int) -> bytes | None:
    """At most ``limit`` bytes of a regular file (opened non-blocking: never a FIFO hang)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        chunks = []
        remaining = limit
        while remaining > 0:
            chunk = os.read(fd, min(remaining, 1 << 24))
            if not chunk:
                break
            chunks.append(chunk)
            remaining -= len(chunk)
        return b"".join(chunks)
    except OSError:
        return None
    finally:
        os.close(fd)


def _parse_glb(st: State, data: bytes) -> tuple[dict[str, Any], memoryview | None] | None:
    if len(data) < 20:
        st.add("GLB_INVALID", f"Expected at least 20 bytes (header and a chunk), got "
                              f"{len(data)}")
        return None
    _, version, length = struct.unpack_from("<4sII", data, 0)
    if version != 2:
        st.add("GLB_INVALID", f"Expected GLB version 2, got {version}")
        return None
    if length > len(data):
        st.add("GLB_INVALID", f"Truncated: the header declares {length} bytes, the file "
                              f"has {len(data)}")
        return None
    if length % 4 or length < len(data):
        st.add("GLB_INVALID", f"The header declares {length} bytes, the file has "
                              f"{len(data)}{' (not a multiple of 4)' if length % 4 else ''}")
        if length < 20:
            return None
    mem = memoryview(data)
    offset, index = 12, 0
    json_chunk: memoryview | None = None
    bin_chunk: memoryview | None = None
    while offset < length:
        if offset + 8 > length:
            st.add("GLB_INVALID", f"Truncated chunk {index} header at byte {offset}")
            return None
        chunk_len, chunk_type = struct.unpack_from("<II", data, offset)
        start = offset + 8
        if start + chunk_len > length:
            st.add("GLB_INVALID", f"Chunk {index} declares {chunk_len} bytes at byte "
                                  f"{start}, only {length - start} remain")
            return None
        if index == 0:
            if chunk_type != container.CHUNK_JSON:
                st.add("GLB_INVALID", f"Expected the first chunk to be JSON, got "
                                      f"0x{chunk_type:08X}")
                return None
            json_chunk = mem[start:start + chunk_len]
        elif chunk_type == container.CHUNK_BIN:
            if index != 1:
                st.add("GLB_INVALID", f"Expected the BIN chunk second, found it as chunk "
                                      f"{index}")
            elif bin_chunk is None:
                bin_chunk = mem[start:start + chunk_len]
        offset = start + ((chunk_len + 3) & ~3)
        index += 1
    if json_chunk is None:
        st.add("GLB_INVALID", "The GLB has no JSON chunk")
        return None
    document = _parse_json(st, bytes(json_chunk))
    if document is None:
        return None
    return document, bin_chunk


def _parse_json(st: State, text: bytes) -> dict[str, Any] | None:
    values = text.count(b",") + text.count(b"[") + text.count(b"{")
    if values > st.limits.max_json_values:
        st.add("JSON_TOO_COMPLEX", f"Expected at most {st.limits.max_json_values} JSON "
                                   f"values, the text holds about {values}")
        return None
    try:
        doc = json.loads(text.decode("utf-8-sig"), parse_constant=reject_constant)
    except UnicodeDecodeError as exc:
        st.add("JSON_INVALID", f"Expected UTF-8 text: invalid byte at position {exc.start}")
        return None
    except json.JSONDecodeError as exc:
        st.add("JSON_INVALID", f"Expected glTF JSON or a GLB: {exc.msg} at line "
                               f"{exc.lineno} column {exc.colno}")
        return None
    except ValueError as exc:  # NaN/Infinity literals, integers of over 4300 digits
        st.add("JSON_INVALID", f"Expected standard JSON: {show(str(exc), 120)}")
        return None
    except RecursionError:
        st.add("JSON_TOO_COMPLEX", "Expected JSON nested less than the parser's depth "
                                   "limit (about 1000 levels)")
        return None
    if not isinstance(doc, dict):
        st.add("JSON_INVALID", f"Expected a JSON object at the top level, got "
                               f"{type(doc).__name__}")
        return None
    return doc
