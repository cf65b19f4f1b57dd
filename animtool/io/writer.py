"""Write an Asset back to ``.glb`` or ``.gltf`` + ``.bin``, losslessly.

What is kept: the source JSON, field for field (``asset.copyright``, ``generator``, extras,
extensions, unknown properties). An animation whose clip no pass replaced is written as it was,
with its accessors untouched. A changed clip gets new channels, samplers and accessors (FLOAT,
or the track's stored format for rotations and weights), with ``min``/``max`` on every accessor
it writes (channels the tracks do not model, such as ``KHR_animation_pointer``, are written
from the clip's passthrough channels, their elements byte for byte); accessors and buffer
views that only the old animation used are dropped and the indices of everything else are
renumbered. The binary data is rebuilt by copying every kept
buffer view's bytes unchanged (keeping each one's 4-byte alignment phase), then appending the
new animation data. External images are embedded when the output does not sit beside them,
and data-URI images go into the BIN chunk of a GLB (data URIs stay as they are in a .gltf).

Output is written to temporary files that are renamed into place: a failure leaves nothing.
"""

from __future__ import annotations

import copy
import mimetypes
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from animtool.core import transform
from animtool.core.asset import Asset, NewNode
from animtool.core.clip import Clip, StoredArray, Track
from animtool.errors import InputError, OutputError
from animtool.io import container
from animtool.io import meshopt as mo
from animtool.io.accessors import COMPONENT_DTYPES, FLOAT, SHORT, encode
from animtool.io.source import ALLOWED_OUTPUT

# Extensions whose JSON may reference accessors or buffer views, and which this writer renumbers.
_KNOWN_SAFE_EXTENSIONS_PREFIXES = ("KHR_", "EXT_texture_", "EXT_lights_", "MSFT_", "ADOBE_")
_RENUMBERED_EXTENSIONS = {"KHR_draco_mesh_compression", "EXT_mesh_gpu_instancing"}
_OUTPUT_TYPE = {"translation": "VEC3", "rotation": "VEC4", "scale": "VEC3", "weights": "SCALAR"}


MESHOPT_MODES = (None, "required", "fallback", "khr-required", "khr-fallback")


def _flavour(meshopt: str) -> mo.Flavour:
    """The extension a meshopt writer mode declares: ``khr-*`` KHR_meshopt_compression with
    the version-1 bitstream, else EXT_meshopt_compression."""
    return mo.KHR if meshopt.startswith("khr-") else mo.EXT


