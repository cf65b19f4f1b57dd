"""animtool compress vs gltfpack and gltf-transform: animation bytes, error and wall time.

Run: ``python benchmarks/compress_vs_peers.py [--assets DIR ...] [--out FILE.json] [--repeat 3]``

For every ``*.glb`` / ``*.gltf`` under the ``--assets`` folders (recursive; the option may be
given several times; default the real assets ``../shared/assets/gltf``, ``multi`` and ``rigs``)
the asset is processed by the tools below. A file without any animation is listed as skipped
with the reason and not counted.

- ``animtool``: ``animtool.passes.compress.run`` with default options, saved as GLB (the CLI
  ``animtool compress IN -o OUT`` is timed instead when that command exists);
- ``animtool --meshopt`` (EXT_meshopt_compression) and ``animtool --meshopt khr`` (``--meshopt
  --meshopt-extension khr``: KHR_meshopt_compression, bitstream version 1);
- ``gltfpack -af 0`` (keyframes kept), ``gltfpack -cc -af 0`` (EXT meshopt), ``gltfpack -cz -af
  0`` (KHR meshopt, version 1, higher compression), ``gltfpack`` default (30 Hz resample);
- ``gltf-transform resample``, and ``resample`` then ``meshopt``.

The best bound-holding peer setting is found per asset for core glTF (no meshopt), for EXT
meshopt (every setting but the KHR ones: what every meshopt reader decodes) and for KHR meshopt
(every setting, the KHR ones included).

Meshopt outputs are decoded to plain glTF (``shared/tools/peers/decode_meshopt.mjs``) so
animtool can read their values (the node TRS of the written file are put back on the decoded one:
glTF-Transform's writer drops values within 1e-5 of the default, see
:func:`restore_node_transforms`); their *bytes* are the compressed bytes stored in the file
(each animation accessor's share of its compressed buffer view), the decoded accessor bytes are
reported too.

Error: animtool's world-space shell metric (:func:`animtool.metrics.clip_error`) against the
original clip, on the ORIGINAL asset's node tree, with the shell and bound compress uses
(bound = 1e-4 x rig height). Peers rewrite the node hierarchy, so each peer clip is mapped back
onto the original node indices: clips by name (unnamed ones in order), nodes by raw glTF name
(unique in both files), then skin joint order, then (for unnamed nodes) a unique structural
match; a peer morph-weight track on a new unnamed mesh node maps to the original mesh node its
parent matches. A (node, path) the original animates but the peer dropped becomes a constant
track holding the peer's rest value of that node (what the peer file plays). Original animated
nodes that could not be matched keep their original track (no error counted) and are listed.

Wall time: median of ``--repeat`` runs (one run when a single run takes over 2 s), including
process start for the peers (node) and load + compress + save for the animtool library call.

Speed criterion (issue 23: compress at or below glTF-Transform resample+meshopt per file, on the
median and on the two largest files): per file, ``animtool --meshopt`` wall time (CLI, process
start included) over ``gltf-transform resample+meshopt`` wall time (both node processes), on the
median file by size and the two largest files. Size is the input's bytes on disk (a ``.gltf``
with its external buffers, not images); the files are chosen among those both tools processed,
the median being the lower middle one when their count is even.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import numpy as np

import animtool
from animtool.io.summary import clip_bytes
from animtool.metrics import clip_error
from animtool.passes import compress as C

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
DEFAULT_ASSETS = tuple(SHARED / "assets" / name for name in ("gltf", "multi", "rigs"))
PEERS_PREFIX = Path(os.environ.get("PEERS_PREFIX", "/opt/peers"))
PEERS_BIN = PEERS_PREFIX / "bin"
DECODE_MESHOPT = SHARED / "tools" / "peers" / "decode_meshopt.mjs"
SLOW_RUN = 2.0  # s: a single run slower than this is not repeated
TIMEOUT = 300  # s per peer invocation
RANGE_TOL = 1e-3  # s: clip start/end differences below this are not reported
REST_TOL = 1e-6  # rest TRS differences below this are not reported
REPORTED_MM_HEIGHT = 1.8  # m: errors also shown as mm on a character this tall

KHR_OURS = "animtool --meshopt khr"  # --meshopt --meshopt-extension khr
TOOLS = ("animtool", "animtool --meshopt", KHR_OURS, "gltfpack -af 0", "gltfpack -cc -af 0",
         "gltfpack -cz -af 0", "gltfpack (30 Hz)", "gltf-transform resample",
         "gltf-transform resample+meshopt")
MESHOPT_TOOLS = {"animtool --meshopt", KHR_OURS, "gltfpack -cc -af 0", "gltfpack -cz -af 0",
                 "gltf-transform resample+meshopt"}
# settings writing KHR_meshopt_compression (bitstream version 1): compared only with ours in
# the same extension; the EXT comparison keeps to what every meshopt reader decodes
KHR_TOOLS = {KHR_OURS, "gltfpack -cz -af 0"}
# peer settings swept for the best one that holds the bound (issue 22): gltfpack keeping every
# key (-af 0) at more rotation / translation / scale bits, without meshopt, with -cc (EXT) and
# with -cz (KHR, version 1); glTF-Transform resample at tighter tolerances, with and without
# meshopt
GLTFPACK_BITS = ((14, 16, 16), (16, 16, 16), (16, 20, 20), (16, 24, 24), (14, 20, 20))
RESAMPLE_TOLERANCES = (1e-5, 1e-6)


def sweep_settings() -> list[tuple[str, bool]]:
    """(label, meshopt) of every swept peer setting besides the main TOOLS."""
    out = []
    for flag in ("", "-cc ", "-cz "):
        for r, t, s in GLTFPACK_BITS:
            out.append((f"gltfpack {flag}-af 0 -ar {r} -at {t} -as {s}", bool(flag)))
    for tol in RESAMPLE_TOLERANCES:
        out.append((f"gltf-transform resample --tolerance {tol:g}", False))
        out.append((f"gltf-transform resample --tolerance {tol:g}+meshopt", True))
    return out


def sweep_steps(label: str, src: Path, out: Path, work: Path) -> list[list[str]]:
    gp, gt = str(PEERS_BIN / "gltfpack"), str(PEERS_BIN / "gltf-transform")
    if label.startswith("gltfpack"):
        return [[gp, "-i", str(src), "-o", str(out), *label.split()[1:]]]
    tol = label.split("--tolerance ")[1].split("+")[0]
    if label.endswith("+meshopt"):
        mid = work / (out.stem + ".rs.glb")
        return [[gt, "resample", str(src), str(mid), "--tolerance", tol],
                [gt, "meshopt", str(mid), str(out)]]
    return [[gt, "resample", str(src), str(out), "--tolerance", tol]]


# ---------------------------------------------------------------------------- glTF JSON
def read_gltf_json(path: Path) -> dict[str, Any]:
    """The JSON document of a .glb or .gltf file."""
    data = path.read_bytes()
    if data[:4] == b"glTF":
        length, kind = struct.unpack_from("<II", data, 12)
        if kind != 0x4E4F534A:
            raise ValueError(f"{path}: first GLB chunk is not JSON")
        return json.loads(data[20:20 + length])
    return json.loads(data)


_NODE_TRS = ("matrix", "translation", "rotation", "scale")


def write_glb_json(path: Path, doc: dict[str, Any]) -> None:
    """Replace the JSON chunk of the GLB at ``path`` by ``doc`` (the other chunks kept)."""
    data = path.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + length:]
    head = struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text) + len(rest))
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(head + struct.pack("<II", len(text), 0x4E4F534A) + text + rest)
    tmp.replace(path)


def as_ext_meshopt(path: Path, work: Path) -> Path:
    """``path``, or for a KHR_meshopt_compression GLB a copy in ``work`` naming the extension
    EXT_meshopt_compression, so glTF-Transform (4.5, which reads only the EXT name) decodes it:
    the JSON is the same but for the name, and its decoder (meshoptimizer's) reads the
    version-1 streams KHR allows from their header byte."""
    text = json.dumps(read_gltf_json(path))
    if "KHR_meshopt_compression" not in text:
        return path
    copy = work / (path.stem + ".as_ext.glb")
    copy.write_bytes(path.read_bytes())
    write_glb_json(copy, json.loads(text.replace("KHR_meshopt_compression",
                                                 "EXT_meshopt_compression")))
    return copy


def restore_node_transforms(written: Path, decoded: Path) -> int | None:
    """Put the node TRS of ``written`` back on the peer decoder's output ``decoded``.

    glTF-Transform's writer leaves out a node's translation / rotation / scale within 1e-5 of
    the default (``MathUtils.eq``), so decoding a meshopt file through it changes near-identity
    rest values (the written file keeps them: they are JSON, never compressed). Nodes pair by
    index; None (nothing changed) when the node lists differ in length or names. Returns how
    many nodes were given back their written TRS.
    """
    src, dec = read_gltf_json(written), read_gltf_json(decoded)
    sn, dn = src.get("nodes", []), dec.get("nodes", [])
    if len(sn) != len(dn) or any(a.get("name") != b.get("name") for a, b in zip(sn, dn,
                                                                                 strict=True)):
        return None
    changed = 0
    for a, b in zip(sn, dn, strict=True):
        if all(a.get(k) == b.get(k) for k in _NODE_TRS):
            continue
        changed += 1
        for k in _NODE_TRS:
            if k in a:
                b[k] = a[k]
            else:
                b.pop(k, None)
    if changed:
        write_glb_json(decoded, dec)
    return changed


def input_bytes(path: Path, doc: dict[str, Any]) -> int:
    """Bytes of the input on disk: the file, plus a ``.gltf``'s external buffers (not images)."""
    total = path.stat().st_size
    for buf in doc.get("buffers", []):
        uri = buf.get("uri")
        if uri and not uri.startswith("data:"):
            try:
                total += (path.parent / unquote(uri)).stat().st_size
            except OSError:
                pass
    return total


def no_animation(asset: Any) -> str | None:
    """Why ``asset`` has nothing to compress (one line), or None when some clip has a track."""
    if not asset.clips:
        return "no animation"
    if not any(c.tracks for c in asset.clips):
        return f"no animation channels ({len(asset.clips)} clip(s), all empty)"
    return None


def node_parents(doc: dict[str, Any]) -> list[int]:
    nodes = doc.get("nodes", [])
    parents = [-1] * len(nodes)
    for i, n in enumerate(nodes):
        for c in n.get("children", []):
            parents[c] = i
    return parents


def clip_accessors(doc: dict[str, Any], anim_index: int) -> set[int]:
    used: set[int] = set()
    for sampler in doc["animations"][anim_index].get("samplers", []):
        used.update((sampler["input"], sampler["output"]))
    return used


_ELEMENT = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_COMPONENT = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}


