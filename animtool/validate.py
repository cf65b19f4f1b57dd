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
joints spread over more than :attr:`Limits.explode_factor` times the rest-pose extent.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any
from urllib.parse import unquote

import numpy as np

from animtool.core import quat, transform
from animtool.core.clip import Clip, Track
from animtool.core.skeleton import Skeleton, build_skeleton
from animtool.errors import InputError, UsageError
from animtool.io import container
from animtool.io.accessors import (
    BYTE,
    COMPONENT_DTYPES,
    FLOAT,
    MAX_ACCESSOR_COUNT,
    SHORT,
    TYPE_SHAPES,
    UNSIGNED_BYTE,
    UNSIGNED_INT,
    UNSIGNED_SHORT,
    AccessorReader,
    element_layout,
)

ERROR, WARNING, INFO, HINT = 0, 1, 2, 3
SEVERITY_NAMES = ("error", "warning", "info", "hint")
SEVERITY_BY_NAME = {name: i for i, name in enumerate(SEVERITY_NAMES)}

ROTATION_UNIT_TOLERANCE = 0.00769  # |length - 1|, Khronos glTF-Validator's threshold
ROTATION_ZERO_LENGTH = 1e-6  # quaternion length under which no rotation can be recovered
CONSTANT_RELATIVE = 1e-6  # track values within 1e-6 x max(1, |value|) count as equal
IBM_SINGULAR_RATIO = 1e-9  # smallest / largest singular value of an IBM's 3x3 part


# ---------------------------------------------------------------------------- rules
@dataclass(frozen=True)
class Rule:
    """One check: a stable ``code``, a default ``severity``, what it finds and how to fix it."""

    code: str
    severity: int
    summary: str
    hint: str
    fatal: bool = False  # the file could not be read at all; survives --only


def _r(code: str, severity: int, summary: str, hint: str, fatal: bool = False) -> Rule:
    return Rule(code, severity, summary, hint, fatal)


_RULE_LIST = (
    # -- the file as a whole
    _r("IO_ERROR", ERROR, "The file cannot be read (missing, not a regular file, no permission).",
       "Name a regular, readable .glb or .gltf file.", fatal=True),
    _r("FILE_TOO_LARGE", ERROR, "The file is larger than animtool reads.",
       "Split the asset; GLB cannot exceed 4 GB and animtool reads at most 2 GiB.", fatal=True),
    _r("GLB_INVALID", ERROR, "The GLB container is malformed (header, length or chunks).",
       "Re-export the file: it is truncated or not a GLB 2.0 container.", fatal=True),
    _r("JSON_INVALID", ERROR, "The glTF JSON is not valid UTF-8 JSON with an object at the top.",
       "Re-export the file; fix the JSON syntax at the position given.", fatal=True),
    _r("JSON_TOO_COMPLEX", ERROR, "The JSON nests deeper or holds more values than animtool reads.",
       "Keep bulk data in buffers and extras shallow.", fatal=True),
    _r("PATH_OUTSIDE", ERROR, "A symlink inside a named directory leads outside it (not read).",
       "Replace the symlink by the file, or name its target on the command line.", fatal=True),
    _r("INTERNAL_ERROR", ERROR, "The validator failed on this file (a bug in animtool).",
       "Please report it with the file; the other results of this file are incomplete.",
       fatal=True),
    _r("VALIDATION_LIMIT", ERROR,
       "Decoding would exceed the memory budget; the remaining data checks were skipped.",
       "Remove accessors that alias the same data, or raise the budget if the file is trusted."),
    _r("CHECK_SKIPPED", INFO, "A costly check was skipped on a very large rig or clip.",
       "Nothing to fix; validate a smaller file to run the check."),
    # -- document structure
    _r("ASSET_VERSION", ERROR, "asset.version is missing or not a glTF 2.x version string.",
       "Set \"asset\": {\"version\": \"2.0\"}."),
    _r("TYPE_MISMATCH", ERROR, "A property has the wrong JSON type or shape.",
       "Give the property the type the glTF 2.0 schema requires."),
    _r("UNRESOLVED_REFERENCE", ERROR, "An index points at an object that does not exist.",
       "Point the index at an existing object, or remove the reference."),
    _r("DUPLICATE_ELEMENTS", ERROR, "An array that must hold unique values has duplicates.",
       "List each element once."),
    _r("NODE_PARENT_OVERRIDE", ERROR, "A node is the child of more than one node.",
       "Give every node at most one parent."),
    _r("NODE_LOOP", ERROR, "Nodes form a loop (a node is its own ancestor).",
       "Break the loop: the node hierarchy must be a forest."),
    _r("NODE_TRANSFORM_INVALID", ERROR,
       "translation/rotation/scale/matrix is not an array of 3/4/3/16 finite numbers.",
       "Write finite numbers of the right count, or drop the property."),
    _r("NODE_MATRIX_TRS", ERROR, "A node has both a matrix and translation/rotation/scale.",
       "Keep either the matrix or the TRS properties."),
    _r("NODE_MATRIX_NON_TRS", ERROR, "A node matrix is not decomposable into T * R * S.",
       "Remove shear and projection; export TRS properties instead."),
    _r("ROTATION_NON_UNIT", ERROR, "A node rotation quaternion is not unit length.",
       "Normalize the quaternion (x, y, z, w) / |q|."),
    _r("NODE_WEIGHTS_INVALID", ERROR, "A weights array does not match the mesh's morph targets.",
       "Give one weight per morph target."),
    _r("NODE_SKIN_WITH_NON_SKINNED_MESH", ERROR,
       "A node has a skin but its mesh has no JOINTS_0/WEIGHTS_0.",
       "Export joints and weights with the mesh, or remove the skin."),
    # -- buffers and URIs
    _r("BUFFER_MISSING_DATA", ERROR, "A buffer has no uri and is not the GLB's BIN chunk.",
       "Give the buffer a uri, or embed it as the first buffer of a GLB."),
    _r("BUFFER_FILE_MISSING", ERROR, "A buffer's external file does not exist.",
       "Ship the .bin beside the .gltf, or pack the asset as .glb."),
    _r("BUFFER_BYTE_LENGTH_MISMATCH", ERROR, "A buffer holds fewer bytes than its byteLength.",
       "Re-export: the .bin, data URI or BIN chunk is truncated."),
    _r("URI_INVALID", ERROR, "A URI is malformed (bad data URI, NUL byte).",
       "Use a base64 data URI or a plain relative path."),
    _r("URI_OUTSIDE_FOLDER", ERROR,
       "A URI points outside the asset's folder ('..', absolute path, file:, symlink); not read.",
       "Keep every referenced file in the asset's folder and use relative paths."),
    _r("URI_REMOTE", ERROR, "A URI points to the network or another scheme; not fetched.",
       "Download the resource and reference it by a relative path or a data URI."),
    _r("IMAGE_FILE_MISSING", WARNING, "An image file named by a URI does not exist.",
       "Ship the image beside the asset (animation is unaffected)."),
    _r("BUFFER_VIEW_TOO_LONG", ERROR, "A bufferView does not fit in its buffer.",
       "Fix byteOffset/byteLength, or re-export the buffer."),
    _r("BUFFER_VIEW_INVALID_BYTE_STRIDE", ERROR,
       "byteStride is not a multiple of 4 in 4..252.", "Use a byteStride of 4..252, step 4."),
    _r("ACCESSOR_INVALID", ERROR, "componentType, type, count or byteOffset is invalid.",
       "Use the glTF enums and a count of at least 1."),
    _r("ACCESSOR_TOO_LONG", ERROR, "An accessor's data does not fit in its bufferView.",
       "Fix count/byteOffset/byteStride, or re-export the buffer."),
    _r("ACCESSOR_TOTAL_OFFSET_ALIGNMENT", ERROR,
       "An accessor's data does not start on a multiple of its component size.",
       "Pad the bufferView/accessor offset to the component size."),
    _r("ACCESSOR_SPARSE_INVALID", ERROR, "An accessor's sparse storage is invalid.",
       "Give sparse indices that are increasing, in range and backed by data."),
    _r("MESHOPT_DECODE_FAILED", ERROR,
       "An EXT_meshopt_compression bufferView cannot be decoded (malformed, or no decoder).",
       "Re-encode the view, or install the meshopt extra: pip install 'animtool[meshopt]'."),
    # -- animation structure
    _r("ANIMATION_EMPTY", ERROR, "An animation has no channels or no samplers.",
       "Remove the animation, or give it channels and samplers."),
    _r("ANIMATION_INTERPOLATION_INVALID", ERROR,
       "A sampler's interpolation is not STEP, LINEAR or CUBICSPLINE.",
       "Use STEP, LINEAR or CUBICSPLINE."),
    _r("ANIMATION_PATH_INVALID", ERROR,
       "A channel's target.path is not translation, rotation, scale or weights.",
       "Use a glTF path, or KHR_animation_pointer with path 'pointer'."),
    _r("ANIMATION_CHANNEL_NO_NODE", INFO, "A channel has no target node; players ignore it.",
       "Give the channel a target node, or remove it."),
    _r("ANIMATION_SAMPLER_INPUT_ACCESSOR_INVALID_FORMAT", ERROR,
       "A sampler's input (key times) is not a FLOAT SCALAR accessor.",
       "Store key times as FLOAT SCALAR seconds."),
    _r("ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS", ERROR,
       "A sampler's input accessor has no min/max.",
       "Write min and max (first and last key time) on the input accessor."),
    _r("ANIMATION_SAMPLER_INPUT_BOUNDS_MISMATCH", ERROR,
       "A sampler's input min/max differ from the key times.",
       "Set min/max to the first and last key time."),
    _r("ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT", ERROR,
       "A sampler's output type/componentType is not allowed for the channel's path.",
       "translation/scale: FLOAT VEC3; rotation: VEC4 FLOAT or normalized ints; weights: SCALAR."),
    _r("ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT", ERROR,
       "A STEP/LINEAR sampler's output count does not match its key count.",
       "Write one output element per key (times the morph target count for weights)."),
    _r("ANIMATION_CUBICSPLINE_KEYS", ERROR,
       "A CUBICSPLINE sampler has fewer than 2 keys or not 3 outputs (in, value, out) per key.",
       "Write in-tangent, value, out-tangent for every key, at least 2 keys."),
    _r("ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE", ERROR,
       "A sampler's accessor sits in a bufferView with byteStride.",
       "Store animation data tightly packed (no byteStride)."),
    _r("ANIMATION_DUPLICATE_TARGETS", ERROR,
       "Two channels of one animation target the same node and path.",
       "Keep one channel per node and path; merge or delete the other."),
    _r("ANIMATION_CHANNEL_TARGET_NODE_MATRIX", ERROR,
       "A channel animates TRS of a node that has a matrix.",
       "Replace the node's matrix by translation/rotation/scale."),
    _r("ANIMATION_CHANNEL_TARGET_NODE_SKIN", WARNING,
       "A channel animates TRS of a node with a skinned mesh; that does not move the mesh.",
       "Animate the skeleton's joints (or their parent), not the skinned mesh's node."),
    _r("ANIMATION_CHANNEL_TARGET_NODE_WEIGHTS_NO_MORPHS", ERROR,
       "A weights channel targets a node whose mesh has no morph targets.",
       "Target the node holding the morph-target mesh, or remove the channel."),
    _r("ANIMATION_WEIGHTS_COUNT", ERROR,
       "A weights channel has a different number of weights per key than the morph targets.",
       "Write one weight per morph target per key."),
    # -- animation data
    _r("VALUE_NON_FINITE", ERROR, "Decoded animation or skin data holds NaN or infinity.",
       "Re-export; replace NaN/Inf keys by real values."),
    _r("ANIMATION_INPUT_NEGATIVE", ERROR, "A key time is negative.",
       "Shift the clip so its first key is at 0 s or later."),
    _r("ANIMATION_INPUT_NON_INCREASING", ERROR, "Key times are not strictly increasing.",
       "Sort the keys and remove duplicate times."),
    _r("ANIMATION_ROTATION_ZERO", ERROR, "A rotation key is the zero quaternion.",
       "Replace it by a real rotation (e.g. the neighbouring key)."),
    _r("ANIMATION_ROTATION_NON_UNIT", ERROR, "A rotation key is not a unit quaternion.",
       "Normalize rotation keys before export (q / |q|)."),
    _r("ANIMATION_ROTATION_HEMISPHERE_FLIP", WARNING,
       "Consecutive LINEAR rotation keys have a negative dot product; nlerp spins the long way.",
       "Negate keys so each has a non-negative dot with the previous one (same rotation)."),
    _r("ANIMATION_ZERO_LENGTH", WARNING, "An animation's keys all sit at one time.",
       "Give the clip a duration, or mark it as a pose in your pipeline."),
    _r("ANIMATION_TRACK_CONSTANT", INFO, "A track holds the same value at every key.",
       "Reduce it to one key, or drop it when it equals the rest pose."),
    _r("ANIMATION_UNNAMED", INFO, "An animation has no name.",
       "Name the clip so tools and runtimes can find it."),
    _r("ANIMATION_POSE_EXPLODES", WARNING,
       "During a clip the joints spread far beyond the rest-pose extent.",
       "Check translation/scale keys and units (cm vs m) of the clip."),
    # -- skins
    _r("SKIN_JOINTS_INVALID", ERROR, "A skin's joints is missing, empty or not an array.",
       "List the joint nodes of the skin."),
    _r("SKIN_IBM_INVALID_FORMAT", ERROR, "inverseBindMatrices is not a FLOAT MAT4 accessor.",
       "Store inverse bind matrices as FLOAT MAT4."),
    _r("SKIN_IBM_ACCESSOR_WITH_BYTESTRIDE", ERROR,
       "The inverse bind matrices sit in a bufferView with byteStride.",
       "Store inverse bind matrices tightly packed."),
    _r("INVALID_IBM_ACCESSOR_COUNT", ERROR, "Fewer inverse bind matrices than joints.",
       "Write one inverse bind matrix per joint."),
    _r("SKIN_IBM_EXTRA_MATRICES", WARNING,
       "More inverse bind matrices than joints (the joint list was likely pruned).",
       "Re-export so matrices and joints match one to one."),
    _r("SKIN_IBM_NOT_AFFINE", ERROR, "An inverse bind matrix's last row is not (0, 0, 0, 1).",
       "Write affine matrices (column-major, last row 0 0 0 1)."),
    _r("SKIN_IBM_NON_INVERTIBLE", ERROR, "An inverse bind matrix is singular.",
       "Re-bind the skin; a joint has a zero or degenerate bind scale."),
    _r("SKIN_NO_COMMON_ROOT", ERROR, "A skin's joints do not share a common root node.",
       "Parent every joint under one root node."),
    _r("SKIN_SKELETON_INVALID", ERROR, "skin.skeleton is not an ancestor of every joint.",
       "Point skin.skeleton at the joints' common root, or omit it."),
    _r("ACCESSOR_JOINTS_INDEX_OOB", ERROR,
       "A mesh's JOINTS_n names a joint index beyond its skin's joints.",
       "Re-export the skin: every JOINTS_n value must be < the number of skin joints."),
    _r("SKIN_BIND_POSE_EXPLODES", WARNING,
       "At rest, a joint's skinning matrix scales or throws the mesh far from the rig.",
       "Recompute inverse bind matrices from the rest pose; check armature units."),
)