def save(asset: Asset, path: str | Path, *, overwrite_input: bool = False,
         meshopt: str | None = None) -> list[Path]:
    """Write ``asset`` to ``path`` (``.glb`` or ``.gltf`` by extension); returns files written.

    The input file (and its buffers) are never overwritten unless ``overwrite_input`` is set.
    ``meshopt``: write rebuilt animation data as EXT_meshopt_compression buffer views, either
    ``"required"`` (no fallback data; the extension is required) or ``"fallback"`` (plain data
    kept beside it for readers without the extension); ``"khr-required"`` and
    ``"khr-fallback"`` the same as KHR_meshopt_compression, in its version-1 bitstream.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".glb", ".gltf"):
        raise OutputError(f"Expected an output path ending in .glb or .gltf, got {path.name!r}")
    src = asset.source
    inputs = set()
    if src is not None and src.path is not None:
        inputs = {src.path.resolve(), *(p.resolve() for p in src.buffer_files)}
    document, binary = build_document(asset, path.parent, "glb" if suffix == ".glb" else "gltf",
                                      meshopt)
    files: dict[Path, bytes] = {}
    if suffix == ".glb":
        files[path] = container.glb_bytes(document, binary)
    else:
        if binary is not None:
            bin_path = path.with_suffix(".bin")
            document["buffers"][0]["uri"] = quote(bin_path.name)
            files[bin_path] = binary
        files[path] = container.gltf_json_bytes(document)
    clash = [p for p in files if p.resolve() in inputs]
    if clash and not overwrite_input:
        raise OutputError(
            f"Refusing to overwrite the input {clash[0]}: name another output (or --in-place)"
        )
    container.atomic_write(files)
    return list(files)


def to_bytes(asset: Asset, *, meshopt: str | None = None) -> bytes:
    """The asset as GLB bytes, in memory (images outside the document are embedded)."""
    document, binary = build_document(asset, None, "glb", meshopt)
    return container.glb_bytes(document, binary)


@dataclass
class _Blob:
    """Bytes of one output buffer view, with the alignment phase they must keep.

    ``compressed``: the meshopt stream of these bytes, with the stride, count and filter the
    extension records, when the view is to be written compressed.
    """

    data: bytes
    phase: int  # required (offset % 4)
    compressed: tuple[bytes, int, int, str | None] | None = None


def build_document(asset: Asset, out_dir: Path | None, kind: str,
                   meshopt: str | None = None) -> tuple[dict[str, Any], bytes | None]:
    """The output JSON and its single binary buffer (``None`` when there is no binary data)."""
    src = asset.source
    if src is None:
        raise OutputError("Asset has no source document to write (load one with animtool.load)")
    if meshopt not in MESHOPT_MODES:
        raise OutputError(f"Expected meshopt in {MESHOPT_MODES}, got {meshopt!r}")
    flavour = None if meshopt is None else _flavour(meshopt)
    if flavour is not None:
        mo.require()
    doc: dict[str, Any] = copy.deepcopy(src.document)
    _add_new_nodes(doc, asset.new_nodes)
    _write_node_transforms(doc, asset)
    old_binds = _detach_edited_skins(doc, asset)
    source_animations: list[dict[str, Any]] = doc.get("animations", [])
    kept = {i for c in asset.clips if (i := asset.is_source_clip(c)) is not None}

    # 1. drop accessors (and buffer views) that only the replaced or removed animations used
    dropped = _animation_accessors(source_animations, set(range(len(source_animations))) - kept)
    image_views = _strip_meshes(doc) if asset.strip_meshes else set()
    dropped |= _stripped_accessors(src.document, asset.strip_meshes)
    doc["animations"] = [source_animations[i] for i in sorted(kept)]
    removable = (dropped | old_binds) - _referenced_accessors(doc)
    blobs: dict[int, _Blob] = {}  # buffer-view index -> the data to write for it
    _decode_meshopt_views(doc, src, blobs)
    if (removable or image_views) and _can_renumber(doc):
        shared = _remove_accessors(doc, removable, image_views)
        _repack_views(doc, shared, src.buffers, blobs)
    kept_json = dict(zip(sorted(kept), doc["animations"], strict=True))

    # 2. animations in clip order: unchanged ones as they were, changed ones rebuilt
    new_data = _NewData(doc.setdefault("accessors", []), doc.setdefault("bufferViews", []),
                        blobs, flavour, dedupe=asset.share_accessors)
    _add_inverse_binds(doc, asset, new_data)
    animations: list[dict[str, Any]] = []
    for clip in asset.clips:
        src_index = asset.is_source_clip(clip)
        if src_index is not None:
            animations.append(kept_json[src_index])
        else:
            animations.append(_build_animation(clip, new_data, source_animations, asset))
    new_data.finish()
    if animations:
        doc["animations"] = animations
    else:
        doc.pop("animations", None)
    _animated_matrix_nodes_to_trs(doc, animations, asset)

    # 3. embed external images when the output will not sit beside them
    _embed_images(doc, src, out_dir, kind, blobs)

    # 4. rebuild the binary: every buffer view's bytes copied, new data appended
    required = meshopt is not None and meshopt.endswith("required")
    extension = (flavour or mo.EXT).extension
    binary = _rebuild_binary(doc, src.buffers, blobs, extension, required)
    _declare_meshopt(doc, extension, views_compressed=any(b.compressed for b in blobs.values()),
                     required=required)
    if not doc.get("accessors"):
        doc.pop("accessors", None)
    if not doc.get("bufferViews"):
        doc.pop("bufferViews", None)
    return doc, binary


def _add_new_nodes(doc: dict[str, Any], new_nodes: Sequence[NewNode]) -> None:
    """Append the nodes a pass added (``Asset.new_nodes``), each in its child's place."""
    nodes = doc.setdefault("nodes", []) if new_nodes else doc.get("nodes", [])
    for added in new_nodes:
        if added.index != len(nodes) or not 0 <= added.child < len(nodes):
            raise OutputError(f"Expected new node {added.name!r} at index {len(nodes)} above a "
                              f"node in 0..{len(nodes) - 1}, got index {added.index} above "
                              f"{added.child}")
        nodes.append({"name": added.name, "children": [added.child]})
        for holder, key in [(n, "children") for n in nodes[:added.index]] + [
                (sc, "nodes") for sc in doc.get("scenes", [])]:
            items = holder.get(key, [])
            if added.child in items:
                holder[key] = [added.index if i == added.child else i for i in items]