def stored_clip_bytes(doc: dict[str, Any], anim_index: int) -> int | None:
    """Bytes a clip's accessors take in the file when some are meshopt-compressed.

    Each accessor in a compressed buffer view is charged its share (by uncompressed size) of the
    view's compressed byte length. ``None`` when no accessor of the clip is compressed.
    """
    views = doc.get("bufferViews", [])
    total = 0.0
    compressed = False
    for a in clip_accessors(doc, anim_index):
        acc = doc["accessors"][a]
        size = acc["count"] * _ELEMENT[acc["type"]] * _COMPONENT[acc["componentType"]]
        bv = acc.get("bufferView")
        ext = None
        if bv is not None:
            exts = views[bv].get("extensions", {})
            ext = exts.get("EXT_meshopt_compression") or exts.get("KHR_meshopt_compression")
        if ext is None:
            total += size
            continue
        compressed = True
        raw = ext["count"] * ext["byteStride"]
        total += ext["byteLength"] * min(1.0, size / raw) if raw else 0.0
    return round(total) if compressed else None


# ---------------------------------------------------------------------------- running tools
@dataclass
class Run:
    """One tool on one asset: the file to measure, the file whose bytes count, and timings."""

    measure_path: Path | None = None
    bytes_path: Path | None = None
    times: list[float] = field(default_factory=list)
    error: str | None = None
    log: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def last_line(*texts: str) -> str:
    for text in texts:
        lines = [ln.strip() for ln in (text or "").splitlines() if ln.strip()]
        if lines:
            return lines[-1]
    return ""


def peer_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{PEERS_BIN}{os.pathsep}{env.get('PATH', '')}"
    env["PEERS_PREFIX"] = str(PEERS_PREFIX)
    return env


def run_cmd(cmd: list[str]) -> tuple[float, subprocess.CompletedProcess[str] | None, str | None]:
    """(seconds, process, error line or None)."""
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, env=peer_env(),
                              timeout=TIMEOUT, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return time.perf_counter() - t0, None, f"{type(exc).__name__}: {exc}"
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        return dt, proc, (f"exit {proc.returncode}: "
                          f"{last_line(proc.stderr, proc.stdout) or '(no output)'}")
    return dt, proc, None


