"""What the glTF reader and writer share: the source handle and the allowed output formats.

:class:`GltfSource` is the reader's handle on the parsed document (kept in ``Asset.source``,
opaque outside ``animtool.io``); the writer copies it. Kept apart so that ``io.gltf`` (reading)
and ``io.writer`` (writing) do not import each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from animtool.core import codec
from animtool.core.storage import (
    BYTE,
    COMPONENT_DTYPES,
    FLOAT,
    SHORT,
    UNSIGNED_BYTE,
    UNSIGNED_SHORT,
)
from animtool.io.accessors import element_layout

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

    def mesh_parts(self) -> tuple[Any, ...]:
        """Every triangle primitive instanced on a node (:class:`animtool.io.meshes.MeshPart`),
        for core code that needs the geometry (a ragdoll's capsule radii) without importing io."""
        from types import SimpleNamespace

        from animtool.io.meshes import read_meshes

        return read_meshes(SimpleNamespace(source=self))  # type: ignore[arg-type]

    def animation_bytes(self, index: int) -> int:
        """Bytes of animation ``index``'s input and output accessors (each counted once)."""
        doc = self.document
        used: set[int] = set()
        for sampler in doc["animations"][index].get("samplers", []):
            used.update((sampler["input"], sampler["output"]))
        return sum(accessor_bytes(doc, a) for a in used)


def accessor_bytes(document: dict[str, Any], index: int) -> int:
    """Bytes an accessor's elements occupy in the file (``count x element size``, plus sparse).

    In a meshopt-compressed buffer view (EXT_ or KHR_meshopt_compression), the accessor's share
    of the compressed length.
    """
    acc = document["accessors"][index]
    layout = element_layout(acc["componentType"], acc["type"])
    n = acc["count"] * layout.element_size if "bufferView" in acc else 0
    if n:
        view = document["bufferViews"][acc["bufferView"]]
        ext = (codec.extension_of(view.get("extensions")) or ("", None))[1]
        if isinstance(ext, dict) and view.get("byteLength"):
            n = round(n * ext.get("byteLength", 0) / view["byteLength"])
    sparse = acc.get("sparse")
    if isinstance(sparse, dict):
        ctype = sparse.get("indices", {}).get("componentType", 5125)
        n += sparse["count"] * (COMPONENT_DTYPES[ctype].itemsize + layout.element_size)
    return n