# ---------------------------------------------------------------------------- edited rest / binds
def _write_node_transforms(doc: dict[str, Any], asset: Asset) -> None:
    """Write the rest TRS of every node a pass edited (``Asset.edited_nodes``) from
    ``asset.scene``; a ``matrix`` node becomes TRS (refused when its matrix has shear, which
    the loader's TRS cannot carry). Identity parts are left out, as glTF's defaults."""
    nodes = doc.get("nodes", [])
    for n in asset.edited_nodes:
        b = asset.scene.bone_of_node(n)
        if b is None or not 0 <= n < len(nodes):
            raise OutputError(f"Expected edited node {n} in 0..{len(nodes) - 1}", "/nodes")
        node = nodes[n]
        if "matrix" in node:
            m = np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
            back = transform.trs_to_matrix(*transform.matrix_to_trs(m))
            if not np.allclose(back, m, rtol=0, atol=1e-6 * max(1.0, float(np.abs(m).max()))):
                raise OutputError(f"Node {n} has a matrix with shear, which cannot be baked into "
                                  "TRS (expected rotation and scale only)", f"/nodes/{n}/matrix")
            del node["matrix"]
        t = asset.scene.rest_translation[b]
        r = asset.scene.rest_rotation[b]
        s = asset.scene.rest_scale[b]
        for key, value, default in (("translation", t, (0.0, 0.0, 0.0)),
                                    ("rotation", r, (0.0, 0.0, 0.0, 1.0)),
                                    ("scale", s, (1.0, 1.0, 1.0))):
            if np.array_equal(value, default):
                node.pop(key, None)
            else:
                node[key] = [float(v) for v in value]


def _detach_edited_skins(doc: dict[str, Any], asset: Asset) -> set[int]:
    """Unhook the inverse bind accessors of edited skins; returns their accessor indices."""
    old: set[int] = set()
    skins = doc.get("skins", [])
    for si in asset.edited_skins:
        if not 0 <= si < len(skins):
            raise OutputError(f"Expected edited skin {si} in 0..{len(skins) - 1}", "/skins")
        index = skins[si].pop("inverseBindMatrices", None)
        if isinstance(index, int):
            old.add(index)
    return old


def _add_inverse_binds(doc: dict[str, Any], asset: Asset, new_data: _NewData) -> None:
    """A new FLOAT MAT4 accessor (column-major) for every edited skin's inverse binds."""
    binds = {b.index: b.inverse_bind for sk in asset.skeletons for b in sk.skins}
    for si in asset.edited_skins:
        flat = np.asarray(binds[si]).transpose(0, 2, 1).reshape(-1, 16)
        doc["skins"][si]["inverseBindMatrices"] = new_data.add(flat, FLOAT, False, "MAT4")


def _animated_matrix_nodes_to_trs(doc: dict[str, Any], animations: list[dict[str, Any]],
                                  asset: Asset) -> None:
    """Give every node that an animation channel targets TRS properties instead of ``matrix``.

    glTF 2.0 (3.7.3.2): a node targeted by animation must not have ``matrix``. The loader has
    decomposed each matrix into the rest TRS kept in ``asset.scene``; this writes it back in
    TRS form, and refuses matrices that TRS cannot express (shear).
    """
    nodes = doc.get("nodes", [])
    targets = {ch.get("target", {}).get("node") for anim in animations
               for ch in anim.get("channels", [])}
    for n in sorted(t for t in targets if isinstance(t, int) and 0 <= t < len(nodes)):
        node = nodes[n]
        if "matrix" not in node:
            continue
        b = asset.scene.bone_of_node(n)
        if b is None:
            continue
        t = asset.scene.rest_translation[b]
        r = asset.scene.rest_rotation[b]
        s = asset.scene.rest_scale[b]
        m = np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
        back = transform.trs_to_matrix(t, r, s)
        if not np.allclose(back, m, rtol=1e-6, atol=1e-6 * max(1.0, float(np.abs(m).max()))):
            raise OutputError(f"Node {n} is animated but its matrix has shear, which TRS cannot "
                              "express", f"/nodes/{n}/matrix")
        del node["matrix"]
        if np.any(t != 0):
            node["translation"] = [float(v) for v in t]
        if np.any(r != np.array([0.0, 0.0, 0.0, 1.0])):
            node["rotation"] = [float(v) for v in r]
        if np.any(s != 1):
            node["scale"] = [float(v) for v in s]


def _animation_accessors(animations: list[dict[str, Any]], which: set[int]) -> set[int]:
    out: set[int] = set()
    for i in which:
        for s in animations[i].get("samplers", []):
            for key in ("input", "output"):
                if isinstance(s.get(key), int):
                    out.add(s[key])
    return out


