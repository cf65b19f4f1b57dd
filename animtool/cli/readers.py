"""Files that a pass option names on the command line, read into the value a pipeline writes
inline (an option's ``cli_parse``: ``"animtool.cli.readers:json_file"``).

Each reader is ``reader(text, where) -> data``: ``text`` is the path the user gave, ``where``
how the error names the option (``look-at: --target-track 'track.json'``); it raises
:class:`~animtool.errors.UsageError` saying what was expected. The option's own ``parse``
then checks the data, as it checks a pipeline's inline table.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

from animtool.errors import UsageError

MAX_BYTES = 64 << 20  # a file larger than this is refused


def _text(path: Path, where: str) -> str:
    try:
        if path.stat().st_size > MAX_BYTES:
            raise UsageError(f"{where}: larger than {MAX_BYTES >> 20} MiB")
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{where}: cannot read it ({exc})") from None


def json_file(text: str, where: str) -> Any:
    """The content of a JSON file."""
    content = _text(Path(text), where)
    try:
        return json.loads(content)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{where}: not JSON ({exc.msg} at line {exc.lineno} column "
                         f"{exc.colno})") from None


def track_file(text: str, where: str) -> Any:
    """A target track file: JSON ``{"times": [s, ...], "points": [[x, y, z], ...]}`` or a
    ``.csv`` of ``t,x,y,z`` rows (an optional header row is skipped), as that JSON object."""
    path = Path(text)
    if path.suffix.lower() != ".csv":
        try:
            return json_file(text, where)
        except UsageError as exc:
            if "not JSON" not in str(exc):
                raise
            raise UsageError(f"{exc}; expected {{\"times\": [...], \"points\": [[x, y, z], "
                             "...]} or a .csv of t,x,y,z rows") from None
    times: list[float] = []
    points: list[list[float]] = []
    for line_no, row in enumerate(csv.reader(io.StringIO(_text(path, where))), start=1):
        cells = [c.strip() for c in row]
        if not cells or all(not c for c in cells):
            continue
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if not times and line_no == 1:  # a header row
                continue
            raise UsageError(f"{where}: line {line_no}: expected t,x,y,z numbers, got "
                             f"{','.join(cells)!r}") from None
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise UsageError(f"{where}: line {line_no}: expected 4 finite numbers t,x,y,z, "
                             f"got {','.join(cells)!r}")
        times.append(values[0])
        points.append(values[1:])
    if not times:
        raise UsageError(f"{where}: no t,x,y,z rows")
    return {"times": times, "points": points}


def toml_contacts_file(text: str, where: str) -> Any:
    """Foot contacts: ``auto``, or the content of a TOML contacts file (what
    ``--print-contacts`` writes)."""
    if text.strip().lower() == "auto":
        return "auto"
    import tomllib

    from animtool.passes.foot_lock import parse_contacts

    content = _text(Path(text), where)
    try:
        table = tomllib.loads(content)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{where}: not TOML ({exc})") from None
    try:
        parse_contacts(table)
    except ValueError as exc:
        raise UsageError(f"{where}: {exc}") from None
    return table


def toml_map_file(text: str, where: str) -> Any:
    """A bone map: ``auto``, or the content of a TOML map file (what ``--print-map`` writes)."""
    if text.strip().lower() == "auto":
        return "auto"
    import tomllib

    content = _text(Path(text), where)
    try:
        return tomllib.loads(content)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{where}: not TOML ({exc})") from None
