"""validate.rules: every rule (stable code, Khronos severity, summary, fix hint) and the Issue.

Severities use the Khronos numbering: 0 error, 1 warning, 2 info, 3 hint. Codes reuse the
Khronos glTF-Validator's name where a Khronos check means the same thing.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from animtool.core import quat

ERROR, WARNING, INFO, HINT = 0, 1, 2, 3
SEVERITY_NAMES = ("error", "warning", "info", "hint")
SEVERITY_BY_NAME = {name: i for i, name in enumerate(SEVERITY_NAMES)}

ROTATION_UNIT_TOLERANCE = quat.UNIT_TOLERANCE  # |length - 1|, the Khronos glTF-Validator's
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
    _r("BUFFER_DATA_URI_MIME_TYPE_INVALID", ERROR,
       "A buffer's data URI has a media type other than application/octet-stream or "
       "application/gltf-buffer.",
       "Write the buffer as 'data:application/octet-stream;base64,...'."),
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
    _r("UNUSED_OBJECT", INFO, "An accessor is not used by any mesh, skin or animation.",
       "Remove the accessor, or reference it where it was meant to be used."),
    _r("ACCESSOR_TOO_LONG", ERROR, "An accessor's data does not fit in its bufferView.",
       "Fix count/byteOffset/byteStride, or re-export the buffer."),
    _r("ACCESSOR_TOTAL_OFFSET_ALIGNMENT", ERROR,
       "An accessor's data does not start on a multiple of its component size.",
       "Pad the bufferView/accessor offset to the component size."),
    _r("ACCESSOR_SPARSE_INVALID", ERROR, "An accessor's sparse storage is invalid.",
       "Give sparse indices that are increasing, in range and backed by data."),
    _r("MESHOPT_BITSTREAM_VERSION", ERROR,
       "An EXT_meshopt_compression ATTRIBUTES stream is not bitstream version 0 (header byte "
       "0xa0), or a KHR_meshopt_compression one neither version 0 nor 1 (0xa1): readers of "
       "the extension need not decode it.",
       "Re-encode the view in version 0, or declare KHR_meshopt_compression for version 1."),
    _r("MESHOPT_DECODE_FAILED", ERROR,
       "An EXT_ or KHR_meshopt_compression bufferView cannot be decoded (malformed, or no "
       "decoder).",
       "Re-encode the view, or install the meshopt extra: pip install 'animtool[meshopt]'."),
    # -- animation structure
    _r("ANIMATION_EMPTY", ERROR, "An animation has no channels or no samplers.",
       "Remove the animation, or give it channels and samplers."),
    _r("ANIMATION_INTERPOLATION_INVALID", ERROR,
       "A sampler's interpolation is not STEP, LINEAR or CUBICSPLINE.",
       "Use STEP, LINEAR or CUBICSPLINE."),
    _r("ANIMATION_PATH_INVALID", WARNING,
       "A channel's target.path is not translation, rotation, scale or weights; the channel is "
       "ignored (Khronos: VALUE_NOT_IN_LIST).",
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
    """``error``, ``warning``, ``info`` or ``hint`` (the number itself when out of range)."""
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

