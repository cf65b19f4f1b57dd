"""The tests' own measure of foot skate (issue 20), independent of foot_lock's detector.

Nothing here imports a pass, ``animtool.metrics`` or ``animtool.core.legs``: feet are named by
hand per asset (``FEET``: the ankle joint and, when the rig has one, the toe joint), positions
come from plain sampling and forward kinematics (``Clip.sample`` and ``Skeleton.world_matrices``
on the asset's whole node tree, which the three.js agreement tests check), and stances are
found by the issue's definition, on a uniform 120 Hz grid (velocities by central differences):

- **rig height** ``h``: the +Y extent of the skin joints' rest world positions.
- **low**: a contact joint (ankle or toe) comes within 1% of ``h`` of its lowest point in the
  clip (the 5th percentile of its height, so one stray frame, such as a T-pose first frame of
  a mocap file, does not set the floor) and stays low until it rises above 2% of ``h``
  (hysteresis: a paw that rolls on the floor stays down). A foot is down while its heel or its
  toe is.
- **travel**: the centroid of every node ends more than 0.25 ``h`` (horizontally) from where
  it starts. The ground is still for a travelling clip; for an in-place clip it moves, per low
  run, at the median horizontal velocity of the foot's low joints over that run.
- **slow**: a low joint of the foot moves, relative to the ground, under 0.5 ``h`` per second or
  under the ground's own speed when that is larger (in place, a swinging foot moves forward
  at about twice the ground speed relative to it, a planted one at about 0). Velocities are
  central differences over 1/60 s.
- **stance core**: the middle 60% of each stance of at least 0.1 s, a stance running from the
  first to the last slow frame of a low run (a foot that slides fast mid-stance has not lifted).
- **skate**: inside each core, the horizontal path length of each contact joint over the frames
  it is low (the heel while the heel is down, the toe while the toe is down: a foot rolling
  onto its toe does not skate), relative to the ground. Travelling clips: the joint's own path.
  In place: the path minus the straight line at that stretch's mean velocity (a foot gliding
  back evenly does not skate; an in-place clip has no other ground speed to hold it to).

Cores, and which joint is down when, are always found on the *source* clip; a result is
measured over the same frames.

``steps`` counts a foot's steps from its height curve alone (the lower of its joints above
their lowest points): local minima below 1% of ``h``, two minima being separate steps when the
foot rises above 2% of ``h`` between them; on a looping clip a stance cut by the clip's end is
counted once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from animtool.core.asset import Asset
from animtool.core.clip import Clip

FloatArray = NDArray[np.float64]

LOW = 0.01  # of rig height above the foot's lowest point: a joint comes down
LOW_EXIT = 0.02  # of rig height: a joint that came down is up again above this
SLOW = 0.5  # rig heights per second, relative to the ground
MIN_RUN = 0.1  # s, shorter low-and-slow runs are no stance
CORE = 0.6  # the middle fraction of a stance that is measured
STEP_FRAMES = 3  # grid frames (25 ms at 120 Hz): a single stray frame is no step
TRAVEL = 0.25  # of rig height: a centroid moving further than this travels
RATE = 120.0  # Hz

FLOOR_PERCENTILE = 5.0  # a joint's lowest point: this percentile of its height

# asset key -> feet, each (ankle, toe or None), written by hand from the files' bone names
FEET: dict[str, tuple[tuple[str, str | None], ...]] = {
    "humanoid": (("LeftFoot", "LeftToeBase"), ("RightFoot", "RightToeBase")),
    "fox": (("b_LeftFoot02_018", None), ("b_RightFoot02_022", None),
            ("b_LeftHand_011", None), ("b_RightHand_08", None)),
    "kaykit": (("foot.l", "toes.l"), ("foot.r", "toes.r")),
    "mannequiny": (("foot.l", "ball.l"), ("foot.r", "ball.r")),
    "cmu": (("LeftFoot", "LeftToeBase"), ("RightFoot", "RightToeBase")),
}


@dataclass(frozen=True)
class FootSkate:
    """One foot over one clip: its stance cores (``(K, 2)`` seconds, from the source) and the
    skate before and after summed over them (scene units; ``*_h``: rig heights)."""

    foot: str
    cores: FloatArray
    before: float
    after: float
    height: float  # rig height, scene units

    @property
    def cut(self) -> float:
        """Fraction of the skate removed (1.0 when there was none)."""
        return 1.0 if self.before <= 0 else 1.0 - self.after / self.before

    @property
    def before_h(self) -> float:
        return self.before / self.height

    @property
    def after_h(self) -> float:
        return self.after / self.height


@dataclass(frozen=True)
class Stance:
    """Where one foot is down on the source: ``cores`` ``(K, 2)`` seconds, and per contact
    joint the ``(F,)`` mask of grid frames inside a core where that joint is low."""

    cores: FloatArray
    down: tuple[NDArray[np.bool_], ...]


def rig_height(asset: Asset) -> float:
    """+Y extent (scene units) of the skin joints' rest world positions (all nodes: no skin)."""
    scene = asset.scene
    rest = scene.rest_world_matrices()[:, :3, 3]
    nodes = {int(sk.nodes[j]) for sk in asset.skeletons for s in sk.skins for j in s.joints}
    bones = [scene.bone_of_node(n) for n in sorted(nodes)]
    pos = rest[[b for b in bones if b is not None]] if nodes else rest
    return float(np.ptp(pos[:, 1]))