def repeated(step: Callable[[], str | None], repeat: int) -> tuple[list[float], str | None]:
    """Run ``step`` (returns an error or None) up to ``repeat`` times; its wall times."""
    times: list[float] = []
    for i in range(repeat):
        t0 = time.perf_counter()
        err = step()
        times.append(time.perf_counter() - t0)
        if err is not None:
            return times, err
        if i == 0 and times[0] > SLOW_RUN:
            break
    return times, None


def run_peer(steps: list[list[str]], out: Path, repeat: int, meshopt: bool, work: Path,
             animtool_output: bool = False) -> Run:
    """Run a pipeline of commands (timed together); decode meshopt output when asked."""
    run = Run()
    logs: list[str] = []

    def step() -> str | None:
        out.unlink(missing_ok=True)
        for cmd in steps:
            _, proc, err = run_cmd(cmd)
            if proc is not None:
                logs.append(last_line(proc.stderr, proc.stdout))
            if err is not None:
                return f"{Path(cmd[0]).name}: {err}"
        if not out.exists():
            return f"{Path(steps[-1][0]).name}: no output written"
        return None

    run.times, run.error = repeated(step, repeat)
    run.log = logs[-1] if logs else ""
    if run.error is not None:
        return run
    run.bytes_path = out
    run.measure_path = out
    if meshopt:
        decoded = work / (out.stem + ".decoded.glb")
        _, _, err = run_cmd(["node", str(DECODE_MESHOPT), str(as_ext_meshopt(out, work)),
                             str(decoded)])
        if err is None:
            run.measure_path = decoded
            restored = restore_node_transforms(out, decoded)
            if restored is None:
                run.extra["decoder_note"] = ("node lists of the decoded and the written file "
                                             "differ: decoder's node TRS kept")
            elif restored:
                run.extra["decoder_restored_nodes"] = restored
        elif animtool_output:  # e.g. a missing image the peer decoder insists on reading
            run.extra["decoder_note"] = ("decoded by animtool's reader (meshoptimizer's "
                                         f"decoder); the peer decoder failed: {err[:60]}")
        else:
            run.error = f"decode_meshopt: {err}"
            return run
    return run


def animtool_exe() -> str | None:
    """The ``animtool`` command of the interpreter running this script (the same install and
    ``PYTHONPATH``), else the one on ``PATH``."""
    beside = Path(sys.executable).parent / "animtool"
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("animtool")


