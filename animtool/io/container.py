"""Reading and writing the glTF containers: GLB chunks, JSON text, buffer URIs.

Reading is bounded and local: declared lengths are checked against the real bytes, and URIs are
resolved only inside the asset's own folder. Nothing is fetched from the network.

This is the one GLB parser (:func:`split_glb`), JSON parser (:func:`decode_json`) and URI policy
(:func:`resolve_local_uri`, :func:`split_data_uri`) of animtool: the loader calls them through
:func:`parse_glb`/:func:`parse_json` and stops at the first :class:`ContainerError`;
:mod:`animtool.validate` calls them directly and reports each error under its ``kind`` (a rule
code) with its JSON pointer, and the non-fatal :attr:`GlbChunks.notes` as well.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
import struct
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from animtool.errors import InputError, OutputError

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
MAX_FILE_BYTES = 2 << 30  # 2 GiB: the GLB length field is 32-bit anyway
BUFFER_MEDIA_TYPES = ("application/octet-stream", "application/gltf-buffer")  # glTF 2.0, 3.6.1.1


# what a ContainerError can be: the animtool.validate rule codes it is reported under
ERROR_KINDS = ("GLB_INVALID", "JSON_INVALID", "JSON_TOO_COMPLEX", "URI_INVALID", "URI_REMOTE",
               "URI_OUTSIDE_FOLDER", "BUFFER_FILE_MISSING")


class ContainerError(InputError):
    """A problem of the container (GLB framing, JSON text) or of a URI.

    ``kind`` (one of :data:`ERROR_KINDS`) names it with the code :mod:`animtool.validate`
    reports it under. The loader raises it as any InputError;
    the validator turns it into an issue and goes on.
    """

    def __init__(self, message: str, pointer: str = "", kind: str = "GLB_INVALID") -> None:
        super().__init__(message, pointer)
        self.kind = kind


# ---------------------------------------------------------------------------- GLB and JSON
@dataclass(frozen=True)
class GlbChunks:
    """The chunks of a GLB as views into its bytes.

    ``notes`` are framing faults that do not stop reading (a length field that disagrees with
    the file size, a BIN chunk out of place): the loader ignores them, the validator reports
    them.
    """

    json: memoryview
    bin: memoryview | None
    notes: tuple[str, ...] = ()


def split_glb(data: bytes) -> GlbChunks:
    """The JSON and BIN chunks of a GLB 2.0 file (``data`` starts with :data:`GLB_MAGIC`).

    Raises :class:`ContainerError` (kind ``GLB_INVALID``, message without the file name) at the
    first fault that leaves no usable JSON chunk. A BIN chunk counts only as the second chunk;
    other chunk types are skipped.
    """
    if len(data) < 20:
        raise ContainerError(f"truncated GLB: expected at least 20 bytes, got {len(data)}")
    _magic, version, length = struct.unpack_from("<4sII", data, 0)
    if version != 2:
        raise ContainerError(f"expected GLB version 2, got {version}")
    if length > len(data):
        raise ContainerError(f"truncated GLB: header declares {length} bytes, file has "
                             f"{len(data)}")
    notes = []
    if length % 4 or length < len(data):
        notes.append(f"the header declares {length} bytes, the file has {len(data)}"
                     f"{' (not a multiple of 4)' if length % 4 else ''}")
    mem = memoryview(data)
    offset, index = 12, 0
    json_chunk: memoryview | None = None
    bin_chunk: memoryview | None = None
    while offset < length:
        if offset + 8 > length:
            raise ContainerError(f"truncated GLB: chunk {index} header at byte {offset}")
        chunk_len, chunk_type = struct.unpack_from("<II", data, offset)
        start = offset + 8
        if start + chunk_len > length:
            raise ContainerError(f"truncated GLB: chunk {index} declares {chunk_len} bytes at "
                                 f"byte {start}, only {length - start} remain")
        if index == 0:
            if chunk_type != CHUNK_JSON:
                raise ContainerError(f"expected the first GLB chunk to be JSON, got "
                                     f"0x{chunk_type:08X}")
            json_chunk = mem[start:start + chunk_len]
        elif chunk_type == CHUNK_BIN:
            if index == 1:
                bin_chunk = mem[start:start + chunk_len]
            else:
                notes.append(f"expected the BIN chunk second, found it as chunk {index}")
        offset = start + ((chunk_len + 3) & ~3)
        index += 1
    if json_chunk is None:
        raise ContainerError("GLB has no JSON chunk")
    return GlbChunks(json_chunk, bin_chunk, tuple(notes))


def decode_json(text: bytes, max_values: int | None = None) -> dict[str, Any]:
    """The glTF JSON object in ``text`` (UTF-8, a BOM tolerated; standard JSON only: no NaN or
    Infinity literals).

    Integer-valued numbers in the properties the glTF schema types as integers (``1.0`` for
    ``1``: JSON Schema counts both as integers) become Python ints (:func:`normalize_integers`).
    Raises :class:`ContainerError` (kind ``JSON_INVALID`` or ``JSON_TOO_COMPLEX``, message
    without the file name); ``max_values`` bounds the number of JSON values (about).
    """
    if max_values is not None:
        values = text.count(b",") + text.count(b"[") + text.count(b"{")
        if values > max_values:
            raise ContainerError(f"not a usable glTF file: expected at most {max_values} JSON "
                                 f"values, the text holds about {values}",
                                 kind="JSON_TOO_COMPLEX")
    try:
        doc = json.loads(text.decode("utf-8-sig"), parse_constant=_reject_constant)
    except RecursionError:
        raise ContainerError("not a usable glTF file: JSON nested too deeply (about 1000 "
                             "levels at most)", kind="JSON_TOO_COMPLEX") from None
    except UnicodeDecodeError as exc:
        raise ContainerError(f"not a glTF file: expected GLB or UTF-8 glTF JSON, invalid byte "
                             f"at position {exc.start}", kind="JSON_INVALID") from None
    except ValueError as exc:  # JSONDecodeError, NaN/Infinity, >4300-digit integers
        raise ContainerError(f"not a glTF file: expected GLB or glTF JSON ({_short(exc)})",
                             kind="JSON_INVALID") from None
    if not isinstance(doc, dict):
        raise ContainerError(f"not a glTF file: expected a JSON object at the top level, got "
                             f"{type(doc).__name__}", kind="JSON_INVALID")
    normalize_integers(doc)
    return doc


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")


def _short(exc: Exception, limit: int = 120) -> str:
    text = str(exc)
    return text if len(text) <= limit else text[:limit - 3] + "..."


# glTF 2.0 properties of type integer (and arrays or maps of integers), core and common
# extensions; "target" is a bufferView's integer or a channel's object (only numbers change)
_INTEGER_KEYS = frozenset((
    "buffer", "bufferView", "byteLength", "byteOffset", "byteStride", "camera", "children",
    "componentType", "count", "index", "indices", "input", "inverseBindMatrices", "joints",
    "magFilter", "material", "mesh", "minFilter", "mode", "node", "nodes", "output", "sampler",
    "scene", "skeleton", "skin", "source", "target", "texCoord", "wrapS", "wrapT",
))
_MAP_KEYS = frozenset(("attributes",))  # objects whose values are integers
_MAP_LIST_KEYS = frozenset(("targets",))  # arrays of such objects (morph targets)
_CONVERTED_KEYS = _INTEGER_KEYS | _MAP_KEYS | _MAP_LIST_KEYS


def normalize_integers(document: dict[str, Any]) -> None:
    """Turn integer-valued floats (``1.0``) into ints, in place, in the properties the glTF
    schema types as integers. JSON Schema (draft 2020-12, glTF's) counts ``1.0`` as an
    integer, and so does the Khronos validator; Python's ``json`` reads it as a float.
    ``extras`` are left as written. Iterative (any nesting depth the parser accepted); costs
    about as much as the JSON parse."""
    stack: list[Any] = [document]
    while stack:
        node = stack.pop()
        if type(node) is list:
            stack.extend(item for item in node if type(item) is dict or type(item) is list)
            continue
        for key in _CONVERTED_KEYS.intersection(node):
            node[key] = _integers(key, node[key])
        for key, value in node.items():
            if type(value) is dict:
                if key != "extras":
                    stack.append(value)
            elif type(value) is list and value and type(value[0]) in (dict, list):
                stack.append(value)  # arrays of numbers (min, matrix, weights) hold no index


def _integers(key: str, value: Any) -> Any:
    """``value`` of property ``key`` with its integer-valued floats as ints."""
    if key in _INTEGER_KEYS:
        if type(value) is float:
            return _as_int(value)
        if type(value) is list:
            return [_as_int(v) if type(v) is float else v for v in value]
    elif type(value) is dict:  # attributes
        return {k: _as_int(v) if type(v) is float else v for k, v in value.items()}
    elif type(value) is list:  # targets
        return [{k: _as_int(v) if type(v) is float else v for k, v in item.items()}
                if type(item) is dict else item for item in value]
    return value


def _as_int(value: float) -> int | float:
    """``value`` as an int when it is one exactly (|value| < 2^53), else unchanged."""
    return int(value) if value.is_integer() and abs(value) < 2.0 ** 53 else value


def parse_glb(data: bytes, source: str) -> tuple[dict[str, Any], bytes | None]:
    """Split a GLB into its JSON document and BIN chunk (``None`` when absent)."""
    try:
        chunks = split_glb(data)
    except ContainerError as exc:
        raise ContainerError(f"{source}: {exc.message}", kind=exc.kind) from None
    document = parse_json(bytes(chunks.json), source)
    return document, bytes(chunks.bin) if chunks.bin is not None else None


def parse_json(text: bytes, source: str) -> dict[str, Any]:
    """The glTF JSON object in ``text``; errors name ``source`` (see :func:`decode_json`)."""
    try:
        return decode_json(text)
    except ContainerError as exc:
        raise ContainerError(f"{source}: {exc.message}", kind=exc.kind) from None


def read_file(path: Path) -> bytes:
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise InputError(f"{path}: file too large ({size} bytes, limit {MAX_FILE_BYTES})")
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a .glb or .gltf file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None


# ---------------------------------------------------------------------------- URIs
def split_data_uri(uri: str, pointer: str) -> tuple[str, bytes]:
    """``(media type, bytes)`` of a ``data:`` URI (base64 only, as glTF requires).

    The media type is as written (lower-cased, parameters dropped); checking it against
    :data:`BUFFER_MEDIA_TYPES` is the caller's business (the loader reads any, the validator
    reports others). Raises :class:`ContainerError` (kind ``URI_INVALID``).
    """
    header, sep, payload = uri.partition(",")
    if not sep or not header.endswith(";base64"):
        raise ContainerError("Expected a base64 data URI ('data:<mime>;base64,...')", pointer,
                             kind="URI_INVALID")
    try:
        data = base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError):
        raise ContainerError("Data URI is not valid base64", pointer, kind="URI_INVALID") from None
    return data_uri_media_type(uri), data


def data_uri_media_type(uri: str) -> str:
    """The media type of a ``data:`` URI, lower-cased, without parameters (``""`` if none)."""
    header = uri.partition(",")[0]
    return header[len("data:"):].split(";", 1)[0].strip().lower()


def _quote(uri: str, limit: int = 120) -> str:
    """A URI for messages: repr, bounded length."""
    text = repr(uri)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def decode_data_uri(uri: str, pointer: str) -> bytes:
    """Bytes of a ``data:`` URI (base64 only, as glTF requires)."""
    return split_data_uri(uri, pointer)[1]


def uri_refusal(uri: str) -> str:
    """Why the URI rule refuses ``uri`` by its text alone (before any folder is looked at):
    ``URI_INVALID`` (a NUL byte), ``URI_REMOTE`` (a scheme other than ``file:``, a network
    path), ``URI_OUTSIDE_FOLDER`` (``file:``, an absolute path); ``""`` when it is a relative
    path (which may still climb out with ``..``: :func:`resolve_local_uri` checks that)."""
    decoded = unquote(uri)
    if "\x00" in decoded:
        return "URI_INVALID"
    scheme = decoded.split(":", 1)[0].lower() if ":" in decoded else ""
    if scheme and "/" not in scheme and len(scheme) > 1:
        return "URI_OUTSIDE_FOLDER" if scheme == "file" else "URI_REMOTE"
    if decoded.startswith(("//", "\\\\")):
        return "URI_REMOTE"
    if decoded.startswith(("/", "\\")):
        return "URI_OUTSIDE_FOLDER"
    return ""


def resolve_local_uri(uri: str, base_dir: Path | None, pointer: str) -> Path:
    """The file a relative URI names, refusing anything outside ``base_dir``.

    Absolute paths, URIs with a scheme (``http:``, ``file:``) and ``..`` escapes are rejected:
    animtool reads only what sits beside the asset. Raises :class:`ContainerError` whose
    ``kind`` says why: ``URI_INVALID`` (a NUL byte, an unusable path), ``URI_REMOTE`` (a scheme
    other than ``file:``, a network path), ``URI_OUTSIDE_FOLDER`` (``file:``, an absolute
    path, ``..``, a symlink out), ``BUFFER_FILE_MISSING`` (no folder: in-memory data).
    """
    decoded = unquote(uri)
    kind = uri_refusal(uri)
    if kind == "URI_INVALID":
        raise ContainerError(f"Refusing URI {_quote(uri)}: it contains a NUL byte", pointer,
                             kind="URI_INVALID")
    if kind:
        raise ContainerError(f"Refusing URI {_quote(uri)}: only relative paths inside the asset's "
                             "folder are read", pointer, kind=kind)
    if base_dir is None:
        raise ContainerError(f"Cannot resolve external URI {_quote(uri)} for in-memory data",
                             pointer, kind="BUFFER_FILE_MISSING")
    try:
        base = base_dir.resolve()
        target = (base / decoded).resolve()
    except (OSError, ValueError, RuntimeError):
        raise ContainerError(f"Refusing URI {_quote(uri)}: not a usable path", pointer,
                             kind="URI_INVALID") from None
    if target != base and base not in target.parents:
        raise ContainerError(f"Refusing URI {_quote(uri)}: it points outside the asset's folder",
                             pointer, kind="URI_OUTSIDE_FOLDER")
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(files: dict[Path, bytes]) -> None:
    """Write each file to a temporary sibling, then rename all into place.

    A failure before the renames leaves no partial output (temporary files are removed).
    Files get the usual permissions (0666 less the umask), not mkstemp's private 0600.
    """
    mode = 0o666 & ~_umask()
    for path in files:
        if path.is_dir():
            raise OutputError(f"Cannot write {path}: it is a directory")
        if not path.parent.is_dir():
            raise OutputError(f"Cannot write {path}: folder {path.parent} does not exist")
    temps: list[tuple[Path, Path]] = []
    try:
        for path, data in files.items():
            if not path.parent.is_dir():
                raise OutputError(f"Cannot write {path}: folder {path.parent} does not exist")
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            temps.append((Path(tmp), path))
            os.fchmod(fd, mode)
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
        _replace_all(temps)
        temps.clear()
    except OSError as exc:
        raise OutputError(f"Cannot write {path}: {exc.strerror or exc}") from None
    finally:
        for tmp, _ in temps:
            tmp.unlink(missing_ok=True)


def _replace_all(temps: list[tuple[Path, Path]]) -> None:
    """Rename every temporary file into place, all or nothing.

    One rename is atomic by itself. With several, existing targets are first moved aside; if a
    rename fails, the files already placed are removed and the old ones restored.
    """
    backups: list[tuple[Path, Path]] = []
    placed: list[Path] = []
    try:
        for _, path in temps if len(temps) > 1 else ():
            if path.exists():
                backup = path.with_name(f".{path.name}.{os.getpid()}.bak")
                os.replace(path, backup)
                backups.append((backup, path))
        for tmp, path in temps:
            os.replace(tmp, path)
            placed.append(path)
    except OSError:
        for path in placed:
            path.unlink(missing_ok=True)
        for backup, path in backups:
            os.replace(backup, path)
        raise
    for backup, _ in backups:
        backup.unlink(missing_ok=True)


def glb_bytes(document: dict[str, Any], binary: bytes | None) -> bytes:
    """Assemble a GLB: JSON chunk padded with spaces, BIN chunk padded with zeros."""
    text = json.dumps(document, separators=(",", ":"), ensure_ascii=False).encode("utf-8")
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), CHUNK_JSON) + text
    if binary is not None:
        binary = binary + b"\0" * (-len(binary) % 4)
        chunks += struct.pack("<II", len(binary), CHUNK_BIN) + binary
    return struct.pack("<4sII", GLB_MAGIC, 2, 12 + len(chunks)) + chunks


def gltf_json_bytes(document: dict[str, Any]) -> bytes:
    return (json.dumps(document, indent=2, ensure_ascii=False) + "\n").encode("utf-8")