def times_of(clip: Clip) -> FloatArray:
    """A uniform grid of about 120 Hz over ``clip``, both ends included, seconds."""
    return np.linspace(clip.start, clip.end, max(2, round(clip.duration * RATE) + 1))


def positions(asset: Asset, clip: Clip, names: tuple[str, ...], times: FloatArray) -> FloatArray:
    """``(F, J, 3)`` world positions of the named nodes playing ``clip`` at ``times``."""
    return all_positions(asset, clip, times)[:, [asset.scene.find(n) for n in names]]


def all_positions(asset: Asset, clip: Clip, times: FloatArray) -> FloatArray:
    """``(F, N, 3)`` world positions of every node of the asset's node tree."""
    scene = asset.scene
    pose = clip.sample(scene, times)
    return scene.world_matrices(pose.translation, pose.rotation, pose.scale)[..., :3, 3]


def travels(asset: Asset, clip: Clip, times: FloatArray, height: float) -> bool:
    """True when the centroid of every node ends more than ``TRAVEL`` x height away,
    horizontally, from where it starts."""
    c = all_positions(asset, clip, times).mean(axis=1)[:, [0, 2]]
    return bool(np.linalg.norm(c[-1] - c[0]) > TRAVEL * height)


def runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """``[(first, last)]`` index ranges (inclusive) where ``mask`` is true."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist(),
                    strict=True))


def lift(joints: FloatArray) -> FloatArray:
    """``(F, J)`` height of each joint ``(F, J, 3)`` above its lowest point (the percentile)."""
    y = joints[..., 1]
    return y - np.percentile(y, FLOOR_PERCENTILE, axis=0)


def hysteresis(lifted: FloatArray, enter: float, leave: float) -> NDArray[np.bool_]:
    """``(F, J)`` low mask: true from a frame at or under ``enter`` until one above ``leave``."""
    low = np.zeros(lifted.shape, dtype=bool)
    for j in range(lifted.shape[1]):
        state = False
        for i, y in enumerate(lifted[:, j]):
            state = y <= enter or (state and y <= leave)
            low[i, j] = state
    return low


def velocity(times: FloatArray, points: FloatArray, span: int = 2) -> FloatArray:
    """Horizontal velocity ``(F, J, 2)`` of points ``(F, J, 3)``: central differences over
    ``span`` grid steps each side (one-sided at the ends)."""
    xz = points[..., [0, 2]]
    hi = np.minimum(np.arange(len(times)) + span, len(times) - 1)
    lo = np.maximum(np.arange(len(times)) - span, 0)
    return (xz[hi] - xz[lo]) / (times[hi] - times[lo])[:, None, None]


def stance(times: FloatArray, joints: FloatArray, height: float, travel: bool) -> Stance:
    """The stance of one foot from its contact joints ``(F, J, 3)`` (ankle, toe)."""
    low = hysteresis(lift(joints), LOW * height, LOW_EXIT * height)  # (F, J)
    vel = velocity(times, joints)  # (F, J, 2)
    cores = []
    for a, b in runs(low.any(axis=1)):
        seg_low, seg_v = low[a:b + 1], vel[a:b + 1]
        ground = np.zeros(2) if travel else np.median(seg_v[seg_low], axis=0)
        speed = np.linalg.norm(seg_v - ground, axis=-1)  # (n, J)
        limit = max(SLOW * height, float(np.linalg.norm(ground)))
        slow = (np.where(seg_low, speed, np.inf) < limit).any(axis=1)
        if not slow.any():
            continue
        first, last = np.flatnonzero(slow)[[0, -1]]  # a slide mid-stance stays in the stance
        t0, t1 = times[a + first], times[a + last]
        if t1 - t0 >= MIN_RUN - 1e-9:
            pad = (1.0 - CORE) / 2 * (t1 - t0)
            cores.append((t0 + pad, t1 - pad))
    core_arr = np.array(cores, dtype=np.float64).reshape(-1, 2)
    inside = ((times[:, None] >= core_arr[:, 0] - 1e-9)
              & (times[:, None] <= core_arr[:, 1] + 1e-9)).any(axis=1)
    return Stance(core_arr, tuple(inside & low[:, j] for j in range(low.shape[1])))


def path_skate(times: FloatArray, joint: FloatArray, down: NDArray[np.bool_], travel: bool
               ) -> float:
    """Skate (scene units) of one joint ``(F, 3)`` over the frames ``down`` ``(F,)``."""
    total = 0.0
    for a, b in runs(down):
        t, p = times[a:b + 1], joint[a:b + 1][:, [0, 2]]
        if len(t) < 2:
            continue
        if not travel:  # remove the even glide: least-squares line through the stretch
            basis = np.stack([np.ones_like(t), t - t.mean()], axis=1)
            coef, *_ = np.linalg.lstsq(basis, p, rcond=None)
            p = p - basis @ coef
        total += float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    return total


def contact_names(foot: tuple[str, str | None]) -> tuple[str, ...]:
    return tuple(n for n in foot if n is not None)


def skate(source: Asset, result: Asset, clip_name: str,
          feet: tuple[tuple[str, str | None], ...]) -> list[FootSkate]:
    """Per foot: the stance found on ``source``'s clip, the skate of source and result in it."""
    src_clip, out_clip = clip_named(source, clip_name), clip_named(result, clip_name)
    times = times_of(src_clip)
    h = rig_height(source)
    travel = travels(source, src_clip, times, h)
    out = []
    for foot in feet:
        names = contact_names(foot)
        before = positions(source, src_clip, names, times)
        after = positions(result, out_clip, names, times)
        st = stance(times, before, h, travel)
        b = sum(path_skate(times, before[:, j], st.down[j], travel) for j in range(len(names)))
        a = sum(path_skate(times, after[:, j], st.down[j], travel) for j in range(len(names)))
        out.append(FootSkate(foot[0], st.cores, b, a, h))
    return out


