"""Helpers for the picture tests (plot, preview, diff): matplotlib presence, PNG size, CLI runs."""

from __future__ import annotations

import importlib.util
import io
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from animtool.cli.main import main
from animtool.plot import PNG_SIGNATURE

HAS_MATPLOTLIB = importlib.util.find_spec("matplotlib") is not None
needs_matplotlib = pytest.mark.skipif(not HAS_MATPLOTLIB,
                                      reason="matplotlib not installed (animtool[plot])")


def run_cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    """``animtool ARGS`` in-process: ``(exit code, stdout, stderr)``."""
    capsys.readouterr()
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def png_size(png: bytes) -> tuple[int, int]:
    """``(width, height)`` from a PNG's IHDR chunk; asserts the signature."""
    assert png[:8] == PNG_SIGNATURE and png[12:16] == b"IHDR"
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")


SHARED_GLTF = Path(__file__).resolve().parents[1].parent / "shared" / "assets" / "gltf"


def shared_gltf(name: str) -> Path:
    """A shared glTF asset (``CesiumMan.glb``, ``Fox.glb`` ...); skips, naming the path, when
    ``../shared/assets`` is not there."""
    path = SHARED_GLTF / name
    if not path.is_file():
        pytest.skip(f"shared asset missing: {path}")
    return path


def pixels(png: bytes) -> np.ndarray:
    """``(H, W, 3|4)`` floats in [0, 1] of PNG bytes."""
    import matplotlib.image

    return matplotlib.image.imread(io.BytesIO(png), format="png")


def figure_pixels(fig: Any) -> np.ndarray:
    """``(H, W, 3)`` floats in [0, 1]: the figure drawn by Agg (the caller closes it)."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(np.float64) / 255.0


def pixel_of(fig: Any, ax: Any, xy: np.ndarray) -> np.ndarray:
    """``(N, 2)`` integer ``(row, column)`` image pixels of ``(N, 2)`` data points of ``ax``."""
    disp = ax.transData.transform(np.asarray(xy, dtype=np.float64).reshape(-1, 2))
    height = fig.canvas.get_width_height()[1]
    return np.stack([height - disp[:, 1], disp[:, 0]], axis=1).astype(np.int64)


def glb_without_meshes(src: Path, dst: Path) -> None:
    """Copy the GLB ``src`` to ``dst`` with every node's ``mesh`` (and ``skin``) removed."""
    data = src.read_bytes()
    n = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n])
    rest = data[20 + n:]
    for node in doc.get("nodes", []):
        node.pop("mesh", None)
        node.pop("skin", None)  # the skins stay: a rig without a mesh
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + rest
    dst.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