def cli_has_compress() -> bool:
    exe = animtool_exe()
    if exe is None:
        return False
    try:
        proc = subprocess.run([exe, "compress", "--help"], capture_output=True, text=True,
                              timeout=60, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return proc.returncode == 0


def run_animtool(src: Path, out: Path, repeat: int, use_cli: bool) -> tuple[Run, Any]:
    """Library call (load, compress, save; timed) and, when it exists, the timed CLI."""
    run = Run()
    holder: dict[str, Any] = {}
    lib_times: list[float] = []

    def step() -> str | None:
        try:
            t0 = time.perf_counter()
            asset = animtool.load(src)
            t1 = time.perf_counter()
            out_asset, report = C.run(asset, C.CompressOptions())
            t2 = time.perf_counter()
            animtool.save(out_asset, out)
            t3 = time.perf_counter()
        except Exception as exc:
            return f"{type(exc).__name__}: {last_line(str(exc))}"
        holder["report"] = report
        holder["memory_bytes"] = sum(clip_bytes(out_asset, c) for c in out_asset.clips)
        lib_times.append(t2 - t1)
        holder.setdefault("load_save", []).append((t1 - t0) + (t3 - t2))
        return None

    run.times, run.error = repeated(step, repeat)
    run.extra["library_times"] = run.times
    run.extra["compress_call_s"] = statistics.median(lib_times) if lib_times else None
    run.extra["load_save_s"] = (statistics.median(holder["load_save"])
                                if holder.get("load_save") else None)
    run.extra["timed"] = "library"
    if run.error is not None:
        return run, None
    if use_cli:
        cli_out = out.with_name(out.stem + ".cli.glb")
        exe = animtool_exe() or "animtool"
        times, err = repeated(
            lambda: run_cmd([exe, "compress", str(src), "-o", str(cli_out)])[2], repeat)
        run.extra["cli_times"] = times
        run.extra["cli_error"] = err
        if err is None:
            run.times = times
            run.extra["timed"] = "cli"
            try:
                cli_asset = animtool.load(cli_out)
                run.extra["cli_bytes"] = sum(clip_bytes(cli_asset, c) for c in cli_asset.clips)
            except Exception as exc:
                run.extra["cli_error"] = f"reading CLI output: {type(exc).__name__}: {exc}"
    run.measure_path = run.bytes_path = out
    run.extra["memory_bytes"] = holder["memory_bytes"]
    return run, holder["report"]


# ---------------------------------------------------------------------------- mapping
@dataclass
class NodeMap:
    to_peer: dict[int, int]
    to_orig: dict[int, int]
    how: dict[str, int]
    conflicts: list[str]


def _raw_names(doc: dict[str, Any]) -> list[str | None]:
    return [n.get("name") or None for n in doc.get("nodes", [])]


def _morph_count(doc: dict[str, Any], node: int) -> int | None:
    """Morph targets of the node's mesh (None: no mesh)."""
    n = doc["nodes"][node]
    if "mesh" not in n:
        return None
    prims = doc["meshes"][n["mesh"]].get("primitives", [])
    return max((len(p.get("targets", [])) for p in prims), default=0)


def match_nodes(orig: dict[str, Any], peer: dict[str, Any], animated: set[int]) -> NodeMap:
    """Original node index -> peer node index (see the module docstring for the rules)."""
    to_peer: dict[int, int] = {}
    how = {"name": 0, "skin": 0, "structure": 0}
    conflicts: list[str] = []
    on, pn = _raw_names(orig), _raw_names(peer)
    if on == pn and len(orig.get("nodes", [])) == len(peer.get("nodes", [])):
        m = {i: i for i in range(len(on))}  # same node list: identity
        return NodeMap(m, dict(m), {"identity": len(m)}, [])
    p_index: dict[str, list[int]] = {}
    for i, n in enumerate(pn):
        if n is not None:
            p_index.setdefault(n, []).append(i)
    o_count: dict[str, int] = {}
    for n in on:
        if n is not None:
            o_count[n] = o_count.get(n, 0) + 1
    for i, n in enumerate(on):
        if n is not None and o_count[n] == 1 and len(p_index.get(n, [])) == 1:
            to_peer[i] = p_index[n][0]
            how["name"] += 1
    used = set(to_peer.values())
    oskins, pskins = orig.get("skins", []), peer.get("skins", [])
    if len(oskins) == len(pskins):
        for so, sp in zip(oskins, pskins, strict=True):
            jo, jp = so.get("joints", []), sp.get("joints", [])
            if len(jo) != len(jp):
                continue
            for a, b in zip(jo, jp, strict=True):
                if a in to_peer:
                    if to_peer[a] != b:
                        conflicts.append(f"skin joint {a}: name says {to_peer[a]}, skin {b}")
                    continue
                if b in used:
                    continue
                to_peer[a] = b
                used.add(b)
                how["skin"] += 1
    oparents, pparents = node_parents(orig), node_parents(peer)
    changed = True
    while changed:  # unique structural matches for animated nodes still unmatched
        changed = False
        for o in sorted(animated - set(to_peer)):
            if o >= len(on):
                continue
            kind = _morph_count(orig, o)
            op = oparents[o]
            cands = []
            for p in range(len(pn)):
                if p in used or _morph_count(peer, p) != kind:
                    continue
                if on[o] is not None and pn[p] != on[o]:
                    continue
                if op >= 0 and op in to_peer and pparents[p] != to_peer[op]:
                    continue
                cands.append(p)
            if len(cands) == 1:
                to_peer[o] = cands[0]
                used.add(cands[0])
                how["structure"] += 1
                changed = True
    return NodeMap(to_peer, {p: o for o, p in to_peer.items()}, how, conflicts)


def match_clips(orig: dict[str, Any], peer: dict[str, Any]) -> list[int | None]:
    """Per original animation, the peer animation index (None: the peer dropped it).

    Animations named in both files pair by name (in order among equal names); the rest pair in
    file order (unnamed clips, and clips a writer named ``animation_<i>``).
    """
    onames = [a.get("name") or None for a in orig.get("animations", [])]
    pnames = [a.get("name") or None for a in peer.get("animations", [])]
    result: list[int | None] = [None] * len(onames)
    taken: set[int] = set()
    for i, name in enumerate(onames):
        if name is None:
            continue
        for j, other in enumerate(pnames):
            if other == name and j not in taken:
                result[i] = j
                taken.add(j)
                break
    rest_o = [i for i in range(len(onames)) if result[i] is None]
    rest_p = [j for j in range(len(pnames)) if j not in taken]
    for i, j in zip(rest_o, rest_p, strict=False):
        result[i] = j
    return result


def peer_rest(peer_asset: Any, peer_doc: dict[str, Any], node: int, path: str) -> Any:
    """The value the peer file shows for ``path`` of ``node`` when no track drives it."""
    if path == "weights":
        mesh_node = node
        if "mesh" not in peer_doc["nodes"][node]:
            kids = [c for c in peer_doc["nodes"][node].get("children", [])
                    if "mesh" in peer_doc["nodes"][c]]
            if len(kids) != 1:
                return None
            mesh_node = kids[0]
        dw = peer_asset.default_weights
        w = dw[mesh_node] if mesh_node < len(dw) else None
        return None if w is None else np.asarray(w, float)
    b = peer_asset.scene.bone_of_node(node)
    if b is None:
        return None
    return {"translation": peer_asset.scene.rest_translation,
            "rotation": peer_asset.scene.rest_rotation,
            "scale": peer_asset.scene.rest_scale}[path][b]


def map_clip(orig_asset: Any, orig_doc: dict[str, Any], orig_clip: Any, peer_asset: Any,
             peer_doc: dict[str, Any], peer_clip: Any | None, nodes: NodeMap,
             notes: dict[str, Any]) -> Any:
    """The peer clip on the original node indices, dropped tracks as the peer's rest value."""
    tracks = []
    covered: set[tuple[int, str]] = set()
    pparents = node_parents(peer_doc)
    for tr in (peer_clip.tracks if peer_clip is not None else ()):
        o = nodes.to_orig.get(tr.node)
        if tr.path == "weights" and (o is None or "mesh" not in orig_doc["nodes"][o]):
            parent = pparents[tr.node]
            if "mesh" in peer_doc["nodes"][tr.node] and parent in nodes.to_orig:
                cand = nodes.to_orig[parent]
                if "mesh" in orig_doc["nodes"][cand]:
                    o = cand
        if o is None:
            notes["unmapped_peer_tracks"] += 1
            continue
        if (o, tr.path) in covered:
            notes["duplicate_peer_tracks"] += 1
            continue
        covered.add((o, tr.path))
        tracks.append(animtool.Track(node=o, path=tr.path, times=tr.times, values=tr.values,
                                     interpolation=tr.interpolation,
                                     output_format=tr.output_format))
    for tr in orig_clip.tracks:
        key = (tr.node, tr.path)
        if key in covered:
            continue
        p = nodes.to_peer.get(tr.node)
        rest = None if p is None else peer_rest(peer_asset, peer_doc, p, tr.path)
        if rest is None:  # cannot tell what the peer shows: keep the original (no error)
            notes["unmatched_animated"].add(orig_asset.node_names[tr.node])
            tracks.append(tr)
            continue
        notes["dropped_tracks"] += 1
        tracks.append(animtool.Track(node=tr.node, path=tr.path, times=[orig_clip.start],
                                     values=np.asarray(rest, float)[None], interpolation="LINEAR"))
    return orig_clip.with_tracks(tracks)


def rest_changes(orig_asset: Any, peer_asset: Any, nodes: NodeMap,
                 animated: set[int]) -> tuple[int, float]:
    """Nodes of ``animated`` whose matched peer node has another rest TRS, and the max diff."""
    n = 0
    largest = 0.0
    for o in animated:
        p = nodes.to_peer.get(o)
        bo, bp = orig_asset.scene.bone_of_node(o), (None if p is None else
                                                     peer_asset.scene.bone_of_node(p))
        if bo is None or bp is None:
            continue
        a, b = orig_asset.scene, peer_asset.scene
        ro, rp = a.rest_rotation[bo], b.rest_rotation[bp]
        diff = max(min(np.abs(ro - rp).max(), np.abs(ro + rp).max()),
                   np.abs(a.rest_translation[bo] - b.rest_translation[bp]).max(),
                   np.abs(a.rest_scale[bo] - b.rest_scale[bp]).max())
        if diff > REST_TOL:
            n += 1
            largest = max(largest, float(diff))
    return n, largest


# ---------------------------------------------------------------------------- measuring
def measure(orig_asset: Any, orig_doc: dict[str, Any], report: Any, run: Run) -> dict[str, Any]:
    """Bytes and error of one tool's output against the original asset."""
    peer_asset = animtool.load(run.measure_path)
    peer_doc = read_gltf_json(run.measure_path)
    bytes_doc = read_gltf_json(run.bytes_path)
    animated = {tr.node for c in orig_asset.clips for tr in c.tracks}
    nodes = match_nodes(orig_doc, peer_doc, animated)
    clip_map = match_clips(orig_doc, peer_doc)
    notes: dict[str, Any] = {"unmapped_peer_tracks": 0, "duplicate_peer_tracks": 0,
                             "dropped_tracks": 0, "unmatched_animated": set()}
    clips = []
    flags: list[str] = []
    if run.extra.get("decoder_note"):
        flags.append(run.extra["decoder_note"])
    total_bytes = total_decoded = 0
    worst = p99 = weights = 0.0
    peer_used = set()
    for oi, oclip in enumerate(orig_asset.clips):
        pi = clip_map[oi] if oi < len(clip_map) else None
        pclip = peer_asset.clips[pi] if pi is not None else None
        entry: dict[str, Any] = {"name": oclip.name, "source_bytes": clip_bytes(orig_asset, oclip),
                                 "start": oclip.start, "end": oclip.end}
        if pclip is None:
            flags.append(f"{oclip.name}: dropped (collapsed constant clip)")
            entry.update(bytes=0, decoded_bytes=0, dropped=True)
        else:
            peer_used.add(pi)
            decoded = clip_bytes(peer_asset, pclip)
            stored = stored_clip_bytes(bytes_doc, pi)
            entry.update(bytes=decoded if stored is None else stored, decoded_bytes=decoded,
                         dropped=False, peer_start=pclip.start, peer_end=pclip.end,
                         peer_tracks=len(pclip.tracks), peer_keys=sum(t.key_count for t in
                                                                      pclip.tracks))
            if pclip.start > oclip.start + RANGE_TOL or pclip.end < oclip.end - RANGE_TOL:
                flags.append(f"{oclip.name}: shorter [{pclip.start:.3f}, {pclip.end:.3f}] "
                             f"vs [{oclip.start:.3f}, {oclip.end:.3f}]")
            elif pclip.start < oclip.start - RANGE_TOL or pclip.end > oclip.end + RANGE_TOL:
                flags.append(f"{oclip.name}: longer [{pclip.start:.3f}, {pclip.end:.3f}] "
                             f"vs [{oclip.start:.3f}, {oclip.end:.3f}]")
        mapped = map_clip(orig_asset, orig_doc, oclip, peer_asset, peer_doc, pclip, nodes, notes)
        err = clip_error(orig_asset.scene, oclip, mapped, shell=report.shell,
                         default_weights=orig_asset.default_weights)
        entry.update(max_error=err.max, p99_error=err.percentile(99),
                     max_weights_error=err.max_weights,
                     error_over_bound=err.max / report.max_error)
        total_bytes += entry["bytes"]
        total_decoded += entry["decoded_bytes"]
        worst, p99 = max(worst, err.max), max(p99, entry["p99_error"])
        weights = max(weights, err.max_weights)
        clips.append(entry)
    extra_clips = len(peer_asset.clips) - len(peer_used)
    if extra_clips:
        flags.append(f"{extra_clips} peer clip(s) match no original clip")
    if notes["unmatched_animated"]:
        flags.append("unmatched animated nodes (not measured): "
                     + ", ".join(sorted(notes["unmatched_animated"])))
    if notes["unmapped_peer_tracks"]:
        flags.append(f"{notes['unmapped_peer_tracks']} peer track(s) on unmatched nodes ignored")
    if nodes.conflicts:
        flags.append(f"node match conflicts: {nodes.conflicts[:3]}")
    trs_animated = {tr.node for c in orig_asset.clips for tr in c.tracks if tr.path != "weights"}
    changed, largest = rest_changes(orig_asset, peer_asset, nodes, trs_animated)
    if changed:
        flags.append(f"rest TRS changed on {changed} animated node(s) (max diff {largest:.1e})")
    return {
        "bytes": total_bytes,
        "decoded_bytes": total_decoded,
        "max_error": worst,
        "p99_error": p99,
        "max_weights_error": weights,
        "error_over_bound": worst / report.max_error,
        "mm_at_1_8m": worst / report.rig_height * REPORTED_MM_HEIGHT * 1000.0,
        "exceeds_bound": bool(worst > report.max_error * (1 + 1e-6)),
        "exceeds_weights": bool(weights > report.weights_tolerance * (1 + 1e-6)),
        "dropped_tracks": notes["dropped_tracks"],
        "node_match": nodes.how,
        "flags": flags,
        "clips": clips,
    }


def bench_asset(path: Path, repeat: int, use_cli: bool, sweep: bool = True) -> dict[str, Any]:
    orig = animtool.load(path)
    orig_doc = read_gltf_json(path)
    file_bytes = input_bytes(path, orig_doc)
    why = no_animation(orig)
    if why is not None:
        return {"asset": str(path), "file_bytes": file_bytes, "skipped": why}
    src_bytes = sum(clip_bytes(orig, c) for c in orig.clips)
    result: dict[str, Any] = {"asset": str(path), "file_bytes": file_bytes,
                              "clips": len(orig.clips), "source_bytes": src_bytes, "tools": {}}
    gp, gt = str(PEERS_BIN / "gltfpack"), str(PEERS_BIN / "gltf-transform")
    with tempfile.TemporaryDirectory(prefix="compress_vs_peers_") as tmp:
        work = Path(tmp)
        runs: dict[str, Run] = {}
        runs["animtool"], report = run_animtool(path, work / "animtool.glb", repeat, use_cli)
        if report is None:  # the bound comes from compress: without it nothing can be measured
            report = C.run(orig, C.CompressOptions())[1]
        result.update(rig_height=report.rig_height, bound=report.max_error, shell=report.shell,
                      weights_tolerance=report.weights_tolerance,
                      compress_report=report.as_dict())

        def out(name: str) -> Path:
            return work / f"{name}.glb"

        exe = animtool_exe() or "animtool"
        runs["animtool --meshopt"] = run_peer(
            [[exe, "compress", str(path), "-o", str(out("at_mo")), "--meshopt"]],
            out("at_mo"), repeat, True, work, animtool_output=True)
        runs["gltfpack -af 0"] = run_peer(
            [[gp, "-i", str(path), "-o", str(out("gp_af0")), "-af", "0"]],
            out("gp_af0"), repeat, False, work)
        runs[KHR_OURS] = run_peer(
            [[exe, "compress", str(path), "-o", str(out("at_khr")), "--meshopt",
              "--meshopt-extension", "khr"]],
            out("at_khr"), repeat, True, work, animtool_output=True)
        runs["gltfpack -cc -af 0"] = run_peer(
            [[gp, "-i", str(path), "-o", str(out("gp_cc")), "-cc", "-af", "0"]],
            out("gp_cc"), repeat, True, work)
        runs["gltfpack -cz -af 0"] = run_peer(
            [[gp, "-i", str(path), "-o", str(out("gp_cz")), "-cz", "-af", "0"]],
            out("gp_cz"), repeat, True, work)
        runs["gltfpack (30 Hz)"] = run_peer(
            [[gp, "-i", str(path), "-o", str(out("gp_30"))]], out("gp_30"), repeat, False, work)
        runs["gltf-transform resample"] = run_peer(
            [[gt, "resample", str(path), str(out("gt_rs"))]], out("gt_rs"), repeat, False, work)
        runs["gltf-transform resample+meshopt"] = run_peer(
            [[gt, "resample", str(path), str(out("gt_rs2"))],
             [gt, "meshopt", str(out("gt_rs2")), str(out("gt_rsm"))]],
            out("gt_rsm"), repeat, True, work)
        for tool in TOOLS:
            run = runs[tool]
            entry: dict[str, Any] = {"times": run.times,
                                     "wall_s": statistics.median(run.times) if run.times else None,
                                     "log": run.log, **run.extra}
            if run.error is None:
                try:
                    entry.update(measure(orig, orig_doc, report, run))
                    if entry.get("cli_error"):
                        entry["flags"].append(f"CLI: {entry['cli_error']}")
                    if "cli_bytes" in entry and entry["cli_bytes"] != entry["bytes"]:
                        entry["flags"].append(f"CLI output {entry['cli_bytes']:,} B differs "
                                              "from the library call's")
                except Exception as exc:
                    run.error = f"measure: {type(exc).__name__}: {last_line(str(exc))}"
            entry["status"] = "ok" if run.error is None else "failed"
            if run.error is not None:
                entry["error"] = run.error
            result["tools"][tool] = entry
        if sweep:
            result["sweep"] = {}
            for k, (label, meshopt) in enumerate(sweep_settings()):
                target = out(f"sweep{k}")
                run = run_peer(sweep_steps(label, path, target, work), target, 1, meshopt, work)
                entry = {"meshopt": meshopt, "wall_s": run.times[0] if run.times else None}
                if run.error is None:
                    try:
                        m = measure(orig, orig_doc, report, run)
                        entry.update({key: m[key] for key in (
                            "bytes", "error_over_bound", "exceeds_bound", "exceeds_weights",
                            "max_weights_error")})
                    except Exception as exc:
                        run.error = f"measure: {type(exc).__name__}: {last_line(str(exc))}"
                entry["status"] = "ok" if run.error is None else "failed"
                if run.error is not None:
                    entry["error"] = run.error
                result["sweep"][label] = entry
        result["best_peer"] = best_peers(result)
    return result


BEST_KINDS = {"core": "animtool", "meshopt": "animtool --meshopt", "meshopt-khr": KHR_OURS}


def is_khr(setting: str) -> bool:
    """True for a setting that writes KHR_meshopt_compression."""
    return setting in KHR_TOOLS or " -cz " in f" {setting} "


def best_peers(result: dict[str, Any]) -> dict[str, Any]:
    """The smallest peer setting that holds the bound (and the weights tolerance), for core
    glTF (settings without meshopt), for meshopt (any setting but the KHR ones) and for
    meshopt-khr (any setting); with animtool's ratio."""
    settings = {t: {**e, "meshopt": t in MESHOPT_TOOLS} for t, e in result["tools"].items()
                if not t.startswith("animtool")}
    settings.update(result.get("sweep", {}))
    holding = {t: e for t, e in settings.items() if e.get("status") == "ok"
               and not e["exceeds_bound"] and not e["exceeds_weights"]}
    out: dict[str, Any] = {}
    for kind, tool in BEST_KINDS.items():
        pool = {t: e for t, e in holding.items() if kind == "meshopt-khr"
                or (kind == "meshopt" and not is_khr(t)) or not e["meshopt"]}
        mine = result["tools"].get(tool, {})
        if not pool:
            out[kind] = None
            continue
        label = min(pool, key=lambda t: pool[t]["bytes"])
        ours = mine.get("bytes") if mine.get("status") == "ok" else None
        out[kind] = {"setting": label, "bytes": pool[label]["bytes"], "animtool_bytes": ours,
                     "ratio": ours / pool[label]["bytes"] if ours is not None
                     and pool[label]["bytes"] else None}
    return out


# ---------------------------------------------------------------------------- reporting
def versions(use_cli: bool) -> dict[str, Any]:
    def out_of(cmd: list[str]) -> str:
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, env=peer_env(),
                                  timeout=60, check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return f"unavailable ({type(exc).__name__})"
        return last_line(proc.stdout, proc.stderr)

    def npm_version(pkg: str) -> str | None:
        p = PEERS_PREFIX / "node_modules" / pkg / "package.json"
        try:
            return json.loads(p.read_text()).get("version")
        except (OSError, ValueError):
            return None

    def git(*args: str) -> str:
        try:
            proc = subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True,
                                  text=True, timeout=60, check=False)
        except (OSError, subprocess.TimeoutExpired):
            return "?"
        return proc.stdout

    dirty = [ln[3:] for ln in git("status", "--porcelain", "--", "animtool").splitlines()
             if len(ln) > 3]
    return {
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "animtool": animtool.__version__,
        "animtool_git": git("rev-parse", "--short", "HEAD").strip()
                        + (f" + uncommitted {','.join(dirty)}" if dirty else ""),
        "animtool_cli_compress": use_cli,
        "node": out_of(["node", "--version"]),
        "gltfpack": f"{out_of([str(PEERS_BIN / 'gltfpack'), '-v'])} "
                    f"(npm {npm_version('gltfpack')})",
        "gltf-transform": out_of([str(PEERS_BIN / "gltf-transform"), "--version"]),
    }


