"""fsspec URLs (``s3://``, ``gs://``, ``memory://``, ``file:///`` ...) as batch inputs and outputs.

Anything of the form ``PROTOCOL://...`` (or an fsspec chain such as ``simplecache::s3://...``) is
a URL; everything else is a local path and never comes here. fsspec is an optional dependency
(the ``animtool[dask]`` extra); :func:`require` fails with one line naming what to install, when
fsspec or the protocol's own package (``s3fs``, ``gcsfs``, ``adlfs`` ...) is missing.

**Reading** (:func:`load_url`): the file's bytes are read through fsspec (bounded by
:data:`animtool.io.container.MAX_FILE_BYTES`). For glTF, the external URIs of its buffers and
images are resolved against the input URL's folder by the same rule as local files
(:func:`animtool.io.container.resolve_local_uri`: relative paths inside the folder only; no
scheme, no absolute path, no ``..`` escape; nothing from ``http(s)`` or any other network URI is
fetched) and fetched through the same filesystem into a private temporary folder, from which
:func:`animtool.io.gltf.load_bytes` loads them as it would beside a local file; so the asset,
and the bytes written from it, are the local ones. A URI the rule refuses is not fetched and the
loader reports it as it does for a local file; ``data:`` URIs work as usual. ``.bvh`` and ``.fbx``
are read into a temporary local file of the same name and loaded by their usual loaders. Error
messages name the URL, never the temporary folder.

**Writing** (:func:`write_url`): all-or-nothing per file, as far as the filesystem allows. Object
stores (S3, GCS, Azure, OSS, and fsspec's ``memory``), where an object only appears once its
upload is complete, get one put of the final name with the complete bytes. Other filesystems
(local ``file://``, SFTP, HDFS, ...) get the bytes under a hidden temporary name beside the
target (``.NAME.<random>.tmp``), then ``fs.mv`` onto it. A ``.gltf`` output and its ``.bin`` are
both written, the ``.bin`` first, so a ``.gltf`` never names a ``.bin`` that is not there yet.
"""

from __future__ import annotations

import importlib.util
import os
import posixpath
import re
import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import unquote

from animtool.core.asset import Asset
from animtool.errors import AnimtoolError, InputError, OutputError, UsageError
from animtool.io import container

if TYPE_CHECKING:
    from fsspec import AbstractFileSystem

FSSPEC_HINT = "install fsspec: pip install 'animtool[dask]' (or pip install fsspec)"
# PROTOCOL:// with optional fsspec chain prefixes (``simplecache::``); group 1: the last protocol
_URL = re.compile(r"^(?:[A-Za-z][A-Za-z0-9+.\-]*::)*([A-Za-z][A-Za-z0-9+.\-]*)://")
# stores where an object appears whole once its single upload completes (no rename there anyway)
DIRECT_PUT = frozenset({"s3", "s3a", "gs", "gcs", "abfs", "abfss", "az", "adl", "oss", "r2",
                        "memory"})


def is_url(location: str | os.PathLike[str]) -> bool:
    """Whether ``location`` is an fsspec URL (``PROTOCOL://...``) rather than a local path."""
    return isinstance(location, str) and _URL.match(location) is not None


def protocols(url: str) -> list[str]:
    """Every protocol of ``url``, chain members included (``simplecache::s3://b`` -> both)."""
    head = url[:_URL.match(url).end() - 3]  # type: ignore[union-attr]
    return head.split("::")


def require(url: str) -> None:
    """One-line :class:`UsageError` unless fsspec and ``url``'s protocol packages are installed."""
    if importlib.util.find_spec("fsspec") is None:
        raise UsageError(f"{url}: URLs need fsspec; {FSSPEC_HINT}")
    import fsspec
    from fsspec.registry import known_implementations

    for proto in protocols(url):
        try:
            fsspec.get_filesystem_class(proto)
        except ValueError:
            raise UsageError(f"{url}: unknown URL protocol {proto + '://'!r} (fsspec has no "
                             "filesystem for it)") from None
        except ImportError as exc:
            package = known_implementations.get(proto, {}).get("class", "").split(".")[0]
            if package and package != "fsspec":
                raise UsageError(f"{url}: {proto}:// URLs need the {package} package: pip "
                                 f"install {package}") from None
            raise UsageError(f"{url}: {proto}:// URLs need a package that is not installed: "
                             f"{str(exc).strip().splitlines()[0]}") from None


def filesystem(url: str) -> tuple[AbstractFileSystem, str]:
    """The fsspec filesystem of ``url`` and the path on it (without the protocol)."""
    from fsspec.core import url_to_fs

    return url_to_fs(url)


def prefix(url: str) -> str:
    """What precedes the path in ``url`` (``s3://``, ``simplecache::s3://``, ``memory://``)."""
    return url[:_URL.match(url).end()]  # type: ignore[union-attr]


def join(url: str, rel: str) -> str:
    """``rel`` (a relative path, ``/`` or the OS separator) under the folder URL ``url``."""
    _, path = filesystem(url)
    return prefix(url) + posixpath.join(path.rstrip("/"), Path(rel).as_posix())


