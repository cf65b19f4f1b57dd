"""Pictures of animation as PNG bytes, drawn headless with matplotlib's Agg backend.

matplotlib is the optional extra ``animtool[plot]``; :func:`require_matplotlib` raises a
:class:`UsageError` (exit 2) naming it when it is not installed.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from animtool.errors import UsageError

if TYPE_CHECKING:
    from animtool.core.asset import Asset
    from animtool.diff import DiffReport

INSTALL_HINT = "drawing needs matplotlib: pip install 'animtool[plot]'"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PATHS = ("rotation", "translation", "scale")


def require_matplotlib() -> Any:
    """``matplotlib.pyplot`` on the Agg backend; UsageError when matplotlib is missing."""
    try:
        import matplotlib
    except ImportError:
        raise UsageError(INSTALL_HINT) from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _png(fig: Any) -> bytes:
    plt = require_matplotlib()
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=100)
    finally:
        plt.close(fig)
    return buf.getvalue()


# ---------------------------------------------------------------------------- diff
def diff_png(report: DiffReport) -> bytes:
    """Error over time per bone group, one panel per compared clip; the bound as a line."""
    from animtool.diff import group_curves

    plt = require_matplotlib()
    clips = report.clips
    rows = max(len(clips), 1)
    fig, axes = plt.subplots(rows, 1, figsize=(10, 2.6 * rows), squeeze=False)
    for ax, clip in zip(axes[:, 0], clips, strict=False):
        times = clip.error.times
        for group, curve in group_curves(clip).items():
            ax.plot(times, curve, label=group, linewidth=1.2)
        if report.max_error is not None:
            ax.axhline(report.max_error, color="red", linestyle="--", linewidth=1,
                       label="--max-error")
        if clip.bone is not None:
            ax.plot([clip.time], [clip.max], "kx")
            ax.annotate(f"{clip.bone} {clip.max:.3g}", (clip.time, clip.max), fontsize=8,
                        xytext=(4, 4), textcoords="offset points")
        ax.set_title(f"{clip.name}: max {clip.max:.3g}, p99 {clip.p99:.3g}", fontsize=10)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("error (scene units)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if not clips:
        axes[0, 0].text(0.5, 0.5, "no clips in common", ha="center", va="center")
        axes[0, 0].set_axis_off()
    fig.tight_layout()
    return _png(fig)


# ---------------------------------------------------------------------------- curves
def _angle_from(q: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """Degrees between unit quaternions ``q`` ``(F, 4)`` and ``rest`` ``(4,)``."""
    n = np.linalg.norm(q, axis=-1)
    dot = np.abs(q @ rest) / np.where(n > 0, n, 1.0) / max(float(np.linalg.norm(rest)), 1e-12)
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def _euler_xyz(q: np.ndarray) -> np.ndarray:
    """Per-axis Euler angles (degrees, intrinsic XYZ of the rotation matrix) of ``(F, 4)`` xyzw,
    unwrapped over time for reading."""
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q / np.where(n > 0, n, 1.0), -1, 0)
    rx = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    ry = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    rz = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(np.unwrap(np.stack([rx, ry, rz], axis=-1), axis=0))


def curves_png(asset: Asset, clip_name: str, bones: Sequence[str] = (),
               paths: Sequence[str] = ("rotation", "translation"),
               rate: float = 120.0) -> bytes:
    """Curves of ``clip_name`` over time: one row per animated bone and path.

    Rotation: angle from rest (thick) and per-axis Euler (thin); translation and scale: the
    components. Keys are dots on the curves; sampling at ``rate`` Hz between them shows the
    interpolation (steps, splines). ``bones`` (names) defaults to every animated bone.
    UsageError for an unknown clip, bone or path.
    """
    from animtool.core.clip import uniform_times

    bad = [p for p in paths if p not in PATHS]
    if bad:
        raise UsageError(f"unknown path {bad[0]!r}; expected one of {', '.join(PATHS)}")
    clip = asset.clip(clip_name)
    names = asset.node_names
    index = {n: i for i, n in enumerate(names)}
    if bones:
        missing = [b for b in bones if b not in index]
        if missing:
            close = [n for n in names if missing[0].lower() in n.lower()][:5]
            hint = f"; candidates: {', '.join(close)}" if close else ""
            raise UsageError(f"no bone named {missing[0]!r}{hint}")
        wanted = [index[b] for b in bones]
    else:
        wanted = sorted(clip.nodes())
    rows = [(node, path, clip.track(node, path)) for node in wanted for path in paths]
    rows = [r for r in rows if r[2] is not None]
    plt = require_matplotlib()
    fig, axes = plt.subplots(max(len(rows), 1), 1, figsize=(10, 2.2 * max(len(rows), 1)),
                             squeeze=False)
    if not rows:
        axes[0, 0].text(0.5, 0.5, f"clip {clip.name!r}: no {'/'.join(paths)} tracks on the "
                        "chosen bones", ha="center", va="center")
        axes[0, 0].set_axis_off()
    dense = uniform_times(clip.start, clip.end, rate) if clip.duration > 0 else np.array(
        [clip.start])
    for ax, (node, path, track) in zip(axes[:, 0], rows, strict=False):
        assert track is not None
        t = np.unique(np.concatenate([dense, track.times]))
        values = track.sample(t)
        keys = track.sample(track.times)
        if path == "rotation":
            bone = asset.scene.bone_of_node(node)
            rest = (asset.scene.rest_rotation[bone] if bone is not None
                    else np.array([0.0, 0.0, 0.0, 1.0]))
            ax.plot(t, _angle_from(values, rest), color="black", linewidth=1.6,
                    label="angle from rest")
            ax.plot(track.times, _angle_from(keys, rest), "k.", markersize=4)
            euler = _euler_xyz(values)
            for k, (axis, color) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"),
                                                  strict=True)):
                ax.plot(t, euler[:, k], color=color, linewidth=0.8, label=f"euler {axis}")
            ax.set_ylabel("degrees")
        else:
            for k, (axis, color) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"),
                                                  strict=True)):
                ax.plot(t, values[:, k], color=color, linewidth=1.0, label=axis)
                ax.plot(track.times, keys[:, k], ".", color=color, markersize=4)
            ax.set_ylabel("scene units" if path == "translation" else "scale")
        ax.set_title(f"{names[node]} {path} ({track.interpolation}, {track.key_count} keys)",
                     fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(f"{clip.name}", fontsize=11)
    fig.tight_layout()
    return _png(fig)