def _build_animation(clip: Clip, new_data: _NewData, source_animations: list[dict[str, Any]],
                     asset: Asset) -> dict[str, Any]:
    anim: dict[str, Any] = {}
    origin = next((i for i, c in enumerate(asset.source_clips) if c.name == clip.name), None)
    if origin is not None:
        for key in ("extras", "extensions"):
            if key in source_animations[origin]:
                anim[key] = copy.deepcopy(source_animations[origin][key])
    if clip.extras:
        extras = anim.get("extras")
        anim["extras"] = {**(extras if isinstance(extras, dict) else {}),
                          **copy.deepcopy(dict(clip.extras))}
    if origin is None:
        anim["name"] = clip.name
    elif "name" in source_animations[origin]:  # as the source had it (a duplicate stays one)
        anim["name"] = copy.deepcopy(source_animations[origin]["name"])
    # else the source animation was unnamed: it stays unnamed (the loader called it
    # animation_<i>, and so will the next reader)
    samplers: list[dict[str, Any]] = []
    channels: list[dict[str, Any]] = []
    time_accessors: dict[bytes, int] = {}
    sampler_of: dict[tuple[int, str, int], int] = {}  # identical samplers (with dedupe)
    for tr in clip.tracks:
        tkey = tr.times.astype(np.float32).tobytes()
        if tkey not in time_accessors:
            time_accessors[tkey] = new_data.add(tr.times[:, None], FLOAT, False, "SCALAR")
        out = _add_output(tr, new_data)
        key = (time_accessors[tkey], tr.interpolation, out)
        if key not in sampler_of or not new_data.dedupe:
            sampler_of[key] = len(samplers)
            samplers.append({"input": time_accessors[tkey], "interpolation": tr.interpolation,
                             "output": out})
        channels.append({"sampler": sampler_of[key], "target": {"node": tr.node,
                                                                  "path": tr.path}})
    for pt in clip.passthrough:
        tkey = pt.input.data.astype(np.float32).tobytes()
        if tkey not in time_accessors:
            time_accessors[tkey] = new_data.add_stored(pt.input, order=(1 << 30, pt.label))
        samplers.append({"input": time_accessors[tkey], "interpolation": pt.interpolation,
                         "output": new_data.add_stored(pt.output, order=(1 << 30, pt.label)),
                         **copy.deepcopy(dict(pt.sampler_fields))})
        channels.append({"sampler": len(samplers) - 1, "target": copy.deepcopy(dict(pt.target)),
                         **copy.deepcopy(dict(pt.channel_fields))})
    anim["channels"] = channels
    anim["samplers"] = samplers
    return anim


def _add_output(tr: Track, new_data: _NewData) -> int:
    fmt = tr.output_format
    if tr.path in ("rotation", "weights") and (fmt.component_type, fmt.normalized) not in \
            ALLOWED_OUTPUT[tr.path]:
        raise OutputError(
            f"Expected {tr.path} output stored as FLOAT or a normalized BYTE/UNSIGNED_BYTE/SHORT/"
            f"UNSIGNED_SHORT (glTF 2.0), got componentType {fmt.component_type} "
            f"normalized={fmt.normalized} on node {tr.node}"
        )
    if tr.path in ("translation", "scale"):
        fmt_type, normalized = FLOAT, False
    else:
        fmt_type, normalized = fmt.component_type, fmt.normalized and fmt.component_type != FLOAT
    keys = tr.values.reshape(-1, tr.width)  # one key per row (weights: one per target)
    flat = keys.reshape(-1, 1) if tr.path == "weights" else keys
    filtered = None
    if new_data.compress and tr.interpolation != "CUBICSPLINE":
        if fmt.filter == "QUATERNION" and fmt_type == SHORT and normalized:
            filtered = (mo.quaternion_rows_for(keys, fmt.bits), "QUATERNION")
        elif fmt.filter == "EXPONENTIAL" and fmt_type == FLOAT:
            # a key's values share an exponent, as the compressor chose them (the decoded
            # bytes are the accessor's elements either way)
            filtered = (mo.exponential_rows(keys, fmt.bits), "EXPONENTIAL")
    # weights are SCALAR (2-byte elements when quantized); one key's weights make a codec row
    # when that is a multiple of 4 bytes, so a meshopt stream delta-codes them key to key
    row_bytes = (tr.width * COMPONENT_DTYPES[fmt_type].itemsize
                 if new_data.compress and tr.path == "weights" and filtered is None else None)
    return new_data.add(flat, fmt_type, normalized, _OUTPUT_TYPE[tr.path], filtered,
                        order=(tr.node, tr.path), row_bytes=row_bytes)


