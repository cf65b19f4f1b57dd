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
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import codec, keyreduce, parallel, quat, transform
from animtool.core.asset import Asset
from animtool.core.clip import Clip, OutputFormat, Track, sample_track, uniform_times
from animtool.core.quantize import quantize_rotations, quantize_unit_range
from animtool.core.rig import rig_height as _rig_height
from animtool.core.skeleton import Skeleton
from animtool.core.storage import (
    BYTE,
    FLOAT,
    SHORT,
    UNSIGNED_BYTE,
    UNSIGNED_SHORT,
    clip_bytes,
    encode,
)
from animtool.errors import UsageError
from animtool.metrics import DEFAULT_RATE, ClipError, ShellReference, clip_error, measure_times
from animtool.options import option
from animtool.units import Length

NAME = "compress"

FloatArray = NDArray[np.float64]

DEFAULT_MAX_ERROR = Length(1e-4, relative=True)  # 0.01% of rig height: 0.18 mm at 1.8 m
DEFAULT_SHELL_MIN = 0.03  # scene units: ACL's 3 cm shell distance
DEFAULT_SHELL_FRACTION = 0.0167  # of rig height, for rigs authored in centimetres
DEFAULT_WEIGHTS_TOLERANCE = 1e-3  # absolute, morph weights are unitless
QUANTIZATION_SHARE = 1.0  # of a track's budget that quantization alone may use
GROW_FACTOR = 1.25  # budget growth per try, for nodes whose subtree error has room
GROW_BELOW = 0.9  # fraction of the bound under which a subtree may grow its budgets
GROW_MIN_GAIN = 0.01  # another growth round only while the last one saved >= 1% of bytes
TRIAL_MARGIN = 1e-3  # of the bound: how far trials (float32 reference) may be off the exact measure
SEARCH_RATE = 30.0  # Hz of the grid (besides every key) the budget search measures on
REFINE_ROUNDS = 2  # passes over single nodes, largest first, doubling one budget at a time
REFINE_FACTOR = 2.0
REFINE_MAX_SAMPLES = 200_000  # measured times x nodes up to which a clip gets those passes
TRIALS_PER_CLIP = 10  # trial measurements a clip's search takes, roughly (for the FK choice)
FK_KERNEL_WORTH = 1_500_000  # bone-frames of trial FK above which loading the kernel (~1 s)
# pays: numpy's FK runs ~1.3 M bone-frames/s on small calls, the kernel 20+ M
SHARE_EXPONENT = 0.25  # node budget = bound / (animated nodes on its longest chain) ** this
REDUCTION_MIN_GAIN = 1.0  # a reduced track must be cheaper than sharing the full key times

# per target path: the error a track's candidates are measured with, and how keys interpolate
_ERROR_MODE: dict[str, tuple[keyreduce.ErrorFn, str]] = {
    "rotation": (keyreduce.rotation_error, "slerp"),
    "translation": (keyreduce.distance_error, "linear"),
    "scale": (keyreduce.max_abs_error, "linear"),
    "weights": (keyreduce.max_abs_error, "linear"),
}
_VALUE_BYTES = {FLOAT: 4, SHORT: 2, UNSIGNED_SHORT: 2, BYTE: 1, UNSIGNED_BYTE: 1}
MESHOPT_QUAT_BITS = (6, 8, 10, 12, 14, 16)  # quaternion filter bits tried, per track
MESHOPT_EXP_BITS = (8, 10, 12, 14, 16, 20, 23)  # exponential filter mantissa bits tried
MESHOPT_ROTATION_EXP_BITS = (18, 21)  # for rotations finer than the quaternion filter's 16 bits
# bit levels of a filter tried, from the first (fewest bits) that fits: a second quaternion
# level can leave room for key reduction; a second exponential one never won (CesiumMan, Fox,
# Wizard, greenman, CMU 09_01); nor did exponential rotations beside a fitting quaternion one, nor
# FLOAT beside a fitting filter on tracks of more than 5 keys (InterpolationTest: 5 keys, FLOAT)
FILTER_LEVELS = {"QUATERNION": 2, "EXPONENTIAL": 1}
PARALLEL_MIN_WORK = 20_000  # search work (see _search_work) from which clips are spread over
# processes: forking and pickling results back cost ~20-40 ms, a search ~2 ms per 1000 units
FLOAT_MAX_KEYS = 8  # with meshopt, FLOAT is still tried beside a fitting filter up to these keys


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
        meshopt: choose values for EXT_meshopt_compression filters (QUATERNION for rotations,
            bits per track from the budget; EXPONENTIAL for translation, scale and morph
            weights, a key's weights sharing an exponent); the writer
            must then be asked for meshopt output. ``rotation_bits`` (4-16) fixes the bits.
        meshopt_fallback: with ``meshopt``: the writer keeps plain data beside the compressed
            streams (the extension is then optional); used by :func:`write_mode` only.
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
        False, help="Write EXT_meshopt_compression buffer views: quaternion filter with bits "
        "per track from the budget, exponential filter for translation, scale and morph "
        "weights, times unfiltered (needs animtool[meshopt]; the extension is required). "
        "Only on the last pass.")
    meshopt_fallback: bool = option(
        False, help="With meshopt: keep plain data beside the compressed streams, so readers "
        "without the extension still load the file (the extension is then optional).")
    jobs: int | None = option(
        None, minimum=1, default_text="every core, when the file has several clips and "
        "enough work", example=2,
        help="Processes that compress clips at once (forked; the output is the same for any "
        "number). Inside a batch worker or a threaded program, 1.")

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


