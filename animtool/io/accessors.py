"""glTF accessor decoding and encoding.

Decoding follows the glTF 2.0 spec section 3.6 to the letter: every component type, normalized
integers by the spec's equations (``f = max(c / 127.0, -1.0)`` for BYTE, ``c / 255.0`` for
UNSIGNED_BYTE, ``max(c / 32767.0, -1.0)`` for SHORT, ``c / 65535.0`` for UNSIGNED_SHORT),
``byteStride``, matrix column padding, sparse substitution, and accessors without a bufferView
(zeros). Every offset and length is checked against the real buffer before any array is made,
and errors carry the JSON pointer of the offending object.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import codec
from animtool.core.storage import (
    BYTE,
    COMPONENT_DTYPES,
    COMPONENT_NAMES,
    FLOAT,
    NORMALIZE_DIVISOR,
    SHORT,
    UNSIGNED_BYTE,
    UNSIGNED_INT,
    UNSIGNED_SHORT,
    encode,
    normalize_integers,
    quantize_normalized,
)
from animtool.errors import InputError

__all__ = [  # the storage facts live in core.storage; io code and tests import them from here too
    "BYTE", "COMPONENT_DTYPES", "COMPONENT_NAMES", "FLOAT", "MAX_ACCESSOR_COUNT",
    "MAX_UNBACKED_BYTES", "NORMALIZE_DIVISOR", "SHORT", "TYPE_SHAPES", "UNSIGNED_BYTE",
    "UNSIGNED_INT", "UNSIGNED_SHORT", "AccessorReader", "Layout", "element_layout", "encode",
    "normalize_integers", "quantize_normalized",
]

# (columns, rows): a VECn is one column of n rows; MATn is n columns of n rows.
TYPE_SHAPES: dict[str, tuple[int, int]] = {
    "SCALAR": (1, 1), "VEC2": (1, 2), "VEC3": (1, 3), "VEC4": (1, 4),
    "MAT2": (2, 2), "MAT3": (3, 3), "MAT4": (4, 4),
}

MAX_ACCESSOR_COUNT = 1 << 28  # elements; a bound on what any declared count may ask for
MAX_UNBACKED_BYTES = 256 << 20  # 256 MiB: zeros an accessor without a bufferView may ask for


@dataclass(frozen=True)
class Layout:
    """Byte layout of one accessor element: ``(columns, rows)``, column stride, element size."""

    columns: int
    rows: int
    component_size: int
    column_stride: int
    element_size: int

    @property
    def components(self) -> int:
        return self.columns * self.rows


def element_layout(component_type: int, type_: str) -> Layout:
    """Element layout, with the spec's matrix column padding (each column starts on 4 bytes)."""
    cols, rows = TYPE_SHAPES[type_]
    size = COMPONENT_DTYPES[component_type].itemsize
    col_bytes = rows * size
    col_stride = (col_bytes + 3) & ~3 if cols > 1 else col_bytes
    return Layout(cols, rows, size, col_stride, cols * col_stride)


def _int_field(obj: dict[str, Any], key: str, pointer: str, default: int | None = None,
               minimum: int = 0) -> int:
    value = obj.get(key, default)
    if value is None:
        raise InputError(f"Expected required property '{key}'", pointer)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InputError(f"Expected '{key}' to be an integer >= {minimum}, got {value!r}",
                         f"{pointer}/{key}")
    return value