def fmt_bytes(n: float | None) -> str:
    return "-" if n is None else f"{int(n):,}"


def print_asset(res: dict[str, Any]) -> None:
    name = Path(res["asset"]).name
    print(f"\n== {name}: {res['clips']} clip(s), source animation {res['source_bytes']:,} B, "
          f"rig height {res['rig_height']:.4g}, bound {res['bound']:.3g}, "
          f"shell {res['shell']:.3g} (scene units)")
    print("  (! = over the bound / over the weights tolerance; frac = of source animation bytes)")
    print(f"  {'tool':<32} {'anim B':>9} {'frac':>6} {'err/bound':>10} {'mm@1.8m':>8} "
          f"{'p99/bnd':>8} {'weights':>8} {'time ms':>8}  notes")
    for tool, t in res["tools"].items():
        time_ms = "-" if t.get("wall_s") is None else f"{t['wall_s'] * 1000:.0f}"
        if t["status"] != "ok":
            print(f"  {tool:<32} {'FAILED':>9} {'':>6} {'':>10} {'':>8} {'':>8} {'':>8} "
                  f"{time_ms:>8}  {t['error']}")
            continue
        frac = t["bytes"] / res["source_bytes"] if res["source_bytes"] else float("nan")
        notes = list(t["flags"])
        if t["bytes"] != t["decoded_bytes"]:
            notes.insert(0, f"decoded {t['decoded_bytes']:,} B")
        if tool == "animtool":
            lib_ms = statistics.median(t["library_times"]) * 1000
            notes.insert(0, f"{t['timed']} timed; library load+compress+save {lib_ms:.0f} ms, "
                            f"compress call {t['compress_call_s'] * 1000:.0f} ms")
        over = "!" if t["exceeds_bound"] else " "
        w_over = "!" if t["exceeds_weights"] else " "
        print(f"  {tool:<32} {fmt_bytes(t['bytes']):>9} {frac:>6.3f} "
              f"{t['error_over_bound']:>9.2f}{over} {t['mm_at_1_8m']:>8.3f} "
              f"{t['p99_error'] / res['bound']:>8.2f} {t['max_weights_error']:>7.1e}{w_over} "
              f"{time_ms:>8}  {'; '.join(notes)}")