class _NewData:
    """Accessors and buffer views for rebuilt animation data.

    Plain output gets one buffer view per accessor. With meshopt (``compress``), accessors
    whose rows are a multiple of 4 bytes are packed, per (row size, filter), into one buffer
    view for the whole file, encoded as one meshopt stream (``flavour``'s): the codec's
    per-stream headers and tail (about 40 bytes) are paid once, not once per track, and the
    delta coding runs across tracks. QUATERNION and EXPONENTIAL filters store their bit count
    and exponents per element, so tracks with different bits share a view.
    """

    def __init__(self, accessors: list[dict[str, Any]], views: list[dict[str, Any]],
                 blobs: dict[int, _Blob], flavour: mo.Flavour | None, dedupe: bool = False):
        self.accessors = accessors
        self.views = views
        self.blobs = blobs
        self.flavour = flavour
        self.compress = flavour is not None
        self.dedupe = dedupe
        # (row bytes, filter) -> [view index, [(order, arrival, bytes, codec rows, accessor)]]
        self._groups: dict[tuple[int, str | None], list[Any]] = {}
        # with ``dedupe`` (Asset.share_accessors), identical accessors (the same bytes, type
        # and filter) are written once, file-wide: key times and outputs shared across clips
        self._same: dict[tuple[Any, ...], int] = {}

    def add(self, values: np.ndarray, component_type: int, normalized: bool, type_: str,
            filtered: tuple[np.ndarray, str] | None = None, order: Any = (),
            row_bytes: int | None = None) -> int:
        """Index of a new accessor holding ``values`` ``(N, C)``; filtered rows when given.

        ``order``: where the rows go in a packed view (sorted by it, then by arrival), so
        similar tracks (one node's across clips) sit together and delta-code well.
        ``row_bytes``: the codec row of unfiltered data, when not one element (a multiple of 4
        that divides the data: the decoded bytes are the same, the codec sees wider rows)."""
        data, lo, hi = encode(values, component_type, normalized)
        if row_bytes is not None and data and (row_bytes % 4 or len(data) % row_bytes):
            row_bytes = None
        if row_bytes is not None and filtered is None and data:
            filtered = (np.frombuffer(data, np.uint8).reshape(-1, row_bytes), None)
        same = (type_, component_type, normalized, data,
                None if filtered is None else (filtered[1], filtered[0].tobytes()))
        if self.dedupe and same in self._same:
            return self._same[same]
        index = self._place(data, len(values), component_type, normalized, type_, lo, hi,
                            filtered, order)
        if self.dedupe:
            self._same[same] = index
        return index

    def add_stored(self, stored: StoredArray, order: Any = ()) -> int:
        """Index of a new accessor holding ``stored``'s elements byte for byte."""
        raw = np.ascontiguousarray(stored.data)
        as_number = float if stored.component_type == FLOAT else int
        lo = [as_number(v) for v in raw.min(axis=0)]
        hi = [as_number(v) for v in raw.max(axis=0)]
        return self._place(raw.tobytes(), len(raw), stored.component_type, stored.normalized,
                           stored.type, lo, hi, None, order)

    def _place(self, data: bytes, count: int, component_type: int, normalized: bool,
               type_: str, lo: list[Any], hi: list[Any],
               filtered: tuple[np.ndarray, str] | None, order: Any) -> int:
        stride = len(data) // max(count, 1)
        acc: dict[str, Any] = {"bufferView": None, "componentType": component_type,
                               "count": count, "type": type_, "min": lo, "max": hi}
        if normalized:
            acc["normalized"] = True
        if self.compress and count and (filtered is not None or stride % 4 == 0):
            rows, name = filtered if filtered is not None else (
                np.frombuffer(data, np.uint8).reshape(count, stride), None)
            group = self._groups.get((rows.shape[1], name))
            if group is None:
                group = self._groups[(rows.shape[1], name)] = [len(self.views), []]
                self.views.append({"buffer": 0, "byteOffset": 0, "byteLength": 0})
            acc["bufferView"] = group[0]
            group[1].append((order, len(group[1]), data, np.ascontiguousarray(rows), acc))
        else:
            acc["bufferView"] = len(self.views)
            self.views.append({"buffer": 0, "byteOffset": 0, "byteLength": len(data)})
            self.blobs[acc["bufferView"]] = _Blob(data, 0)
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def finish(self) -> None:
        """Encode every packed view (stored plainly when the codec would not save bytes)."""
        for (stride, name), (view_index, chunks) in self._groups.items():
            chunks.sort(key=lambda c: (c[0], c[1]))
            offset = 0
            for _, _, data, _, acc in chunks:
                if offset:
                    acc["byteOffset"] = offset
                offset += len(data)
            data = b"".join(c[2] for c in chunks)
            rows = np.concatenate([c[3] for c in chunks])
            count = len(rows)
            self.views[view_index]["byteLength"] = len(data)
            stream = mo.encode_rows(rows, self.flavour or mo.EXT)
            # filtered values are fixed points of their filter, so plain data decodes the same
            compressed = (stream, stride, count, name) if len(stream) < len(data) else None
            self.blobs[view_index] = _Blob(data, 0, compressed)
        self._groups.clear()


