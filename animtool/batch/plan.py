"""The plan of a batch: inputs (files, directories, globs, URLs) to checked jobs with outputs."""

from __future__ import annotations

import glob
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from animtool.errors import UsageError
from animtool.io import fsspec_paths as fsp
from animtool.io.anyformat import SUFFIXES
from animtool.pipeline import output_files

_GLOB_CHARS = frozenset("*?[")


@dataclass(frozen=True)
class Job:
    """One file of a batch: ``input``/``output`` as shown, ``src``/``dst`` absolute (a URL
    stays the URL)."""

    index: int
    input: str
    output: str
    src: str
    dst: str


def cpu_count() -> int:
    """CPUs this process may run on (the default ``--jobs``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


def _inside(path: str, root: str) -> bool:
    return path == root or path.startswith(root.rstrip(os.sep) + os.sep)


def _walk(root: str, exclude: str) -> list[str]:
    """Supported files under ``root``, sorted, not following symlinked directories."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        dirnames[:] = sorted(d for d in dirnames
                             if not _inside(os.path.realpath(os.path.join(dirpath, d)), exclude))
        out += [os.path.join(dirpath, n) for n in sorted(filenames)
                if n.lower().endswith(SUFFIXES) and not n.startswith(".")]
    return out


def _glob_base(pattern: str, posix: bool = False) -> str:
    """The directory part of a glob before its first wildcard (``lib`` for ``lib/**/*.glb``);
    ``posix``: ``/``-separated whatever the OS (a path on a URL's filesystem)."""
    flavor = PurePosixPath if posix else Path
    parts = flavor(pattern).parts
    fixed = []
    for part in parts[:-1]:
        if _GLOB_CHARS & set(part):
            break
        fixed.append(part)
    return str(flavor(*fixed)) if fixed else "."


def expand_inputs(inputs: Iterable[str | Path], out_dir: str | Path) -> list[tuple[str, str]]:
    """``(path, relative output path)`` for INPUTS: files, directories and globs.

    Files under ``out_dir`` are left out of directories and globs. The same file named twice
    is taken once. UsageError for an argument that names nothing. URL arguments give URLs
    (:func:`animtool.io.fsspec_paths.expand`).
    """
    out_dir = str(out_dir)
    out_url = fsp.is_url(out_dir)
    out_local = fsp.local_path(out_dir) if out_url else out_dir
    out_real = os.path.realpath(out_local) if out_local is not None else "\0"  # "\0": no path
    out_key = fsp.key(out_dir) if out_url else os.path.normcase(out_real)
    found: list[tuple[str, str]] = []
    for arg in map(str, inputs):
        if fsp.is_url(arg):
            urls, named = fsp.expand(arg, out_key, SUFFIXES, _GLOB_CHARS,
                                      lambda p: _glob_base(p, posix=True))
            if not named:
                raise UsageError(f"no files match {arg!r}" if _GLOB_CHARS & set(arg) else
                                 f"no such file or directory: {arg!r}")
            found += urls
            continue
        if os.path.lexists(arg):
            matches, base = [arg], None
        elif _GLOB_CHARS & set(arg):
            matches = sorted(glob.glob(arg, recursive=True))
            if not matches:
                raise UsageError(f"no files match {arg!r}")
            base = _glob_base(arg)
        else:
            raise UsageError(f"no such file or directory: {arg!r}")
        for m in matches:
            if os.path.isdir(m):
                if os.path.islink(m) and base is None:
                    raise UsageError(f"{m!r} is a symlink to a directory; name its target")
                if os.path.islink(m):
                    continue
                files = _walk(m, out_real)
                if not files and base is None:
                    raise UsageError(f"no .glb, .gltf or .bvh files under {m!r}")
                root = m if base is None else base
                found += [(f, os.path.relpath(f, root)) for f in files]
            elif base is not None:
                if not m.lower().endswith(SUFFIXES) or _inside(os.path.realpath(m), out_real):
                    continue
                found.append((m, os.path.relpath(m, base)))
            else:
                found.append((m, os.path.basename(m)))
    seen: set[str] = set()
    unique = []
    for path, rel in found:
        key = fsp.key(path) if fsp.is_url(path) else os.path.realpath(path)
        if key not in seen:
            seen.add(key)
            unique.append((path, rel))
    if not unique:
        raise UsageError("no .glb, .gltf or .bvh files to process")
    return unique


def output_name(rel: str) -> str:
    """The output's relative path: the input's, with ``.glb`` for anything but glTF."""
    path = Path(rel)
    return str(path if path.suffix.lower() in (".glb", ".gltf") else path.with_suffix(".glb"))


def location_key(location: str) -> str:
    """What two names of one file share: the real path, or the URL as fsspec spells it."""
    return (fsp.key(location) if fsp.is_url(location) else
            os.path.normcase(os.path.realpath(location)))


def written_files(dst: str) -> list[str]:
    """The files an output writes (``.gltf`` also writes a ``.bin`` beside it)."""
    if not fsp.is_url(dst):
        return [str(f) for f in output_files(Path(dst))]
    stem, dot, suffix = dst.rpartition(".")
    return [dst, f"{stem}.bin"] if dot and suffix.lower() == "gltf" else [dst]


def require_urls(inputs: Iterable[str | Path], out_dir: str | Path) -> None:
    """One-line UsageError when a URL among ``inputs`` or ``out_dir`` cannot be opened here
    (fsspec or the protocol's package not installed)."""
    for location in (*map(str, inputs), str(out_dir)):
        if fsp.is_url(location):
            fsp.require(location)


def plan(inputs: Iterable[str | Path], out_dir: str | Path) -> list[Job]:
    """The jobs of a batch, checked: no two inputs share an output, no output is an input."""
    inputs = list(inputs)
    require_urls(inputs, out_dir)
    pairs = expand_inputs(inputs, out_dir)
    jobs = []
    for i, (path, rel) in enumerate(pairs):
        if fsp.is_url(str(out_dir)):
            dst = fsp.join(str(out_dir), output_name(rel))
            absolute = dst
        else:
            dst = str(Path(out_dir) / output_name(rel))
            absolute = os.path.abspath(dst)
        jobs.append(Job(i, path, dst, path if fsp.is_url(path) else os.path.abspath(path),
                        absolute))
    owners: dict[str, Job] = {}
    clashes = []
    for job in jobs:
        for f in written_files(job.dst):
            key = location_key(f)
            if key in owners:
                clashes.append(f"{owners[key].input} and {job.input} -> {f}")
            owners[key] = job
    if clashes:
        more = f" (and {len(clashes) - 3} more)" if len(clashes) > 3 else ""
        raise UsageError(f"two inputs would write the same output: {'; '.join(clashes[:3])}"
                         f"{more}; rename one or run them into different --out-dir")
    sources = {location_key(j.src): j for j in jobs}
    over = [(sources[k], owners[k]) for k in owners if k in sources]
    if over:
        src, job = over[0]
        raise UsageError(f"refusing to overwrite the input {src.input} (the output of "
                         f"{job.input}); choose an --out-dir outside the inputs")
    return jobs
