"""``animtool info``: what a glTF or BVH file holds (skeletons, clips, morph targets, meshes)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from animtool.cli.options import echo_json, format_option, input_argument
from animtool.core.skeleton import Skeleton
from animtool.io.anyformat import load_any
from animtool.io.summary import summarize

_PATH_LETTERS = (("translation", "T"), ("rotation", "R"), ("scale", "S"), ("weights", "W"))


@click.command()
@input_argument
@format_option
@click.option("--tree", is_flag=True, help="Also print each skeleton's bone tree.")
def info(input_path: Path, output_format: str, tree: bool) -> None:
    """Summarise IN: skeletons, clips, morph targets and meshes.

    For each skeleton: bone count, depth, roots, skins, rig height (scene units). For each
    clip: duration, channels by path, keys, interpolations and the bytes of animation data;
    channels outside T/R/S/W (KHR_animation_pointer, other extensions) are listed under it.
    Meshes are read through trimesh (vertices, faces, bounds).
    """
    asset = load_any(input_path)
    data = summarize(asset)
    if tree:
        data["trees"] = [_tree_rows(sk) for sk in asset.skeletons]
    if output_format == "json":
        echo_json(data)
        return
    for line in _text(data):
        click.echo(line)


def _tree_rows(sk: Skeleton) -> list[dict[str, Any]]:
    depth = [0] * sk.bone_count
    rows = []
    joints = {int(j) for j in sk.joint_bones()} if sk.skins else set()
    for i, p in enumerate(sk.parents):
        depth[i] = depth[p] + 1 if p >= 0 else 0
        rows.append({"bone": i, "name": sk.names[i], "parent": int(p), "depth": depth[i],
                     "node": int(sk.nodes[i]), "joint": i in joints})
    return rows


def _fmt_len(x: float) -> str:
    return f"{x:.4g}"


def _text(data: dict[str, Any]) -> list[str]:
    lines = [
        f"{data['file']}  ({data['container']}, glTF {data['version']}"
        + (f", generator: {data['generator']}" if data["generator"] else "")
        + f")  {data['nodes']} nodes"
    ]
    if data["extensions_used"]:
        required = set(data["extensions_required"])
        lines.append("Extensions: " + ", ".join(
            f"{e} (required)" if e in required else e for e in data["extensions_used"]))
    lines.append("")
    lines.append(f"Skeletons: {len(data['skeletons'])}")
    for sk in data["skeletons"]:
        skins = ", ".join(f"{s['name']} ({s['joints']} joints)" for s in sk["skins"])
        lines.append(
            f"  #{sk['index']}  {sk['bones']} bones ({sk['joints']} joints), depth {sk['depth']}, "
            f"root {', '.join(sk['roots'])}; skins: {skins}; "
            f"rig height {_fmt_len(sk['rig_height'])}"
        )
    for k, rows in enumerate(data.get("trees", [])):
        lines.append(f"  tree #{k}:")
        for row in rows:
            mark = "" if row["joint"] else "  (node)"
            lines.append(f"    {'  ' * row['depth']}{row['name']}{mark}")
    lines.append("")
    lines.append(f"Clips: {len(data['clips'])}  ({data['animation_bytes']:,} bytes of animation)")
    if data["clips"]:
        width = max(12, *(len(c["name"]) for c in data["clips"]))
        lines.append(f"  {'name':<{width}}  {'duration':>9}  {'channels T/R/S/W':>18}  "
                     f"{'keys':>7}  {'interpolation':<22} {'bytes':>10}")
        for c in data["clips"]:
            by = c["channels_by_path"]
            counts = "/".join(str(by.get(p, 0)) for p, _ in _PATH_LETTERS)
            interp = ", ".join(f"{k} {v}" for k, v in c["interpolations"].items())
            lines.append(
                f"  {c['name']:<{width}}  {c['duration']:>7.3f} s  "
                f"{c['channels']:>5} ({counts:>9})  {c['keys']:>7}  {interp:<22} {c['bytes']:>10,}"
            )
            for o in c.get("other_channels", []):
                lines.append(f"  {'':<{width}}  + {o['path']} channel: {o['target']} "
                             f"({o['keys']} keys, {o['interpolation']})")
    if data["morph_targets"]:
        lines.append("")
        lines.append("Morph targets:")
        for m in data["morph_targets"]:
            lines.append(f"  node {m['name']!r}: {m['targets']} targets")
    lines.append("")
    lines.append(f"Meshes: {len(data['meshes'])}")
    for m in data["meshes"]:
        parts = [f"{m['primitives']} primitive{'s' if m['primitives'] != 1 else ''}"]
        if "vertices" in m:
            parts.append(f"{m['vertices']:,} vertices, {m['faces']:,} faces")
        if m["skinned"]:
            parts.append("skinned")
        if m["morph_targets"]:
            parts.append(f"{m['morph_targets']} morph targets")
        if "bounds" in m:
            lo, hi = m["bounds"]
            parts.append("bounds " + " .. ".join(
                "(" + ", ".join(_fmt_len(v) for v in p) + ")" for p in (lo, hi)))
        lines.append(f"  {m['name']}: " + "; ".join(parts))
    return lines
