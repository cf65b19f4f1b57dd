"""Contact sheets of a clip's poses as PNG bytes (``animtool preview``), drawn with Agg.

Bones are lines from parent to child joint, joints are dots, the ground (y = 0) is a line in
the front and side views and a grid in the top view. Every panel of a view shares one frame:
the joint bounds of the clip over all its frames, so the character does not jump between
panels. An extra panel shows the root path (and any trails) seen from above.

With ``mesh=True`` (``--mesh``) the asset's skinned meshes are posed per drawn frame by linear
blend skinning (:mod:`animtool.core.skinning`: joint world matrices times inverse bind
matrices, ``JOINTS_n`` / ``WEIGHTS_n``), and meshes rigidly attached below a joint by their
node's world matrix; they are drawn as one light filled silhouette behind the skeleton (the
projected triangles, one PolyCollection per panel). Morph targets are not applied. An asset
without a skinned mesh on the drawn skeleton is a UsageError (exit 2), not a silent fallback.

Views (glTF: +Y up, the character faces +Z):

- ``front``: seen from +Z, horizontal +X, vertical +Y.
- ``side``: seen from the character's right (-X), horizontal +Z, vertical +Y.
- ``top``: seen from above, horizontal -X, vertical +Z (forward is up).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from animtool.errors import UsageError
from animtool.plot import _png, require_matplotlib

if TYPE_CHECKING:
    from animtool.core.asset import Asset
    from animtool.core.clip import Clip
    from animtool.core.skeleton import Skeleton

VIEWS = ("front", "side", "top")
VIEW_CHOICES = (*VIEWS, "all")
MAX_PER_ROW = 8
TRAIL_RATE = 60.0  # Hz, sampling of the bounds, the root path and the trails
DPI = 100
MIN_SIZE, MAX_SIZE = 200, 8000  # pixels per side
_AXES = {"front": ((0, 1.0), (1, 1.0)), "side": ((2, 1.0), (1, 1.0)),
         "top": ((0, -1.0), (2, 1.0))}
TRAIL_COLORS = ("tab:orange", "tab:green", "tab:purple", "tab:red", "tab:cyan", "tab:olive")
SILHOUETTE = "#c6d3e3"  # light blue-grey fill of the posed mesh
MIN_TRIANGLE_AREA = 1e-12  # relative to the squared panel span: thinner triangles are not drawn


def project(points: np.ndarray, view: str) -> np.ndarray:
    """``(..., 3)`` world points to ``(..., 2)`` drawing coordinates of ``view``."""
    (hx, sx), (vy, sy) = _AXES[view]
    return np.stack([sx * points[..., hx], sy * points[..., vy]], axis=-1)


def parse_size(text: str) -> tuple[int, int]:
    """``"WxH"`` in pixels; UsageError unless both are integers in [200, 8000]."""
    parts = text.lower().split("x")
    try:
        w, h = (int(p) for p in parts) if len(parts) == 2 else (0, -1)
    except ValueError:
        w, h = 0, -1
    if h < 0:
        raise UsageError(f"--size: expected WxH in pixels such as 1600x900, got {text!r}")
    if not (MIN_SIZE <= w <= MAX_SIZE and MIN_SIZE <= h <= MAX_SIZE):
        raise UsageError(f"--size: width and height must be {MIN_SIZE}..{MAX_SIZE} pixels, "
                         f"got {text!r}")
    return w, h


def parse_times(text: str) -> tuple[float, ...]:
    """``"T,..."`` seconds; UsageError for an empty list or a value that is not a number."""
    try:
        times = tuple(float(p) for p in text.split(",") if p.strip())
    except ValueError:
        raise UsageError(f"--times: expected comma-separated seconds, got {text!r}") from None
    if not times or not all(math.isfinite(t) for t in times):
        raise UsageError(f"--times: expected comma-separated seconds, got {text!r}")
    return times


def _skeleton(asset: Asset) -> Skeleton:
    """The skinned skeleton with the most bones, else the scene's node tree."""
    if asset.skeletons:
        return max(asset.skeletons, key=lambda s: s.bone_count)
    return asset.scene