def local_path(location: str) -> str | None:
    """The local path a ``file://`` URL names (``None`` for other URLs)."""
    fs, path = filesystem(location)
    return path if _is_local(fs) else None


def _is_local(fs: AbstractFileSystem) -> bool:
    from fsspec.implementations.local import LocalFileSystem

    return isinstance(fs, LocalFileSystem)


def key(location: str) -> str:
    """A name to compare locations by: the real local path for ``file://`` (so it matches the
    same file named as a local path), else the URL with fsspec's own spelling of protocol."""
    fs, path = filesystem(location)
    if _is_local(fs):
        return os.path.normcase(os.path.realpath(path))
    return fs.unstrip_protocol(path.rstrip("/"))


def inside(location_key: str, root_key: str) -> bool:
    """Whether the key ``location_key`` is ``root_key`` or under it."""
    sep = os.sep if not is_url(root_key) else "/"
    return location_key == root_key or location_key.startswith(root_key.rstrip(sep) + sep)


def walk_order(rel: str) -> tuple[tuple[int, str], ...]:
    """A sort key giving ``os.walk``'s top-down order (a folder's files before its subfolders,
    each sorted), so URL inputs are listed in the order local ones are."""
    parts = rel.split("/")
    return (*((1, p) for p in parts[:-1]), (0, parts[-1]))


def expand(arg: str, out_key: str, suffixes: tuple[str, ...], glob_chars: frozenset[str],
           glob_base: Any) -> tuple[list[tuple[str, str]], bool]:
    """``(URL, relative output path)`` for one URL argument: a file, a folder or a glob.

    Folders are listed with ``fs.find``, globs with ``fs.glob`` (``**`` included); hidden files
    and files under ``out_key`` are left out, as for local inputs. Returns the pairs and whether
    ``arg`` named something. UsageError for a folder with no supported file.
    """
    fs, path = filesystem(arg)
    head = prefix(arg)
    try:
        if glob_chars & set(path):
            base = glob_base(path)
            infos = fs.glob(path, detail=True)
            named = bool(infos)
        elif fs.isdir(path):
            base, infos, named = path, {path: {"type": "directory"}}, True
        elif fs.isfile(path):
            return [(arg, posixpath.basename(path.rstrip("/")))], True
        else:
            return [], False
    except OSError as exc:
        raise UsageError(f"cannot list {arg}: {exc}") from None
    found: list[tuple[str, str]] = []
    for match, info in sorted(infos.items()):
        if info.get("type") == "directory":
            # as the local walk, which never enters a subfolder inside the output folder
            files = sorted((p for p in fs.find(match) if _wanted(p, suffixes) and not (
                posixpath.dirname(p) != match.rstrip("/")
                and inside(key(head + posixpath.dirname(p)), out_key))),
                key=lambda p, m=match: walk_order(posixpath.relpath(p, m)))
            if not files and match == path:
                raise UsageError(f"no .glb, .gltf or .bvh files under {arg!r}")
        else:
            files = ([match] if _wanted(match, suffixes) and not inside(key(head + match),
                                                                         out_key) else [])
        found += [(head + f, posixpath.relpath(f, base)) for f in files]
    return found, named


def _wanted(path: str, suffixes: tuple[str, ...]) -> bool:
    name = posixpath.basename(path)
    return name.lower().endswith(suffixes) and not name.startswith(".")


def exists(url: str) -> bool:
    fs, path = filesystem(url)
    return bool(fs.exists(path))


def size(url: str) -> int:
    """Bytes of the file at ``url`` (0 when it cannot be asked)."""
    fs, path = filesystem(url)
    try:
        return int(fs.size(path) or 0)
    except (OSError, ValueError):
        return 0


def makedirs(url: str) -> None:
    """Create the folder ``url`` where folders exist (not on object stores, where ``makedirs``
    could create a bucket and folders are only key prefixes)."""
    fs, path = filesystem(url)
    if not set(protocols(url)) & DIRECT_PUT:
        fs.makedirs(path, exist_ok=True)


# ---------------------------------------------------------------------------- reading
def _read(fs: AbstractFileSystem, path: str, url: str) -> bytes:
    try:
        n = fs.size(path)
        if n is not None and n > container.MAX_FILE_BYTES:
            raise InputError(f"{url}: file too large ({n} bytes, limit "
                             f"{container.MAX_FILE_BYTES})")
        return bytes(fs.cat_file(path))
    except FileNotFoundError:
        raise InputError(f"{url}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{url}: is a directory, expected a .glb or .gltf file") from None
    except OSError as exc:
        raise InputError(f"{url}: cannot read ({exc})") from None


def resolve_uri(uri: str) -> str | None:
    """The relative path (``/``-separated) a glTF URI names inside the asset's folder, or
    ``None`` when :func:`~animtool.io.container.resolve_local_uri`'s rule refuses it (a scheme
    such as ``http:``, an absolute path, a NUL byte, a ``..`` that leaves the folder)."""
    if container.uri_refusal(uri):
        return None
    decoded = unquote(uri)
    rel = posixpath.normpath(decoded)
    return None if rel == ".." or rel.startswith("../") else rel