def stances(source: Asset, clip_name: str, foot: tuple[str, str | None]) -> FloatArray:
    """``(K, 2)`` stance cores (seconds) of ``foot`` on ``source``'s clip."""
    clip = clip_named(source, clip_name)
    times = times_of(clip)
    h = rig_height(source)
    joints = positions(source, clip, contact_names(foot), times)
    return stance(times, joints, h, travels(source, clip, times, h)).cores


def loops(asset: Asset, clip: Clip, height: float, tolerance: float = 1e-3) -> bool:
    """True when every node ends where it starts, within ``tolerance`` x height."""
    ends = all_positions(asset, clip, np.array([clip.start, clip.end]))
    return bool(np.abs(ends[1] - ends[0]).max() <= tolerance * height)


def steps(source: Asset, clip_name: str, foot: tuple[str, str | None]) -> FloatArray:
    """``(S,)`` times of the foot's steps from its height curve alone (the lower of its joints
    above their lowest points): each stretch where it comes below 1% of ``h`` and stays under
    2% for at least ``STEP_FRAMES`` grid frames is one step, timed at its lowest frame; on a
    clip that loops, a stretch running off the end and one running in at the start are one."""
    clip = clip_named(source, clip_name)
    times = times_of(clip)
    h = rig_height(source)
    y = lift(positions(source, clip, contact_names(foot), times)).min(axis=1)
    down = hysteresis(y[:, None], LOW * h, LOW_EXIT * h)[:, 0]
    found = [(a, b) for a, b in runs(down) if b - a + 1 >= STEP_FRAMES]
    if len(found) > 1 and found[0][0] == 0 and found[-1][1] == len(y) - 1 \
            and loops(source, clip, h):
        found = found[1:]  # the stretch at the start goes on from the one at the end
    return np.array([times[a + int(np.argmin(y[a:b + 1]))] for a, b in found])


def clip_named(asset: Asset, name: str) -> Clip:
    for c in asset.clips:
        if c.name == name:
            return c
    raise KeyError(f"no clip {name!r} in the asset: {[c.name for c in asset.clips]}")
