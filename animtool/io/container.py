"""Reading and writing the glTF containers: GLB chunks, JSON text, buffer URIs.

Reading is bounded and local: declared lengths are checked against the real bytes, and URIs are
resolved only inside the asset's own folder. Nothing is fetched from the network.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
import struct
import tempfile
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from animtool.errors import InputError, OutputError

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
MAX_FILE_BYTES = 2 << 30  # 2 GiB: the GLB length field is 32-bit anyway


def parse_glb(data: bytes, source: str) -> tuple[dict[str, Any], bytes | None]:
    """Split a GLB into its JSON document and BIN chunk (``None`` when absent)."""
    if len(data) < 20:
        raise InputError(f"{source}: truncated GLB: expected at least 20 bytes, got {len(data)}")
    _magic, version, length = struct.unpack_from("<4sII", data, 0)
    if version != 2:
        raise InputError(f"{source}: expected GLB version 2, got {version}")
    if length > len(data):
        raise InputError(
            f"{source}: truncated GLB: header declares {length} bytes, file has {len(data)}"
        )
    offset = 12
    document: dict[str, Any] | None = None
    bin_chunk: bytes | None = None
    index = 0
    while offset < length:
        if offset + 8 > length:
            raise InputError(f"{source}: truncated GLB: chunk {index} header at byte {offset}")
        chunk_len, chunk_type = struct.unpack_from("<II", data, offset)
        start = offset + 8
        if start + chunk_len > length:
            raise InputError(
                f"{source}: truncated GLB: chunk {index} declares {chunk_len} bytes at byte "
                f"{start}, only {length - start} remain"
            )
        body = data[start:start + chunk_len]
        if index == 0:
            if chunk_type != CHUNK_JSON:
                raise InputError(f"{source}: expected the first GLB chunk to be JSON, got "
                                 f"0x{chunk_type:08X}")
            document = parse_json(body, source)
        elif index == 1 and chunk_type == CHUNK_BIN:
            bin_chunk = body
        offset = start + ((chunk_len + 3) & ~3)
        index += 1
    if document is None:
        raise InputError(f"{source}: GLB has no JSON chunk")
    return document, bin_chunk


def parse_json(text: bytes, source: str) -> dict[str, Any]:
    try:
        doc = json.loads(text.decode("utf-8-sig"))
    except RecursionError:
        raise InputError(f"{source}: not a usable glTF file: JSON nested too deeply") from None
    except (UnicodeDecodeError, ValueError) as exc:  # JSONDecodeError, >4300-digit integers
        raise InputError(f"{source}: not a glTF file: expected GLB or glTF JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{source}: not a glTF file: expected a JSON object at the top level")
    return doc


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


def decode_data_uri(uri: str, pointer: str) -> bytes:
    """Bytes of a ``data:`` URI (base64 only, as glTF requires)."""
    header, sep, payload = uri.partition(",")
    if not sep or not header.endswith(";base64"):
        raise InputError("Expected a base64 data URI ('data:<mime>;base64,...')", pointer)
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError):
        raise InputError("Data URI is not valid base64", pointer) from None


def resolve_local_uri(uri: str, base_dir: Path | None, pointer: str) -> Path:
    """The file a relative URI names, refusing anything outside ``base_dir``.

    Absolute paths, URIs with a scheme (``http:``, ``file:``) and ``..`` escapes are rejected:
    animtool reads only what sits beside the asset.
    """
    if base_dir is None:
        raise InputError(f"Cannot resolve external URI {uri!r} for in-memory data", pointer)
    decoded = unquote(uri)
    if "\x00" in decoded:
        raise InputError(f"Refusing URI {uri!r}: it contains a NUL byte", pointer)
    scheme = decoded.split(":", 1)[0] if ":" in decoded else ""
    if (scheme and "/" not in scheme and len(scheme) > 1) or decoded.startswith(("/", "\\")):
        raise InputError(f"Refusing URI {uri!r}: only relative paths inside the asset's folder "
                         "are read", pointer)
    try:
        base = base_dir.resolve()
        target = (base / decoded).resolve()
    except (OSError, ValueError, RuntimeError):
        raise InputError(f"Refusing URI {uri!r}: not a usable path", pointer) from None
    if target != base and base not in target.parents:
        raise InputError(f"Refusing URI {uri!r}: it points outside the asset's folder", pointer)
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