# ---------------------------------------------------------------------------- references
def _accessor_refs(doc: dict[str, Any]) -> list[tuple[dict[str, Any], str]]:
    """Every (container, key) slot in ``doc`` that holds an accessor index."""
    refs: list[tuple[dict[str, Any], str]] = []
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            attrs = prim.get("attributes", {})
            refs += [(attrs, k) for k in attrs]
            if "indices" in prim:
                refs.append((prim, "indices"))
            for target in prim.get("targets", []):
                refs += [(target, k) for k in target]
    for skin in doc.get("skins", []):
        if "inverseBindMatrices" in skin:
            refs.append((skin, "inverseBindMatrices"))
    for anim in doc.get("animations", []):
        for s in anim.get("samplers", []):
            refs += [(s, k) for k in ("input", "output") if k in s]
    for node in doc.get("nodes", []):
        inst = node.get("extensions", {}).get("EXT_mesh_gpu_instancing")
        if isinstance(inst, dict):
            attrs = inst.get("attributes", {})
            refs += [(attrs, k) for k in attrs]
    return refs


def _view_refs(doc: dict[str, Any]) -> list[tuple[dict[str, Any], str]]:
    refs: list[tuple[dict[str, Any], str]] = []
    for acc in doc.get("accessors", []):
        if "bufferView" in acc:
            refs.append((acc, "bufferView"))
        sparse = acc.get("sparse")
        if isinstance(sparse, dict):
            for part in ("indices", "values"):
                if isinstance(sparse.get(part), dict) and "bufferView" in sparse[part]:
                    refs.append((sparse[part], "bufferView"))
    for img in doc.get("images", []):
        if "bufferView" in img:
            refs.append((img, "bufferView"))
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            draco = prim.get("extensions", {}).get("KHR_draco_mesh_compression")
            if isinstance(draco, dict) and "bufferView" in draco:
                refs.append((draco, "bufferView"))
    return refs


def _referenced_accessors(doc: dict[str, Any]) -> set[int]:
    return {c[k] for c, k in _accessor_refs(doc) if isinstance(c[k], int)}


def _can_renumber(doc: dict[str, Any]) -> bool:
    """True when every extension in use is one whose index references this writer knows."""
    for ext in doc.get("extensionsUsed", []):
        if ext in _RENUMBERED_EXTENSIONS:
            continue
        if not ext.startswith(_KNOWN_SAFE_EXTENSIONS_PREFIXES):
            return False
    return True


_MESH_EXTENSIONS = ("KHR_materials_", "KHR_texture_", "EXT_texture_", "KHR_draco_mesh_compression",
                    "KHR_mesh_quantization", "EXT_mesh_gpu_instancing")


def _stripped_accessors(document: dict[str, Any], strip: bool) -> set[int]:
    """Accessors of the source's meshes (attributes, indices, morph targets), when stripping."""
    if not strip:
        return set()
    view = {"meshes": document.get("meshes", [])}
    return _referenced_accessors(view)


def _strip_meshes(doc: dict[str, Any]) -> set[int]:
    """Remove meshes, materials, textures, images and texture samplers from ``doc`` (nodes
    lose ``mesh``, ``skin`` and ``weights``; skins stay, holding the bind pose); returns the
    buffer views the images used. The animation-only file of ``Asset.strip_meshes``."""
    views = {img["bufferView"] for img in doc.get("images", []) if "bufferView" in img}
    for key in ("meshes", "materials", "textures", "images", "samplers"):
        doc.pop(key, None)
    for node in doc.get("nodes", []):
        for key in ("mesh", "skin", "weights"):
            node.pop(key, None)
        ext = node.get("extensions")
        if isinstance(ext, dict):
            ext.pop("EXT_mesh_gpu_instancing", None)  # instances of the mesh: gone with it
            if not ext:
                del node["extensions"]
    for key in ("extensionsUsed", "extensionsRequired"):
        names = [e for e in doc.get(key, []) if not e.startswith(_MESH_EXTENSIONS)]
        if names:
            doc[key] = names
        else:
            doc.pop(key, None)
    return views


