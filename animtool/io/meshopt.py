"""EXT_meshopt_compression and KHR_meshopt_compression: decoding buffer views on read (the
writer encodes on write). Both extensions share the modes and filters; KHR also allows version 1
of the attribute bitstream, which the decoder tells from the stream's header byte.

The filter math (what a reader decodes, fixed points, filter rows, encoded sizes) is
:mod:`animtool.core.codec`, shared with the compress pass; this module reads the extension's
JSON and decodes its views, and re-exports the codec's names for the rest of ``io``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from animtool.core.codec import (
    AVAILABLE,
    EXT,
    EXTENSION,
    EXTENSIONS,
    INSTALL_HINT,
    KHR,
    KHR_EXTENSION,
    Flavour,
    encode_rows,
    exponential_rows,
    exponential_values,
    extension_of,
    is_fixed_point,
    quaternion_rows,
    quaternion_rows_for,
    quaternion_values,
    require,
)
from animtool.errors import InputError

__all__ = [
    "AVAILABLE", "EXT", "EXTENSION", "EXTENSIONS", "INSTALL_HINT", "KHR", "KHR_EXTENSION",
    "Flavour", "decode_view", "encode_rows", "exponential_rows", "exponential_values",
    "extension_of", "is_fixed_point", "quaternion_rows", "quaternion_rows_for",
    "quaternion_values", "require",
]


def decode_view(data: bytes | memoryview, ext: dict[str, Any], pointer: str,
                name: str = EXTENSION) -> bytes:
    """The plain bytes of a compressed buffer view (``count x byteStride``); ``name``: the
    extension ``ext`` is the JSON of, for the error."""
    mo = require(for_reading=True)
    try:
        count = int(ext["count"])
        stride = int(ext["byteStride"])
        mode = ext.get("mode", "ATTRIBUTES")
        filt = ext.get("filter", "NONE")
        out = mo.decode_gltf_buffer(bytes(data), count, stride, mode,
                                    None if filt == "NONE" else filt)
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise InputError(f"Cannot decode {name} data ({exc})", pointer) from None
    return np.ascontiguousarray(out).tobytes()
