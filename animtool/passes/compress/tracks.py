"""compress, track level: one track's plan within its budget.

For a track and a budget (world units, turned into the track's own units by the node's reach
and scales): drop it when it stays within budget of the rest value, make a cubic one LINEAR
when that fits, choose the quantized formats within the budget (meshopt filters or normalized
integers), reduce its keys per format (every pending track of a build at once), and keep the
cheapest, by the bytes it will take (the encoded size with meshopt). Everything that does not
depend on the budget is memoised per track, so the clip search (:mod:`.search`) can rebuild a
clip many times cheaply.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import codec, keyreduce, quat
from animtool.core.asset import Asset
from animtool.core.clip import Clip, OutputFormat, Track, sample_track, uniform_times
from animtool.core.quantize import quantize_rotations, quantize_unit_range
from animtool.core.skeleton import Skeleton
from animtool.core.storage import (
    BYTE,
    FLOAT,
    SHORT,
    UNSIGNED_BYTE,
    UNSIGNED_SHORT,
    encode,
)

if TYPE_CHECKING:
    from animtool.passes.compress import CompressOptions

FloatArray = NDArray[np.float64]

QUANTIZATION_SHARE = 1.0  # of a track's budget that quantization alone may use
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
FLOAT_MAX_KEYS = 8  # with meshopt, FLOAT is still tried beside a fitting filter up to these keys


@dataclass
class TrackPlan:
    track: Track | None  # None: dropped
    stages: set[str]


@dataclass
class Job:
    """A track waiting for key reduction: its tolerance, error and candidate formats."""

    track: Track  # as it will be reduced (a cubic one already made LINEAR)
    tol: float
    mode: str
    error: keyreduce.ErrorFn
    reference: FloatArray
    stages: set[str]
    candidates: list[tuple[OutputFormat, FloatArray]]  # (format, quantized values)
    kept: list[NDArray[np.int64] | None]  # per candidate, filled by the batched reduction



class TrackPlanner:
    """Per-asset track-level state: the options, the node tree and every per-track cache."""

    def __init__(self, asset: Asset, options: CompressOptions):
        self.asset = asset
        self.options = options
        self.tree: Skeleton = asset.scene
        # per track (identity keys, which also keep the track alive): continuous reference
        # values and quantized values per format
        self._reference: dict[Track, FloatArray] = {}
        self._quantized: dict[tuple[Track, OutputFormat], FloatArray] = {}
        self._quantized_error: dict[tuple[Track, OutputFormat], float] = {}  # max, vs reference
        # (track, then per candidate its format and kept keys) -> the plan they make
        self._choices: dict[tuple[Any, ...], TrackPlan] = {}
        # per (track, format): the tolerance below which key reduction keeps every key
        self._thresholds: dict[tuple[Track, OutputFormat], float] = {}
        # budget-independent per track: the error of the rest value, the LINEAR version of a
        # cubic track and its error, a cubic track's quantized versions and their errors
        self._rest_error: dict[Track, float] = {}
        self._written: dict[Track, Track] = {}  # tracks kept as they are, with stored times
        self._linear: dict[Track, tuple[Track, float]] = {}
        self._cubic_formats: dict[Track, list[tuple[Track, float]]] = {}
        self._sharing: dict[bytes, int] = {}  # key-time arrays of the clip -> tracks using them
        # (track, format, kept keys) -> (values, times) bytes; the values of a (track, format)
        # are always its quantized ones, so the keys kept decide the size
        self._costs: dict[tuple[Track, OutputFormat, bytes], tuple[float, float]] = {}

    def _plan_tracks(self, pending: list[tuple[int, Track, float, int | None]],
                     reach: dict[str, FloatArray]) -> list[TrackPlan]:
        """Compress tracks within their budgets (world units, or weights units): ``pending``
        holds ``(slot, track, budget, bone)``; the plans come back in its order."""
        plans: list[TrackPlan | None] = []
        jobs: list[tuple[int, Job]] = []
        for _, tr, budget, bone in pending:
            prepared = self._prepare(tr, budget, reach, bone)
            if isinstance(prepared, Job):
                jobs.append((len(plans), prepared))
                plans.append(None)
            else:
                plans.append(prepared)
        groups: dict[tuple[Any, ...], list[tuple[Job, int]]] = {}
        for _, job in jobs:
            for ci, (_, values) in enumerate(job.candidates):
                groups.setdefault((job.mode, job.error, values.shape[1]), []).append((job, ci))
        for (mode, error, _), members in groups.items():
            self._reduction_thresholds(members, mode, error)
            # below its threshold a candidate keeps every key: only the others are reduced
            reducible = []
            for job, ci in members:
                if job.tol < self._thresholds[(job.track, job.candidates[ci][0])]:
                    job.kept[ci] = np.arange(job.track.key_count)
                else:
                    reducible.append((job, ci))
            kept = keyreduce.reduce_keys_many(
                [job.track.times for job, _ in reducible],
                [job.candidates[ci][1] for job, ci in reducible],
                [job.reference for job, _ in reducible], [job.tol for job, _ in reducible],
                mode, error, constant=True)
            for (job, ci), k in zip(reducible, kept, strict=True):
                job.kept[ci] = k
        for i, job in jobs:
            # the plan is decided by the candidates and the keys each keeps: a budget that
            # changes neither gets the very same plan back, its track the same object, so
            # trial measurements find that node unchanged
            choice = (job.track, *((fmt, kept.tobytes()) for (fmt, _), kept in
                                   zip(job.candidates, job.kept, strict=True)))
            plan = self._choices.get(choice)
            if plan is None:
                plan = self._choices[choice] = self._choose(job)
            plans[i] = plan
        return [plan for plan in plans if plan is not None]

    def _reduction_thresholds(self, members: list[tuple[Job, int]], mode: str,
                              error: keyreduce.ErrorFn) -> None:
        """Fill :attr:`_thresholds` for the ``(job, candidate)`` pairs that lack it: the
        tolerance below which the candidate's key reduction keeps every key (budget-free, so
        computed once per track and format, for many at once)."""
        missing = [(job, ci) for job, ci in members
                   if (job.track, job.candidates[ci][0]) not in self._thresholds]
        if not missing:
            return
        found = keyreduce.reduction_thresholds(
            [job.track.times for job, _ in missing],
            [job.candidates[ci][1] for job, ci in missing],
            [job.reference for job, _ in missing], mode, error, constant=True)
        for (job, ci), threshold in zip(missing, found, strict=True):
            self._thresholds[(job.track, job.candidates[ci][0])] = float(threshold)

    def _prepare(self, tr: Track, budget: float, reach: dict[str, FloatArray],
                 bone: int | None) -> TrackPlan | Job:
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
                    return TrackPlan(self._as_written(tr), stages)
                return TrackPlan(quantized, stages | {"quantize"})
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
                return TrackPlan(None, stages)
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
        return Job(tr, float(tol), mode, error, reference, stages, candidates,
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

    def _choose(self, job: Job) -> TrackPlan:
        """The cheapest of a job's candidates, each with its reduced keys or all of them."""
        tr = job.track
        stages = set(job.stages)
        best: tuple[float, OutputFormat, FloatArray, NDArray[np.int64]] | None = None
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
            if best is None or cost < best[0]:
                best = (cost, fmt, values, kept)
        assert best is not None  # FLOAT is always a candidate
        _, fmt, values, kept = best
        chosen = Track(tr.node, tr.path, as_stored(tr.times[kept]), values[kept],
                       tr.interpolation, fmt)
        if chosen.key_count == 1:
            stages.add("constant")
        elif chosen.key_count < tr.key_count:
            stages.add("reduce")
        if chosen.output_format.component_type != FLOAT:
            stages.add("quantize")
        return TrackPlan(chosen, stages)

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
            flavour = self.options.meshopt_flavour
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
                plain_values = min(plain_values, codec.packed_bytes(rows, flavour))
            times = tr.times[kept].astype("<f4").view(np.uint8).reshape(keys, 4)
            plain_times = min(plain_times, codec.packed_bytes(times, flavour))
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


def as_stored(times: FloatArray) -> FloatArray:
    """Key times as the file stores them (float32, the only type glTF allows for animation
    input), back in float64: the compressor builds and measures candidates on these, so an
    input with finer times (BVH, an in-memory asset) is measured as it will be written."""
    return np.asarray(times, dtype=np.float64).astype(np.float32).astype(np.float64)