@dataclass
class ClipReport:
    """What compress did to one clip (errors in scene units)."""

    name: str
    tracks_before: int
    tracks_after: int
    keys_before: int
    keys_after: int
    bytes_before: int
    bytes_after: int
    max_error: float
    p99_error: float
    max_weights_error: float
    attempts: int
    stages: list[str] = field(default_factory=list)
    kept_original: bool = False

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class CompressReport:
    rig_height: float
    max_error: float
    shell: float
    weights_tolerance: float
    clips: list[ClipReport]
    warnings: list[str] = field(default_factory=list)  # one line each, printed on stderr
    jobs: int = 1  # processes the clips were compressed in; the written check uses as many

    def as_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k != "clips"}
        out["clips"] = [c.as_dict() for c in self.clips]
        out["bytes_before"] = sum(c.bytes_before for c in self.clips)
        out["bytes_after"] = sum(c.bytes_after for c in self.clips)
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
    ctx = _Context(asset, options, bound, shell)
    work = [_search_work(asset, clip, options) for clip in asset.clips]
    jobs = options.jobs if options.jobs is not None else parallel.auto_jobs(
        len(work), sum(work), PARALLEL_MIN_WORK)
    if jobs > 1 and parallel.can_fork() and ctx.compiled_fk:
        transform.load_fk_kernel()  # once, before forking, instead of once per worker
    results = parallel.map_forked(_Context.compress_clip, ctx, asset.clips, jobs, cost=work)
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


def _search_work(asset: Asset, clip: Clip, options: CompressOptions) -> float:
    """A clip's expected search cost: trial bone-frames of one measurement (the search grid
    and its keys, times the nodes), plus a little per track (planning)."""
    if not clip.tracks:
        return 0.0
    frames = len(measure_times(clip, None, min(options.rate, SEARCH_RATE)))
    return float(frames * asset.scene.bone_count + 50 * len(clip.tracks))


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


# ---------------------------------------------------------------------------- internals
@dataclass
class _TrackPlan:
    track: Track | None  # None: dropped
    stages: set[str]


@dataclass
class _Job:
    """A track waiting for key reduction: its tolerance, error and candidate formats."""

    track: Track  # as it will be reduced (a cubic one already made LINEAR)
    tol: float
    mode: str
    error: keyreduce.ErrorFn
    reference: FloatArray
    stages: set[str]
    candidates: list[tuple[OutputFormat, FloatArray]]  # (format, quantized values)
    kept: list[NDArray[np.int64] | None]  # per candidate, filled by the batched reduction


