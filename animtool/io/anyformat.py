"""Load any supported input by its extension: ``.glb``/``.gltf`` (glTF), ``.bvh`` or ``.fbx``.

``load_any`` is what commands call on their input so that every pass and ``info`` accept
motion capture directly. BVH options (``scale``, ``units``, ``up``, ``fps``) are rejected for
glTF input rather than ignored; ``None`` means "not given". ``.fbx`` goes to
:func:`animtool.io.fbx.load_fbx` (the ``ufbx`` package, extra ``animtool[fbx]``), which takes
the same options. A file with another extension is sniffed: text starting with
``HIERARCHY`` is read as BVH, anything else goes to the glTF reader (which names the problem).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from animtool.core.asset import Asset
from animtool.errors import UsageError

BVH_SUFFIXES = (".bvh",)
FBX_SUFFIXES = (".fbx",)
GLTF_SUFFIXES = (".glb", ".gltf")
SUFFIXES = GLTF_SUFFIXES + BVH_SUFFIXES + FBX_SUFFIXES
_BVH_OPTIONS = ("scale", "units", "up", "fps", "mesh")
_FBX_OPTIONS = (*_BVH_OPTIONS, "max_influences")


def input_kind(path: str | Path) -> str:
    """``"bvh"``, ``"gltf"`` or ``"fbx"`` for ``path``, by extension, else by its first bytes."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in BVH_SUFFIXES:
        return "bvh"
    if suffix in GLTF_SUFFIXES:
        return "gltf"
    if suffix in FBX_SUFFIXES:
        return "fbx"
    try:
        with path.open("rb") as fh:
            head = fh.read(64)
    except OSError:
        return "gltf"  # the glTF reader reports the missing or unreadable file
    return "bvh" if head.lstrip(b"\xef\xbb\xbf \t\r\n").upper().startswith(b"HIERARCHY") else "gltf"


def load_any(path: str | Path, *, log: Callable[[str], None] | None = None,
             **options: Any) -> Asset:
    """Load ``path`` as an Asset, whatever its format (see the module docstring).

    Args:
        path: a ``.glb``, ``.gltf``, ``.bvh`` or ``.fbx`` file.
        log: for BVH and FBX, called with a one-line summary of the import (units chosen, height).
        options: BVH import options, passed to :func:`animtool.io.bvh.load_bvh`: ``scale``
            (m per file unit), ``units`` (``auto``, ``m``, ``cm``, ``mm``, ``in``, ``cmu``),
            ``up`` (``y`` or ``z``), ``fps`` (Hz), ``mesh`` (bool). ``None`` values count as
            not given. FBX takes the same options, with ``units`` in ``auto`` (the file's
            unit), ``m``, ``cm``, ``mm``, ``in``, and ``max_influences`` (4 or 8 joints per
            mesh vertex).

    Raises :class:`InputError` for unreadable input (exit code 2) and :class:`UsageError` for
    options that do not apply.
    """
    given = {k: v for k, v in options.items() if v is not None}
    unknown = sorted(set(given) - set(_FBX_OPTIONS))
    if unknown:
        raise UsageError(f"Unknown load option(s) {', '.join(unknown)}; expected "
                         f"{', '.join(_FBX_OPTIONS)}")
    kind = input_kind(path)
    if kind != "fbx" and "max_influences" in given:
        raise UsageError(f"--max-influences applies to FBX input only; {Path(path).name} is "
                         f"not FBX")
    if kind == "bvh":
        from animtool.io.bvh import load_bvh

        return load_bvh(path, log=log, **given)
    if kind == "fbx":
        from animtool.io.fbx import load_fbx

        return load_fbx(path, log=log, **given)
    if given:
        names = ", ".join(f"--{k}" for k in sorted(given))
        raise UsageError(f"{names} appl{'ies' if len(given) == 1 else 'y'} to BVH input only; "
                         f"{Path(path).name} is glTF")
    from animtool.io.gltf import load

    return load(path)
