"""compress: error-bounded keyframe reduction and rotation quantization.

Result: ``animtool compress in.glb -o out.glb`` -> every clip within 0.01% of rig height
(0.18 mm on a 1.8 m character) on virtual vertices, measured in world space.

Stages, in order, per track (each says whether it is lossy):

1. **Hemisphere continuity** (lossless): consecutive rotation keys are flipped to share a
   hemisphere; q and -q are one rotation, and LINEAR playback is shortest-path either way.
2. **Rest and constant tracks** (lossy within budget): a track that stays within its budget of
   the node's rest value is dropped (``keep_constant`` keeps it, as one key); one that stays
   within budget of its first key becomes a single key.
3. **CUBICSPLINE to LINEAR** (lossy within budget, only when it fits): the spline is replaced by
   lines through its keys when that stays within half the track's budget on a dense grid;
   otherwise the track is kept exactly as it was (tangents are never quantized).
4. **Quantization** (lossy within budget): rotation outputs to normalized BYTE or SHORT (core
   glTF; every loader reads them), whichever is smaller within half the track budget; weights
   to normalized (UNSIGNED_)SHORT when in range; translation and scale stay FLOAT, as the spec
   requires. With ``meshopt``, the filters' values instead (quaternion filter at 6-16 bits,
   exponential filter for translation, scale and weights), what a reader decodes exactly.
5. **Keyframe reduction** (lossy within budget): LINEAR and STEP tracks lose every key that
   interpolation reproduces within the track budget (STEP stays STEP).

Budgets are hierarchy-aware. The clip's bound E is measured on virtual vertices in world space;
each node gets a share of it that shrinks with the number of animated nodes on its longest
chain (so errors do not pile up toward hands and feet), turned into an angle by the node's
world-space reach to its farthest descendant. Then the guarantee: the compressed clip is
measured against the input on every key and a 120 Hz grid; nodes whose vertices exceed E, and
their ancestors, get half the budget and the clip is rebuilt, up to ``max_attempts`` times; a
clip that still fails is kept exactly as it came. Clip start and end times never move.

The search for budgets measures candidates on every key and a 30 Hz grid (the compressed and
original curves are interpolated between the same keys, so their difference peaks near keys);
the winner is then measured on the full grid, and only if it fails there is the search
repeated on the full grid.

Modules: this one holds the pass (options, :func:`run`, the post-write check and the command
hooks); :mod:`.search` the budget search of one clip; :mod:`.tracks` one track's plan within
its budget (quantized formats, key reduction, encoded sizes); :mod:`.report` the report. Clips
are independent, so :func:`run` may spread them over processes (``jobs``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool import metrics
from animtool.core import codec, parallel, quat, transform
from animtool.core.asset import Asset
from animtool.core.rig import rig_height as _rig_height
from animtool.core.storage import clip_bytes
from animtool.errors import UsageError
from animtool.metrics import DEFAULT_RATE, ClipError, clip_error
from animtool.options import option
from animtool.passes.compress.report import (
    ClipReport,
    CompressReport,
    describe,
    report_lines,
    summarize,
)
from animtool.passes.compress.search import PARALLEL_MIN_WORK, ClipSearch, search_work
from animtool.passes.compress.tracks import as_stored
from animtool.units import Length

__all__ = [  # the pass, its options and report, and the hooks the CLI and pipeline look up
    "COMMAND_HELP", "NAME", "PLOT", "ClipReport", "CompressOptions", "CompressReport",
    "as_stored", "check_written", "compress", "describe", "finish", "keep_as_they_came",
    "report_lines", "rig_height", "run", "summarize", "unit_rotations", "write_mode",
]

NAME = "compress"

FloatArray = NDArray[np.float64]

DEFAULT_MAX_ERROR = Length(1e-4, relative=True)  # 0.01% of rig height: 0.18 mm at 1.8 m
DEFAULT_SHELL_MIN = 0.03  # scene units: ACL's 3 cm shell distance
DEFAULT_SHELL_FRACTION = 0.0167  # of rig height, for rigs authored in centimetres
DEFAULT_WEIGHTS_TOLERANCE = 1e-3  # absolute, morph weights are unitless
MESHOPT_EXTENSIONS = ("ext", "khr")  # EXT_meshopt_compression, KHR_meshopt_compression


@dataclass(frozen=True)
class CompressOptions:
    """Settings of the compress pass; lengths resolve against the rig height.

    Attributes:
        max_error: bound on the world-space vertex error of every clip (default 0.01% of rig
            height, i.e. 1e-4 x height; 0.18 mm on a 1.8 m character).
        shell: virtual vertex distance (default max(0.03 scene units, 1.67% of rig height)).
        weights_tolerance: bound on morph weight error, absolute (default 1e-3).
        rotation_bits: ``None`` picks 8 or 16 bits per track; 16 forces SHORT, 8 allows BYTE
            where it fits (else SHORT), 32 keeps FLOAT.
        keep_constant: keep tracks that equal the rest pose (as one key) instead of dropping.
        rate: Hz of the dense grid the error is measured on, besides every key.
        max_attempts: rebuilds with tighter budgets before a clip is kept as it came.
        meshopt: choose values for the meshopt filters (QUATERNION for rotations,
            bits per track from the budget; EXPONENTIAL for translation, scale and morph
            weights, a key's weights sharing an exponent); the writer
            must then be asked for meshopt output. ``rotation_bits`` (4-16) fixes the bits.
        meshopt_fallback: with ``meshopt``: the writer keeps plain data beside the compressed
            streams (the extension is then optional); used by :func:`write_mode` only.
        meshopt_extension: with ``meshopt``: ``"ext"`` writes EXT_meshopt_compression (its
            bitstream version 0, which every meshopt reader decodes), ``"khr"``
            KHR_meshopt_compression in its version-1 bitstream (smaller; for readers that
            support the KHR extension). Sizes are estimated in the chosen bitstream.
        jobs: processes that compress clips at once (``None``: every usable core when the
            search is big enough to repay forking, see :data:`PARALLEL_MIN_WORK`); clips are
            independent, so the output is byte-identical for any value.
    """

    max_error: Length = option(
        DEFAULT_MAX_ERROR, help="Bound on world-space vertex error per clip (0.01% = 1e-4 x "
        "rig height, 0.18 mm on a 1.8 m character).")
    shell: Length | None = option(
        None, default_text="max(0.03 scene units, 1.67% of rig height)", example="3cm",
        help="Virtual vertex distance from each joint.")
    weights_tolerance: float = option(
        DEFAULT_WEIGHTS_TOLERANCE, minimum=0.0, min_open=True,
        help="Bound on morph weight error (absolute, weights are unitless).")
    rotation_bits: int | None = option(
        None, minimum=4, maximum=32, range_note="8, 16 or 32 (4-16 with meshopt)",
        default_text="chosen per track", example=16,
        help="Rotation storage: 16 (normalized SHORT), 8 (BYTE where it fits, else SHORT), 32 "
        "(FLOAT, no quantization); 4-16 with meshopt.")
    keep_constant: bool = option(
        False, help="Keep tracks that equal the rest pose (as one key) instead of dropping "
        "them.")
    rate: float = DEFAULT_RATE
    max_attempts: int = 12
    meshopt: bool = option(
        False, help="Write meshopt-compressed buffer views (EXT_meshopt_compression, or KHR_ "
        "with --meshopt-extension khr): quaternion filter with bits "
        "per track from the budget, exponential filter for translation, scale and morph "
        "weights, times unfiltered (needs animtool[meshopt]; the extension is required). "
        "Only on the last pass.")
    meshopt_fallback: bool = option(
        False, help="With meshopt: keep plain data beside the compressed streams, so readers "
        "without the extension still load the file (the extension is then optional).")
    meshopt_extension: str = option(
        "ext", choices=MESHOPT_EXTENSIONS, help="With meshopt: ext writes "
        "EXT_meshopt_compression (bitstream version 0, read by every meshopt reader); khr "
        "writes KHR_meshopt_compression in bitstream version 1, 8-10% smaller, for readers that "
        "support it (three.js's GLTFLoader does; gltfpack -cz writes the same extension).")
    jobs: int | None = option(
        None, minimum=1, default_text="every core, when the file has several clips and "
        "enough work", example=2,
        help="Processes that compress clips at once (forked; the output is the same for any "
        "number). Inside a batch worker or a threaded program, 1.")

    @property
    def meshopt_flavour(self) -> codec.Flavour:
        """The meshopt extension and bitstream version the output will use."""
        return codec.KHR if self.meshopt_extension == "khr" else codec.EXT

    def problems(self) -> list[str]:
        """Every reason these options cannot be used (empty when they are fine)."""
        out = []
        if self.meshopt:
            if self.rotation_bits is not None and not 4 <= self.rotation_bits <= 16:
                out.append(f"rotation_bits: expected 4-16 (the meshopt quaternion filter), "
                           f"got {self.rotation_bits}")
        elif self.rotation_bits not in (None, 8, 16, 32):
            out.append(f"rotation_bits: expected 8, 16 or 32 (glTF stores rotations as "
                       f"normalized BYTE, SHORT or FLOAT), got {self.rotation_bits}")
        if self.meshopt_fallback and not self.meshopt:
            out.append("meshopt_fallback: needs meshopt = true")
        if self.meshopt_extension != "ext" and not self.meshopt:
            out.append(f"meshopt_extension: {self.meshopt_extension} needs meshopt = true")
        if not (self.weights_tolerance > 0 and np.isfinite(self.weights_tolerance)):
            out.append(f"weights_tolerance: expected a positive number, got "
                       f"{self.weights_tolerance}")
        if not (self.rate > 0 and np.isfinite(self.rate)):
            out.append(f"rate: expected a positive number of Hz, got {self.rate}")
        if self.jobs is not None and self.jobs < 1:
            out.append(f"jobs: expected >= 1, got {self.jobs}")
        if self.max_attempts < 1:
            out.append(f"max_attempts: expected >= 1, got {self.max_attempts}")
        for name in ("max_error", "shell"):
            value = getattr(self, name)
            if value is not None and not (value.value > 0 and np.isfinite(value.value)):
                out.append(f"{name}: expected a positive length, got {value}")
        return out

def rig_height(asset: Asset) -> float:
    """The length compress scales its defaults by: the tallest skeleton, else the node tree
    (:func:`animtool.core.rig.rig_height`)."""
    return _rig_height(asset)


def compress(asset: Asset, options: CompressOptions | None = None) -> Asset:
    """The compressed asset (see :func:`run` for the report)."""
    return run(asset, options)[0]


def run(asset: Asset, options: CompressOptions | None = None) -> tuple[Asset, CompressReport]:
    """Compress every clip of ``asset`` within the error bound; returns the asset and report."""
    options = options or CompressOptions()
    problems = options.problems()
    if problems:
        raise UsageError(f"{NAME}: " + "; ".join(problems))
    height = rig_height(asset)
    bound = options.max_error.resolve(height)
    shell = (options.shell.resolve(height) if options.shell is not None
             else max(DEFAULT_SHELL_MIN, DEFAULT_SHELL_FRACTION * height))
    asset, warnings = unit_rotations(asset)
    ctx = ClipSearch(asset, options, bound, shell)
    work = [search_work(asset, clip, options) for clip in asset.clips]
    jobs = options.jobs if options.jobs is not None else parallel.auto_jobs(
        len(work), sum(work), PARALLEL_MIN_WORK)
    jobs = max(1, min(jobs, len(work))) if parallel.can_fork() else 1  # what runs (report)
    if jobs > 1 and ctx.compiled_fk:
        transform.load_fk_kernel()  # once, before forking, instead of once per worker
        metrics.load_kernels()
    results = parallel.map_forked(ClipSearch.compress_clip, ctx, asset.clips, jobs, cost=work)
    clips = []
    reports = []
    for original, (new_clip, report) in zip(asset.clips, results, strict=True):
        # a clip kept as it came must be the input's own object (a worker's comes back a
        # copy), so the writer knows it and keeps its bytes
        clips.append(original if report.kept_original else new_clip)
        reports.append(report)
    report = CompressReport(height, bound, shell, options.weights_tolerance, reports, warnings,
                            jobs=jobs)
    return asset.with_clips(clips), report


def unit_rotations(asset: Asset) -> tuple[Asset, list[str]]:
    """``asset`` with rotation keys further than :data:`quat.UNIT_TOLERANCE` from unit length
    renormalised (glTF requires unit quaternions; players use stored ones as they are, so a
    short key scales the bone), and one warning line per track changed, with its animation's
    JSON pointer. Tracks within the tolerance are left exactly as they came."""
    warnings: list[str] = []
    clips = []
    for clip in asset.clips:
        tracks, changed = [], False
        for tr in clip.tracks:
            if tr.path != "rotation":
                tracks.append(tr)
                continue
            keys = tr.values[:, 1] if tr.interpolation == "CUBICSPLINE" else tr.values
            length = np.linalg.norm(keys, axis=-1)
            off = np.abs(length - 1.0) > quat.UNIT_TOLERANCE
            if not off.any() or not np.all(length > 0):
                tracks.append(tr)
                continue
            values = np.array(tr.values, dtype=np.float64)
            if tr.interpolation == "CUBICSPLINE":
                values[:, 1] = keys / length[:, None]
            else:
                values = keys / length[:, None]
            tracks.append(dataclasses.replace(tr, values=values))
            changed = True
            index = asset.is_source_clip(clip)
            where = f"/animations/{index}" if index is not None else f"clip {clip.name!r}"
            warnings.append(f"{NAME}: {where} (clip {clip.name!r}): {int(off.sum())} rotation "
                            f"keys of node {asset.node_names[tr.node]!r} are not unit length "
                            f"(|q| {length.min():.4g} to {length.max():.4g}; glTF requires 1): "
                            "renormalised before compressing")
        clips.append(clip.with_tracks(tracks) if changed else clip)
    return (asset.with_clips(clips) if warnings else asset), warnings


def check_written(before: Asset, written: Asset, report: CompressReport) -> list[int]:
    """Measure the compressed clips as a reader decodes them; returns those over the bound.

    ``written`` is the output loaded back from its file (or bytes). Each compressed clip's
    report entry gets the errors and bytes of the written data.
    """
    failed = []
    measured = [i for i, entry in enumerate(report.clips) if not entry.kept_original]
    work = [float(len(written.clips[i].key_times())) for i in measured]
    errors = parallel.map_forked(_written_error, (before, written, report.shell), measured,
                                 report.jobs, cost=work)
    for i, err in zip(measured, errors, strict=True):
        entry = report.clips[i]
        clip = written.clips[i]
        entry.max_error, entry.p99_error = err.max, err.percentile(99)
        entry.max_weights_error = err.max_weights
        entry.bytes_after = clip_bytes(written, clip)
        if err.max > report.max_error or err.max_weights > report.weights_tolerance:
            failed.append(i)
    return failed


def _written_error(state: tuple[Asset, Asset, float], index: int) -> ClipError:
    """The error of written clip ``index`` against the input's (``state``: input, written
    asset, shell)."""
    before, written, shell = state
    return clip_error(before.scene, before.clips[index], written.clips[index], shell,
                      default_weights=before.default_weights)


def keep_as_they_came(after: Asset, before: Asset, report: CompressReport,
                      indices: list[int]) -> Asset:
    """``after`` with the clips at ``indices`` replaced by the input's, exactly as they came."""
    clips = list(after.clips)
    for i in indices:
        clips[i] = before.clips[i]
        entry = report.clips[i]
        entry.kept_original = True
        entry.stages = []
        entry.bytes_after = entry.bytes_before
        entry.max_error = entry.p99_error = 0.0
    return after.with_clips(clips)