RULES: Mapping[str, Rule] = MappingProxyType({r.code: r for r in _RULE_LIST})


def severity_name(severity: int) -> str:
    return SEVERITY_NAMES[severity] if 0 <= severity < len(SEVERITY_NAMES) else str(severity)


@dataclass(frozen=True)
class Issue:
    """One finding: ``code`` (a key of :data:`RULES`), ``severity`` (0 error .. 3 hint),
    ``message`` (what was expected and found, with values) and a JSON ``pointer``."""

    code: str
    severity: int
    message: str
    pointer: str = ""

    @property
    def hint(self) -> str:
        rule = RULES.get(self.code)
        return rule.hint if rule else ""

    @property
    def severity_name(self) -> str:
        return severity_name(self.severity)

    def to_dict(self) -> dict[str, Any]:
        """The Khronos message shape, plus the fix hint."""
        return {"code": self.code, "message": self.message, "severity": self.severity,
                "pointer": self.pointer, "hint": self.hint}


@dataclass(frozen=True)
class Limits:
    """Bounds on what one validation may cost.

    ``decode_budget`` bytes of decoded (float64) data per file on top of
    ``decode_factor`` x the bytes read; ``max_json_values`` values in the JSON; the pose checks
    sample at most ``max_pose_samples`` frames x bones.
    """

    max_file_bytes: int = container.MAX_FILE_BYTES
    max_json_values: int = 2_000_000
    decode_budget: int = 64 << 20  # bytes
    decode_factor: int = 4
    max_pose_samples: int = 400_000  # frames x bones
    explode_factor: float = 5.0  # x rest-pose extent


DEFAULT_LIMITS = Limits()


# ---------------------------------------------------------------------------- config
@dataclass(frozen=True)
class Config:
    """Which issues to keep and at what severity.

    ``ignore``: codes dropped. ``only``: when set, only these codes are kept (codes of files
    that could not be read at all are kept regardless, unless ignored). ``severity``: per-code
    severity overrides.
    """

    ignore: frozenset[str] = frozenset()
    only: frozenset[str] | None = None
    severity: Mapping[str, int] = field(default_factory=dict)

    def apply(self, issues: Iterable[Issue]) -> list[Issue]:
        out = []
        for issue in issues:
            if issue.code in self.ignore:
                continue
            rule = RULES.get(issue.code)
            if self.only is not None and issue.code not in self.only and not (rule and rule.fatal):
                continue
            if issue.code in self.severity:
                issue = replace(issue, severity=self.severity[issue.code])
            out.append(issue)
        return out

    def merged(self, ignore: Iterable[str] = (), only: Iterable[str] | None = None) -> Config:
        """This config with extra ignored codes and (when given) another only-list."""
        return Config(self.ignore | frozenset(ignore),
                      frozenset(only) if only is not None else self.only, self.severity)


def check_codes(codes: Iterable[str], where: str) -> list[str]:
    """Upper-cased codes; UsageError naming ``where`` for codes no rule has."""
    out = [c.strip().upper() for c in codes if c.strip()]
    unknown = sorted({c for c in out if c not in RULES})
    if unknown:
        raise UsageError(f"{where}: unknown issue code(s) {', '.join(unknown)} "
                         f"(known: {len(RULES)} codes; see 'animtool validate --list-rules')")
    return out


CONFIG_KEYS = ("ignore", "only", "severity", "fail_on", "max_issues")


def load_config(path: Path) -> tuple[Config, dict[str, Any]]:
    """Read a TOML config: ``(Config, extras)``; extras hold ``fail_on`` and ``max_issues``.

    Format::

        ignore = ["ANIMATION_UNNAMED"]
        only = ["ANIMATION_ROTATION_HEMISPHERE_FLIP"]   # optional
        fail_on = "warning"                              # optional
        max_issues = 50                                  # optional
        [severity]
        ANIMATION_TRACK_CONSTANT = "warning"
    """
    try:
        size = path.stat().st_size
        if size > 1 << 20:
            raise UsageError(f"{path}: config too large ({size} bytes, limit 1 MiB)")
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UsageError(f"{path}: no such config file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path}: cannot read config ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{path}: invalid TOML ({exc})") from None
    unknown = sorted(set(data) - set(CONFIG_KEYS))
    if unknown:
        raise UsageError(f"{path}: unknown key(s) {', '.join(unknown)}; expected "
                         f"{', '.join(CONFIG_KEYS)}")

    def code_list(key: str) -> list[str] | None:
        value = data.get(key)
        if value is None:
            return None
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise UsageError(f"{path}: expected '{key}' to be a list of code strings, "
                             f"got {value!r}")
        return check_codes(value, f"{path}: {key}")

    ignore = code_list("ignore") or []
    only = code_list("only")
    overrides: dict[str, int] = {}
    sev = data.get("severity", {})
    if not isinstance(sev, dict):
        raise UsageError(f"{path}: expected a [severity] table, got {sev!r}")
    for code, level in sev.items():
        check_codes([code], f"{path}: severity")
        if not isinstance(level, str) or level.lower() not in SEVERITY_BY_NAME:
            raise UsageError(f"{path}: severity.{code}: expected one of "
                             f"{', '.join(SEVERITY_NAMES)}, got {level!r}")
        overrides[code.upper()] = SEVERITY_BY_NAME[level.lower()]
    extras: dict[str, Any] = {}
    if "fail_on" in data:
        if data["fail_on"] not in ("error", "warning"):
            raise UsageError(f"{path}: fail_on: expected 'error' or 'warning', "
                             f"got {data['fail_on']!r}")
        extras["fail_on"] = data["fail_on"]
    if "max_issues" in data:
        m = data["max_issues"]
        if isinstance(m, bool) or not isinstance(m, int) or m < 0:
            raise UsageError(f"{path}: max_issues: expected an integer >= 0, got {m!r}")
        extras["max_issues"] = m
    return Config(frozenset(ignore), frozenset(only) if only is not None else None,
                  MappingProxyType(overrides)), extras


def cap_issues(issues: Sequence[Issue], max_issues: int | None) -> tuple[list[Issue], bool]:
    """At most ``max_issues`` messages, most severe first (an error is never dropped to make
    room for a warning). Returns ``(kept, truncated)``; order is by severity, then as found."""
    ordered = sorted(issues, key=lambda i: i.severity)
    if max_issues is None or len(ordered) <= max_issues:
        return ordered, False
    return ordered[:max_issues], True


def counts(issues: Iterable[Issue]) -> dict[str, int]:
    """``numErrors``, ``numWarnings``, ``numInfos``, ``numHints`` as the Khronos report has."""
    n = [0, 0, 0, 0]
    for issue in issues:
        if 0 <= issue.severity <= 3:
            n[issue.severity] += 1
    return {"numErrors": n[0], "numWarnings": n[1], "numInfos": n[2], "numHints": n[3]}


# ---------------------------------------------------------------------------- entry points
def validate_file(path: str | os.PathLike[str], limits: Limits = DEFAULT_LIMITS) -> list[Issue]:
    """Validate one ``.glb``/``.gltf`` file. Never raises on bad input: problems are Issues."""
    path = Path(path)
    v = _Validator(str(path), path.parent, limits)
    try:
        data = v.read_main(path)
        if data is not None:
            v.run(data)
    except Exception as exc:  # a validator bug must not hide the other files' results
        v.internal_error(exc)
    return v.issues


def validate_bytes(data: bytes, source: str = "<bytes>", base_dir: Path | None = None,
                   limits: Limits = DEFAULT_LIMITS) -> list[Issue]:
    """Validate GLB or glTF bytes; external URIs resolve inside ``base_dir`` only."""
    v = _Validator(source, base_dir, limits)
    try:
        v.total_read += len(data)
        v.run(data)
    except Exception as exc:
        v.internal_error(exc)
    return v.issues