class _Context:
    """Per-asset state: the node tree, rest values and clip-independent settings."""

    def __init__(self, asset: Asset, options: CompressOptions, bound: float, shell: float):
        self.asset = asset
        self.options = options
        self.bound = bound
        self.limit = bound  # what trial measurements must stay within (the bound, or tighter)
        self.shell = shell
        self.tree: Skeleton = asset.scene
        self.compiled_fk = _compiled_fk(asset, options)
        self._reach: dict[str, dict[str, FloatArray]] = {}
        # per track (identity keys, which also keep the track alive): continuous reference
        # values, quantized values per format, and finished plans per budget: attempts that
        # leave a node's budget unchanged reuse its tracks instead of recomputing them
        self._reference: dict[Track, FloatArray] = {}
        self._quantized: dict[tuple[Track, OutputFormat], FloatArray] = {}
        self._quantized_error: dict[tuple[Track, OutputFormat], float] = {}  # max, vs reference
        # budget-independent per track: the error of the rest value, the LINEAR version of a
        # cubic track and its error, a cubic track's quantized versions and their errors
        self._rest_error: dict[Track, float] = {}
        self._written: dict[Track, Track] = {}  # tracks kept as they are, with stored times
        self._static: dict[Clip, tuple[list[int | None], dict[bytes, int],
                                       tuple[float, float]]] = {}
        self._linear: dict[Track, tuple[Track, float]] = {}
        self._cubic_formats: dict[Track, list[tuple[Track, float]]] = {}
        self._plans: dict[tuple[Track, float], _TrackPlan] = {}
        self._sharing: dict[bytes, int] = {}  # key-time arrays of the clip -> tracks using them
        self._sizes: dict[Track, tuple[float, float]] = {}  # estimated (values, times) bytes
        # (track, format, kept keys) -> (values, times) bytes; the values of a (track, format)
        # are always its quantized ones, so the keys kept decide the size
        self._costs: dict[tuple[Track, OutputFormat, bytes], tuple[float, float]] = {}

    # ------------------------------------------------------------------ clip level
    def compress_clip(self, clip: Clip) -> tuple[Clip, ClipReport]:
        if not clip.tracks:  # nothing it models (only passthrough channels): kept as it came
            size = clip_bytes(self.asset, clip)
            return clip, ClipReport(clip.name, 0, 0, 0, 0, size, size, 0.0, 0.0, 0.0, 0, [],
                                    kept_original=True)
        tree = self.tree
        # the candidates' keys sit at the input's key times as the file stores them (float32),
        # which are measured too when they differ (BVH, in-memory input), as a reader sees them
        self._prequantize(clip)
        stored = as_stored(clip.key_times())
        times = np.union1d(measure_times(clip, None, self.options.rate), stored)
        weights = self.asset.default_weights
        reference = ShellReference(tree, clip, self.shell, times, default_weights=weights,
                                   cache=False)  # for exact measurements only
        before = (len(clip.tracks), sum(t.key_count for t in clip.tracks),
                  clip_bytes(self.asset, clip))
        # search on the keys and a coarse grid first (both curves are interpolated between
        # the same keys, so their difference peaks near keys), then confirm on every measured
        # time; only when that fails is the search run again on every time
        best: tuple[Clip, ClipError, set[str]] | None = None
        attempt = 0
        coarse = np.union1d(measure_times(clip, None, min(self.options.rate, SEARCH_RATE)),
                            stored)
        searches = [(t, 1.0) for t in ([times] if len(coarse) >= 0.8 * len(times)
                                       else [coarse, times])]
        # a candidate the trials put within the bound and the exact measure just above it
        # (float32 reference) is searched for once more, under a bound a little tighter
        searches.append((times, 1.0 - TRIAL_MARGIN))
        missed: float | None = None  # exact error / bound of the last search's candidate
        for search_times, limit in searches:
            if limit < 1.0 and (missed is None or missed > 1.0 + TRIAL_MARGIN):
                break  # the last search found nothing, or missed by more than the margin
            self.limit = self.bound * limit
            best, tries = self._search(clip, ShellReference(tree, clip, self.shell, search_times,
                                                            default_weights=weights,
                                                            compiled=self.compiled_fk))
            attempt += tries
            missed = None
            if best is None:
                continue
            exact = reference.error(best[0])  # trials used a float32 reference
            if exact.max <= self.bound and exact.max_weights <= self.options.weights_tolerance:
                best = (best[0], exact, best[2])
                break
            missed = exact.max / self.bound if exact.max_weights <= \
                self.options.weights_tolerance else None
            best = None
        self.limit = self.bound
        if best is not None and clip_bytes(self.asset, best[0]) > before[2]:
            best = None  # compressing did not pay (e.g. keys added to keep the clip's range)
        if best is None:  # could not meet the bound, or did not pay: keep the clip as it came
            return clip, ClipReport(clip.name, before[0], before[0], before[1], before[1],
                                    before[2], before[2], 0.0, 0.0, 0.0, attempt, [],
                                    kept_original=True)
        candidate, err, stages = best
        report = ClipReport(
            name=clip.name,
            tracks_before=before[0],
            tracks_after=len(candidate.tracks),
            keys_before=before[1],
            keys_after=sum(t.key_count for t in candidate.tracks),
            bytes_before=before[2],
            bytes_after=clip_bytes(self.asset, candidate),
            max_error=err.max,
            p99_error=err.percentile(99),
            max_weights_error=err.max_weights,
            attempts=attempt,
            stages=sorted(stages),
        )
        return candidate, report

    def _search(self, clip: Clip, reference: ShellReference
                ) -> tuple[tuple[Clip, ClipError, set[str]] | None, int]:
        """The smallest candidate found within the bound on ``reference``'s times, and the
        number of candidates built: budgets halve along chains that break the bound and grow
        where whole subtrees stay well inside it, then single nodes grow (small clips)."""
        tree = self.tree
        budgets = self._node_budgets(clip)
        factor = np.ones(tree.bone_count)
        weight_factor = 1.0
        best: tuple[Clip, ClipError, set[str]] | None = None
        best_size = 0.0
        good_factor = factor.copy()
        frozen = np.zeros(tree.bone_count, dtype=bool)  # nodes whose budget may not grow
        attempt = 0
        for attempt in range(1, self.options.max_attempts + 1):  # noqa: B007
            candidate, stages = self._build(clip, budgets * factor, weight_factor)
            err = reference.error(candidate, exact=False)
            per_bone = err.vertex.max(axis=0)
            over = per_bone > self.limit
            weights_over = err.max_weights > self.options.weights_tolerance
            if weights_over:
                weight_factor *= 0.5
            if over.any():
                chains = np.unique(np.concatenate([tree.chain(int(b)) for b in
                                                   np.flatnonzero(over)]))
                if best is not None:  # back off where growing broke the bound, and stay there
                    factor[chains] = good_factor[chains]
                    frozen[chains] = True
                else:
                    factor[chains] *= 0.5
                continue
            if weights_over:
                continue
            size = self._size(candidate)
            if best is not None and size >= best_size:
                break  # growing no longer pays
            if best is not None and size > (1.0 - GROW_MIN_GAIN) * best_size:
                best, best_size = (candidate, err, stages), size
                break  # growing pays too little for another round
            best, best_size = (candidate, err, stages), size
            good_factor = factor.copy()
            # grow the budgets of nodes whose whole subtree is well inside the bound
            subtree_err = np.array([per_bone[tree.subtree(j)].max() for j in
                                    range(tree.bone_count)])
            grow = ~frozen & (subtree_err < GROW_BELOW * self.bound)
            if not grow.any():
                break
            factor[grow] *= GROW_FACTOR
        if best is not None and len(reference.times) * tree.bone_count <= REFINE_MAX_SAMPLES:
            best, best_size = self._refine(clip, reference, budgets, good_factor, weight_factor,
                                           best, best_size)
        return best, attempt

    def _refine(self, clip: Clip, reference: ShellReference, budgets: FloatArray,
                factor: FloatArray, weight_factor: float, best: Any, best_size: float) -> Any:
        """Grow single nodes' budgets, biggest tracks first, while the clip stays in bound."""
        tree = self.tree
        node_bytes = np.zeros(tree.bone_count)
        for tr in best[0].tracks:
            b = tree.bone_of_node(tr.node)
            if b is not None:
                node_bytes[b] += tr.values.nbytes
        factor = factor.copy()
        reach = self._reach_cache(clip)
        for _ in range(REFINE_ROUNDS):
            improved = False
            # every trial's tracks planned at once (one node's budget changes per trial, and
            # its tracks' plans do not depend on the other nodes'): the builds then find them
            pending = []
            for tr in clip.tracks:
                b = tree.bone_of_node(tr.node)
                if b is None or tr.path == "weights" or node_bytes[b] == 0:
                    continue
                tol = float(budgets[b] * (factor[b] * REFINE_FACTOR))
                if (tr, tol) not in self._plans:
                    pending.append((0, tr, tol, b))
            for (_, tr, tol, _), plan in zip(pending, self._plan_tracks(pending, reach),
                                             strict=True):
                self._plans[(tr, tol)] = plan
            for j in np.argsort(-node_bytes):
                if node_bytes[j] == 0:
                    break
                trial = factor.copy()
                trial[j] *= REFINE_FACTOR
                candidate, stages = self._build(clip, budgets * trial, weight_factor)
                size = self._size(candidate)
                if size >= best_size:
                    continue
                err = reference.error(candidate, exact=False)
                if err.max > self.limit or err.max_weights > self.options.weights_tolerance:
                    continue
                factor, best, best_size = trial, (candidate, err, stages), size
                improved = True
            if not improved:
                break
        return best, best_size

    def _size(self, clip: Clip) -> float:
        """Bytes the clip will take: exact for core glTF, the encoded estimate with meshopt."""
        if not self.options.meshopt:
            return clip_bytes(self.asset, clip)
        sharing: dict[bytes, int] = {}
        for tr in clip.tracks:
            key = tr.times.tobytes()
            sharing[key] = sharing.get(key, 0) + 1
        total = 0.0
        for tr in clip.tracks:
            cost = self._sizes.get(tr)
            if cost is None:
                cost = self._sizes[tr] = self._cost(np.arange(tr.key_count), tr,
                                                    tr.output_format, tr.values, split=True)
            total += cost[0] + cost[1] / sharing[tr.times.tobytes()]
        return total

    def _node_budgets(self, clip: Clip) -> FloatArray:
        """Per node: the share of the bound its own tracks may use, in world units."""
        tree = self.tree
        animated = np.zeros(tree.bone_count, dtype=bool)
        for tr in clip.tracks:
            b = tree.bone_of_node(tr.node)
            if b is not None and tr.path != "weights":
                animated[b] = True
        # animated nodes on the path from the root, then the longest such chain below each node
        on_path = np.zeros(tree.bone_count, dtype=np.int64)
        for i, p in enumerate(tree.parents):
            on_path[i] = (on_path[p] if p >= 0 else 0) + int(animated[i])
        longest = on_path.copy()
        for i in range(tree.bone_count - 1, -1, -1):
            p = tree.parents[i]
            if p >= 0:
                longest[p] = max(longest[p], longest[i])
        share = 1.0 / np.maximum(longest, 1) ** SHARE_EXPONENT
        return share * self.bound

    # ------------------------------------------------------------------ track level
    def _build(self, clip: Clip, budgets: FloatArray, weight_factor: float) -> tuple[Clip, set]:
        reach = self._reach_cache(clip)
        stages: set[str] = set()
        bones, self._sharing, span = self._clip_static(clip)
        # plans memoised per (track, budget); the others are planned together, so the key
        # reduction of every track runs in one set of numpy calls per round
        slots: list[Track | _TrackPlan | None] = []
        pending: list[tuple[int, Track, float, int | None]] = []
        for tr, b in zip(clip.tracks, bones, strict=True):
            if tr.path == "weights":
                tol = self.options.weights_tolerance * weight_factor
            elif b is None:
                slots.append(tr)
                continue
            else:
                tol = float(budgets[b])
            plan = self._plans.get((tr, float(tol)))
            if plan is None:
                pending.append((len(slots), tr, float(tol), b))
            slots.append(plan)
        for (i, tr, tol, _), plan in zip(pending, self._plan_tracks(pending, reach),
                                         strict=True):
            slots[i] = self._plans[(tr, tol)] = plan
        tracks: list[Track] = []
        for slot in slots:
            if isinstance(slot, Track):
                tracks.append(slot)
            elif slot is not None:
                stages |= slot.stages
                if slot.track is not None:
                    tracks.append(slot.track)
        tracks = _keep_range(clip, tracks, span)
        return clip.with_tracks(tracks), stages

    def _clip_static(self, clip: Clip) -> tuple[list[int | None], dict[bytes, int],
                                                tuple[float, float]]:
        """What every build of ``clip`` needs and no budget changes: each track's bone, how
        many tracks share each key-time array, and the clip's start and end as stored."""
        static = self._static.get(clip)
        if static is None:
            sharing: dict[bytes, int] = {}
            for tr in clip.tracks:
                key = tr.times.tobytes()
                sharing[key] = sharing.get(key, 0) + 1
            start, end = (float(v) for v in as_stored(np.array([clip.start, clip.end])))
            static = self._static[clip] = ([self.tree.bone_of_node(tr.node)
                                            for tr in clip.tracks], sharing, (start, end))
        return static

    def _reach_cache(self, clip: Clip) -> dict[str, FloatArray]:
        """World reach (farthest descendant + shell) and parent world scale per node."""
        if clip.name in self._reach:
            return self._reach[clip.name]
        tree = self.tree
        times = uniform_times(clip.start, clip.end, 30.0)[:600]
        pose = clip.sample(tree, times)
        world = tree.world_matrices(pose.translation, pose.rotation, pose.scale)
        pos = world[..., :3, 3]  # (T, B, 3)
        reach = np.zeros(tree.bone_count)
        for i in range(tree.bone_count):
            sl = tree.subtree(i)
            d = np.linalg.norm(pos[:, sl] - pos[:, i:i + 1], axis=-1)
            reach[i] = float(d.max(initial=0.0))
        lin_norm = np.linalg.norm(world[..., :3, :3], axis=-2).max(axis=(0, 2))  # (B,)
        parent_scale = np.where(tree.parents >= 0, lin_norm[np.maximum(tree.parents, 0)], 1.0)
        out = {"reach": reach + self.shell, "parent_scale": np.maximum(parent_scale, 1e-12),
               "own_scale": np.maximum(lin_norm, 1e-12)}
        self._reach[clip.name] = out
        return out

    def _plan_tracks(self, pending: list[tuple[int, Track, float, int | None]],
                     reach: dict[str, FloatArray]) -> list[_TrackPlan]:
        """Compress tracks within their budgets (world units, or weights units): ``pending``
        holds ``(slot, track, budget, bone)``; the plans come back in its order."""
        plans: list[_TrackPlan | None] = []
        jobs: list[tuple[int, _Job]] = []
        for _, tr, budget, bone in pending:
            prepared = self._prepare(tr, budget, reach, bone)
            if isinstance(prepared, _Job):
                jobs.append((len(plans), prepared))
                plans.append(None)
            else:
                plans.append(prepared)
        groups: dict[tuple[Any, ...], list[tuple[_Job, int]]] = {}
        for _, job in jobs:
            for ci, (_, values) in enumerate(job.candidates):
                groups.setdefault((job.mode, job.error, values.shape[1]), []).append((job, ci))
        for (mode, error, _), members in groups.items():
            kept = keyreduce.reduce_keys_many(
                [job.track.times for job, _ in members],
                [job.candidates[ci][1] for job, ci in members],
                [job.reference for job, _ in members], [job.tol for job, _ in members],
                mode, error, constant=True)
            for (job, ci), k in zip(members, kept, strict=True):
                job.kept[ci] = k
        for i, job in jobs:
            plans[i] = self._choose(job)
        return [plan for plan in plans if plan is not None]

    def _prepare(self, tr: Track, budget: float, reach: dict[str, FloatArray],
                 bone: int | None) -> _TrackPlan | _Job:
        """A track's plan when it needs no key reduction (kept, dropped, cubic), else the
        job: its tolerance and the quantized values of every format within it."""
        stages: set[str] = set()
        error, mode = _ERROR_MODE.get(tr.path, _ERROR_MODE["weights"])
        if tr.path == "rotation":
            tol = budget / reach["reach"][bone]  # radians
        elif tr.path == "translation":
            tol = budget / reach["parent_scale"][bone]  # local units
        elif tr.path == "scale":
            local_scale = reach["own_scale"][bone] / reach["parent_scale"][bone]
            tol = budget / reach["reach"][bone] * local_scale  # absolute scale units
        else:
            tol = budget
        if tr.interpolation == "CUBICSPLINE":
            linear = self._cubic_to_linear(tr, tol * 0.5, error)
            if linear is None:
                quantized = self._cubic_quantized(tr, tol, error)
                if quantized is None:
                    return _TrackPlan(self._as_written(tr), stages)
                return _TrackPlan(quantized, stages | {"quantize"})
            tr = linear
            tol *= 0.5
            stages.add("cubic-to-linear")
        if tr.interpolation == "STEP":
            mode = "step"
        reference = self._reference_values(tr)
        if reference is not tr.values and not np.array_equal(reference, tr.values):
            stages.add("hemisphere")
        if not self.options.keep_constant:
            rest_error = self._rest_error.get(tr)
            if rest_error is None:
                rest = self._rest_value(tr)
                rest_error = self._rest_error[tr] = np.inf if rest is None else float(
                    error(np.broadcast_to(rest, reference.shape), reference).max())
            if rest_error <= tol:
                stages.add("drop-rest")
                return _TrackPlan(None, stages)
        candidates: list[tuple[OutputFormat, FloatArray]] = []
        passed: dict[str | None, int] = {}  # filter -> bit levels that passed so far
        for fmt in self._formats(tr, reference):
            if fmt.filter is not None and passed.get(fmt.filter, 0) >= FILTER_LEVELS[fmt.filter]:
                continue  # more bits only cost more bytes per key
            if passed and (fmt.filter == "EXPONENTIAL" or (
                    fmt == OutputFormat() and tr.key_count > FLOAT_MAX_KEYS)):
                continue  # a filter fits: wider rows cannot win, nor floats beyond a few keys
            qkey = (tr, fmt)
            values = self._quantized.get(qkey)
            if values is None:
                values = self._quantized[qkey] = self._quantize(reference, fmt, tr.path)
                # float32 storage of float32 data is lossless
                self._quantized_error[qkey] = (0.0 if fmt == OutputFormat() else
                                               float(error(values, reference).max()))
            if self._quantized_error[qkey] > tol * QUANTIZATION_SHARE:
                continue
            if fmt.filter is not None:
                passed[fmt.filter] = passed.get(fmt.filter, 0) + 1
            candidates.append((fmt, values))
        return _Job(tr, float(tol), mode, error, reference, stages, candidates,
                    [None] * len(candidates))

    def _reference_values(self, tr: Track) -> FloatArray:
        """The values a (non-cubic) track's candidates are measured against: its own, with
        rotation keys made continuous (one hemisphere from key to key)."""
        reference = self._reference.get(tr)
        if reference is None:
            reference = tr.values
            if tr.path == "rotation":
                reference = quat.make_continuous(reference)
            self._reference[tr] = reference
        return reference

    def _prequantize(self, clip: Clip) -> None:
        """Every candidate format's values and error for the clip's non-cubic tracks, one
        batched call per format instead of one per track (the search asks for them track by
        track, as budgets change; each track gets exactly what its own call would give)."""
        batches: dict[tuple[str, OutputFormat], list[tuple[Track, FloatArray]]] = {}
        for tr in clip.tracks:
            if tr.interpolation == "CUBICSPLINE" or (
                    tr.path != "weights" and self.tree.bone_of_node(tr.node) is None):
                continue
            reference = self._reference_values(tr)
            for fmt in self._formats(tr, reference):
                if (tr, fmt) not in self._quantized:
                    batches.setdefault((tr.path, fmt), []).append((tr, reference))
        for (path, fmt), members in batches.items():
            references = [reference for _, reference in members]
            stacked = np.concatenate(references)
            counts = [len(reference) for reference in references]
            groups = np.repeat(np.arange(len(members)), counts)
            values = self._quantize(stacked, fmt, path, groups)
            starts = np.cumsum([0, *counts[:-1]])
            if fmt == OutputFormat():  # float32 storage of float32 data is lossless
                errors = np.zeros(len(members))
            else:
                error = _ERROR_MODE.get(path, _ERROR_MODE["weights"])[0]
                errors = np.maximum.reduceat(error(values, stacked), starts)
            for (tr, _), part, err in zip(members, np.split(values, starts[1:]), errors,
                                          strict=True):
                self._quantized[(tr, fmt)] = part
                self._quantized_error[(tr, fmt)] = float(err)

    def _choose(self, job: _Job) -> _TrackPlan:
        """The cheapest of a job's candidates, each with its reduced keys or all of them."""
        tr = job.track
        stages = set(job.stages)
        best: tuple[float, Track] | None = None
        shared_by = self._sharing.get(tr.times.tobytes(), 1)
        every = np.arange(tr.key_count)
        for (fmt, values), kept in zip(job.candidates, job.kept, strict=True):
            assert kept is not None
            cost = self._cost(kept, tr, fmt, values)
            # keeping every key shares the time accessor with the other tracks on those times
            full_cost = self._cost(every, tr, fmt, values, share=shared_by)
            if len(kept) > 1 and full_cost <= cost * REDUCTION_MIN_GAIN:
                kept = every
                cost = full_cost
            candidate = Track(tr.node, tr.path, as_stored(tr.times[kept]), values[kept],
                              tr.interpolation,
                              fmt)
            if best is None or cost < best[0]:
                best = (cost, candidate)
        assert best is not None  # FLOAT is always a candidate
        chosen = best[1]
        if chosen.key_count == 1:
            stages.add("constant")
        elif chosen.key_count < tr.key_count:
            stages.add("reduce")
        if chosen.output_format.component_type != FLOAT:
            stages.add("quantize")
        return _TrackPlan(chosen, stages)

    def _formats(self, tr: Track, values: FloatArray) -> list[OutputFormat]:
        if self.options.meshopt and tr.interpolation != "CUBICSPLINE":
            if tr.path == "rotation":
                bits = ([self.options.rotation_bits] if self.options.rotation_bits
                        else MESHOPT_QUAT_BITS)
                return ([OutputFormat(SHORT, True, "QUATERNION", b) for b in bits]
                        + [OutputFormat(FLOAT, False, "EXPONENTIAL", b) for b in
                           MESHOPT_ROTATION_EXP_BITS] + [OutputFormat(SHORT, True), OutputFormat()])
            if tr.path in ("translation", "scale"):
                return [OutputFormat(FLOAT, False, "EXPONENTIAL", b) for b in MESHOPT_EXP_BITS
                        ] + [OutputFormat()]
        if tr.path == "rotation":
            bits = self.options.rotation_bits
            if bits == 32:
                return [OutputFormat()]
            if bits == 16:
                return [OutputFormat(SHORT, True), OutputFormat()]
            return [OutputFormat(BYTE, True), OutputFormat(SHORT, True), OutputFormat()]
        if tr.path == "weights":
            # with meshopt, FLOAT weights under the exponential filter too: a key's weights
            # share an exponent and delta-code key to key (finer steps than UNSIGNED_BYTE's)
            filtered = ([OutputFormat(FLOAT, False, "EXPONENTIAL", b) for b in MESHOPT_EXP_BITS]
                        if self.options.meshopt and tr.interpolation != "CUBICSPLINE" else [])
            if values.min() >= 0 and values.max() <= 1:
                return [*filtered, OutputFormat(UNSIGNED_BYTE, True),
                        OutputFormat(UNSIGNED_SHORT, True), OutputFormat()]
            if values.min() >= -1 and values.max() <= 1:
                return [*filtered, OutputFormat(BYTE, True), OutputFormat(SHORT, True),
                        OutputFormat()]
            return [*filtered, OutputFormat()]
        return [OutputFormat()]

    @staticmethod
    def _quantize(values: FloatArray, fmt: OutputFormat, path: str,
                  groups: NDArray[np.int64] | None = None) -> FloatArray:
        """What a reader decodes from ``values`` ``(K, C)`` stored in ``fmt``; ``groups``
        ``(K,)`` marks the rows of each track when several are quantized at once."""
        if fmt.filter == "QUATERNION":
            return codec.quaternion_values_nearest(values, fmt.bits, groups)
        if fmt.filter == "EXPONENTIAL":
            return codec.exponential_values(values, fmt.bits)
        if fmt.component_type == FLOAT:
            return values.astype(np.float32).astype(np.float64)
        if path == "rotation":
            return quantize_rotations(values, fmt.component_type)
        return quantize_unit_range(values, fmt.component_type)

    def _cost(self, kept: NDArray[np.int64], tr: Track, fmt: OutputFormat,
              values: FloatArray, share: int = 0, split: bool = False) -> Any:
        """Bytes the track takes with keys ``kept``; its key times are shared by ``share``
        tracks (0: a time accessor of its own). With meshopt, the real encoded size.
        ``split``: return ``(value bytes, time bytes)`` instead."""
        memo = (tr, fmt, kept.tobytes())
        sizes = self._costs.get(memo)
        if sizes is None:
            sizes = self._costs[memo] = self._cost_uncached(kept, tr, fmt, values)
        plain_values, plain_times = sizes
        if split:
            return plain_values, plain_times
        return plain_values + (plain_times / share if share else plain_times)

    def _cost_uncached(self, kept: NDArray[np.int64], tr: Track, fmt: OutputFormat,
                       values: FloatArray) -> tuple[float, float]:
        """``(value bytes, time bytes)`` of :meth:`_cost`."""
        keys = len(kept)
        per_value = _VALUE_BYTES[fmt.component_type] * tr.width
        if tr.path != "weights":
            per_value = (per_value + 3) & ~3  # accessor elements align to 4 bytes
        plain_values = keys * per_value * (3 if tr.interpolation == "CUBICSPLINE" else 1)
        plain_times = 4 * keys
        if self.options.meshopt and keys > 1 and tr.interpolation != "CUBICSPLINE":
            kept_values = values[kept]
            if fmt.filter == "QUATERNION":
                rows = codec.quaternion_rows_for(kept_values, fmt.bits)
            elif fmt.filter == "EXPONENTIAL":
                rows = codec.exponential_rows(kept_values, fmt.bits)
            else:  # unfiltered: the stored bytes themselves
                data = encode(kept_values, fmt.component_type, fmt.normalized)[0]
                rows = np.frombuffer(data, np.uint8).reshape(keys, -1)
                if rows.shape[1] % 4:
                    rows = None
            # the writer packs every track into a few streams: a track costs its encoded size
            # less the stream overhead it shares
            if rows is not None:
                plain_values = min(plain_values, codec.packed_bytes(rows))
            times = tr.times[kept].astype("<f4").view(np.uint8).reshape(keys, 4)
            plain_times = min(plain_times, codec.packed_bytes(times))
        return plain_values, plain_times

    def _rest_value(self, tr: Track) -> FloatArray | None:
        if tr.path == "weights":
            default = self.asset.default_weights[tr.node] if tr.node < len(
                self.asset.default_weights) else None
            return np.zeros(tr.width) if default is None else np.asarray(default, float)
        b = self.tree.bone_of_node(tr.node)
        if b is None:
            return None
        return {"translation": self.tree.rest_translation, "rotation": self.tree.rest_rotation,
                "scale": self.tree.rest_scale}[tr.path][b]

    def _as_written(self, tr: Track) -> Track:
        """``tr`` with its key times as the file stores them (itself when they already are)."""
        out = self._written.get(tr)
        if out is None:
            stored = as_stored(tr.times)
            out = self._written[tr] = tr if np.array_equal(stored, tr.times) else Track(
                tr.node, tr.path, stored, tr.values, tr.interpolation, tr.output_format)
        return out

    def _cubic_quantized(self, tr: Track, tol: float, error: keyreduce.ErrorFn) -> Track | None:
        """A CUBICSPLINE rotation or weights track stored as normalized integers, tangents
        included (one accessor holds both, so they share its type), when every stored number
        is within [-1, 1] (weights: their range) and the spline stays within ``tol`` on a
        dense grid; the smallest such format, or None."""
        values = tr.values  # (K, 3, C)
        if tr.path == "rotation":
            bits = None if self.options.meshopt else self.options.rotation_bits
            formats = {None: [BYTE, SHORT], 8: [BYTE, SHORT], 16: [SHORT]}.get(bits, [])
        elif tr.path == "weights":
            formats = [f.component_type for f in self._formats(tr, values.reshape(-1, tr.width))
                       if f.component_type != FLOAT]
        else:
            return None
        if not formats or np.abs(values).max() > 1.0:
            return None
        tried = self._cubic_formats.get(tr)
        if tried is None:  # budget-independent: each format's track and its error, once
            dense = np.unique(np.concatenate([tr.times, uniform_times(tr.start, tr.end,
                                                                      self.options.rate * 2)]))
            exact = tr.sample(dense)
            tried = self._cubic_formats[tr] = []
            for component_type in formats:
                stored = quantize_unit_range(values, component_type)
                if tr.path == "rotation":
                    stored[:, 1] = quantize_rotations(values[:, 1], component_type)
                candidate = Track(tr.node, tr.path, as_stored(tr.times), stored, "CUBICSPLINE",
                                  OutputFormat(component_type, True))
                tried.append((candidate, float(error(candidate.sample(dense), exact).max())))
        return next((candidate for candidate, err in tried if err <= tol), None)

    def _cubic_to_linear(self, tr: Track, tol: float, error: keyreduce.ErrorFn) -> Track | None:
        cached = self._linear.get(tr)
        if cached is None:  # one LINEAR track per cubic one, so the caches below it hit
            dense = np.unique(np.concatenate([tr.times, uniform_times(tr.start, tr.end,
                                                                      self.options.rate * 2)]))
            exact = tr.sample(dense)
            keys = tr.key_values
            if tr.path == "rotation":
                keys = quat.normalize(keys)
            approx = sample_track(tr.times, keys, "LINEAR", tr.path, dense)
            cached = self._linear[tr] = (Track(tr.node, tr.path, tr.times, keys, "LINEAR",
                                               OutputFormat()), float(error(approx, exact).max()))
        return cached[0] if cached[1] <= tol else None