# ---------------------------------------------------------------------------- command hooks
COMMAND_HELP = """Compress every clip of IN within a guaranteed world-space error bound.

Drops tracks that equal the rest pose, collapses constant tracks, removes keys that
interpolation reproduces, and stores rotations as normalized SHORT or BYTE; the result is
decoded and measured against IN on every key and a 120 Hz grid, and any clip over the bound
is rebuilt tighter (or kept as it came). Timing and interpolation meaning never change.

The bound (--max-error) is on virtual vertices: three per joint, --shell scene units from it
along each of its local axes, carried to world space by the joint's world matrix (ACL's rigid
shell). The error of a clip is the largest distance between a vertex of IN and the same vertex
of the output, over every key time of either clip and a 120 Hz grid over the clip. Morph
weights are bounded by --weights-tolerance. Relative lengths (%) are of the rig height: the
extent along +Y of the tallest skeleton's rest-pose joints (its largest extent when it lies
flat), else of the node tree.
"""
PLOT = "animtool.before_after:compress_draw"


def write_mode(options: CompressOptions) -> str | None:
    """The writer's meshopt mode: ``None`` (plain glTF), ``"required"`` or ``"fallback"``,
    ``khr-`` before it for KHR_meshopt_compression."""
    if not options.meshopt:
        return None
    mode = "fallback" if options.meshopt_fallback else "required"
    return f"khr-{mode}" if options.meshopt_extension == "khr" else mode


def finish(before: Asset, after: Asset, report: CompressReport,
           roundtrip: Any) -> tuple[Asset, CompressReport, Asset]:
    """The post-write check: the result as a reader decodes it, measured against the input.

    ``roundtrip(asset) -> Asset`` writes ``asset`` in the write mode and reads it back (in
    memory; supplied by the pipeline or the command, so this pass never touches files). Each
    clip's errors and bytes become those of the written data; a clip over the bound (which the
    pass's own check makes unexpected) is replaced by the input clip, exactly as it came, and
    the result written again. Returns ``(after, report, written)``. The input is measured as
    the pass compressed it: with non-unit rotation keys renormalised (:func:`unit_rotations`).
    """
    before, _ = unit_rotations(before)
    for _ in range(len(before.clips) + 1):  # each round keeps at least one more clip as it came
        written = roundtrip(after)
        failed = check_written(before, written, report)
        if not failed:
            return after, report, written
        after = keep_as_they_came(after, before, report, failed)
    raise AssertionError("unreachable: every clip kept as it came passes the check")

