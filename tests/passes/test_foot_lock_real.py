"""Issue 20's acceptance tests: foot-lock on real clips and on rigs it has never seen by name,
every verdict from the tests' own stance measure (``stance_measure.py``: hand-named foot
joints, stances from their height and ground-relative speed, skate over the source's stance
cores, steps from the height curve), never from the pass's report or detector.

- skate inside stance cut by >= 90% (or to <= 0.002 x rig height) per foot and per clip;
- one stance per step counted from the height curve (two documented disagreements, below);
- frames outside the pass's stance windows (plus blend) and every joint off the legs stay
  within 1e-6 x rig height of the source, and those windows cover the measure's cores;
- no foot joint below its source's lowest point by more than 0.5% of rig height;
- the knee angle never jumps by more than 5 degrees between 120 Hz samples (on clips whose own
  knee already moves faster than that -- Fox Run 9.1, KayKit Running_A 14.6, CMU 16_30 --
  by at most 2 degrees more than the clip's own largest jump);
- outputs pass the Khronos validator with no new problems.

CMU BVH clips are converted with ``animtool convert`` first. Assets missing: skipped, naming
the path.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import khronos
import numpy as np
import pytest
from passes import foot_lock_rigs as rigs
from passes import stance_measure as m

import animtool
from animtool.cli.main import main
from animtool.core.asset import Asset
from animtool.passes.foot_lock import ClipReport, FootLockOptions, FootLockReport, run

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "assets"
CUT = 0.9  # of the skate inside stance removed
FLOOR = 0.002  # x rig height: skate left that counts as none
BLEND = FootLockOptions().blend  # s
KNEE_JUMP = 5.0  # degrees between 120 Hz samples
KNEE_MORE = 2.0  # degrees: on a clip whose own knee moves faster, the most the hold adds

ANKLE_TOE = (("LeftAnkle", "LeftToe"), ("RightAnkle", "RightToe"))  # CMU 131_*
# asset key -> (path, clips, feet for stance_measure: hand-written tables)
ASSETS: dict[str, tuple[Path, tuple[str, ...], tuple[tuple[str, str | None], ...]]] = {
    "humanoid": (ROOT / "sample_assets" / "humanoid.glb", ("Walk", "Run"), m.FEET["humanoid"]),
    "fox": (SHARED / "gltf" / "Fox.glb", ("Walk", "Run"), m.FEET["fox"]),
    "kaykit": (SHARED / "multi" / "kaykit_animations" / "Med_MovementBasic.glb",
               ("Rig_Medium|Walking_A", "Rig_Medium|Running_A"), m.FEET["kaykit"]),
    "mannequiny": (SHARED / "rigs" / "mannequiny" / "mannequiny-0.3.0.glb", ("run",),
                   m.FEET["mannequiny"]),
    "09_01": (SHARED / "bvh" / "09_01.bvh", ("09_01",), m.FEET["cmu"]),
    "16_30": (SHARED / "bvh" / "16_30.bvh", ("16_30",), m.FEET["cmu"]),
    "131_01": (SHARED / "bvh" / "131_01.bvh", ("131_01",), ANKLE_TOE),
    "131_03": (SHARED / "bvh" / "131_03.bvh", ("131_03",), ANKLE_TOE),
    "quadruped": (Path("quadruped.glb"), ("Walk",), rigs.QUAD_FEET),
    "controller": (Path("controller.glb"), ("Walk",), rigs.CTRL_FEET),
}
CASES = [(key, clip) for key, (_, clips, _) in ASSETS.items() for clip in clips]

# Where the height curve counts a step the pass does not (and why: measured below)
#  - Fox Walk, right front paw: a 25 ms dip to 0.4% of rig height at 0.09 s while the paw
#    sweeps forward at ~2.3 rig heights/s (4.8 relative to the in-place ground): a scuff at the
#    start of the swing, no stance.
#  - CMU 131_01, left foot: the heel-to-toe roll at 5.9-6.6 s is one stance; the lower of
#    heel and toe rises to 2.004% of rig height for one 120 Hz frame at 6.50 s, just over the
#    measure's 2% step separation.
NOT_A_STANCE = {("fox", "Walk", "b_RightHand_08"): 1, ("131_01", "131_01", "LeftAnkle"): 1}


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("foot_lock_real")


@cache
def _source(key: str, folder: str) -> Asset:
    path = ASSETS[key][0]
    if key == "quadruped":
        return animtool.load(rigs.quadruped(Path(folder) / "quadruped.glb"))
    if key == "controller":
        return animtool.load(rigs.controller_biped(Path(folder) / "controller.glb"))
    if not path.is_file():
        pytest.skip(f"asset not found: {path}")
    if path.suffix == ".bvh":  # converted as a user would
        out = Path(folder) / f"{path.stem}.glb"
        try:
            main(["convert", str(path), "-o", str(out)])
        except SystemExit as exc:
            assert not exc.code, f"animtool convert {path} failed"
        return animtool.load(out)
    return animtool.load(path)


@cache
def _locked(key: str, folder: str) -> tuple[Asset, Asset, FootLockReport]:
    src = _source(key, folder)
    out, report = run(src, FootLockOptions(clips=ASSETS[key][1]))
    return src, out, report


def _clip_report(report: FootLockReport, clip: str) -> ClipReport:
    return next(c for c in report.clips if c.name == clip)


def _pass_foot(src: Asset, report: FootLockReport, joint: str) -> str:
    """The pass's foot whose leg the measure's hand-named joint is on (the same joint, or its
    child or parent: the Fox's hind paws are named at their toe)."""
    sk = src.scene
    b = sk.find(joint)
    line = {int(x) for x in sk.chain(b)}
    for f in report.feet:
        foot = sk.find(f["foot"])
        if foot in line or b in {int(x) for x in sk.chain(foot)}:
            return f["foot"]
    raise AssertionError(f"no leg of the pass ends at {joint!r}: {report.feet}")


@pytest.mark.parametrize(("key", "clip"), CASES)
def test_skate_inside_stance_is_cut(key: str, clip: str, work: Path) -> None:
    src, out, _ = _locked(key, str(work))
    feet = m.skate(src, out, clip, ASSETS[key][2])
    assert any(len(f.cores) for f in feet), "the measure finds no stance"
    before = sum(f.before_h for f in feet)
    after = sum(f.after_h for f in feet)
    assert after <= FLOOR or after <= (1 - CUT) * before, (before, after)
    for f in feet:
        assert f.after_h <= FLOOR or f.cut >= CUT, f


@pytest.mark.parametrize(("key", "clip"), CASES)
def test_one_stance_per_step(key: str, clip: str, work: Path) -> None:
    src, _, report = _locked(key, str(work))
    contacts = _clip_report(report, clip).contacts
    for foot in ASSETS[key][2]:
        steps = m.steps(src, clip, foot)
        mine = [c for c in contacts if c.foot == _pass_foot(src, report, foot[0])]
        extra = NOT_A_STANCE.get((key, clip, foot[0]), 0)
        assert len(mine) == len(steps) - extra, (foot[0], steps, [(c.start, c.end)
                                                                  for c in mine])
        # each step's lowest point is in a stance or its blend (a paw may reach its lowest
        # point sliding fast, after the stance it ends)
        inside = [any(c.start - BLEND <= s <= c.end + BLEND for c in mine) for s in steps]
        assert sum(inside) >= len(steps) - extra, (foot[0], steps)


def test_the_two_step_counts_that_differ_are_a_scuff_and_a_roll(work: Path) -> None:
    fox = _source("fox", str(work))
    times = m.times_of(fox.clip("Walk"))
    paw = m.positions(fox, fox.clip("Walk"), ("b_RightHand_08",), times)[:, 0]
    h = m.rig_height(fox)
    at = int(np.argmin(np.abs(times - m.steps(fox, "Walk", ("b_RightHand_08", None))[0])))
    assert m.lift(paw[:, None])[at, 0] < 0.01 * h
    assert abs(np.gradient(paw[:, 2], times)[at]) > 2.0 * h  # sweeping forward: no stance
    cmu = _source("131_01", str(work))
    times = m.times_of(cmu.clip("131_01"))
    y = m.lift(m.positions(cmu, cmu.clip("131_01"), ANKLE_TOE[0], times)).min(axis=1)
    between = (times > 5.9) & (times < 6.57)
    assert 0.02 < y[between].max() / m.rig_height(cmu) < 0.0201


def _world(asset: Asset, clip: str, times: np.ndarray) -> np.ndarray:
    return m.all_positions(asset, asset.clip(clip), times)


@pytest.mark.parametrize(("key", "clip"), CASES)
def test_only_legs_change_and_only_around_stances(key: str, clip: str, work: Path) -> None:
    src, out, report = _locked(key, str(work))
    sk = src.scene
    times = m.times_of(src.clip(clip))
    h = m.rig_height(src)
    moved = np.linalg.norm(_world(out, clip, times) - _world(src, clip, times), axis=-1)
    legs: dict[str, set[int]] = {}
    for f in report.feet:
        top = sk.find(f["leg"][0])
        sub = sk.subtree(top)
        legs[f["foot"]] = set(range(sub.start, sub.stop)) | {sk.find(f["foot"])}
    on_legs = set().union(*legs.values())
    off = [b for b in range(sk.bone_count) if b not in on_legs]
    assert moved[:, off].max(initial=0.0) <= 1e-6 * h
    contacts = _clip_report(report, clip).contacts
    for foot, bones in legs.items():
        near = np.zeros(len(times), dtype=bool)
        for c in contacts:
            if c.foot == foot:
                near |= (times >= c.start - c.blend_in - 1e-9) \
                    & (times <= c.end + c.blend_out + 1e-9)
        if (~near).any():
            assert moved[~near][:, sorted(bones)].max() <= 1e-6 * h, foot
    for joint in ASSETS[key][2]:  # the windows cover the measure's cores
        mine = [c for c in contacts if c.foot == _pass_foot(src, report, joint[0])]
        for a, b in m.stances(src, clip, joint):
            assert any(c.start - 1e-6 <= a and b <= c.end + 1e-6 for c in mine), (joint, a, b)


@pytest.mark.parametrize(("key", "clip"), CASES)
def test_no_foot_below_the_ground_and_knees_continuous(key: str, clip: str,
                                                       work: Path) -> None:
    src, out, report = _locked(key, str(work))
    sk = src.scene
    times = m.times_of(src.clip(clip))
    h = m.rig_height(src)
    before, after = _world(src, clip, times), _world(out, clip, times)
    for foot in ASSETS[key][2]:
        for name in m.contact_names(foot):
            b = sk.find(name)
            assert after[:, b, 1].min() >= before[:, b, 1].min() - 0.005 * h, name
    for f in report.feet:
        top, mid = (sk.find(n) for n in f["leg"])
        end = sk.find(f["foot"])

        def angle(p: np.ndarray, top: int = top, mid: int = mid, end: int = end) -> np.ndarray:
            u, v = p[:, top] - p[:, mid], p[:, end] - p[:, mid]
            cos = np.sum(u * v, axis=-1) / (np.linalg.norm(u, axis=-1) *
                                             np.linalg.norm(v, axis=-1))
            return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))

        own = np.abs(np.diff(angle(before))).max()
        jump = np.abs(np.diff(angle(after))).max()
        assert jump <= max(KNEE_JUMP, own + KNEE_MORE), (f["foot"], own, jump)


@khronos.requires_validator
@pytest.mark.parametrize("key", ["fox", "mannequiny", "09_01", "controller"])
def test_outputs_pass_the_validator(key: str, work: Path) -> None:
    src, out, _ = _locked(key, str(work))
    a, b = work / f"{key}_in.glb", work / f"{key}_out.glb"
    animtool.save(src, a)
    animtool.save(out, b)
    assert khronos.new_problems(khronos.validate(a), khronos.validate(b)) == []


def test_the_unseen_rigs_are_found_by_structure(work: Path) -> None:
    _, _, quad = _locked("quadruped", str(work))
    assert sorted(f["foot"] for f in quad.feet) == ["Qc", "Qf", "Qi", "Ql"]
    assert not any(f["controller"] for f in quad.feet)
    _, _, ctrl = _locked("controller", str(work))
    assert {f["foot"]: (tuple(f["leg"]), f["controller"]) for f in ctrl.feet} == {
        "Fiz": (("Zig", "Zag"), True), "Fuz": (("Zog", "Zug"), True)}
    _, _, fox = _locked("fox", str(work))
    assert len(fox.feet) == 4  # the front legs are b_*UpperArm > b_*ForeArm > b_*Hand
