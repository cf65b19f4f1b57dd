"""What the glTF reader and writer share: the source handle and the allowed output formats.

:class:`GltfSource` is the reader's handle on the parsed document (kept in ``Asset.source``,
opaque outside ``animtool.io``); the writer copies it. Kept apart so that ``io.gltf`` (reading)
and ``io.writer`` (writing) do not import each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from animtool.core.storage import BYTE, FLOAT, SHORT, UNSIGNED_BYTE, UNSIGNED_SHORT

# Output component types glTF allows per animated path (spec 3.11, animation samplers table).
ALLOWED_OUTPUT = {
    "translation": {(FLOAT, False)},
    "scale": {(FLOAT, False)},
    "rotation": {(FLOAT, False), (BYTE, True), (UNSIGNED_BYTE, True), (SHORT, True),
                 (UNSIGNED_SHORT, True)},
    "weights": {(FLOAT, False), (BYTE, True), (UNSIGNED_BYTE, True), (SHORT, True),
                (UNSIGNED_SHORT, True)},
}
OUTPUT_TYPE = {"translation": "VEC3", "rotation": "VEC4", "scale": "VEC3", "weights": "SCALAR"}


@dataclass
class GltfSource:
    """The parsed source document: JSON as read, buffer bytes, and where it came from.

    Treated as read-only; the writer deep-copies the JSON before changing anything.
    """

    document: dict[str, Any]
    buffers: list[bytes | None]
    path: Path | None
    base_dir: Path | None
    container: str  # "glb" or "gltf"
    buffer_files: list[Path] = field(default_factory=list)