def totals(results: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for tool in TOOLS:
        ok = [r for r in results if r["tools"].get(tool, {}).get("status") == "ok"]
        both = [r for r in ok if r["tools"]["animtool"].get("status") == "ok"]
        src = sum(r["source_bytes"] for r in ok)
        tb = sum(r["tools"][tool]["bytes"] for r in ok)
        tt = sum(r["tools"][tool]["wall_s"] for r in ok)
        a_b = sum(r["tools"]["animtool"]["bytes"] for r in both)
        p_b = sum(r["tools"][tool]["bytes"] for r in both)
        a_t = sum(r["tools"]["animtool"]["wall_s"] for r in both)
        a_lib = sum(statistics.median(r["tools"]["animtool"]["library_times"]) for r in both)
        p_t = sum(r["tools"][tool]["wall_s"] for r in both)
        out[tool] = {
            "assets_ok": len(ok),
            "assets_failed": [Path(r["asset"]).name for r in results if r not in ok],
            "bytes": tb,
            "source_bytes": src,
            "fraction": tb / src if src else None,
            "exceeds_bound": [Path(r["asset"]).name for r in ok
                              if r["tools"][tool]["exceeds_bound"]],
            "exceeds_weights": [Path(r["asset"]).name for r in ok
                                if r["tools"][tool]["exceeds_weights"]],
            "worst_error_over_bound": max((r["tools"][tool]["error_over_bound"] for r in ok),
                                          default=None),
            "wall_s": tt,
            "animtool_over_peer_bytes": a_b / p_b if p_b else None,
            "animtool_over_peer_time": a_t / p_t if p_t else None,
            "animtool_library_over_peer_time": a_lib / p_t if p_t else None,
            "common_assets": len(both),
        }
    return out


SPEED_OURS = "animtool --meshopt"
SPEED_PEER = "gltf-transform resample+meshopt"


def speed_criterion(results: list[dict[str, Any]]) -> dict[str, Any]:
    """Issue 23's speed criterion: ``animtool --meshopt`` time over glTF-Transform
    resample+meshopt time on the median file by size and on the two largest files.

    The files are chosen among those both tools processed (``left_out`` names the others); the
    median is the lower middle one when the count is even. ``holds``: every ratio <= 1.
    """
    def ok(r: dict[str, Any], tool: str) -> bool:
        t = r["tools"].get(tool, {})
        return t.get("status") == "ok" and t.get("wall_s") is not None

    both = sorted((r for r in results if ok(r, SPEED_OURS) and ok(r, SPEED_PEER)),
                  key=lambda r: (r["file_bytes"], Path(r["asset"]).name))
    left_out = [Path(r["asset"]).name for r in results if r not in both]
    picks: list[tuple[str, dict[str, Any]]] = []
    if both:
        picks.append(("median", both[(len(both) - 1) // 2]))
        picks += [(f"largest {k + 1}", r) for k, r in enumerate(both[::-1][:2])]
    files = []
    for role, r in picks:
        ours, peer = r["tools"][SPEED_OURS]["wall_s"], r["tools"][SPEED_PEER]["wall_s"]
        files.append({"role": role, "asset": Path(r["asset"]).name, "file_bytes": r["file_bytes"],
                      "animtool_s": ours, "peer_s": peer, "ratio": ours / peer if peer else None})
    ratios = [f["ratio"] for f in files]
    return {"ours": SPEED_OURS, "peer": SPEED_PEER, "files": files, "left_out": left_out,
            "holds": bool(files) and all(x is not None and x <= 1.0 for x in ratios)}


def add_one_process_times(speed: dict[str, Any], results: list[dict[str, Any]],
                          repeat: int) -> None:
    """Beside each speed file's time (clips spread over the cores, the default), the same
    command with ``--jobs 1``: what one process takes (``animtool_one_process_s``)."""
    paths = {Path(r["asset"]).name: Path(r["asset"]) for r in results}
    exe = animtool_exe() or "animtool"
    for f in speed["files"]:
        with tempfile.TemporaryDirectory(prefix="compress_vs_peers_jobs1_") as tmp:
            out = Path(tmp) / "jobs1.glb"
            times, err = repeated(lambda out=out, f=f: run_cmd(
                [exe, "compress", str(paths[f["asset"]]), "-o", str(out), "--meshopt",
                 "--jobs", "1"])[2], repeat)
        f["animtool_one_process_s"] = None if err else statistics.median(times)


def print_speed(speed: dict[str, Any]) -> None:
    """The speed criterion's line under the totals."""
    parts = [f"{f['role']} {f['asset']} ({f['file_bytes']:,} B) "
             f"{f['animtool_s']:.2f} s / {f['peer_s']:.2f} s = "
             f"{'-' if f['ratio'] is None else format(f['ratio'], '.3f')}"
             + (f" (one process: {f['animtool_one_process_s']:.2f} s)"
                if f.get("animtool_one_process_s") is not None else "")
             for f in speed["files"]]
    verdict = "holds" if speed["holds"] else "does not hold"
    print(f"  speed ({speed['ours']} time / {speed['peer']} time, per file): "
          + ("; ".join(parts) or "no file both tools processed") + f"; {verdict}"
          + (f" (not both processed: {', '.join(speed['left_out'])})"
             if speed["left_out"] else ""))


def print_best(results: list[dict[str, Any]]) -> dict[str, Any]:
    """Per asset, the best bound-holding peer setting and animtool's ratio to it; totals."""
    print("\n== against the best peer setting that holds the bound (per asset; core = no "
          "meshopt, meshopt = any setting but KHR_meshopt_compression's, meshopt-khr = any "
          "setting)")
    out: dict[str, Any] = {}
    for kind in BEST_KINDS:
        ours = peer = 0
        worst = (0.0, "")
        missing = []
        print(f"  {kind}:")
        for r in results:
            best = r.get("best_peer", {}).get(kind)
            name = Path(r["asset"]).name
            if best is None or best["animtool_bytes"] is None:
                missing.append(name)
                print(f"    {name:<28} no peer setting holds the bound")
                continue
            ours += best["animtool_bytes"]
            peer += best["bytes"]
            worst = max(worst, (best["ratio"], name))
            print(f"    {name:<28} animtool {best['animtool_bytes']:>8,} B  best peer "
                  f"{best['bytes']:>8,} B  ratio {best['ratio']:.3f}  ({best['setting']})")
        total = ours / peer if peer else None
        print(f"    total: animtool {ours:,} B / best peers {peer:,} B = "
              f"{'-' if total is None else f'{total:.3f}'}; worst asset {worst[0]:.3f} "
              f"({worst[1]}); no holding peer: {', '.join(missing) or 'none'}")
        out[kind] = {"animtool_bytes": ours, "peer_bytes": peer, "ratio": total,
                     "worst_ratio": worst[0], "worst_asset": worst[1], "no_holding_peer": missing}
    return out


def print_totals(tot: dict[str, Any]) -> None:
    print("\n== totals (bytes over assets the tool processed; ratios over assets both did)")
    print(f"  {'tool':<32} {'ok':>3} {'anim B':>9} {'src B':>9} {'frac':>6} {'>bound':>6} "
          f"{'>wts':>4} {'worst/bnd':>10} {'time s':>7} {'at/peer B':>9} {'at/peer t':>9} "
          f"{'lib/peer t':>10}")
    for tool, t in tot.items():
        def ratio(x: float | None) -> str:
            return "-" if x is None else f"{x:.3f}"
        print(f"  {tool:<32} {t['assets_ok']:>3} {t['bytes']:>9,} {t['source_bytes']:>9,} "
              f"{ratio(t['fraction']):>6} {len(t['exceeds_bound']):>6} "
              f"{len(t['exceeds_weights']):>4} "
              f"{ratio(t['worst_error_over_bound']):>10} {t['wall_s']:>7.2f} "
              f"{ratio(t['animtool_over_peer_bytes']):>9} {ratio(t['animtool_over_peer_time']):>9} "
              f"{ratio(t['animtool_library_over_peer_time']):>10}")
    for tool, t in tot.items():
        bits = []
        if t["assets_failed"]:
            bits.append(f"failed on {', '.join(t['assets_failed'])}")
        if t["exceeds_bound"]:
            bits.append(f"over the bound on {', '.join(t['exceeds_bound'])}")
        if t["exceeds_weights"]:
            bits.append(f"over the weights tolerance on {', '.join(t['exceeds_weights'])}")
        if bits:
            print(f"  {tool}: " + "; ".join(bits))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--assets", type=Path, action="append", default=None, metavar="DIR",
                        help="folder of *.glb / *.gltf (recursive); may be given several times "
                             "(default: ../shared/assets/gltf, multi and rigs)")
    parser.add_argument("--out", type=Path, default=None, help="write all numbers as JSON")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per tool and asset")
    parser.add_argument("--no-sweep", action="store_true",
                        help="skip the sweep of peer settings (best setting holding the bound)")
    args = parser.parse_args()

    folders = list(args.assets or DEFAULT_ASSETS)
    for folder in folders:
        if not folder.is_dir():
            sys.exit(f"--assets {folder}: not a folder")
    paths = sorted({p.resolve() for folder in folders for pat in ("*.glb", "*.gltf")
                    for p in folder.rglob(pat)})
    if not paths:
        sys.exit(f"no *.glb / *.gltf under {', '.join(map(str, folders))}")
    use_cli = cli_has_compress()
    machine = versions(use_cli)
    print("machine: " + ", ".join(f"{k}={v}" for k, v in machine.items()))
    print(f"assets: {', '.join(map(str, folders))} ({len(paths)} files); "
          f"time = median of {args.repeat} "
          f"(1 when a run > {SLOW_RUN:.0f} s); animtool timed via "
          f"{'CLI' if use_cli else 'library (load+compress+save; no compress CLI command)'}")
    t_start = time.perf_counter()
    # warm up (numba JIT, imports) so the first asset's animtool time is not compile time
    animated = [p for p in paths if _has_animations(p)] or paths
    smallest = min(animated, key=lambda p: p.stat().st_size)
    try:
        C.run(animtool.load(smallest), C.CompressOptions())
    except Exception as exc:
        print(f"warm-up on {smallest.name} failed: {exc}")
    results = []
    for path in paths:
        try:
            res = bench_asset(path, max(1, args.repeat), use_cli, sweep=not args.no_sweep)
        except Exception as exc:  # the source itself cannot be loaded or compressed
            print(f"\n== {path.name}: skipped ({type(exc).__name__}: {last_line(str(exc))})")
            results.append({"asset": str(path), "skipped": f"{type(exc).__name__}: {exc}"})
            continue
        results.append(res)
        if "skipped" in res:
            print(f"\n== {path.name}: skipped ({res['skipped']})")
            continue
        print_asset(res)
    done = [r for r in results if "skipped" not in r]
    tot = totals(done)
    print_totals(tot)
    speed = speed_criterion(done)
    add_one_process_times(speed, done, args.repeat)
    print_speed(speed)
    best = print_best(done)
    elapsed = time.perf_counter() - t_start
    print(f"\nbenchmark wall time {elapsed:.1f} s")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"machine": machine, "repeat": args.repeat,
                                        "elapsed_s": elapsed, "assets": results,
                                        "totals": tot, "speed": speed,
                                        "best_peer": best}, indent=1,
                                       default=_json_default) + "\n")
        print(f"wrote {args.out}")


def _has_animations(path: Path) -> bool:
    try:
        return bool(read_gltf_json(path).get("animations"))
    except (OSError, ValueError):
        return False


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, set):
        return sorted(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


if __name__ == "__main__":
    main()