def _remove_accessors(doc: dict[str, Any], removable: set[int],
                      extra_views: set[int] | None = None) -> set[int]:
    """Drop ``removable`` accessors and the buffer views only they used; renumber the rest.

    Returns the (new) indices of buffer views that lost some accessors but keep others: their
    dropped bytes are still inside and :func:`_repack_views` cuts them out.
    """
    accessors = doc["accessors"]
    remap = {}
    kept = []
    for i, acc in enumerate(accessors):
        if i not in removable:
            remap[i] = len(kept)
            kept.append(acc)
    for holder, key in _accessor_refs(doc):
        if isinstance(holder[key], int):
            holder[key] = remap.get(holder[key], holder[key])
    doc["accessors"] = kept
    # buffer views no longer referenced by anything, and referenced before only by removed ones
    removed_views = set()
    for i in removable:
        acc = accessors[i]
        if "bufferView" in acc:
            removed_views.add(acc["bufferView"])
        sparse = acc.get("sparse") or {}
        for part in ("indices", "values"):
            if isinstance(sparse.get(part), dict) and "bufferView" in sparse[part]:
                removed_views.add(sparse[part]["bufferView"])
    removed_views |= extra_views or set()
    still = {c[k] for c, k in _view_refs(doc)}
    drop = removed_views - still
    shared = removed_views & still
    if not drop:
        return shared
    vremap = {}
    views = []
    for i, view in enumerate(doc["bufferViews"]):
        if i not in drop:
            vremap[i] = len(views)
            views.append(view)
    for holder, key in _view_refs(doc):
        holder[key] = vremap.get(holder[key], holder[key])
    doc["bufferViews"] = views
    return {vremap[v] for v in shared}


def _repack_views(doc: dict[str, Any], shared: set[int], buffers: list[bytes | None],
                  blobs: dict[int, _Blob]) -> None:
    """Cut the bytes of dropped accessors out of views that other accessors still use.

    Only plain views (no byteStride, referenced by accessors alone) are repacked; the kept
    accessors' bytes are copied unchanged, each starting on a 4-byte boundary.
    """
    from animtool.io.accessors import element_layout

    users: dict[int, list[dict[str, Any]]] = {v: [] for v in shared}
    others: set[int] = set()
    for holder, key in _view_refs(doc):
        v = holder[key]
        if v not in users:
            continue
        if holder in doc.get("accessors", []) and key == "bufferView":
            users[v].append(holder)
        else:
            others.add(v)  # images, sparse parts, extensions: keep the view whole
    for v, accs in users.items():
        view = doc["bufferViews"][v]
        data = buffers[view["buffer"]]
        if v in others or "byteStride" in view or data is None or not accs:
            continue
        base = view.get("byteOffset", 0)
        out = bytearray()
        for acc in sorted(accs, key=lambda a: a.get("byteOffset", 0)):
            layout = element_layout(acc["componentType"], acc["type"])
            start = base + acc.get("byteOffset", 0)
            out += b"\0" * (-len(out) % 4)
            acc_offset = len(out)
            out += data[start:start + acc["count"] * layout.element_size]
            if acc_offset or "byteOffset" in acc:
                acc["byteOffset"] = acc_offset
        view["byteLength"] = len(out)
        blobs[v] = _Blob(bytes(out), 0)


# ---------------------------------------------------------------------------- binary data
def _embed_images(doc: dict[str, Any], src: Any, out_dir: Path | None, kind: str,
                  blobs: dict[int, _Blob]) -> None:
    same_place = (kind == "gltf" and out_dir is not None and src.base_dir is not None
                  and out_dir.resolve() == src.base_dir.resolve())
    if same_place:
        return
    views = doc.setdefault("bufferViews", [])
    for i, img in enumerate(doc.get("images", [])):
        uri = img.get("uri")
        if not isinstance(uri, str):
            continue
        if uri.startswith("data:"):
            if kind != "glb":
                continue  # a data URI travels with a .gltf as it is
            # in a GLB the bytes belong in the BIN chunk (Khronos DATA_URI_GLB)
            try:
                data = container.decode_data_uri(uri, f"/images/{i}/uri")
            except InputError:
                continue  # kept as it was: not ours to repair
            declared = uri[5:].split(";", 1)[0].split(",", 1)[0]
            mime = img.get("mimeType") or declared or "image/png"
        else:
            try:
                target = container.resolve_local_uri(uri, src.base_dir, f"/images/{i}/uri")
            except InputError:
                continue  # kept as it was: not ours to read
            if not target.is_file():
                continue  # a missing image stays a missing image, as in the input
            data = container.read_file(target)
            mime = img.get("mimeType") or mimetypes.guess_type(target.name)[0] or "image/png"
        view_index = len(views)
        views.append({"buffer": 0, "byteOffset": 0, "byteLength": len(data)})
        blobs[view_index] = _Blob(data, 0)
        del img["uri"]
        img["bufferView"] = view_index
        img["mimeType"] = mime