@dataclass(frozen=True)
class PosedMesh:
    """Mesh geometry posed at a sheet's frames, world coordinates (scene units)."""

    vertices: np.ndarray  # (F, V, 3) posed positions of every part, concatenated
    triangles: np.ndarray  # (T, 3) indices into the V axis
    parts: tuple[str, ...]  # the mesh parts drawn (``mesh/primitive``)
    skinned: int  # how many of them are skinned (the rest ride rigidly on a joint)


def _rigid_on_joint(scene: Skeleton, node: int, joint_nodes: set[int]) -> bool:
    """Whether glTF node ``node`` is a joint or hangs below one (in the scene tree)."""
    bone = scene.bone_of_node(node)
    while bone is not None and bone >= 0:
        if int(scene.nodes[bone]) in joint_nodes:
            return True
        bone = int(scene.parents[bone])
    return False


def pose_mesh(asset: Asset, clip: Clip, times: np.ndarray,
              skeleton: Skeleton | None = None) -> PosedMesh:
    """The meshes on ``skeleton`` (default: the drawn one) posed by ``clip`` at ``times``
    ``(F,)`` seconds.

    Skinned parts by linear blend skinning (the mesh node's own transform ignored, as glTF
    says), rigid parts below one of the skeleton's joints by their node's world matrix. Raises
    UsageError when no part is skinned to the skeleton.
    """
    from animtool.core.skinning import joint_matrices, linear_blend_skinning, rigid_transform
    from animtool.io.meshes import read_meshes

    sk = _skeleton(asset) if skeleton is None else skeleton
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    parts = read_meshes(asset)
    bindings = {b.index: b for b in sk.skins}
    joint_nodes = {int(n) for n in sk.nodes[sk.joint_bones()]} if sk.skins else set()
    skinned = [p for p in parts if p.skin in bindings]
    rigid = [p for p in parts if p.skin is None and _rigid_on_joint(asset.scene, p.node,
                                                                    joint_nodes)]
    if not skinned:
        other = sum(p.skin is not None for p in parts)
        found = (f"{len(parts)} mesh primitive{'s' if len(parts) != 1 else ''}, "
                 + (f"{other} skinned to another skeleton" if other else "none skinned"))
        raise UsageError(f"--mesh: the asset has no skinned mesh on its skeleton ({found}); "
                         "leave out --mesh to draw the skeleton alone")
    scene = asset.scene
    pose = clip.sample(scene, t)
    world = scene.world_matrices(pose.translation, pose.rotation, pose.scale)  # (F, N, 4, 4)

    def bones_of(nodes: np.ndarray) -> np.ndarray:
        return np.asarray([scene.bone_of_node(int(n)) for n in nodes], dtype=np.int64)

    vertices, triangles, offset = [], [], 0
    for p in skinned + rigid:
        if p.skin is not None:
            b = bindings[p.skin]
            m = joint_matrices(world[:, bones_of(sk.nodes[b.joints])], b.inverse_bind)
            assert p.joints is not None and p.weights is not None
            v = linear_blend_skinning(p.positions, p.joints, p.weights, m)
        else:
            v = rigid_transform(p.positions, world[:, bones_of(np.array([p.node]))[0]])
        vertices.append(v)
        triangles.append(p.triangles + offset)
        offset += len(p.positions)
    return PosedMesh(np.concatenate(vertices, axis=1), np.concatenate(triangles),
                     tuple(p.name for p in skinned + rigid), len(skinned))


@dataclass(frozen=True)
class Sheet:
    """What a contact sheet draws, in world coordinates (scene units)."""

    clip: str
    times: np.ndarray  # (F,) pose times
    joints: np.ndarray  # (F, B, 3) joint positions of the poses
    parents: np.ndarray  # (B,) drawn parent per bone, -1 when no line goes up from it
    shown: np.ndarray  # (B,) bones drawn as dots
    dense_times: np.ndarray  # (D,) times of the bounds, root path and trails
    dense: np.ndarray  # (D, B, 3) joint positions over the clip
    root: int  # the bone whose path is drawn from above
    trails: dict[str, int]  # trail bone name -> bone index
    bone_names: tuple[str, ...]
    mesh: PosedMesh | None = None  # the posed meshes at ``times`` when asked for