def _compiled_fk(asset: Asset, options: CompressOptions) -> bool | None:
    """True (the compiled FK kernel for every trial measurement) when the asset's search is
    expected to run enough FK to repay loading the kernel, else None (chosen per call)."""
    if not transform.fk_kernel_available():
        return None
    frames = sum(len(measure_times(c, None, min(options.rate, SEARCH_RATE))) for c in asset.clips
                 if c.tracks)
    work = frames * asset.scene.bone_count * TRIALS_PER_CLIP
    return True if work >= FK_KERNEL_WORTH else None


def as_stored(times: FloatArray) -> FloatArray:
    """Key times as the file stores them (float32, the only type glTF allows for animation
    input), back in float64: the compressor builds and measures candidates on these, so an
    input with finer times (BVH, an in-memory asset) is measured as it will be written."""
    return np.asarray(times, dtype=np.float64).astype(np.float32).astype(np.float64)


def _keep_range(clip: Clip, tracks: list[Track], span: tuple[float, float]) -> list[Track]:
    """Make sure the compressed clip starts and ends when the original did.

    When dropping and collapsing moved the first or last key, the longest remaining non-cubic
    track gets a key at the original start and/or end (its own value there: exact, since it
    is clamped). With no such track, a dropped track comes back as a constant over the range,
    keeping its interpolation (a cubic one comes back LINEAR).
    """
    if not clip.tracks:
        return tracks
    start, end = span  # the clip's, as stored
    cur_start = min((t.start for t in tracks), default=np.inf)
    cur_end = max((t.end for t in tracks), default=-np.inf)
    if cur_start <= start and cur_end >= end:
        return tracks
    tracks = list(tracks)
    movable = [i for i, t in enumerate(tracks) if t.interpolation != "CUBICSPLINE"]
    if movable:
        i = max(movable, key=lambda k: tracks[k].key_count)
        base = tracks[i]
    else:
        kept = {(t.node, t.path) for t in tracks}
        orig = next((t for t in clip.tracks if (t.node, t.path) not in kept), clip.tracks[0])
        interp = "LINEAR" if orig.interpolation == "CUBICSPLINE" else orig.interpolation
        fmt = orig.output_format if orig.interpolation != "CUBICSPLINE" else OutputFormat()
        base = Track(orig.node, orig.path, as_stored(orig.times[:1]), orig.key_values[:1], interp,
                     fmt)
        i = len(tracks)
        tracks.append(base)
    times = base.times
    values = base.values
    if cur_start > start and base.start > start:
        times = np.concatenate([[start], times])
        values = np.concatenate([base.sample([start]), values])
    if cur_end < end and base.end < end:
        times = np.concatenate([times, [end]])
        values = np.concatenate([values, base.sample([end])])
    tracks[i] = Track(base.node, base.path, times, values, base.interpolation,
                      base.output_format)
    return tracks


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
    """The writer's meshopt mode: ``None`` (plain glTF), ``"required"`` or ``"fallback"``."""
    if not options.meshopt:
        return None
    return "fallback" if options.meshopt_fallback else "required"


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