def _rebuild_binary(doc: dict[str, Any], buffers: list[bytes | None],
                    blobs: dict[int, _Blob], extension: str = mo.EXTENSION,
                    meshopt_required: bool = False) -> bytes | None:
    """Concatenate every buffer view into one buffer; point all views at buffer 0.

    Compressed views (meshopt ``extension``) store their stream in buffer 0; their plain
    data goes there too (fallback), or, when the extension is required, into a second buffer
    that holds no data (``fallback: true``), as the extension defines.
    """
    views = doc.get("bufferViews", [])
    if not views:
        doc.pop("buffers", None)
        return None
    out = bytearray()
    fallback_length = 0
    for i, view in enumerate(views):
        if i in blobs:
            blob = blobs[i]
        else:
            data = buffers[view["buffer"]]
            if data is None:
                raise OutputError(f"Buffer {view['buffer']} has no data to copy",
                                  f"/bufferViews/{i}")
            start = view.get("byteOffset", 0)
            blob = _Blob(bytes(data[start:start + view["byteLength"]]), start % 4)
        if blob.compressed is not None:
            stream, stride, count, filt = blob.compressed
            out += b"\0" * (-len(out) % 4)
            ext: dict[str, Any] = {"buffer": 0, "byteOffset": len(out), "byteLength": len(stream),
                                   "byteStride": stride, "count": count, "mode": "ATTRIBUTES"}
            if filt:
                ext["filter"] = filt
            out += stream
            view.setdefault("extensions", {})[extension] = ext
            if meshopt_required:
                fallback_length += -fallback_length % 4
                view["buffer"] = 1
                view["byteOffset"] = fallback_length
                fallback_length += len(blob.data)
                continue
        out += b"\0" * ((blob.phase - len(out)) % 4)
        view["buffer"] = 0
        if len(out) or "byteOffset" in view:
            view["byteOffset"] = len(out)
        out += blob.data
    first = (doc.get("buffers") or [{}])[0]
    buffer: dict[str, Any] = {k: v for k, v in first.items() if k in ("name", "extras",
                                                                          "extensions")}
    for name in mo.EXTENSIONS:
        buffer.get("extensions", {}).pop(name, None)
    if "extensions" in buffer and not buffer["extensions"]:
        del buffer["extensions"]
    buffer["byteLength"] = len(out)
    doc["buffers"] = [buffer]
    if fallback_length:
        doc["buffers"].append({"byteLength": fallback_length,
                               "extensions": {extension: {"fallback": True}}})
    return bytes(out)


def _decode_meshopt_views(doc: dict[str, Any], src: Any, blobs: dict[int, _Blob]) -> None:
    """Source views stored with a meshopt extension are written back as plain data."""
    from animtool.io.accessors import AccessorReader

    reader: AccessorReader | None = None
    for i, view in enumerate(doc.get("bufferViews", [])):
        ext = view.get("extensions", {})
        found = mo.extension_of(ext)
        name = found[0] if found is not None and isinstance(found[1], dict) else None
        if name is not None:  # as the reader decodes it (a malformed one it reads as plain)
            reader = reader or AccessorReader(src.document, src.buffers)
            blobs[i] = _Blob(reader.meshopt_view(i), 0)
            del ext[name]
            if not ext:
                del view["extensions"]


def _declare_meshopt(doc: dict[str, Any], extension: str, views_compressed: bool,
                     required: bool) -> None:
    """List the meshopt ``extension`` in extensionsUsed/Required exactly when views use it
    (every source view was decoded, so neither meshopt extension is listed otherwise)."""
    for key in ("extensionsUsed", "extensionsRequired"):
        names = [e for e in doc.get(key, []) if e not in mo.EXTENSIONS]
        if views_compressed and (key == "extensionsUsed" or required):
            names.append(extension)
        if names:
            doc[key] = names
        else:
            doc.pop(key, None)
