"""validate.container (stage 1): the file is a regular readable file of bounded size, its GLB
framing is sound and its JSON parses to an object of bounded size and depth.

Never raises on bad input: each problem is an issue, and an unusable file sets ``st.stop``.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

from animtool.io import container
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
    """The document and BIN chunk of a GLB (io's parser); every framing fault is an issue."""
    try:
        chunks = container.split_glb(data)
    except container.ContainerError as exc:
        st.add(exc.kind, _sentence(exc.message))
        return None
    for note in chunks.notes:
        st.add("GLB_INVALID", _sentence(note))
    document = _parse_json(st, bytes(chunks.json))
    return None if document is None else (document, chunks.bin)


def _parse_json(st: State, text: bytes) -> dict[str, Any] | None:
    """The glTF JSON object (io's parser, within the JSON value limit), or None and an issue."""
    try:
        return container.decode_json(text, st.limits.max_json_values)
    except container.ContainerError as exc:
        st.add(exc.kind, _sentence(exc.message))
        return None


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:]