def report_lines(data: dict[str, Any]) -> list[str]:
    """The command's text report of :meth:`CompressReport.as_dict` (plus input/output)."""
    lines = [
        f"{data['input']} -> {data['output']}",
        f"bound {data['max_error']:.4g} scene units (rig height {data['rig_height']:.4g}), "
        f"shell {data['shell']:.4g}",
    ]
    width = max([4, *(len(c["name"]) for c in data["clips"])])
    lines.append(f"  {'clip':<{width}}  {'keys':>15}  {'bytes':>17}  {'max err':>9}  "
                 f"{'p99 err':>9}  stages")
    for c in data["clips"]:
        keys = f"{c['keys_before']}->{c['keys_after']}"
        size = f"{c['bytes_before']}->{c['bytes_after']}"
        stages = "kept as it came" if c["kept_original"] else ", ".join(c["stages"]) or "-"
        lines.append(f"  {c['name']:<{width}}  {keys:>15}  {size:>17}  {c['max_error']:9.3g}  "
                     f"{c['p99_error']:9.3g}  {stages}")
    before, after = data["bytes_before"], data["bytes_after"]
    ratio = after / before if before else 1.0
    lines.append(f"animation bytes {before} -> {after} ({ratio:.1%})")
    return lines


def summarize(d: dict[str, Any]) -> dict[str, Any]:
    """The few figures a batch report keeps of a compress report."""
    clips = d.get("clips", [])
    return {
        "clips": len(clips),
        "bytes_before": d.get("bytes_before", 0),
        "bytes_after": d.get("bytes_after", 0),
        "max_error": max((c["max_error"] for c in clips), default=0.0),
        "bound": d.get("max_error"),
        "kept_original": sum(bool(c.get("kept_original")) for c in clips),
    }


def describe(s: dict[str, Any]) -> str:
    """One line of :func:`summarize`'s figures."""
    before, after = s["bytes_before"], s["bytes_after"]
    ratio = f" ({after / before:.1%})" if before else ""
    kept = f", {s['kept_original']} kept as they came" if s["kept_original"] else ""
    return (f"bytes {before} -> {after}{ratio}, max error {s['max_error']:.3g} <= "
            f"{s['bound']:.3g}{kept}")