def _external_uris(document: dict[str, Any]) -> set[str]:
    """The relative paths named by the buffers' and the images' external URIs that may be read
    (the loader and the writer look at nothing else beside the file)."""
    items = [i for key in ("buffers", "images") if isinstance(document.get(key), list)
             for i in document[key] if isinstance(i, dict)]
    uris = [i.get("uri") for i in items]
    return {r for u in uris if isinstance(u, str) and not u.startswith("data:")
            and (r := resolve_uri(u)) is not None}


def _relabel(exc: AnimtoolError, workdir: Path, remote: str) -> AnimtoolError:
    """``exc`` with the temporary folder ``workdir`` in its message replaced by ``remote``."""
    for local in {str(workdir.resolve()), str(workdir)}:
        exc.message = exc.message.replace(local, remote)
    exc.args = (exc.message,)
    return exc


@dataclass
class UrlInput:
    """An asset read from a URL: the URLs it came from (the file, its buffers) and their bytes."""

    asset: Asset
    sources: list[str]
    bytes_in: int


def load_url(url: str, workdir: Path) -> UrlInput:
    """Load the asset at ``url`` (see the module docstring); ``workdir``: an empty private
    folder that must outlive the asset's use. Raises :class:`InputError` for unreadable input."""
    from animtool.io.anyformat import input_kind, load_any
    from animtool.io.gltf import load_bytes

    fs, path = filesystem(url)
    data = _read(fs, path, url)
    name = posixpath.basename(path) or "input"
    folder = posixpath.dirname(path)
    folder_url = prefix(url) + folder
    local = workdir / name
    workdir.mkdir(parents=True, exist_ok=True)
    if Path(name).suffix.lower() not in (".glb", ".gltf"):
        local.write_bytes(data)  # a BVH or FBX loader reads files; sniffed like a local one
        if input_kind(local) != "gltf":
            try:
                asset = load_any(local)
            except AnimtoolError as exc:
                raise _relabel(exc, workdir, folder_url) from None
            return UrlInput(asset, [url], len(data))
        local.unlink()
    if data[:4] == container.GLB_MAGIC:
        document, _ = container.parse_glb(data, url)
    else:
        document = container.parse_json(data, url)
    # one by one: fs.cat on a list would take a "[" in a file name for a glob
    for rel in sorted(_external_uris(document)):
        blob = _fetch(fs, folder, rel, f"{folder_url}/{rel}")
        if blob is not None:
            target = workdir / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(blob)
    try:
        asset = load_bytes(data, source_name=url, base_dir=workdir)
    except AnimtoolError as exc:
        raise _relabel(exc, workdir, folder_url) from None
    files = getattr(asset.source, "buffer_files", None) or []
    root = workdir.resolve()
    sources = [url, *(folder_url + "/" + p.relative_to(root).as_posix() for p in files)]
    return UrlInput(asset, sources, len(data) + sum(p.stat().st_size for p in files))


def _fetch(fs: AbstractFileSystem, folder: str, rel: str, url: str) -> bytes | None:
    """The bytes of ``rel`` in the input's ``folder``, or ``None`` when there is none (the loader
    then reports a missing buffer, and the writer keeps a missing image's URI, as for local
    files). On a local filesystem (``file://``), a symlink that leads out of the folder counts as
    none, as :func:`~animtool.io.container.resolve_local_uri` refuses it."""
    path = posixpath.join(folder, rel)
    if _is_local(fs):
        real = os.path.realpath(folder)
        if not inside(os.path.realpath(path), real):
            return None
    try:
        if fs.info(path).get("type") == "directory":
            return None
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise InputError(f"{url}: cannot read ({exc})") from None
    return _read(fs, path, url)


# ---------------------------------------------------------------------------- writing
def write_url(files: Mapping[str, bytes]) -> None:
    """Write each ``URL -> bytes`` of ``files`` whole and in order (see the module docstring);
    the URLs are on one filesystem. Raises :class:`OutputError` when the filesystem refuses;
    temporary names are removed.
    """
    temps: list[tuple[str, str]] = []
    url = ""
    fs: AbstractFileSystem | None = None
    try:
        for url, data in files.items():
            fs, path = filesystem(url)
            if set(protocols(url)) & DIRECT_PUT:
                fs.pipe_file(path, data)  # the object appears once complete
                continue
            parent, name = posixpath.split(path)
            fs.makedirs(parent, exist_ok=True)
            tmp = posixpath.join(parent, f".{name}.{uuid.uuid4().hex[:12]}.tmp")
            temps.append((tmp, path))
            fs.pipe_file(tmp, data)
        while temps and fs is not None:
            tmp, path = temps[0]
            url = fs.unstrip_protocol(path)
            fs.mv(tmp, path)
            temps.pop(0)
    except OSError as exc:
        raise OutputError(f"Cannot write {url}: {exc.strerror or exc}") from None
    finally:
        for tmp, _ in temps:
            try:
                fs.rm_file(tmp)  # type: ignore[union-attr]
            except OSError:
                pass
