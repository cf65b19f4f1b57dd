"""compress, clip level: the search for per-node budgets that keeps a clip within the bound.

Each node gets a share of the bound (:meth:`ClipSearch._node_budgets`); a build plans every
track at its node's budget (:class:`.tracks.TrackPlanner`), and the built clip is measured on
virtual vertices against the input (``metrics.ShellReference``). Budgets halve along chains
that break the bound and grow where whole subtrees stay well inside it, then single nodes grow
(small clips); the smallest build within the bound is then measured on every time, and kept.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import transform
from animtool.core.asset import Asset
from animtool.core.clip import Clip, OutputFormat, Track, uniform_times
from animtool.core.storage import (
    clip_bytes,
)
from animtool.metrics import ClipError, ShellReference, measure_times
from animtool.passes.compress.report import ClipReport
from animtool.passes.compress.tracks import TrackPlan, TrackPlanner, as_stored

if TYPE_CHECKING:
    from animtool.passes.compress import CompressOptions

FloatArray = NDArray[np.float64]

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
PARALLEL_MIN_WORK = 20_000  # search work (see search_work) from which clips are spread over
# processes: forking and pickling results back cost ~20-40 ms, a search ~2 ms per 1000 units


class ClipSearch(TrackPlanner):
    """Per-asset state: the node tree, rest values and clip-independent settings."""

    def __init__(self, asset: Asset, options: CompressOptions, bound: float, shell: float):
        super().__init__(asset, options)
        self.bound = bound
        self.limit = bound  # what trial measurements must stay within (the bound, or tighter)
        self.shell = shell
        self.compiled_fk = compiled_fk(asset, options)
        self._reach: dict[str, dict[str, FloatArray]] = {}
        self._static: dict[Clip, tuple[list[int | None], dict[bytes, int],
                                       tuple[float, float]]] = {}
        # finished plans per (track, budget): attempts that leave a node's budget unchanged
        # reuse its tracks instead of recomputing them
        self._plans: dict[tuple[Track, float], TrackPlan] = {}
        self._sizes: dict[Track, tuple[float, float]] = {}  # estimated (values, times) bytes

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
                                   cache=False, compiled=self.compiled_fk)  # exact ones only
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
        slots: list[Track | TrackPlan | None] = []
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
        tracks = keep_range(clip, tracks, span)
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


def compiled_fk(asset: Asset, options: CompressOptions) -> bool | None:
    """True (the compiled FK kernel for every trial measurement) when the asset's search is
    expected to run enough FK to repay loading the kernel, else None (chosen per call)."""
    if not transform.fk_kernel_available():
        return None
    work = sum(trial_bone_frames(asset, c, options) for c in asset.clips) * TRIALS_PER_CLIP
    return True if work >= FK_KERNEL_WORTH else None


def trial_bone_frames(asset: Asset, clip: Clip, options: CompressOptions) -> int:
    """Bone-frames of one trial measurement of ``clip``: the search grid and its keys, times
    the nodes (0 for a clip with no tracks to compress)."""
    if not clip.tracks:
        return 0
    return len(measure_times(clip, None, min(options.rate, SEARCH_RATE))) * asset.scene.bone_count


def keep_range(clip: Clip, tracks: list[Track], span: tuple[float, float]) -> list[Track]:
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



def search_work(asset: Asset, clip: Clip, options: CompressOptions) -> float:
    """A clip's expected search cost: :func:`trial_bone_frames`, plus a little per track
    (planning)."""
    if not clip.tracks:
        return 0.0
    return float(trial_bone_frames(asset, clip, options) + 50 * len(clip.tracks))

