"""compress --jobs: clips compressed in forked processes give the serial run's bytes.

Checked on the written GLB bytes (not the pass's report): a shared multi-clip asset and a
built one where one clip must be kept as it came (the writer then keeps that animation's own
bytes, which it only does for the input's own clip object).
"""

from __future__ import annotations

import dataclasses
import multiprocessing

import pytest
from passes.compress_helpers import (
    SHARED_GLTF,
    chain_asset,
    roundtrip,
    tree_asset,
    white_noise_clip,
)

import animtool
from animtool.core import parallel
from animtool.passes.compress import CompressOptions, run
from animtool.synth import chain_rig
from animtool.units import Length

pytestmark = pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(),
                                reason="no fork on this platform")



def _bytes(asset: animtool.Asset, options: CompressOptions) -> tuple[bytes, animtool.Asset]:
    result, _ = run(asset, options)
    mode = "required" if options.meshopt else None
    return animtool.to_bytes(result, meshopt=mode), result


@pytest.mark.parametrize("meshopt", [False, True])
def test_fox_in_two_processes_is_byte_identical(meshopt: bool, forking: None) -> None:
    path = SHARED_GLTF / "Fox.glb"
    if not path.exists():
        pytest.skip(f"shared asset missing: {path}")
    if meshopt:
        pytest.importorskip("meshopt")
    asset = animtool.load(path)
    serial, _ = _bytes(asset, CompressOptions(meshopt=meshopt, jobs=1))
    forked, _ = _bytes(asset, CompressOptions(meshopt=meshopt, jobs=2))
    assert forked == serial


def test_a_clip_kept_as_it_came_keeps_its_bytes_from_a_worker(forking: None) -> None:
    skeleton, smooth = chain_rig(6, 30, 1)
    base = tree_asset(skeleton, [])
    noise = white_noise_clip(base, list(range(6)), 60, 1)
    asset = roundtrip(base.with_clips([noise, smooth]))
    options = CompressOptions(max_error=Length(1e-2, relative=True), max_attempts=1, jobs=2)
    forked, result = _bytes(asset, options)
    _, report = run(asset, options)
    assert report.clips[0].kept_original and not report.clips[1].kept_original
    assert result.clips[0] is asset.clips[0]  # kept: the input's own clip object
    assert forked == _bytes(asset, dataclasses.replace(options, jobs=1))[0]


def test_auto_jobs_leave_small_files_serial() -> None:
    """A one-clip file never forks; the result is the same as asking for one job."""
    asset = chain_asset(4, 20, 2)
    auto, _ = _bytes(asset, CompressOptions())
    serial, _ = _bytes(asset, CompressOptions(jobs=1))
    assert auto == serial


def test_the_report_says_how_many_processes_ran() -> None:
    """``jobs`` in the report is what ran: capped at the clip count, 1 for a one-clip file
    (and 1 wherever this process may not fork)."""
    asset = chain_asset(4, 20, 2)
    assert run(asset, CompressOptions(jobs=4))[1].jobs == 1
    skeleton, smooth = chain_rig(5, 30, 3)
    two = roundtrip(tree_asset(skeleton, [smooth, dataclasses.replace(smooth, name="again")]))
    # 1 when this process may not fork (a thread an earlier test left running, e.g. Dask's)
    expected = 2 if parallel.can_fork() else 1
    assert run(two, CompressOptions(jobs=8))[1].as_dict()["jobs"] == expected