def validate_asset(asset: Any, limits: Limits = DEFAULT_LIMITS) -> list[Issue]:
    """Validate a loaded Asset's source document and buffers (no file is read again)."""
    src = asset.source
    v = _Validator(str(src.path) if src.path else "<asset>", src.base_dir, limits)
    try:
        v.total_read += sum(len(b) for b in src.buffers if b is not None)
        v.check_document(src.document, preloaded=list(src.buffers), kind=src.container)
    except Exception as exc:
        v.internal_error(exc)
    return v.issues


# ---------------------------------------------------------------------------- helpers
def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _show(value: Any, limit: int = 60) -> str:
    """A file-provided value for a message: repr, one line, bounded length."""
    try:
        text = repr(value)
    except Exception:  # pragma: no cover - repr of JSON values does not fail
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _clean(text: str) -> str:
    """One line, no control characters (messages go to terminals, JSON and XML)."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else " " for ch in text)


def _esc(token: Any) -> str:
    """A JSON-pointer reference token (RFC 6901)."""
    return str(token).replace("~", "~0").replace("/", "~1")


def _fmt(x: float) -> str:
    return f"{x:.6g}"


_ALLOWED_OUTPUT = {
    "translation": ({(FLOAT, False)}, "VEC3"),
    "scale": ({(FLOAT, False)}, "VEC3"),
    "rotation": ({(FLOAT, False), (BYTE, True), (UNSIGNED_BYTE, True), (SHORT, True),
                  (UNSIGNED_SHORT, True)}, "VEC4"),
    "weights": ({(FLOAT, False), (BYTE, True), (UNSIGNED_BYTE, True), (SHORT, True),
                 (UNSIGNED_SHORT, True)}, "SCALAR"),
}
_TRS_LEN = {"translation": 3, "rotation": 4, "scale": 3, "matrix": 16}
_MESHOPT = "EXT_meshopt_compression"  # the extension the loader decodes
_SINGULAR = {"accessors": "accessor", "animations": "animation", "buffers": "buffer",
             "bufferViews": "bufferView", "cameras": "camera", "images": "image",
             "materials": "material", "meshes": "mesh", "nodes": "node", "samplers": "sampler",
             "scenes": "scene", "skins": "skin", "textures": "texture"}
_COLLECTIONS = ("accessors", "animations", "buffers", "bufferViews", "cameras", "images",
                "materials", "meshes", "nodes", "samplers", "scenes", "skins", "textures")


@dataclass
class _Sampler:
    """What stage 2 learned about one animation sampler."""

    interpolation: str | None = None
    input: int | None = None  # accessor index when structurally sound
    output: int | None = None
    times: np.ndarray | None = None  # decoded and sound key times
    paths: set[str] = field(default_factory=set)
    channels: list[tuple[int, int, str]] = field(default_factory=list)  # (channel, node, path)


class _Validator:
    def __init__(self, source: str, base_dir: Path | None, limits: Limits) -> None:
        self.source = source
        self.base_dir = base_dir
        self.limits = limits
        self.issues: list[Issue] = []
        self.total_read = 0
        self.decoded = 0
        self.budget_hit = False

    # ------------------------------------------------------------ reporting
    def add(self, code: str, message: str, pointer: str = "") -> None:
        self.issues.append(Issue(code, RULES[code].severity, _clean(message), pointer))

    def internal_error(self, exc: BaseException) -> None:
        import traceback

        frames = traceback.extract_tb(exc.__traceback__)
        where = f" at {Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else ""
        self.add("INTERNAL_ERROR", f"{type(exc).__name__}: {exc}{where}")

    # ------------------------------------------------------------ stage 1: container
    def read_main(self, path: Path) -> bytes | None:
        try:
            st = path.stat()
        except FileNotFoundError:
            self.add("IO_ERROR", f"No such file: {path}")
            return None
        except OSError as exc:
            self.add("IO_ERROR", f"Cannot stat {path}: {exc.strerror or exc}")
            return None
        if not stat.S_ISREG(st.st_mode):
            kind = "a directory" if stat.S_ISDIR(st.st_mode) else "a special file"
            self.add("IO_ERROR", f"Expected a regular file, got {kind}")
            return None
        if st.st_size > self.limits.max_file_bytes:
            self.add("FILE_TOO_LARGE", f"Expected at most {self.limits.max_file_bytes} bytes, "
                                       f"got {st.st_size}")
            return None
        data = self._read_regular(path, st.st_size)
        if data is None:
            self.add("IO_ERROR", f"Cannot read {path}")
            return None
        self.total_read += len(data)
        return data

    @staticmethod
    def _read_regular(path: Path, limit: int) -> bytes | None:
        """At most ``limit`` bytes of a regular file (opened non-blocking: never a FIFO hang)."""
        try:
            fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        except OSError:
            return None
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                return None
            chunks = []
            remaining = limit
            while remaining > 0:
                chunk = os.read(fd, min(remaining, 1 << 24))
                if not chunk:
                    break
                chunks.append(chunk)
                remaining -= len(chunk)
            return b"".join(chunks)
        except OSError:
            return None
        finally:
            os.close(fd)

    def run(self, data: bytes) -> None:
        if data[:4] == container.GLB_MAGIC:
            parsed = self._parse_glb(data)
            if parsed is None:
                return
            document, bin_chunk = parsed
            kind = "glb"
        else:
            document = self._parse_json(data)
            if document is None:
                return
            bin_chunk = None
            kind = "gltf"
        del data
        self.check_document(document, bin_chunk=bin_chunk, kind=kind)

    def _parse_glb(self, data: bytes) -> tuple[dict[str, Any], memoryview | None] | None:
        import struct

        if len(data) < 20:
            self.add("GLB_INVALID", f"Expected at least 20 bytes (header and a chunk), got "
                                    f"{len(data)}")
            return None
        _, version, length = struct.unpack_from("<4sII", data, 0)
        if version != 2:
            self.add("GLB_INVALID", f"Expected GLB version 2, got {version}")
            return None
        if length > len(data):
            self.add("GLB_INVALID", f"Truncated: the header declares {length} bytes, the file "
                                    f"has {len(data)}")
            return None
        if length % 4 or length < len(data):
            self.add("GLB_INVALID", f"The header declares {length} bytes, the file has "
                                    f"{len(data)}{' (not a multiple of 4)' if length % 4 else ''}")
            if length < 20:
                return None
        mem = memoryview(data)
        offset, index = 12, 0
        json_chunk: memoryview | None = None
        bin_chunk: memoryview | None = None
        while offset < length:
            if offset + 8 > length:
                self.add("GLB_INVALID", f"Truncated chunk {index} header at byte {offset}")
                return None
            chunk_len, chunk_type = struct.unpack_from("<II", data, offset)
            start = offset + 8
            if start + chunk_len > length:
                self.add("GLB_INVALID", f"Chunk {index} declares {chunk_len} bytes at byte "
                                        f"{start}, only {length - start} remain")
                return None
            if index == 0:
                if chunk_type != container.CHUNK_JSON:
                    self.add("GLB_INVALID", f"Expected the first chunk to be JSON, got "
                                            f"0x{chunk_type:08X}")
                    return None
                json_chunk = mem[start:start + chunk_len]
            elif chunk_type == container.CHUNK_BIN:
                if index != 1:
                    self.add("GLB_INVALID", f"Expected the BIN chunk second, found it as chunk "
                                            f"{index}")
                elif bin_chunk is None:
                    bin_chunk = mem[start:start + chunk_len]
            offset = start + ((chunk_len + 3) & ~3)
            index += 1
        if json_chunk is None:
            self.add("GLB_INVALID", "The GLB has no JSON chunk")
            return None
        document = self._parse_json(bytes(json_chunk))
        if document is None:
            return None
        return document, bin_chunk

    def _parse_json(self, text: bytes) -> dict[str, Any] | None:
        values = text.count(b",") + text.count(b"[") + text.count(b"{")
        if values > self.limits.max_json_values:
            self.add("JSON_TOO_COMPLEX", f"Expected at most {self.limits.max_json_values} JSON "
                                         f"values, the text holds about {values}")
            return None
        try:
            doc = json.loads(text.decode("utf-8-sig"), parse_constant=_reject_constant)
        except UnicodeDecodeError as exc:
            self.add("JSON_INVALID", f"Expected UTF-8 text: invalid byte at position {exc.start}")
            return None
        except json.JSONDecodeError as exc:
            self.add("JSON_INVALID", f"Expected glTF JSON or a GLB: {exc.msg} at line "
                                     f"{exc.lineno} column {exc.colno}")
            return None
        except ValueError as exc:  # NaN/Infinity literals, integers of over 4300 digits
            self.add("JSON_INVALID", f"Expected standard JSON: {_show(str(exc), 120)}")
            return None
        except RecursionError:
            self.add("JSON_TOO_COMPLEX", "Expected JSON nested less than the parser's depth "
                                         "limit (about 1000 levels)")
            return None
        if not isinstance(doc, dict):
            self.add("JSON_INVALID", f"Expected a JSON object at the top level, got "
                                     f"{type(doc).__name__}")
            return None
        return doc

    # ------------------------------------------------------------ stage 2: structure
    def check_document(self, document: dict[str, Any], bin_chunk: memoryview | None = None,
                       kind: str = "gltf",
                       preloaded: list[bytes | None] | None = None) -> None:
        with np.errstate(all="ignore"):  # overflow to inf is checked, not warned about
            self._check_document(document, bin_chunk, kind, preloaded)

    def _check_document(self, document: dict[str, Any], bin_chunk: memoryview | None,
                        kind: str, preloaded: list[bytes | None] | None) -> None:
        self.doc = document
        self.kind = kind
        self._check_asset()
        self.col: dict[str, list[dict[str, Any] | None]] = {}
        for key in _COLLECTIONS:
            self.col[key] = self._collection(key)
        self._check_extensions_required()
        if preloaded is not None:
            self.buffers: list[Any] = [b if b is not None else None for b in preloaded]
            self._check_images()
        else:
            self.buffers = self._check_buffers(bin_chunk)
            self._check_images()
        self.view_ok, self.view_compressed = self._check_buffer_views()
        self.acc_ok = self._check_accessors()
        self.reader = AccessorReader(
            {"accessors": [a if a is not None else {} for a in self.col["accessors"]],
             "bufferViews": [v if v is not None else {} for v in self.col["bufferViews"]]},
            self.buffers)
        self.cache: dict[int, np.ndarray | None] = {}
        self.meshopt_views: set[int] = set()
        self.mesh_info = self._check_meshes()
        self._check_nodes()
        self._check_scenes()
        self.skins = self._check_skins()
        self._check_joint_indices()
        self.samplers = self._check_animations()

    def _check_asset(self) -> None:
        info = self.doc.get("asset")
        if not isinstance(info, dict):
            self.add("ASSET_VERSION", f"Expected an 'asset' object with version '2.x', got "
                                      f"{_show(info)}", "/asset")
            return
        version = info.get("version")
        if not isinstance(version, str) or not version.startswith("2."):
            self.add("ASSET_VERSION", f"Expected asset.version '2.x' (a string), got "
                                      f"{_show(version)}", "/asset/version")

    def _collection(self, key: str) -> list[dict[str, Any] | None]:
        value = self.doc.get(key, [])
        if not isinstance(value, list):
            self.add("TYPE_MISMATCH", f"Expected '{key}' to be an array, got "
                                      f"{type(value).__name__}", f"/{key}")
            return []
        out: list[dict[str, Any] | None] = []
        for i, item in enumerate(value):
            if isinstance(item, dict):
                out.append(item)
            else:
                self.add("TYPE_MISMATCH", f"Expected an object, got {type(item).__name__}",
                         f"/{key}/{i}")
                out.append(None)
        return out

    def _check_extensions_required(self) -> None:
        for key in ("extensionsUsed", "extensionsRequired"):
            value = self.doc.get(key)
            if value is not None and (not isinstance(value, list)
                                      or not all(isinstance(v, str) for v in value)):
                self.add("TYPE_MISMATCH", f"Expected '{key}' to be an array of strings, got "
                                          f"{_show(value)}", f"/{key}")

    def _ref(self, value: Any, key: str, pointer: str, required: bool = True) -> int | None:
        """``value`` as a valid index into collection ``key``, or None (and an issue)."""
        items = self.col.get(key, [])
        what = _SINGULAR[key]
        if value is None:
            if required:
                self.add("TYPE_MISMATCH", f"Expected a {what} index, the property is "
                                          f"missing", pointer)
            return None
        if not _is_int(value):
            self.add("TYPE_MISMATCH", f"Expected a {what} index (integer), got "
                                      f"{_show(value)}", pointer)
            return None
        if not 0 <= value < len(items):
            self.add("UNRESOLVED_REFERENCE",
                     f"Expected a {what} index in 0..{len(items) - 1}, got {value}"
                     if items else f"Expected a {what} index, but the file has no {key} "
                                   f"(got {value})", pointer)
            return None
        if items[value] is None:
            return None  # the object itself is broken (reported already)
        return value

    def _int_prop(self, obj: dict[str, Any], key: str, pointer: str, code: str,
                  default: int | None = None, minimum: int = 0) -> int | None:
        value = obj.get(key, default)
        if value is None:
            self.add(code, f"Expected required property '{key}'", pointer)
            return None
        if not _is_int(value) or value < minimum:
            self.add(code, f"Expected '{key}' to be an integer >= {minimum}, got {_show(value)}",
                     f"{pointer}/{key}")
            return None
        return value

    # --- URIs
    def _resolve_uri(self, uri: str, pointer: str) -> Path | None:
        """The local file a URI names, or None (and an issue) when it may not be opened."""
        decoded = unquote(uri)
        if "\x00" in decoded:
            self.add("URI_INVALID", f"Refusing URI {_show(uri)}: it contains a NUL byte",
                     pointer)
            return None
        scheme = decoded.split(":", 1)[0].lower() if ":" in decoded else ""
        has_scheme = bool(scheme) and "/" not in scheme and len(scheme) > 1
        if has_scheme and scheme == "file":
            self.add("URI_OUTSIDE_FOLDER", f"Refusing URI {_show(uri)}: file: URIs are not "
                                           "read; use a path relative to the asset", pointer)
            return None
        if has_scheme or decoded.startswith(("//", "\\\\")):
            self.add("URI_REMOTE", f"Refusing URI {_show(uri)}: animtool never fetches "
                                   f"{scheme or 'network'} resources", pointer)
            return None
        if decoded.startswith(("/", "\\")):
            self.add("URI_OUTSIDE_FOLDER", f"Refusing URI {_show(uri)}: absolute paths are not "
                                           "read", pointer)
            return None
        if self.base_dir is None:
            self.add("BUFFER_FILE_MISSING", f"Cannot resolve external URI {_show(uri)} for "
                                            "in-memory data", pointer)
            return None
        try:
            return container.resolve_local_uri(uri, self.base_dir, pointer)
        except InputError as exc:
            self.add("URI_OUTSIDE_FOLDER", exc.message, pointer)
            return None

    def _check_buffers(self, bin_chunk: memoryview | None) -> list[Any]:
        buffers = self.col["buffers"]
        out: list[Any] = [None] * len(buffers)
        wanted: dict[Path, int] = {}
        targets: dict[int, Path] = {}
        lengths: dict[int, int] = {}
        for i, buf in enumerate(buffers):
            if buf is None:
                continue
            ptr = f"/buffers/{i}"
            length = buf.get("byteLength")
            if not _is_int(length) or length < 1:
                self.add("TYPE_MISMATCH", f"Expected byteLength to be an integer >= 1, got "
                                          f"{_show(length)}", f"{ptr}/byteLength")
                continue
            lengths[i] = length
            uri = buf.get("uri")
            ext = buf.get("extensions")
            ext = ext.get(_MESHOPT) if isinstance(ext, dict) else None
            fallback = isinstance(ext, dict) and bool(ext.get("fallback"))
            if uri is None:
                if self.kind == "glb" and i == 0:
                    if bin_chunk is None:
                        self.add("BUFFER_MISSING_DATA", "Expected a GLB BIN chunk for buffer 0, "
                                                        "the file has none", ptr)
                    else:
                        out[i] = bin_chunk
                elif not fallback:
                    self.add("BUFFER_MISSING_DATA", "Expected a 'uri' (only the first buffer of "
                                                    "a GLB may omit it)", ptr)
                continue
            if not isinstance(uri, str):
                self.add("TYPE_MISMATCH", f"Expected uri to be a string, got {_show(uri)}",
                         f"{ptr}/uri")
                continue
            if uri.startswith("data:"):
                try:
                    out[i] = container.decode_data_uri(uri, f"{ptr}/uri")
                except InputError as exc:
                    self.add("URI_INVALID", exc.message, f"{ptr}/uri")
                continue
            target = self._resolve_uri(uri, f"{ptr}/uri")
            if target is None:
                continue
            if not target.is_file():
                self.add("BUFFER_FILE_MISSING", f"Missing buffer file {_show(uri)} (expected "
                                                f"{_show(str(target), 120)})", f"{ptr}/uri")
                continue
            targets[i] = target
            wanted[target] = max(wanted.get(target, 0), length)
        files: dict[Path, bytes | None] = {}
        for target, need in wanted.items():
            data = self._read_regular(target, min(need, self.limits.max_file_bytes))
            files[target] = data
            if data is not None:
                self.total_read += len(data)
        for i, target in targets.items():
            data = files[target]
            if data is None:
                self.add("BUFFER_FILE_MISSING", f"Cannot read buffer file "
                                                f"{_show(str(target), 120)}", f"/buffers/{i}/uri")
                continue
            out[i] = data
        for i, data in enumerate(out):
            if data is not None and len(data) < lengths[i]:
                self.add("BUFFER_BYTE_LENGTH_MISMATCH",
                         f"Expected byteLength {lengths[i]} bytes, got {len(data)} bytes",
                         f"/buffers/{i}")
                out[i] = None
        return out

    def _check_images(self) -> None:
        for i, img in enumerate(self.col["images"]):
            if img is None or "uri" not in img:
                continue
            uri = img["uri"]
            ptr = f"/images/{i}/uri"
            if not isinstance(uri, str):
                self.add("TYPE_MISMATCH", f"Expected uri to be a string, got {_show(uri)}", ptr)
                continue
            if uri.startswith("data:"):
                continue
            if self.base_dir is None:
                continue
            target = self._resolve_uri(uri, ptr)
            if target is not None and not target.is_file():
                self.add("IMAGE_FILE_MISSING", f"Missing image file {_show(uri)}", ptr)

    def _check_buffer_views(self) -> tuple[list[bool], list[bool]]:
        views = self.col["bufferViews"]
        ok = [False] * len(views)
        compressed = [False] * len(views)
        for i, view in enumerate(views):
            if view is None:
                continue
            ptr = f"/bufferViews/{i}"
            ext = view.get("extensions")
            ext = ext.get(_MESHOPT) if isinstance(ext, dict) else None
            if ext is not None:
                compressed[i] = True
                if not self._meshopt_view_ok(ext, f"{ptr}/extensions/{_MESHOPT}"):
                    continue
            bi = self._ref(view.get("buffer"), "buffers", f"{ptr}/buffer")
            offset = self._int_prop(view, "byteOffset", ptr, "TYPE_MISMATCH", default=0)
            length = self._int_prop(view, "byteLength", ptr, "TYPE_MISMATCH", minimum=1)
            stride = view.get("byteStride")
            stride_ok = True
            if stride is not None and (not _is_int(stride) or not 4 <= stride <= 252
                                       or stride % 4):
                self.add("BUFFER_VIEW_INVALID_BYTE_STRIDE", f"Expected byteStride a multiple of "
                                                            f"4 in 4..252, got {_show(stride)}",
                         f"{ptr}/byteStride")
                stride_ok = False
            if bi is None or offset is None or length is None or not stride_ok:
                continue
            declared = self.col["buffers"][bi].get("byteLength")
            if _is_int(declared) and offset + length > declared:
                self.add("BUFFER_VIEW_TOO_LONG",
                         f"Expected byteOffset + byteLength <= buffer {bi}'s byteLength "
                         f"{declared}, got {offset} + {length} = {offset + length}", ptr)
                continue
            if compressed[i]:
                ok[i] = True  # the data lives in the extension's buffer (checked above)
                continue
            data = self.buffers[bi] if bi < len(self.buffers) else None
            if data is None:
                continue  # the buffer's own issue says why
            if offset + length > len(data):
                self.add("BUFFER_VIEW_TOO_LONG",
                         f"Expected the view to fit in buffer {bi} ({len(data)} bytes), got "
                         f"{offset} + {length} = {offset + length}", ptr)
                continue
            ok[i] = True
        return ok, compressed

    def _meshopt_view_ok(self, ext: Any, ptr: str) -> bool:
        if not isinstance(ext, dict):
            self.add("TYPE_MISMATCH", f"Expected an extension object, got {_show(ext)}", ptr)
            return False
        bi = self._ref(ext.get("buffer"), "buffers", f"{ptr}/buffer")
        offset = self._int_prop(ext, "byteOffset", ptr, "MESHOPT_DECODE_FAILED", default=0)
        length = self._int_prop(ext, "byteLength", ptr, "MESHOPT_DECODE_FAILED", minimum=1)
        count = self._int_prop(ext, "count", ptr, "MESHOPT_DECODE_FAILED", minimum=1)
        stride = self._int_prop(ext, "byteStride", ptr, "MESHOPT_DECODE_FAILED", minimum=1)
        if None in (bi, offset, length, count, stride):
            return False
        data = self.buffers[bi] if bi is not None and bi < len(self.buffers) else None
        if data is None:
            self.add("MESHOPT_DECODE_FAILED", f"Expected compressed data in buffer {bi}, it has "
                                              "none", f"{ptr}/buffer")
            return False
        if offset + length > len(data):
            self.add("MESHOPT_DECODE_FAILED", f"Expected the compressed data to fit in buffer "
                                              f"{bi} ({len(data)} bytes), got {offset} + "
                                              f"{length}", ptr)
            return False
        return True

    def _check_accessors(self) -> list[bool]:
        accessors = self.col["accessors"]
        ok = [False] * len(accessors)
        for i, acc in enumerate(accessors):
            if acc is None:
                continue
            ptr = f"/accessors/{i}"
            ctype = acc.get("componentType")
            type_ = acc.get("type")
            good = True
            if not _is_int(ctype) or ctype not in COMPONENT_DTYPES:
                self.add("ACCESSOR_INVALID", f"Expected componentType in "
                                             f"{sorted(COMPONENT_DTYPES)}, got {_show(ctype)}",
                         f"{ptr}/componentType")
                good = False
            if not isinstance(type_, str) or type_ not in TYPE_SHAPES:
                self.add("ACCESSOR_INVALID", f"Expected type in {list(TYPE_SHAPES)}, got "
                                             f"{_show(type_)}", f"{ptr}/type")
                good = False
            count = self._int_prop(acc, "count", ptr, "ACCESSOR_INVALID", minimum=1)
            if count is not None and count > MAX_ACCESSOR_COUNT:
                self.add("ACCESSOR_INVALID", f"Expected count <= {MAX_ACCESSOR_COUNT}, got "
                                             f"{count}", f"{ptr}/count")
                count = None
            normalized = acc.get("normalized", False)
            if not isinstance(normalized, bool):
                self.add("TYPE_MISMATCH", f"Expected normalized to be a boolean, got "
                                          f"{_show(normalized)}", f"{ptr}/normalized")
            offset = self._int_prop(acc, "byteOffset", ptr, "ACCESSOR_INVALID", default=0)
            if not good or count is None or offset is None:
                continue
            layout = element_layout(ctype, type_)
            if "bufferView" in acc:
                vi = self._ref(acc["bufferView"], "bufferViews", f"{ptr}/bufferView")
                if vi is None:
                    continue
                if not self.view_ok[vi]:
                    continue
                view = self.col["bufferViews"][vi]
                stride = view.get("byteStride") or layout.element_size
                if stride < layout.element_size:
                    self.add("ACCESSOR_TOO_LONG", f"Expected the bufferView's byteStride >= "
                                                  f"the element size {layout.element_size}, got "
                                                  f"{stride}", ptr)
                    continue
                needed = offset + (count - 1) * stride + layout.element_size
                if needed > view["byteLength"]:
                    self.add("ACCESSOR_TOO_LONG",
                             f"Expected the data to fit in bufferView {vi} ({view['byteLength']} "
                             f"bytes), it needs {needed} (byteOffset {offset}, count {count}, "
                             f"stride {stride})", ptr)
                    continue
                if (offset + view.get("byteOffset", 0)) % layout.component_size:
                    self.add("ACCESSOR_TOTAL_OFFSET_ALIGNMENT",
                             f"Expected the data to start on a multiple of "
                             f"{layout.component_size} bytes, got byteOffset {offset} + "
                             f"bufferView offset {view.get('byteOffset', 0)}", ptr)
            sparse = acc.get("sparse")
            if sparse is not None and not self._sparse_ok(sparse, count, f"{ptr}/sparse"):
                continue
            ok[i] = True
        return ok

    def _sparse_ok(self, sparse: Any, count: int, ptr: str) -> bool:
        if not isinstance(sparse, dict):
            self.add("ACCESSOR_SPARSE_INVALID", f"Expected a sparse object, got {_show(sparse)}",
                     ptr)
            return False
        n = sparse.get("count")
        if not _is_int(n) or not 1 <= n <= count:
            self.add("ACCESSOR_SPARSE_INVALID", f"Expected sparse count in 1..{count}, got "
                                                f"{_show(n)}", f"{ptr}/count")
            return False
        for part in ("indices", "values"):
            obj = sparse.get(part)
            if not isinstance(obj, dict):
                self.add("ACCESSOR_SPARSE_INVALID", f"Expected a sparse '{part}' object",
                         f"{ptr}/{part}")
                return False
            vi = self._ref(obj.get("bufferView"), "bufferViews", f"{ptr}/{part}/bufferView")
            if vi is None or not self.view_ok[vi]:
                return False
            if not _is_int(obj.get("byteOffset", 0)) or obj.get("byteOffset", 0) < 0:
                self.add("ACCESSOR_SPARSE_INVALID", "Expected byteOffset to be an integer >= 0",
                         f"{ptr}/{part}/byteOffset")
                return False
        if sparse["indices"].get("componentType") not in (UNSIGNED_BYTE, UNSIGNED_SHORT,
                                                          UNSIGNED_INT):
            self.add("ACCESSOR_SPARSE_INVALID",
                     f"Expected sparse indices componentType 5121, 5123 or 5125, got "
                     f"{_show(sparse['indices'].get('componentType'))}",
                     f"{ptr}/indices/componentType")
            return False
        return True

    # --- decoding
    def decode(self, index: int, purpose: str) -> np.ndarray | None:
        """Accessor ``index`` as float64 ``(count, components)``, or None (and an issue)."""
        if index in self.cache:
            return self.cache[index]
        result: np.ndarray | None = None
        acc = self.col["accessors"][index]
        if acc is not None and self.acc_ok[index]:
            result = self._decode_within_budget(index, acc, purpose)
        self.cache[index] = result
        return result

    def _decode_within_budget(self, index: int, acc: dict[str, Any],
                              purpose: str) -> np.ndarray | None:
        ncomp = element_layout(acc["componentType"], acc["type"]).components
        size = acc["count"] * ncomp * 8
        views = {acc.get("bufferView")}
        sparse = acc.get("sparse") or {}
        views |= {sparse.get(p, {}).get("bufferView") for p in ("indices", "values")}
        fresh = {v for v in views if _is_int(v) and 0 <= v < len(self.view_compressed)
                 and self.view_compressed[v] and v not in self.meshopt_views}
        for v in fresh:  # decoded once per view, count x byteStride bytes
            ext = self.col["bufferViews"][v]["extensions"][_MESHOPT]
            size += ext["count"] * ext["byteStride"]
        budget = self.limits.decode_budget + self.limits.decode_factor * self.total_read
        if self.decoded + size > budget:
            if not self.budget_hit:
                self.add("VALIDATION_LIMIT",
                         f"Decoding accessor {index} ({purpose}, {size} bytes as float64) would "
                         f"exceed the budget of {budget} bytes for this file",
                         f"/accessors/{index}")
                self.budget_hit = True
            return None
        self.meshopt_views |= fresh
        try:
            values = self.reader.read(index)
        except InputError as exc:
            if _MESHOPT in exc.pointer or _MESHOPT in exc.message:
                code = "MESHOPT_DECODE_FAILED"
            elif "/sparse" in exc.pointer:
                code = "ACCESSOR_SPARSE_INVALID"
            else:
                code = "ACCESSOR_INVALID"
            self.add(code, exc.message, exc.pointer or f"/accessors/{index}")
            return None
        self.decoded += values.nbytes + sum(
            ext["count"] * ext["byteStride"] for ext in
            (self.col["bufferViews"][v]["extensions"][_MESHOPT] for v in fresh))
        return values

    # --- meshes, nodes, scenes
    def _check_meshes(self) -> list[tuple[int, bool]]:
        """Per mesh: ``(morph target count, has JOINTS_0 and WEIGHTS_0)``."""
        info: list[tuple[int, bool]] = []
        for mi, mesh in enumerate(self.col["meshes"]):
            targets = 0
            skinned = False
            if mesh is None:
                info.append((0, False))
                continue
            ptr = f"/meshes/{mi}"
            prims = mesh.get("primitives")
            if not isinstance(prims, list):
                self.add("TYPE_MISMATCH", f"Expected 'primitives' to be an array, got "
                                          f"{_show(prims)}", f"{ptr}/primitives")
                prims = []
            for pi, prim in enumerate(prims):
                pptr = f"{ptr}/primitives/{pi}"
                if not isinstance(prim, dict):
                    self.add("TYPE_MISMATCH", f"Expected an object, got {type(prim).__name__}",
                             pptr)
                    continue
                attrs = prim.get("attributes")
                if not isinstance(attrs, dict):
                    self.add("TYPE_MISMATCH", "Expected an 'attributes' object",
                             f"{pptr}/attributes")
                    attrs = {}
                for name, ai in attrs.items():
                    self._ref(ai, "accessors", f"{pptr}/attributes/{_esc(name)}")
                if "JOINTS_0" in attrs and "WEIGHTS_0" in attrs:
                    skinned = True
                if "indices" in prim:
                    self._ref(prim["indices"], "accessors", f"{pptr}/indices")
                tg = prim.get("targets", [])
                if not isinstance(tg, list):
                    self.add("TYPE_MISMATCH", f"Expected 'targets' to be an array, got "
                                              f"{_show(tg)}", f"{pptr}/targets")
                    tg = []
                targets = max(targets, len(tg))
            weights = mesh.get("weights")
            if weights is not None:
                self._weights_ok(weights, targets, f"{ptr}/weights")
            info.append((targets, skinned))
        return info

    def _weights_ok(self, weights: Any, targets: int, ptr: str) -> None:
        if not isinstance(weights, list) or not all(_is_num(w) for w in weights):
            self.add("TYPE_MISMATCH", f"Expected an array of numbers, got {_show(weights)}", ptr)
        elif len(weights) != targets:
            self.add("NODE_WEIGHTS_INVALID", f"Expected {targets} weights (one per morph "
                                             f"target), got {len(weights)}", ptr)

    def _check_nodes(self) -> None:
        nodes = self.col["nodes"]
        n = len(nodes)
        parents = [-1] * n
        children: list[list[int]] = [[] for _ in range(n)]
        for i, node in enumerate(nodes):
            if node is None:
                continue
            kids = node.get("children", [])
            if not isinstance(kids, list):
                self.add("TYPE_MISMATCH", f"Expected children to be an array, got {_show(kids)}",
                         f"/nodes/{i}/children")
                continue
            for j, c in enumerate(kids):
                cptr = f"/nodes/{i}/children/{j}"
                if not _is_int(c) or not 0 <= c < n:
                    self.add("UNRESOLVED_REFERENCE" if _is_int(c) else "TYPE_MISMATCH",
                             f"Expected a node index in 0..{n - 1}, got {_show(c)}", cptr)
                    continue
                if c == i:
                    self.add("NODE_LOOP", f"Node {i} lists itself as a child", cptr)
                    continue
                if parents[c] != -1:
                    self.add("NODE_PARENT_OVERRIDE", f"Node {c} is already a child of node "
                                                     f"{parents[c]}", cptr)
                    continue
                parents[c] = i
                children[i].append(c)
        # loops: with one parent per node, a loop is a walk up that never reaches a root
        state = [0] * n  # 0 unseen, 1 on the current walk, 2 done
        for i in range(n):
            walk = []
            k = i
            while k != -1 and state[k] == 0:
                state[k] = 1
                walk.append(k)
                k = parents[k]
            if k != -1 and state[k] == 1:  # found a loop through k
                self.add("NODE_LOOP", f"Node {k} is its own ancestor", f"/nodes/{k}")
                p = parents[k]
                children[p].remove(k)
                parents[k] = -1  # break the loop so later stages see a forest
            for w in walk:
                state[w] = 2
        self.parents = parents
        self.children = children
        self.node_ok = [nd is not None for nd in nodes]
        # transforms
        t = np.zeros((n, 3))
        r = np.tile(quat.IDENTITY, (n, 1))
        s = np.ones((n, 3))
        self.has_matrix = [False] * n
        for i, node in enumerate(nodes):
            if node is None:
                continue
            ptr = f"/nodes/{i}"
            vals = {}
            for key, width in _TRS_LEN.items():
                if key in node:
                    arr = self._numbers(node[key], width, f"{ptr}/{key}")
                    if arr is None:
                        self.node_ok[i] = False
                    vals[key] = arr
            if "matrix" in node:
                self.has_matrix[i] = True
                if any(k in node for k in ("translation", "rotation", "scale")):
                    self.add("NODE_MATRIX_TRS", "Expected either 'matrix' or translation/"
                                                "rotation/scale, got both", ptr)
                m = vals["matrix"]
                if m is not None:
                    mat = m.reshape(4, 4).T
                    ti, ri, si = transform.matrix_to_trs(mat)
                    back = transform.trs_to_matrix(ti, ri, si)
                    scale = max(1.0, float(np.abs(mat).max()))
                    if not np.allclose(back, mat, rtol=0, atol=1e-4 * scale):
                        self.add("NODE_MATRIX_NON_TRS", "Expected a matrix composed of "
                                                        "translation, rotation and scale (no "
                                                        "shear or projection)", f"{ptr}/matrix")
                    t[i], r[i], s[i] = ti, ri, si
                continue
            if vals.get("translation") is not None:
                t[i] = vals["translation"]
            if vals.get("rotation") is not None:
                q = vals["rotation"]
                length = float(np.linalg.norm(q))
                if abs(length - 1.0) > ROTATION_UNIT_TOLERANCE:
                    self.add("ROTATION_NON_UNIT", f"Expected a unit quaternion, got length "
                                                  f"{_fmt(length)}", f"{ptr}/rotation")
                r[i] = q / length if length > 0 else quat.IDENTITY
            if vals.get("scale") is not None:
                s[i] = vals["scale"]
        self.trs = (t, r, s)
        # references
        meshes = self.col["meshes"]
        self.node_mesh: list[int | None] = [None] * n
        for i, node in enumerate(nodes):
            if node is None:
                continue
            ptr = f"/nodes/{i}"
            if "mesh" in node:
                mi = self._ref(node["mesh"], "meshes", f"{ptr}/mesh")
                self.node_mesh[i] = mi
                if mi is not None and "weights" in node:
                    self._weights_ok(node["weights"], self.mesh_info[mi][0], f"{ptr}/weights")
                if mi is not None and "skin" in node and not self.mesh_info[mi][1] \
                        and meshes[mi] is not None:
                    self.add("NODE_SKIN_WITH_NON_SKINNED_MESH",
                             f"Expected mesh {mi} to have JOINTS_0 and WEIGHTS_0 for skin "
                             f"{_show(node['skin'])}", ptr)
            if "skin" in node:
                self._ref(node["skin"], "skins", f"{ptr}/skin")
        # names (the loader's naming, for messages)
        self.node_names = [
            nd.get("name") if nd is not None and isinstance(nd.get("name"), str)
            and nd.get("name") else f"node_{i}" for i, nd in enumerate(nodes)
        ]

    def _numbers(self, value: Any, width: int, ptr: str) -> np.ndarray | None:
        if (not isinstance(value, list) or len(value) != width
                or not all(_is_num(v) for v in value)):
            self.add("NODE_TRANSFORM_INVALID", f"Expected an array of {width} numbers, got "
                                               f"{_show(value)}", ptr)
            return None
        try:
            arr = np.asarray(value, dtype=np.float64)
        except OverflowError:
            arr = np.array([math.inf])
        if not np.all(np.isfinite(arr)):
            self.add("NODE_TRANSFORM_INVALID", f"Expected finite numbers, got {_show(value)}",
                     ptr)
            return None
        return arr

    def _check_scenes(self) -> None:
        for si, scene in enumerate(self.col["scenes"]):
            if scene is None:
                continue
            roots = scene.get("nodes", [])
            if not isinstance(roots, list):
                self.add("TYPE_MISMATCH", "Expected 'nodes' to be an array", f"/scenes/{si}/nodes")
                continue
            for j, ni in enumerate(roots):
                self._ref(ni, "nodes", f"/scenes/{si}/nodes/{j}")
        if "scene" in self.doc:
            self._ref(self.doc["scene"], "scenes", "/scene")

    def node_label(self, i: int) -> str:
        return f"node {i} ({_show(self.node_names[i], 40)})"

    # --- skins
    def _check_skins(self) -> list[tuple[int, list[int], np.ndarray | None, int | None]]:
        """Sound skins: ``(skin index, joints, inverse binds (J, 4, 4) or None, skeleton)``."""
        top = self._tops()
        out = []
        for si, skin in enumerate(self.col["skins"]):
            if skin is None:
                continue
            ptr = f"/skins/{si}"
            joints = skin.get("joints")
            if not isinstance(joints, list) or not joints:
                self.add("SKIN_JOINTS_INVALID", f"Expected a non-empty 'joints' array, got "
                                                f"{_show(joints)}", f"{ptr}/joints")
                continue
            good = True
            for j, node in enumerate(joints):
                if self._ref(node, "nodes", f"{ptr}/joints/{j}") is None:
                    good = False
            if not good:
                continue
            if len(set(joints)) != len(joints):
                seen: set[int] = set()
                dup = next(j for j in joints if j in seen or seen.add(j))
                self.add("DUPLICATE_ELEMENTS", f"Expected unique joints, node {dup} is listed "
                                               f"{joints.count(dup)} times", f"{ptr}/joints")
                continue
            ibm = self._skin_ibm(skin, si, len(joints))
            skel = skin.get("skeleton")
            if skel is not None:
                skel = self._ref(skel, "nodes", f"{ptr}/skeleton")
            tops = {top[j] for j in joints}
            if len(tops) > 1:
                self.add("SKIN_NO_COMMON_ROOT", f"Expected the joints under one root node, they "
                                                f"hang under {len(tops)} roots: "
                                                f"{sorted(tops)[:8]}", f"{ptr}/joints")
                skel = None
            elif skel is not None and not all(self._is_ancestor(skel, j) for j in joints):
                bad = next(j for j in joints if not self._is_ancestor(skel, j))
                self.add("SKIN_SKELETON_INVALID", f"Expected skeleton node {skel} to be an "
                                                  f"ancestor of every joint, it is not one of "
                                                  f"{self.node_label(bad)}", f"{ptr}/skeleton")
            out.append((si, list(joints), ibm, skel))
        return out

    def _check_joint_indices(self) -> None:
        """JOINTS_n of skinned meshes stay below their skin's joint count (once per pair)."""
        joint_count = {si: len(joints) for si, joints, _, _ in self.skins}
        done: set[tuple[int, int]] = set()
        for i, node in enumerate(self.col["nodes"]):
            mi, si = self.node_mesh[i], node.get("skin") if node is not None else None
            if mi is None or not _is_int(si) or si not in joint_count \
                    or self.col["meshes"][mi] is None:
                continue
            prims = self.col["meshes"][mi].get("primitives")
            for pi, prim in enumerate(prims if isinstance(prims, list) else []):
                attrs = prim.get("attributes") if isinstance(prim, dict) else None
                for name, ai in (attrs.items() if isinstance(attrs, dict) else ()):
                    if not (isinstance(name, str) and name.startswith("JOINTS_")) or \
                            not _is_int(ai) or not 0 <= ai < len(self.acc_ok) or \
                            not self.acc_ok[ai] or (ai, si) in done:
                        continue
                    done.add((ai, si))
                    acc = self.col["accessors"][ai]
                    if acc["componentType"] not in (UNSIGNED_BYTE, UNSIGNED_SHORT) or \
                            acc["type"] != "VEC4":
                        continue
                    values = self.decode(ai, f"{name} of mesh {mi}")
                    if values is None or not values.size:
                        continue
                    high = values.max(axis=1)
                    bad = high >= joint_count[si]
                    if bad.any():
                        k = int(np.flatnonzero(bad)[0])
                        self.add("ACCESSOR_JOINTS_INDEX_OOB",
                                 f"Expected joint indices < {joint_count[si]} (skin {si}'s "
                                 f"joints), vertex {k} uses {int(high[k])} "
                                 f"({int(bad.sum())} such vertices)",
                                 f"/meshes/{mi}/primitives/{pi}/attributes/{_esc(name)}")

    def _tops(self) -> list[int]:
        n = len(self.parents)
        top = [-1] * n
        for i in range(n):
            walk = []
            k = i
            while top[k] == -1 and self.parents[k] != -1:
                walk.append(k)
                k = self.parents[k]
            root = top[k] if top[k] != -1 else k
            top[k] = root
            for w in walk:
                top[w] = root
        # interval labels for ancestor tests
        self._tin = [0] * n
        self._tout = [0] * n
        clock = 0
        for root in (i for i in range(n) if self.parents[i] == -1):
            stack = [(root, False)]
            while stack:
                node, done = stack.pop()
                if done:
                    self._tout[node] = clock
                    clock += 1
                    continue
                self._tin[node] = clock
                clock += 1
                stack.append((node, True))
                stack.extend((c, False) for c in reversed(self.children[node]))
        return top

    def _is_ancestor(self, a: int, b: int) -> bool:
        """``a`` is ``b`` or an ancestor of ``b``."""
        return self._tin[a] <= self._tin[b] and self._tout[b] <= self._tout[a]

    def _skin_ibm(self, skin: dict[str, Any], si: int, joints: int) -> np.ndarray | None:
        ptr = f"/skins/{si}/inverseBindMatrices"
        if "inverseBindMatrices" not in skin:
            return np.tile(np.eye(4), (joints, 1, 1))
        ai = self._ref(skin["inverseBindMatrices"], "accessors", ptr)
        if ai is None or not self.acc_ok[ai]:
            return None
        acc = self.col["accessors"][ai]
        if acc["componentType"] != FLOAT or acc["type"] != "MAT4":
            self.add("SKIN_IBM_INVALID_FORMAT", f"Expected a FLOAT MAT4 accessor, got "
                                                f"{acc['type']} of componentType "
                                                f"{acc['componentType']}", ptr)
            return None
        if acc["count"] < joints:
            self.add("INVALID_IBM_ACCESSOR_COUNT", f"Expected at least {joints} matrices (one per "
                                                   f"joint), got {acc['count']}", ptr)
            return None
        if acc["count"] > joints:
            self.add("SKIN_IBM_EXTRA_MATRICES", f"Expected {joints} matrices (one per joint), "
                                                f"got {acc['count']}", ptr)
        if self._has_stride(acc):
            self.add("SKIN_IBM_ACCESSOR_WITH_BYTESTRIDE", "Expected a bufferView without "
                                                          "byteStride", ptr)
        flat = self.decode(ai, f"inverse bind matrices of skin {si}")
        if flat is None:
            return None
        m = flat[:joints].reshape(-1, 4, 4).transpose(0, 2, 1)
        finite = np.isfinite(m).all(axis=(1, 2))
        if not finite.all():
            k = int(np.flatnonzero(~finite)[0])
            self.add("VALUE_NON_FINITE", f"Expected finite inverse bind matrices, matrix {k} "
                                         f"(joint {k}) holds NaN or infinity", f"/accessors/{ai}")
            return None
        last = np.abs(m[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
        if (last > 1e-5).any():
            k = int(np.flatnonzero(last > 1e-5)[0])
            self.add("SKIN_IBM_NOT_AFFINE", f"Expected the last row (0, 0, 0, 1), matrix {k} has "
                                            f"{_vec(m[k, 3])}",
                     f"/accessors/{ai}")
            return None
        sv = np.linalg.svd(m[:, :3, :3], compute_uv=False)
        singular = sv[:, 2] <= IBM_SINGULAR_RATIO * np.maximum(sv[:, 0], 1e-300)
        if singular.any():
            k = int(np.flatnonzero(singular)[0])
            self.add("SKIN_IBM_NON_INVERTIBLE", f"Expected invertible matrices, matrix {k} (joint "
                                                f"{k}) has singular values "
                                                f"{_vec(sv[k])}",
                     f"/accessors/{ai}")
            return None
        return m

    def _has_stride(self, acc: dict[str, Any]) -> bool:
        vi = acc.get("bufferView")
        if not _is_int(vi) or not 0 <= vi < len(self.col["bufferViews"]):
            return False
        view = self.col["bufferViews"][vi]
        return view is not None and view.get("byteStride") is not None

    # --- animations
    def _check_animations(self) -> dict[tuple[int, int], _Sampler]:
        result: dict[tuple[int, int], _Sampler] = {}
        nodes = self.col["nodes"]
        n = len(nodes)
        for ai, anim in enumerate(self.col["animations"]):
            if anim is None:
                continue
            ptr = f"/animations/{ai}"
            name = anim.get("name")
            if name is not None and not isinstance(name, str):
                self.add("TYPE_MISMATCH", f"Expected name to be a string, got {_show(name)}",
                         f"{ptr}/name")
            elif not name:
                self.add("ANIMATION_UNNAMED", f"Animation {ai} has no name (tools call it "
                                              f"'animation_{ai}')", ptr)
            samplers = anim.get("samplers", [])
            channels = anim.get("channels", [])
            lists_ok = True
            for key, value in (("samplers", samplers), ("channels", channels)):
                if not isinstance(value, list):
                    self.add("TYPE_MISMATCH", f"Expected '{key}' to be an array, got "
                                              f"{_show(value)}", f"{ptr}/{key}")
                    lists_ok = False
            if not lists_ok:
                continue
            if not samplers or not channels:
                self.add("ANIMATION_EMPTY", f"Expected at least one channel and one sampler, got "
                                            f"{len(channels)} channels and {len(samplers)} "
                                            "samplers", ptr)
            infos = [self._check_sampler(ai, si, s) for si, s in enumerate(samplers)]
            for si, info in enumerate(infos):
                if info is not None:
                    result[(ai, si)] = info
            targets: dict[tuple[int, str], int] = {}
            for ci, channel in enumerate(channels):
                cptr = f"{ptr}/channels/{ci}"
                if not isinstance(channel, dict):
                    self.add("TYPE_MISMATCH", f"Expected an object, got "
                                              f"{type(channel).__name__}", cptr)
                    continue
                si = channel.get("sampler")
                info = None
                if not _is_int(si):
                    self.add("TYPE_MISMATCH", f"Expected a sampler index, got {_show(si)}",
                             f"{cptr}/sampler")
                elif not 0 <= si < len(samplers):
                    self.add("UNRESOLVED_REFERENCE", f"Expected a sampler index in "
                                                     f"0..{len(samplers) - 1}, got {si}",
                             f"{cptr}/sampler")
                else:
                    info = infos[si]
                target = channel.get("target")
                if not isinstance(target, dict):
                    self.add("TYPE_MISMATCH", "Expected a 'target' object", f"{cptr}/target")
                    continue
                path = target.get("path")
                if not isinstance(path, str) or path not in _ALLOWED_OUTPUT:
                    if path == "pointer" or "extensions" in target:
                        continue  # KHR_animation_pointer and friends: not checked here
                    self.add("ANIMATION_PATH_INVALID", f"Expected target.path in "
                                                       f"{list(_ALLOWED_OUTPUT)}, got "
                                                       f"{_show(path)}", f"{cptr}/target/path")
                    continue
                node = target.get("node")
                if node is None:
                    self.add("ANIMATION_CHANNEL_NO_NODE", f"Channel {ci} ({path}) has no target "
                                                          "node and is ignored", f"{cptr}/target")
                    continue
                if self._ref(node, "nodes", f"{cptr}/target/node") is None:
                    continue
                key = (node, path)
                if key in targets:
                    self.add("ANIMATION_DUPLICATE_TARGETS",
                             f"Channel {ci} animates {path} of {self.node_label(node)}, like "
                             f"channel {targets[key]}", cptr)
                else:
                    targets[key] = ci
                if path != "weights" and self.has_matrix[node]:
                    self.add("ANIMATION_CHANNEL_TARGET_NODE_MATRIX",
                             f"Channel {ci} animates {path} of {self.node_label(node)}, which "
                             "has a matrix", cptr)
                if path != "weights" and node < n and nodes[node] is not None \
                        and "skin" in nodes[node] and self.node_mesh[node] is not None:
                    self.add("ANIMATION_CHANNEL_TARGET_NODE_SKIN",
                             f"Channel {ci} animates {path} of {self.node_label(node)}, which "
                             "holds a skinned mesh", cptr)
                if info is not None:
                    info.paths.add(path)
                    info.channels.append((ci, node, path))
        for (ai, si), info in result.items():
            for path in sorted(info.paths):
                self._check_output(ai, si, info, path)
        self._check_clips(result)
        return result

    def _check_sampler(self, ai: int, si: int, sampler: Any) -> _Sampler | None:
        ptr = f"/animations/{ai}/samplers/{si}"
        if not isinstance(sampler, dict):
            self.add("TYPE_MISMATCH", f"Expected an object, got {type(sampler).__name__}", ptr)
            return None
        info = _Sampler()
        interp = sampler.get("interpolation", "LINEAR")
        if interp not in ("STEP", "LINEAR", "CUBICSPLINE"):
            self.add("ANIMATION_INTERPOLATION_INVALID", f"Expected STEP, LINEAR or CUBICSPLINE, "
                                                        f"got {_show(interp)}",
                     f"{ptr}/interpolation")
        else:
            info.interpolation = interp
        ii = self._ref(sampler.get("input"), "accessors", f"{ptr}/input")
        oi = self._ref(sampler.get("output"), "accessors", f"{ptr}/output")
        if ii is not None and self.acc_ok[ii]:
            acc = self.col["accessors"][ii]
            if acc["componentType"] != FLOAT or acc["type"] != "SCALAR" \
                    or acc.get("normalized", False):
                self.add("ANIMATION_SAMPLER_INPUT_ACCESSOR_INVALID_FORMAT",
                         f"Expected input as FLOAT SCALAR, got {acc['type']} of componentType "
                         f"{acc['componentType']}", f"{ptr}/input")
            else:
                if self._has_stride(acc):
                    self.add("ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE", "Expected the input's "
                                                                           "bufferView without "
                                                                           "byteStride",
                             f"{ptr}/input")
                info.input = ii
                info.times = self._check_times(ii, f"key times of {ptr}")
                if info.interpolation == "CUBICSPLINE" and acc["count"] < 2:
                    self.add("ANIMATION_CUBICSPLINE_KEYS", f"Expected at least 2 keys for "
                                                           f"CUBICSPLINE, got {acc['count']}",
                             f"{ptr}/input")
        if oi is not None and self.acc_ok[oi]:
            info.output = oi
            if self._has_stride(self.col["accessors"][oi]):
                self.add("ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE", "Expected the output's "
                                                                       "bufferView without "
                                                                       "byteStride",
                         f"{ptr}/output")
        return info

    def _check_times(self, ii: int, purpose: str) -> np.ndarray | None:
        """Decoded key times when they are usable (finite, sorted); issues once per accessor."""
        first = ii not in self.cache
        flat = self.decode(ii, purpose)
        if flat is None:
            return None
        times = flat[:, 0]
        ptr = f"/accessors/{ii}"
        finite = np.isfinite(times)
        if not finite.all():
            if first:
                k = int(np.flatnonzero(~finite)[0])
                self.add("VALUE_NON_FINITE", f"Expected finite key times, key {k} is "
                                             f"{times[k]} ({int((~finite).sum())} such keys)", ptr)
            return None
        usable = True
        if first:
            acc = self.col["accessors"][ii]
            lo, hi = acc.get("min"), acc.get("max")
            if lo is None or hi is None:
                self.add("ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS",
                         f"Expected min and max on the input accessor (here "
                         f"[{_fmt(times.min())}] and [{_fmt(times.max())}])", ptr)
            else:
                for key, declared, actual in (("min", lo, times.min()), ("max", hi, times.max())):
                    if not (isinstance(declared, list) and len(declared) == 1
                            and _is_num(declared[0])):
                        self.add("TYPE_MISMATCH", f"Expected {key} to be an array of 1 number, "
                                                  f"got {_show(declared)}", f"{ptr}/{key}")
                    elif not _f32_equal(declared[0], actual):
                        self.add("ANIMATION_SAMPLER_INPUT_BOUNDS_MISMATCH",
                                 f"Expected {key} [{_fmt(actual)}] (the key times), got "
                                 f"[{_fmt(declared[0])}]", f"{ptr}/{key}")
            if times[0] < 0:
                neg = int((times < 0).sum())
                self.add("ANIMATION_INPUT_NEGATIVE", f"Expected key times >= 0, key 0 is "
                                                     f"{_fmt(times[0])} s ({neg} negative keys)",
                         ptr)
            if len(times) > 1:
                bad = np.diff(times) <= 0
                if bad.any():
                    k = int(np.flatnonzero(bad)[0])
                    self.add("ANIMATION_INPUT_NON_INCREASING",
                             f"Expected strictly increasing key times, key {k + 1} is "
                             f"{_fmt(times[k + 1])} s after {_fmt(times[k])} s "
                             f"({int(bad.sum())} such steps)", ptr)
        if len(times) > 1 and np.any(np.diff(times) < 0):
            usable = False
        return times if usable else None

    def _check_output(self, ai: int, si: int, info: _Sampler, path: str) -> None:
        ptr = f"/animations/{ai}/samplers/{si}"
        if info.output is None:
            return
        oi = info.output
        acc = self.col["accessors"][oi]
        allowed, type_ = _ALLOWED_OUTPUT[path]
        fmt = (acc["componentType"], bool(acc.get("normalized", False)))
        if acc["type"] != type_ or fmt not in allowed:
            self.add("ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT",
                     f"Expected {path} output as {type_} "
                     f"{'FLOAT' if len(allowed) == 1 else 'FLOAT or normalized integers'}, "
                     f"got {acc['type']} of componentType {fmt[0]}"
                     f"{' (normalized)' if fmt[1] else ''}", f"{ptr}/output")
            return
        if info.input is None or info.interpolation is None:
            return
        keys = self.col["accessors"][info.input]["count"]
        per_key = 3 if info.interpolation == "CUBICSPLINE" else 1
        count = acc["count"]
        width = 1
        if path == "weights":
            if count % (keys * per_key):
                self._count_issue(info, keys, per_key, count, f"{ptr}/output",
                                  "a multiple of ")
                return
            width = count // (keys * per_key)
            for _, node, p in info.channels:
                if p != "weights":
                    continue
                mi = self.node_mesh[node]
                morphs = self.mesh_info[mi][0] if mi is not None else 0
                if not morphs:
                    self.add("ANIMATION_CHANNEL_TARGET_NODE_WEIGHTS_NO_MORPHS",
                             f"Expected {self.node_label(node)} to hold a mesh with morph "
                             "targets", f"{ptr}/output")
                elif width != morphs:
                    self.add("ANIMATION_WEIGHTS_COUNT", f"Expected {morphs} weights per key "
                                                        f"({self.node_label(node)}'s morph "
                                                        f"targets), got {width}", f"{ptr}/output")
        elif count != keys * per_key:
            self._count_issue(info, keys, per_key, count, f"{ptr}/output", "")
            return
        if info.times is None:
            return
        flat = self.decode(oi, f"output of {ptr}")
        if flat is None:
            return
        finite = np.isfinite(flat).all(axis=1)
        if not finite.all():
            k = int(np.flatnonzero(~finite)[0])
            self.add("VALUE_NON_FINITE", f"Expected finite {path} values, element {k} is "
                                         f"{_vec(flat[k])} "
                                         f"({int((~finite).sum())} such elements)",
                     f"/accessors/{oi}")
            return
        values = flat.reshape(keys, per_key, -1) if path == "weights" else \
            flat.reshape(keys, per_key, flat.shape[1])
        points = values[:, 1 if per_key == 3 else 0]
        if path == "rotation":
            self._check_rotations(ptr, info, points, oi)
        if keys > 1:
            self._check_constant(ptr, info, path, points, width)

    def _count_issue(self, info: _Sampler, keys: int, per_key: int, count: int, ptr: str,
                     multiple: str) -> None:
        if per_key == 3:
            self.add("ANIMATION_CUBICSPLINE_KEYS", f"Expected {multiple}{keys * 3} output "
                                                   f"elements (in-tangent, value, out-tangent "
                                                   f"for {keys} keys), got {count}", ptr)
        else:
            self.add("ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT",
                     f"Expected {multiple}{keys} output elements for {keys} "
                     f"{info.interpolation} keys, got {count}", ptr)

    def _check_rotations(self, ptr: str, info: _Sampler, q: np.ndarray, oi: int) -> None:
        length = np.linalg.norm(q, axis=1)
        zero = length < ROTATION_ZERO_LENGTH
        if zero.any():
            k = int(np.flatnonzero(zero)[0])
            self.add("ANIMATION_ROTATION_ZERO", f"Expected unit quaternions, key {k} is "
                                                f"{_vec(q[k])} "
                                                f"({int(zero.sum())} zero keys)", f"{ptr}/output")
        off = np.abs(length - 1.0) > ROTATION_UNIT_TOLERANCE
        off &= ~zero
        if off.any():
            k = int(np.flatnonzero(off)[0])
            self.add("ANIMATION_ROTATION_NON_UNIT",
                     f"Expected unit quaternions (|length - 1| <= {ROTATION_UNIT_TOLERANCE}), key "
                     f"{k} has length {_fmt(length[k])} ({int(off.sum())} such keys)",
                     f"{ptr}/output")
        if info.interpolation == "LINEAR" and len(q) > 1:
            dots = np.einsum("ij,ij->i", q[:-1], q[1:])
            flips = dots < 0
            if flips.any():
                k = int(np.flatnonzero(flips)[0])
                who = ", ".join(self.node_label(nd) for _, nd, p in info.channels
                                if p == "rotation")
                self.add("ANIMATION_ROTATION_HEMISPHERE_FLIP",
                         f"Expected consecutive keys in one hemisphere, keys {k} and {k + 1} have "
                         f"dot {_fmt(dots[k])} ({_count(int(flips.sum()), 'flip')}; {who})",
                         f"{ptr}/output")

    def _check_constant(self, ptr: str, info: _Sampler, path: str, points: np.ndarray,
                        width: int) -> None:
        first = points[0]
        if path == "rotation":
            unit = quat.normalize(points)
            constant = bool(np.all(np.abs(unit @ unit[0]) >= 1.0 - 1e-12))
        else:
            tol = CONSTANT_RELATIVE * max(1.0, float(np.abs(points).max()))
            constant = bool(np.all(np.abs(points - first) <= tol))
        if not constant:
            return
        rest = ""
        if path != "weights":
            t, r, s = self.trs
            for _, node, p in info.channels:
                if p != path:
                    continue
                ref = {"translation": t, "rotation": r, "scale": s}[path][node]
                same = (abs(float(np.dot(quat.normalize(first), ref))) >= 1 - 1e-12
                        if path == "rotation"
                        else bool(np.all(np.abs(first - ref) <= CONSTANT_RELATIVE
                                         * max(1.0, float(np.abs(ref).max())))))
                rest = " and equals the rest pose" if same else " (differs from the rest pose)"
                break
        self.add("ANIMATION_TRACK_CONSTANT", f"The {path} track holds "
                                             f"{_vec(first)} at all "
                                             f"{len(points)} keys{rest}", f"{ptr}/output")

    # --- clip-level semantics
    def _check_clips(self, samplers: dict[tuple[int, int], _Sampler]) -> None:
        tracks_by_anim: dict[int, list[Track]] = {}
        for (ai, _si), info in samplers.items():
            if info.times is None or info.output is None or info.interpolation is None:
                continue
            for _ci, node, path in info.channels:
                if path == "weights":
                    continue
                track = self._track(info, node, path)
                if track is not None:
                    tracks_by_anim.setdefault(ai, []).append(track)
        for ai, anim in enumerate(self.col["animations"]):
            if anim is None:
                continue
            times = [info.times for (a, _), info in samplers.items()
                     if a == ai and info.times is not None and info.channels]
            if times and all(len(t) for t in times):
                start = min(float(t[0]) for t in times)
                end = max(float(t[-1]) for t in times)
                if end - start <= 0:
                    self.add("ANIMATION_ZERO_LENGTH", f"Expected keys spanning some time, all "
                                                      f"keys are at {_fmt(start)} s",
                             f"/animations/{ai}")
        self._check_poses(tracks_by_anim)

    def _track(self, info: _Sampler, node: int, path: str) -> Track | None:
        oi = info.output
        if oi is None or oi not in self.cache or self.cache[oi] is None:
            return None
        flat = self.cache[oi]
        per_key = 3 if info.interpolation == "CUBICSPLINE" else 1
        keys = len(info.times)
        if flat.shape[0] != keys * per_key or flat.shape[1] != {"translation": 3,
                                                                "rotation": 4,
                                                                "scale": 3}[path]:
            return None
        if not np.isfinite(flat).all():
            return None
        values = flat.reshape(keys, 3, -1) if per_key == 3 else flat
        if path == "rotation" and per_key == 1:
            values = quat.normalize(values)  # CUBICSPLINE rotations are normalized when sampled
        try:
            return Track(node=node, path=path, times=info.times, values=values,
                         interpolation=info.interpolation)
        except ValueError:
            return None

    def _check_poses(self, tracks_by_anim: dict[int, list[Track]]) -> None:
        if not self.skins:
            return
        n = len(self.parents)
        t, r, s = self.trs
        for si, joints, ibm, _skel in self.skins:
            members: set[int] = set()
            for j in joints:
                while j != -1 and j not in members:
                    members.add(j)
                    j = self.parents[j]
            names = [f"n{i}" for i in range(n)]
            skin_tuple = (si, "", joints, ibm if ibm is not None else
                          np.tile(np.eye(4), (len(joints), 1, 1)), None)
            skeleton = build_skeleton(sorted(members), self.parents, self.children, names,
                                      (t, r, s), [skin_tuple])
            joint_bones = skeleton.skins[0].joints
            rest_world = skeleton.rest_world_matrices()
            rest_pos = rest_world[joint_bones][:, :3, 3]
            extent = _extent(rest_pos)
            bind_pos = None
            if ibm is not None:
                bind_pos = np.linalg.inv(ibm)[:, :3, 3]
                if extent == 0.0:
                    extent = _extent(bind_pos)
                self._check_bind_pose(si, joints, rest_world[joint_bones], ibm, rest_pos,
                                      bind_pos, extent)
            if extent == 0.0:
                continue
            for ai, tracks in sorted(tracks_by_anim.items()):
                self._check_clip_pose(ai, si, skeleton, joint_bones, tracks, extent)

    def _check_bind_pose(self, si: int, joints: list[int], world: np.ndarray, ibm: np.ndarray,
                         rest_pos: np.ndarray, bind_pos: np.ndarray, extent: float) -> None:
        if extent == 0.0:
            return
        factor = self.limits.explode_factor
        skinning = world @ ibm  # (J, 4, 4): mesh space -> world, at rest
        sv = np.linalg.svd(skinning[:, :3, :3], compute_uv=False)
        center = 0.5 * (rest_pos.min(axis=0) + rest_pos.max(axis=0))
        # the mesh sits around the bind-pose joints: map the corners of their box (the farthest
        # point of an affine image of the box is a corner), O(J) for any rig size
        lo, hi = bind_pos.min(axis=0), bind_pos.max(axis=0)
        corners = np.array([[(lo, hi)[(c >> a) & 1][a] for a in range(3)] for c in range(8)])
        mapped = np.einsum("jab,kb->jka", skinning[:, :3, :3], corners) \
            + skinning[:, None, :3, 3]
        reach = np.linalg.norm(mapped - center, axis=2).max(axis=1) / extent
        scale_bad = (sv[:, 0] > factor) | (sv[:, 2] < 1.0 / factor)
        reach_bad = reach > factor
        bad = scale_bad | reach_bad
        if not bad.any():
            return
        k = int(np.argmax(np.where(bad, np.maximum(reach, sv[:, 0] + 1.0 / sv[:, 2]), -1)))
        what = (f"scales the mesh by {_fmt(sv[k, 2])}..{_fmt(sv[k, 0])}" if scale_bad[k]
                else f"throws mesh points {_fmt(reach[k])} rig extents from the rig")
        self.add("SKIN_BIND_POSE_EXPLODES",
                 f"Expected joint skinning matrices near a rigid motion at rest; joint {k} "
                 f"({self.node_label(joints[k])}) {what} ({int(bad.sum())} joints; rig extent "
                 f"{_fmt(extent)})", f"/skins/{si}")

    def _check_clip_pose(self, ai: int, si: int, skeleton: Skeleton, joint_bones: np.ndarray,
                         tracks: list[Track], extent: float) -> None:
        relevant = [tr for tr in tracks if skeleton.bone_of_node(tr.node) is not None]
        if not relevant:
            return
        clip = Clip(f"animation_{ai}", tuple(relevant))
        times = clip.key_times()
        mids = 0.5 * (times[1:] + times[:-1])
        times = np.union1d(times, mids)
        cap = max(2, self.limits.max_pose_samples // max(1, skeleton.bone_count))
        if skeleton.bone_count > self.limits.max_pose_samples // 2:
            self.add("CHECK_SKIPPED", f"Pose check of animation {ai} skipped: skin {si} has "
                                      f"{skeleton.bone_count} bones", f"/animations/{ai}")
            return
        if len(times) > cap:
            times = times[np.linspace(0, len(times) - 1, cap).round().astype(np.int64)]
        pose = clip.sample(skeleton, times)
        # the numpy FK path: no numba load (~0.4 s) for at most max_pose_samples bone-frames
        world = transform.forward_kinematics_trs(skeleton.parents, pose.translation,
                                                 pose.rotation, pose.scale,
                                                 levels=skeleton.levels, compiled=False)
        pos = world[:, joint_bones][..., :3, 3]  # (F, J, 3)
        finite = np.isfinite(pos).all(axis=(1, 2))
        spread = np.where(finite, np.linalg.norm(pos.max(axis=1) - pos.min(axis=1), axis=1),
                          np.inf)
        ratio = spread / extent
        f = int(np.argmax(ratio))
        if ratio[f] > self.limits.explode_factor:
            self.add("ANIMATION_POSE_EXPLODES",
                     f"Expected skin {si}'s joints to stay within "
                     f"{_fmt(self.limits.explode_factor)}x the rest extent ({_fmt(extent)}), "
                     f"at {_fmt(times[f])} s they spread "
                     f"over {_fmt(spread[f])} ({_fmt(ratio[f])}x)", f"/animations/{ai}")


def _count(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")


def _vec(values: Any, limit: int = 4) -> str:
    """Up to ``limit`` numbers of a vector, for messages."""
    items = [_fmt(float(v)) for v in list(values)[:limit]]
    more = ", ..." if len(values) > limit else ""
    return f"({', '.join(items)}{more})"


def _f32_equal(declared: float, actual: float) -> bool:
    try:
        d = np.float32(declared)
    except OverflowError:
        return False
    a = np.float32(actual)
    if d == a:
        return True
    return bool(abs(float(d) - float(a)) <= 1e-6 * max(1.0, abs(float(a))))


def _extent(points: np.ndarray) -> float:
    if len(points) == 0 or not np.isfinite(points).all():
        return 0.0
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