def build_sheet(asset: Asset, clip_name: str, frames: int | None = 8,
                times: Sequence[float] | None = None, trail: Sequence[str] = (),
                mesh: bool = False) -> Sheet:
    """Sample ``clip_name`` for a contact sheet; UsageError for an unknown clip or bone, a
    frame count under 1, a time outside the clip, or ``mesh`` without a skinned mesh."""
    clip: Clip = asset.clip(clip_name)
    sk = _skeleton(asset)
    start, end = clip.start, clip.end
    if times is not None:
        t = np.asarray(list(times), dtype=np.float64)
        tol = 1e-6 * max(1.0, abs(end))
        bad = [x for x in t if x < start - tol or x > end + tol]
        if len(t) == 0 or bad:
            raise UsageError(f"--times: {bad[0] if bad else 'none'} is outside clip "
                             f"{clip.name!r} ({start:g}..{end:g} s)")
    else:
        if frames is None or frames < 1:
            raise UsageError(f"--frames: expected at least 1, got {frames}")
        t = np.linspace(start, end, frames) if frames > 1 else np.array([start])
    index: dict[str, int] = {}
    for name in trail:
        bone = sk.get(name)
        if bone is None:
            close = [n for n in sk.names if name.lower() in n.lower()][:5]
            hint = f"; candidates: {', '.join(close)}" if close else ""
            raise UsageError(f"no bone named {name!r}{hint}")
        index[name] = bone
    steps = max(math.ceil((end - start) * TRAIL_RATE), 1)
    dense_t = np.linspace(start, end, steps + 1)

    def positions(at: np.ndarray) -> np.ndarray:
        pose = clip.sample(sk, at)
        return sk.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]

    joints = sk.joint_bones()
    shown = np.zeros(sk.bone_count, dtype=bool)
    shown[joints] = True
    # a line from each shown bone to its nearest shown ancestor
    parents = np.full(sk.bone_count, -1, dtype=np.int64)
    for b in range(sk.bone_count):
        p = int(sk.parents[b])
        while p >= 0 and not shown[p]:
            p = int(sk.parents[p])
        parents[b] = p if shown[b] else -1
    root = int(joints[0]) if len(joints) else 0
    posed = pose_mesh(asset, clip, t, sk) if mesh else None
    return Sheet(clip.name, t, positions(t), parents, shown, dense_t, positions(dense_t), root,
                 index, sk.names, posed)


def _limits(points: np.ndarray, pad: float) -> tuple[tuple[float, float], tuple[float, float]]:
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-6))
    m = pad * span
    return (float(lo[0] - m), float(hi[0] + m)), (float(lo[1] - m), float(hi[1] + m))


def _nice_step(span: float) -> float:
    raw = span / 6.0
    mag = 10.0 ** math.floor(math.log10(raw)) if raw > 0 else 1.0
    return next(k * mag for k in (1.0, 2.0, 5.0, 10.0) if k * mag >= raw)


def _ground(ax: Any, view: str, xlim: tuple[float, float], ylim: tuple[float, float]) -> None:
    step = _nice_step(max(xlim[1] - xlim[0], ylim[1] - ylim[0]))
    if view == "top":
        for x in np.arange(math.floor(xlim[0] / step) * step, xlim[1] + step, step):
            ax.axvline(x, color="0.85", linewidth=0.6, zorder=0)
        for y in np.arange(math.floor(ylim[0] / step) * step, ylim[1] + step, step):
            ax.axhline(y, color="0.85", linewidth=0.6, zorder=0)
    else:
        ax.axhspan(min(ylim[0], 0.0), 0.0, color="0.93", zorder=0)
        ax.axhline(0.0, color="0.55", linewidth=1.0, zorder=0)
        for x in np.arange(math.floor(xlim[0] / step) * step, xlim[1] + step, step):
            ax.plot([x, x], [min(ylim[0], 0.0), 0.0], color="0.8", linewidth=0.6, zorder=0)


