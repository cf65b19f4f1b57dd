"""validate.common: small pure helpers shared by the stages (value tests, message text, the
glTF tables the checks use). No state, no issues."""

from __future__ import annotations

from typing import Any

import numpy as np

from animtool.io.accessors import BYTE, FLOAT, SHORT, UNSIGNED_BYTE, UNSIGNED_SHORT


def is_int(v: Any) -> bool:
    """A JSON integer (not a boolean)."""
    return isinstance(v, int) and not isinstance(v, bool)


def is_num(v: Any) -> bool:
    """A JSON number (not a boolean)."""
    return isinstance(v, int | float) and not isinstance(v, bool)


def show(value: Any, limit: int = 60) -> str:
    """A file-provided value for a message: repr, one line, bounded length."""
    try:
        text = repr(value)
    except Exception:  # pragma: no cover - repr of JSON values does not fail
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def clean(text: str) -> str:
    """One line, no control characters (messages go to terminals, JSON and XML)."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else " " for ch in text)


def esc(token: Any) -> str:
    """A JSON-pointer reference token (RFC 6901)."""
    return str(token).replace("~", "~0").replace("/", "~1")


def fmt(x: float) -> str:
    """A number for messages, 6 significant digits."""
    return f"{x:.6g}"


ALLOWED_OUTPUT = {
    "translation": ({(FLOAT, False)}, "VEC3"),
    "scale": ({(FLOAT, False)}, "VEC3"),
    "rotation": ({(FLOAT, False), (BYTE, True), (UNSIGNED_BYTE, True), (SHORT, True),
                  (UNSIGNED_SHORT, True)}, "VEC4"),
    "weights": ({(FLOAT, False), (BYTE, True), (UNSIGNED_BYTE, True), (SHORT, True),
                 (UNSIGNED_SHORT, True)}, "SCALAR"),
}
TRS_LEN = {"translation": 3, "rotation": 4, "scale": 3, "matrix": 16}
SINGULAR = {"accessors": "accessor", "animations": "animation", "buffers": "buffer",
             "bufferViews": "bufferView", "cameras": "camera", "images": "image",
             "materials": "material", "meshes": "mesh", "nodes": "node", "samplers": "sampler",
             "scenes": "scene", "skins": "skin", "textures": "texture"}
COLLECTIONS = ("accessors", "animations", "buffers", "bufferViews", "cameras", "images",
                "materials", "meshes", "nodes", "samplers", "scenes", "skins", "textures")


def plural(n: int, word: str) -> str:
    """``3 flips``, ``1 flip``."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def vec(values: Any, limit: int = 4) -> str:
    """Up to ``limit`` numbers of a vector, for messages."""
    items = [fmt(float(v)) for v in list(values)[:limit]]
    more = ", ..." if len(values) > limit else ""
    return f"({', '.join(items)}{more})"


def f32_equal(declared: float, actual: float) -> bool:
    """``declared`` equals ``actual`` at float32 precision (min/max are written as float32)."""
    try:
        d = np.float32(declared)
    except OverflowError:
        return False
    a = np.float32(actual)
    if d == a:
        return True
    return bool(abs(float(d) - float(a)) <= 1e-6 * max(1.0, abs(float(a))))


def bbox_diagonal(points: np.ndarray) -> float:
    """Diagonal of the bounding box of ``points`` (P, 3), in their unit; 0 when empty or not
    finite."""
    if len(points) == 0 or not np.isfinite(points).all():
        return 0.0
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