def _index(array: Sequence[Any], value: Any, what: str, pointer: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < len(array):
        raise InputError(
            f"Expected {what} index in 0..{len(array) - 1}, got {value!r}"
            if array else f"Expected {what} index, but the file has no {what}s (got {value!r})",
            pointer,
        )
    return value


class AccessorReader:
    """Decodes accessors of one document against its loaded buffers (bytes per buffer)."""

    def __init__(self, document: dict[str, Any], buffers: Sequence[bytes | None]) -> None:
        self.document = document
        self.buffers = buffers
        self.accessors: list[dict[str, Any]] = document.get("accessors", [])
        self.buffer_views: list[dict[str, Any]] = document.get("bufferViews", [])
        self._decoded: dict[int, bytes] = {}  # meshopt-compressed views, decoded once

    def check_index(self, index: Any, pointer: str) -> int:
        """Validate an accessor reference found at ``pointer``."""
        return _index(self.accessors, index, "accessor", pointer)

    def header(self, index: int) -> tuple[int, str, int, bool]:
        """``(componentType, type, count, normalized)`` of accessor ``index``, validated."""
        ptr = f"/accessors/{index}"
        acc = self.accessors[index]
        if not isinstance(acc, dict):
            raise InputError("Expected an accessor object", ptr)
        ctype = acc.get("componentType")
        if isinstance(ctype, bool) or not isinstance(ctype, int) or (
            ctype not in COMPONENT_DTYPES
        ):
            raise InputError(
                f"Expected componentType in {sorted(COMPONENT_DTYPES)}, got {ctype!r}",
                f"{ptr}/componentType",
            )
        type_ = acc.get("type")
        if not isinstance(type_, str) or type_ not in TYPE_SHAPES:
            raise InputError(f"Expected type in {list(TYPE_SHAPES)}, got {type_!r}", f"{ptr}/type")
        count = _int_field(acc, "count", ptr, minimum=1)
        if count > MAX_ACCESSOR_COUNT:
            raise InputError(f"Expected count <= {MAX_ACCESSOR_COUNT}, got {count}", f"{ptr}/count")
        return ctype, type_, count, bool(acc.get("normalized", False))

    def _view_bytes(self, view_index: Any, pointer: str) -> tuple[memoryview, int | None]:
        vi = _index(self.buffer_views, view_index, "bufferView", pointer)
        vptr = f"/bufferViews/{vi}"
        view = self.buffer_views[vi]
        found = codec.extension_of(view.get("extensions"))
        if found is not None and isinstance(found[1], dict):
            return memoryview(self.meshopt_view(vi)), view.get("byteStride")
        bi = _index(self.buffers, view.get("buffer"), "buffer", f"{vptr}/buffer")
        data = self.buffers[bi]
        if data is None:
            raise InputError("Buffer data is not available", f"/buffers/{bi}")
        offset = _int_field(view, "byteOffset", vptr, default=0)
        length = _int_field(view, "byteLength", vptr, minimum=1)
        if offset + length > len(data):
            raise InputError(
                f"Expected bufferView to fit in buffer {bi} ({len(data)} bytes), "
                f"got byteOffset {offset} + byteLength {length} = {offset + length}",
                vptr,
            )
        stride = view.get("byteStride")
        if stride is not None and (
            not isinstance(stride, int) or isinstance(stride, bool) or not 4 <= stride <= 252
            or stride % 4
        ):
            raise InputError(f"Expected byteStride a multiple of 4 in 4..252, got {stride!r}",
                             f"{vptr}/byteStride")
        return memoryview(data)[offset:offset + length], stride

    def meshopt_view(self, vi: int) -> bytes:
        """Decoded bytes of meshopt-compressed buffer view ``vi`` (EXT_ or
        KHR_meshopt_compression; checked, cached)."""
        if vi in self._decoded:
            return self._decoded[vi]
        from animtool.io import meshopt

        vptr = f"/bufferViews/{vi}"
        view = self.buffer_views[vi]
        name, ext = codec.extension_of(view["extensions"]) or ("", {})
        eptr = f"{vptr}/extensions/{name}"
        bi = _index(self.buffers, ext.get("buffer"), "buffer", f"{eptr}/buffer")
        data = self.buffers[bi]
        if data is None:
            raise InputError("Compressed data buffer has no data", f"/buffers/{bi}")
        offset = _int_field(ext, "byteOffset", eptr, default=0)
        length = _int_field(ext, "byteLength", eptr, minimum=1)
        count = _int_field(ext, "count", eptr, minimum=1)
        stride = _int_field(ext, "byteStride", eptr, minimum=1)
        if offset + length > len(data):
            raise InputError(f"Expected compressed data to fit in buffer {bi} ({len(data)} "
                             f"bytes), got {offset} + {length}", eptr)
        if count * stride > MAX_UNBACKED_BYTES:
            raise InputError(f"Expected decoded size <= {MAX_UNBACKED_BYTES} bytes, got "
                             f"{count} x {stride}", eptr)
        out = meshopt.decode_view(memoryview(data)[offset:offset + length], ext, eptr, name)
        self._decoded[vi] = out
        return out

    def _strided(self, view_index: Any, byte_offset: int, count: int, ctype: int, type_: str,
                 pointer: str, tight: bool = False) -> NDArray[Any]:
        layout = element_layout(ctype, type_)
        mem, stride = self._view_bytes(view_index, f"{pointer}/bufferView")
        if tight or stride is None:
            stride = layout.element_size
        if stride < layout.element_size:
            raise InputError(
                f"Expected byteStride >= element size {layout.element_size}, got {stride}", pointer
            )
        needed = byte_offset + (count - 1) * stride + layout.element_size
        if needed > len(mem):
            raise InputError(
                f"Expected accessor data to fit in its bufferView ({len(mem)} bytes), "
                f"needs {needed} bytes (byteOffset {byte_offset}, count {count}, stride {stride})",
                pointer,
            )
        dtype = COMPONENT_DTYPES[ctype]
        if byte_offset % layout.component_size:
            # misaligned data is invalid glTF, but decode it anyway by copying
            raw = np.frombuffer(bytes(mem[byte_offset:needed]), dtype=np.uint8)
            mem = memoryview(raw.tobytes())
            byte_offset = 0
        arr = np.ndarray(
            shape=(count, layout.columns, layout.rows),
            dtype=dtype,
            buffer=mem,
            offset=byte_offset,
            strides=(stride, layout.column_stride, layout.component_size),
        )
        return arr.reshape(count, layout.components).copy()

    def read_raw(self, index: int) -> NDArray[Any]:
        """Accessor ``index`` as stored: ``(count, components)`` in its component dtype.

        Matrix elements come out column-major, as stored. Sparse values are substituted.
        """
        ptr = f"/accessors/{index}"
        ctype, type_, count, _ = self.header(index)
        acc = self.accessors[index]
        ncomp = element_layout(ctype, type_).components
        if "bufferView" in acc:
            offset = _int_field(acc, "byteOffset", ptr, default=0)
            out = self._strided(acc["bufferView"], offset, count, ctype, type_, ptr)
        else:
            size = count * ncomp * COMPONENT_DTYPES[ctype].itemsize
            if size > MAX_UNBACKED_BYTES:
                raise InputError(
                    f"Expected an accessor without bufferView to need at most "
                    f"{MAX_UNBACKED_BYTES} bytes, got count {count} ({size} bytes)",
                    f"{ptr}/count",
                )
            out = np.zeros((count, ncomp), dtype=COMPONENT_DTYPES[ctype])
        sparse = acc.get("sparse")
        if sparse is not None:
            self._apply_sparse(out, sparse, ctype, type_, count, f"{ptr}/sparse")
        return out

    def _apply_sparse(self, out: NDArray[Any], sparse: dict[str, Any], ctype: int, type_: str,
                      count: int, ptr: str) -> None:
        n = _int_field(sparse, "count", ptr, minimum=1)
        if n > count:
            raise InputError(f"Expected sparse count <= accessor count {count}, got {n}",
                             f"{ptr}/count")
        ind = sparse.get("indices")
        val = sparse.get("values")
        if not isinstance(ind, dict) or not isinstance(val, dict):
            raise InputError("Expected sparse 'indices' and 'values' objects", ptr)
        ictype = ind.get("componentType")
        if ictype not in (UNSIGNED_BYTE, UNSIGNED_SHORT, UNSIGNED_INT):
            raise InputError(
                f"Expected sparse indices componentType 5121, 5123 or 5125, got {ictype!r}",
                f"{ptr}/indices/componentType",
            )
        indices = self._strided(ind.get("bufferView"), _int_field(ind, "byteOffset", ptr, 0), n,
                                ictype, "SCALAR", f"{ptr}/indices", tight=True)[:, 0]
        indices = indices.astype(np.int64)
        if np.any(indices >= count):
            raise InputError(f"Expected sparse indices < {count}, got {int(indices.max())}",
                             f"{ptr}/indices")
        if n > 1 and np.any(np.diff(indices) <= 0):
            raise InputError("Expected strictly increasing sparse indices", f"{ptr}/indices")
        values = self._strided(val.get("bufferView"), _int_field(val, "byteOffset", ptr, 0), n,
                               ctype, type_, f"{ptr}/values", tight=True)
        out[indices] = values

    def read(self, index: int) -> NDArray[np.float64]:
        """Accessor ``index`` as float64 ``(count, components)``, normalized ints converted."""
        ctype, _, _, normalized = self.header(index)
        raw = self.read_raw(index)
        if normalized and ctype in NORMALIZE_DIVISOR:
            return normalize_integers(raw, ctype)
        return raw.astype(np.float64)

    def read_matrices(self, index: int) -> NDArray[np.float64]:
        """A MAT4 accessor as ``(count, 4, 4)`` row-major matrices (stored column-major)."""
        flat = self.read(index)
        return flat.reshape(-1, 4, 4).transpose(0, 2, 1).copy()
