"""validate.buffers (stage 2b): buffers and their URIs, images' URIs, buffer views.

URIs are resolved only inside the asset's folder; anything else is reported and never opened.
External buffers are read at most once per file, at most their declared byteLength.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from animtool.core import codec
from animtool.io import container
from animtool.validate.common import is_int, show
from animtool.validate.container import read_regular
from animtool.validate.state import State, int_prop, ref


def check(st: State) -> None:
    """Stage: ``st.buffers`` (bytes or None per buffer), image files, ``st.view_ok``."""
    if st.preloaded is not None:
        st.buffers = list(st.preloaded)
    else:
        st.buffers = _check_buffers(st, st.bin_chunk)
    _check_media_types(st)
    _check_images(st)
    st.view_ok, st.view_compressed = _check_buffer_views(st)


def _resolve_uri(st: State, uri: str, pointer: str) -> Path | None:
    """The local file a URI names (io's confinement policy), or None and an issue saying why it
    may not be opened."""
    try:
        return container.resolve_local_uri(uri, st.base_dir, pointer)
    except container.ContainerError as exc:
        st.add(exc.kind, exc.message, pointer)
        return None


def _check_buffers(st: State, bin_chunk: memoryview | None) -> list[Any]:
    buffers = st.col["buffers"]
    out: list[Any] = [None] * len(buffers)
    wanted: dict[Path, int] = {}
    targets: dict[int, Path] = {}
    lengths: dict[int, int] = {}
    placeholders = codec.placeholder_buffers({"bufferViews": st.col["bufferViews"]})
    for i, buf in enumerate(buffers):
        if buf is None:
            continue
        ptr = f"/buffers/{i}"
        length = buf.get("byteLength")
        if not is_int(length) or length < 1:
            st.add("TYPE_MISMATCH", f"Expected byteLength to be an integer >= 1, got "
                                    f"{show(length)}", f"{ptr}/byteLength")
            continue
        lengths[i] = length
        uri = buf.get("uri")
        ext = (codec.extension_of(buf.get("extensions")) or ("", None))[1]
        fallback = isinstance(ext, dict) and bool(ext.get("fallback"))
        if uri is None:
            if st.kind == "glb" and i == 0:
                if bin_chunk is None:
                    st.add("BUFFER_MISSING_DATA", "Expected a GLB BIN chunk for buffer 0, "
                                                  "the file has none", ptr)
                else:
                    out[i] = bin_chunk
            elif not fallback and i not in placeholders:
                st.add("BUFFER_MISSING_DATA", "Expected a 'uri' (only the first buffer of "
                                              "a GLB, or a placeholder only meshopt-compressed "
                                              "views use, may omit it)", ptr)
            continue
        if not isinstance(uri, str):
            st.add("TYPE_MISMATCH", f"Expected uri to be a string, got {show(uri)}",
                   f"{ptr}/uri")
            continue
        if uri.startswith("data:"):
            try:
                out[i] = container.decode_data_uri(uri, f"{ptr}/uri")
            except container.ContainerError as exc:
                st.add(exc.kind, exc.message, f"{ptr}/uri")
            continue
        target = _resolve_uri(st, uri, f"{ptr}/uri")
        if target is None:
            continue
        if not target.is_file():
            st.add("BUFFER_FILE_MISSING", f"Missing buffer file {show(uri)} (expected "
                                          f"{show(str(target), 120)})", f"{ptr}/uri")
            continue
        targets[i] = target
        wanted[target] = max(wanted.get(target, 0), length)
    files: dict[Path, bytes | None] = {}
    for target, need in wanted.items():
        data = read_regular(target, min(need, st.limits.max_file_bytes))
        files[target] = data
        if data is not None:
            st.total_read += len(data)
    for i, target in targets.items():
        data = files[target]
        if data is None:
            st.add("BUFFER_FILE_MISSING", f"Cannot read buffer file "
                                          f"{show(str(target), 120)}", f"/buffers/{i}/uri")
            continue
        out[i] = data
    for i, data in enumerate(out):
        if data is not None and len(data) < lengths[i]:
            st.add("BUFFER_BYTE_LENGTH_MISMATCH",
                   f"Expected byteLength {lengths[i]} bytes, got {len(data)} bytes",
                   f"/buffers/{i}")
            out[i] = None
    return out


def _check_media_types(st: State) -> None:
    """A buffer's data URI says application/octet-stream or application/gltf-buffer (the
    loader reads any; Khronos and the spec do not)."""
    for i, buf in enumerate(st.col["buffers"]):
        uri = buf.get("uri") if buf is not None else None
        if not isinstance(uri, str) or not uri.startswith("data:"):
            continue
        media = container.data_uri_media_type(uri)
        if media not in container.BUFFER_MEDIA_TYPES:
            st.add("BUFFER_DATA_URI_MIME_TYPE_INVALID",
                   f"Expected the data URI's media type to be "
                   f"{' or '.join(container.BUFFER_MEDIA_TYPES)}, got {show(media)}",
                   f"/buffers/{i}/uri")


def _check_images(st: State) -> None:
    for i, img in enumerate(st.col["images"]):
        if img is None or "uri" not in img:
            continue
        uri = img["uri"]
        ptr = f"/images/{i}/uri"
        if not isinstance(uri, str):
            st.add("TYPE_MISMATCH", f"Expected uri to be a string, got {show(uri)}", ptr)
            continue
        if uri.startswith("data:"):
            continue
        if st.base_dir is None:
            continue
        target = _resolve_uri(st, uri, ptr)
        if target is not None and not target.is_file():
            st.add("IMAGE_FILE_MISSING", f"Missing image file {show(uri)}", ptr)


def _check_buffer_views(st: State) -> tuple[list[bool], list[bool]]:
    views = st.col["bufferViews"]
    ok = [False] * len(views)
    compressed = [False] * len(views)
    for i, view in enumerate(views):
        if view is None:
            continue
        ptr = f"/bufferViews/{i}"
        name, ext = codec.extension_of(view.get("extensions")) or ("", None)
        if ext is not None:
            compressed[i] = True
            if not _meshopt_view_ok(st, ext, f"{ptr}/extensions/{name}", name):
                continue
        bi = ref(st, view.get("buffer"), "buffers", f"{ptr}/buffer")
        offset = int_prop(st, view, "byteOffset", ptr, "TYPE_MISMATCH", default=0)
        length = int_prop(st, view, "byteLength", ptr, "TYPE_MISMATCH", minimum=1)
        stride = view.get("byteStride")
        stride_ok = True
        if stride is not None and (not is_int(stride) or not 4 <= stride <= 252
                                   or stride % 4):
            st.add("BUFFER_VIEW_INVALID_BYTE_STRIDE", f"Expected byteStride a multiple of "
                                                      f"4 in 4..252, got {show(stride)}",
                   f"{ptr}/byteStride")
            stride_ok = False
        if bi is None or offset is None or length is None or not stride_ok:
            continue
        declared = st.col["buffers"][bi].get("byteLength")
        if is_int(declared) and offset + length > declared:
            st.add("BUFFER_VIEW_TOO_LONG",
                   f"Expected byteOffset + byteLength <= buffer {bi}'s byteLength "
                   f"{declared}, got {offset} + {length} = {offset + length}", ptr)
            continue
        if compressed[i]:
            ok[i] = True  # the data lives in the extension's buffer (checked above)
            continue
        data = st.buffers[bi] if bi < len(st.buffers) else None
        if data is None:
            continue  # the buffer's own issue says why
        if offset + length > len(data):
            st.add("BUFFER_VIEW_TOO_LONG",
                   f"Expected the view to fit in buffer {bi} ({len(data)} bytes), got "
                   f"{offset} + {length} = {offset + length}", ptr)
            continue
        ok[i] = True
    return ok, compressed


# the attribute bitstream versions each extension allows (the stream's first byte)
_MESHOPT_HEADERS = {"EXT_meshopt_compression": (0xA0,), "KHR_meshopt_compression": (0xA0, 0xA1)}


def _meshopt_view_ok(st: State, ext: Any, ptr: str, name: str) -> bool:
    if not isinstance(ext, dict):
        st.add("TYPE_MISMATCH", f"Expected an extension object, got {show(ext)}", ptr)
        return False
    bi = ref(st, ext.get("buffer"), "buffers", f"{ptr}/buffer")
    offset = int_prop(st, ext, "byteOffset", ptr, "MESHOPT_DECODE_FAILED", default=0)
    length = int_prop(st, ext, "byteLength", ptr, "MESHOPT_DECODE_FAILED", minimum=1)
    count = int_prop(st, ext, "count", ptr, "MESHOPT_DECODE_FAILED", minimum=1)
    stride = int_prop(st, ext, "byteStride", ptr, "MESHOPT_DECODE_FAILED", minimum=1)
    if None in (bi, offset, length, count, stride):
        return False
    data = st.buffers[bi] if bi is not None and bi < len(st.buffers) else None
    if data is None:
        st.add("MESHOPT_DECODE_FAILED", f"Expected compressed data in buffer {bi}, it has "
                                        "none", f"{ptr}/buffer")
        return False
    if offset + length > len(data):
        st.add("MESHOPT_DECODE_FAILED", f"Expected the compressed data to fit in buffer "
                                        f"{bi} ({len(data)} bytes), got {offset} + "
                                        f"{length}", ptr)
        return False
    allowed = _MESHOPT_HEADERS[name]
    if ext.get("mode") == "ATTRIBUTES" and data[offset] not in allowed:
        st.add("MESHOPT_BITSTREAM_VERSION",
               f"Expected an ATTRIBUTES stream of bitstream version "
               f"{' or '.join(str(h - 0xA0) for h in allowed)} (header byte "
               f"{' or '.join(f'0x{h:02x}' for h in allowed)}) in {name}, got header byte "
               f"0x{data[offset]:02x}", f"{ptr}/byteOffset")
        return False
    return True
