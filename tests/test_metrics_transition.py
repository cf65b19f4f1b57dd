"""animtool.metrics.transition on hand-made cases: a "transition" of a clip into itself that
is the clip itself measures no pop and no deviation; a baked clip that is another clip
measures its distance from the sources."""

from __future__ import annotations

import numpy as np
import pytest

from animtool.core.locomotion import motion_rig, sample_state
from animtool.core.state_blend import BlendedWindow
from animtool.metrics.transition import measure_transition
from animtool.synth import humanoid_asset


@pytest.fixture(scope="module")
def asset():
    return humanoid_asset()


def _window(rig, clip, at: float, duration: float, n: int) -> BlendedWindow:
    s = np.linspace(0.0, duration, n + 1)
    sa = sample_state(rig, clip, at + s)
    return BlendedWindow(at, at, n, duration / n, s, sa, sample_state(rig, clip, at + s),
                         sa.t, sa.r, sa.s, None, np.eye(4), None)


def test_a_clip_into_itself_has_no_pop_and_no_deviation(asset) -> None:
    walk = asset.clip("Walk")
    rig = motion_rig(asset, (walk,), None, "none", "test")
    q = measure_transition(rig, "crossfade", walk, walk, walk, _window(rig, walk, 0.5, 0.3, 9),
                           30.0, 0.3)
    h = rig.height
    assert q.max_jump < 1e-9 * h and q.cut_jump < 1e-9 * h and q.reduction is None
    assert q.max_deviation_before == 0.0 and q.max_deviation_after == 0.0
    assert q.overshoot < 1e-9 * h
    assert q.source_max_jump > 0.0  # the walk itself accelerates
    assert q.foot_skate == pytest.approx(q.foot_skate_from)


def test_a_different_clip_deviates_from_the_sources(asset) -> None:
    walk, run = asset.clip("Walk"), asset.clip("Run")
    rig = motion_rig(asset, (walk, run), None, "none", "test")
    q = measure_transition(rig, "crossfade", walk, walk, run, _window(rig, walk, 0.5, 0.3, 9),
                           30.0, 0.3)
    assert q.max_deviation_before > 0.05 * rig.height  # run is not walk