def _draw_mesh(ax: Any, mesh: PosedMesh, frame: int, view: str, span: float) -> None:
    """The posed mesh of ``frame`` as one filled silhouette (zorder 1, behind the bones)."""
    from matplotlib.collections import PolyCollection

    tri = project(mesh.vertices[frame], view)[mesh.triangles]  # (T, 3, 2)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    tri = tri[area > MIN_TRIANGLE_AREA * span * span]
    # no edges and no antialiasing: no seams between triangles, and fast in Agg
    ax.add_collection(PolyCollection(tri, facecolors=SILHOUETTE, edgecolors="none",
                                     linewidths=0.0, antialiased=False, zorder=1))


def _draw_pose(ax: Any, sheet: Sheet, frame: int, view: str) -> None:
    from matplotlib.collections import LineCollection

    pts = project(sheet.joints[frame], view)
    child = np.flatnonzero(sheet.parents >= 0)
    segs = np.stack([pts[sheet.parents[child]], pts[child]], axis=1)
    ax.add_collection(LineCollection(segs, colors="0.15", linewidths=1.6, zorder=3))
    shown = pts[sheet.shown]
    ax.plot(shown[:, 0], shown[:, 1], "o", color="tab:blue", markersize=2.8, zorder=4)
    for k, (_, bone) in enumerate(sheet.trails.items()):
        color = TRAIL_COLORS[k % len(TRAIL_COLORS)]
        path = project(sheet.dense[:, bone], view)
        ax.plot(path[:, 0], path[:, 1], color=color, linewidth=0.9, alpha=0.8, zorder=2)
        ax.plot(pts[bone, 0], pts[bone, 1], "o", color=color, markersize=4.5, zorder=5)


def _style(ax: Any, xlim: tuple[float, float], ylim: tuple[float, float]) -> None:
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_color("0.8")


def preview_png(asset: Asset, clip_name: str, frames: int | None = 8,
                times: Sequence[float] | None = None, view: str = "front",
                size: tuple[int, int] | None = None, trail: Sequence[str] = (),
                mesh: bool = False) -> bytes:
    """A contact sheet of ``clip_name``'s poses as PNG bytes.

    ``frames`` poses evenly spaced over the clip (ends included), or the poses at ``times``
    (seconds); ``view`` one of front, side, top or all (one band of rows per view); ``size``
    the picture in pixels (default from the panel count); ``trail`` bone names whose path over
    the clip is drawn; ``mesh`` the skinned mesh as a silhouette behind each pose. UsageError
    for an unknown clip, bone or view, bad frames/times, or ``mesh`` without a skinned mesh.
    """
    if view not in VIEW_CHOICES:
        raise UsageError(f"unknown view {view!r}; expected one of {', '.join(VIEW_CHOICES)}")
    sheet = build_sheet(asset, clip_name, frames, times, trail, mesh)
    require_matplotlib()
    fig, _ = render_sheet(sheet, view, size)
    return _png(fig)


@dataclass(frozen=True)
class Panel:
    """One pose panel of a rendered sheet: its axes, view and frame (index into the poses)."""

    ax: Any
    view: str
    frame: int


