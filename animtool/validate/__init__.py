"""Asset validation: rules over a glTF document and its decoded data -> ``list[Issue]``.

The validator works on the raw JSON and on the bytes it decodes itself, never on a loaded
:class:`~animtool.core.asset.Asset`, so it reports every problem the loader would refuse
instead of stopping at the first one, and it never raises on bad input. Checks run in stages:

1. container: the file is a regular file, GLB framing, JSON syntax, JSON size and depth;
2. structure: types, indices, buffers and URIs, buffer views, accessor bounds, the node tree,
   skins, animation samplers and channels (everything the loader depends on);
3. data: accessors that passed stage 2 are decoded (within a memory budget) and checked:
   NaN/Inf, key times, quaternions, inverse bind matrices;
4. animation semantics on what decoded: hemisphere flips, constant tracks, zero-length and
   unnamed clips, bind poses and clips that blow the rig up.

Every rule has a stable code, a severity (Khronos numbering: 0 error, 1 warning, 2 info,
3 hint) and a one-line fix hint (:data:`RULES`). Codes reuse the Khronos glTF-Validator's name
where a Khronos check means the same thing.

Reading is bounded and local: declared sizes are checked before any allocation, decoded data is
capped at :attr:`Limits.decode_budget`, URIs resolve only inside the asset's folder (anything
else is reported and never opened), nothing is fetched from the network.

Tolerances: a rotation output is non-unit when ``|len - 1| > 0.00769`` (the Khronos
validator's threshold, loose enough for normalized BYTE rotations); a pose "explodes" when the

The package: :mod:`~animtool.validate.rules` (codes, severities, hints),
:mod:`~animtool.validate.config` (limits, user config), :mod:`~animtool.validate.state` (the
state the stages share), one module per stage, and :mod:`~animtool.validate.stages` (the
stages in order).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from animtool.validate import stages
from animtool.validate.config import (
    CONFIG_KEYS,
    DEFAULT_LIMITS,
    Config,
    Limits,
    cap_issues,
    check_codes,
    counts,
    load_config,
)
from animtool.validate.rules import (
    CONSTANT_RELATIVE,
    ERROR,
    HINT,
    IBM_SINGULAR_RATIO,
    INFO,
    ROTATION_UNIT_TOLERANCE,
    ROTATION_ZERO_LENGTH,
    RULES,
    SEVERITY_BY_NAME,
    SEVERITY_NAMES,
    WARNING,
    Issue,
    Rule,
    severity_name,
)
from animtool.validate.state import State

__all__ = [
    "CONFIG_KEYS", "CONSTANT_RELATIVE", "DEFAULT_LIMITS", "ERROR", "HINT", "IBM_SINGULAR_RATIO",
    "INFO", "ROTATION_UNIT_TOLERANCE", "ROTATION_ZERO_LENGTH", "RULES", "SEVERITY_BY_NAME",
    "SEVERITY_NAMES", "WARNING", "Config", "Issue", "Limits", "Rule", "cap_issues",
    "check_codes", "counts", "load_config", "severity_name", "validate_asset", "validate_bytes",
    "validate_file",
]


def _run(state: State) -> list[Issue]:
    try:
        stages.run(state)
    except Exception as exc:  # a validator bug must not hide the other files' results
        state.internal_error(exc)
    return state.issues


def validate_file(path: str | os.PathLike[str], limits: Limits = DEFAULT_LIMITS) -> list[Issue]:
    """Validate one ``.glb``/``.gltf`` file. Never raises on bad input: problems are Issues."""
    path = Path(path)
    return _run(State(str(path), path.parent, limits, path=path))


def validate_bytes(data: bytes, source: str = "<bytes>", base_dir: Path | None = None,
                   limits: Limits = DEFAULT_LIMITS) -> list[Issue]:
    """Validate GLB or glTF bytes; external URIs resolve inside ``base_dir`` only."""
    return _run(State(source, base_dir, limits, data=data, total_read=len(data)))


def validate_asset(asset: Any, limits: Limits = DEFAULT_LIMITS) -> list[Issue]:
    """Validate a loaded Asset's source document and buffers (no file is read again)."""
    src = asset.source
    return _run(State(str(src.path) if src.path else "<asset>", src.base_dir, limits,
                      doc=src.document, kind=src.container, preloaded=list(src.buffers),
                      total_read=sum(len(b) for b in src.buffers if b is not None)))