def render_sheet(sheet: Sheet, view: str = "front", size: tuple[int, int] | None = None,
                 skeleton: bool = True) -> tuple[Any, list[Panel]]:
    """Draw ``sheet`` into a new matplotlib figure; returns it and its pose panels.

    ``skeleton=False`` leaves out bones, joints and trails (the silhouette alone, for checks).
    The caller owns the figure (``animtool.plot._png`` renders and closes it).
    """
    plt = require_matplotlib()
    views = VIEWS if view == "all" else (view,)
    n = len(sheet.times)
    per_row = min(n, MAX_PER_ROW)
    rows_per_view = math.ceil(n / per_row)
    rows = rows_per_view * len(views)
    drawn = [sheet.dense[:, sheet.shown].reshape(-1, 3),
             sheet.joints[:, sheet.shown].reshape(-1, 3)]
    if sheet.mesh is not None:
        drawn.append(sheet.mesh.vertices.reshape(-1, 3))
    points = np.concatenate(drawn, axis=0)
    frames_of = {v: _limits(project(points, v), 0.06) for v in views}
    aspect = {v: max(0.3, min(2.5, (fr[1][1] - fr[1][0]) / max(fr[0][1] - fr[0][0], 1e-6)))
              for v, fr in frames_of.items()}
    ratios = [aspect[v] for v in views for _ in range(rows_per_view)]
    if size is None:
        height = sum(1.9 * r for r in ratios) + 0.45 * rows
        figsize = (1.9 * (per_row + 1.6), max(2.6, min(height, 22.0)) + 0.6)
    else:
        figsize = (size[0] / DPI, size[1] / DPI)
    fig = plt.figure(figsize=figsize, dpi=DPI)
    grid = fig.add_gridspec(rows, per_row + 2, width_ratios=[1.0] * per_row + [0.15, 1.6],
                            height_ratios=ratios)
    panels: list[Panel] = []
    for vi, v in enumerate(views):
        xlim, ylim = frames_of[v]
        span = max(xlim[1] - xlim[0], ylim[1] - ylim[0])
        for k in range(n):
            r, c = vi * rows_per_view + k // per_row, k % per_row
            ax = fig.add_subplot(grid[r, c])
            _ground(ax, v, xlim, ylim)
            if sheet.mesh is not None:
                _draw_mesh(ax, sheet.mesh, k, v, span)
            if skeleton:
                _draw_pose(ax, sheet, k, v)
            _style(ax, xlim, ylim)
            ax.set_xlabel(f"{sheet.times[k]:.2f} s", fontsize=8, labelpad=2)
            if c == 0:
                ax.set_ylabel(v, fontsize=9)
            panels.append(Panel(ax, v, k))
    # the root path (and trails) seen from above, spanning every row
    ax = fig.add_subplot(grid[:, per_row + 1])
    top = project(np.concatenate([sheet.dense[:, sheet.root]]
                                 + [sheet.dense[:, b] for b in sheet.trails.values()]), "top")
    xlim, ylim = _limits(top, 0.15)
    _ground(ax, "top", xlim, ylim)
    root_path = project(sheet.dense[:, sheet.root], "top")
    ax.plot(root_path[:, 0], root_path[:, 1], color="0.2", linewidth=1.4,
            label=f"root ({sheet.bone_names[sheet.root]})")
    at = project(sheet.joints[:, sheet.root], "top")
    ax.plot(at[:, 0], at[:, 1], "o", color="tab:blue", markersize=3.5)
    ax.plot(root_path[0, 0], root_path[0, 1], "s", color="0.2", markersize=5)
    for k, (name, bone) in enumerate(sheet.trails.items()):
        p = project(sheet.dense[:, bone], "top")
        ax.plot(p[:, 0], p[:, 1], color=TRAIL_COLORS[k % len(TRAIL_COLORS)], linewidth=0.9,
                label=name)
    _style(ax, xlim, ylim)
    ax.set_title("from above", fontsize=9)
    ax.set_xlabel(f"{sheet.dense_times[0]:.2f}–{sheet.dense_times[-1]:.2f} s "
                  f"(■ start, grid {_nice_step(max(xlim[1] - xlim[0], ylim[1] - ylim[0])):g})",
                  fontsize=8)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.08), frameon=False)
    title = f"{sheet.clip}: {n} pose{'s' if n != 1 else ''}"
    if sheet.mesh is not None:
        title += f", mesh ({len(sheet.mesh.triangles):,} triangles)"
    fig.suptitle(title, fontsize=11)
    fig.subplots_adjust(left=0.04, right=0.98, top=0.92, bottom=0.1, wspace=0.08, hspace=0.3)
    return fig, panels
