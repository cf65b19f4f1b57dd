"""The ragdoll simulation (MuJoCo) and the bake of the fall back into bones' local TRS.

MuJoCo (optional extra ``animtool[physics]``) steps the model of :mod:`animtool.core.ragdoll`
with a fixed timestep (:data:`SIM_RATE` or finer, a whole number of steps per baked frame), one
thread, no noise unless a seed asks for it: the same inputs give the same numbers.

- **Start.** ``qpos`` from the bones' world transforms at the hand-off; ``qvel`` from the
  finite difference of the clip over one baked frame before it (``mj_differentiatePos``: the
  velocities the animation had, in MuJoCo's own joint conventions).
- **Impulse.** ``N s`` on one body's centre of mass, applied as a force over the first step.
- **Seed.** Adds reproducible noise (normal, :data:`SEED_SPIN` rad/s) to the joints' angular
  velocities, for variety between copies of one fall; none without a seed.
- **Rest.** The body rests when its kinetic energy stays under :data:`REST_FRACTION` of its peak
  (or under :data:`REST_FLOOR` x ``m g h``) for :data:`REST_HOLD` seconds; the simulation stops
  there (or at the duration asked for, at most :data:`MAX_DURATION`).
- **Bake.** Each body's world frame becomes its bone's local rotation (relative to the parent
  body) and, for free bodies, its local translation (in the frozen parent's frame). Every other
  channel keeps its value of the hand-off, so bone lengths do not change and non-physical bones
  (fingers, face, props) follow their parent.

Units: seconds, scene units, kg, joules (kg scene-unit^2/s^2), radians.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat, transform
from animtool.core.clip import Clip, Pose, Track, uniform_times
from animtool.core.ragdoll import GRAVITY, RagdollModel, _rotations, hinge_angle
from animtool.core.skeleton import Skeleton
from animtool.errors import UsageError

FloatArray = NDArray[np.float64]

INSTALL_HINT = "install the physics extra: pip install 'animtool[physics]'"
SIM_RATE = 600.0  # Hz, the coarsest simulation step
MAX_DURATION = 5.0  # s, the longest fall simulated
REST_FRACTION = 0.002  # of the peak kinetic energy: at rest below it
REST_FLOOR = 1e-5  # of m g h: at rest below it whatever the peak
REST_HOLD = 0.3  # s the energy must stay low
MIN_FALL = 0.2  # s simulated before rest is looked for
SEED_SPIN = 0.5  # rad/s, std of the seed's joint velocity noise
BLEND_BACK = 0.5  # s, the blend from the rested pose into a get-up clip
MIN_GAP = 1e-4  # s: the least spacing of written key times (float32 keeps them increasing)


class PhysicsUnavailable(UsageError):
    """MuJoCo is not installed (the ``physics`` extra)."""


def mujoco_available() -> bool:
    """Whether MuJoCo can be imported (without importing it)."""
    try:
        return importlib.util.find_spec("mujoco") is not None
    except (ImportError, ValueError):  # a None entry in sys.modules (tests) raises ValueError
        return False


def require_mujoco() -> Any:
    """The ``mujoco`` module, or :class:`PhysicsUnavailable` naming the extra."""
    try:
        import mujoco
    except ImportError:
        raise PhysicsUnavailable(INSTALL_HINT) from None
    return mujoco


@dataclass(frozen=True, eq=False)
class Fall:
    """A simulated fall, one row per baked frame.

    Attributes:
        times: ``(F,)`` seconds on the source clip's clock, ``times[0]`` the hand-off.
        positions: ``(F, N, 3)`` body origins (world, scene units).
        rotations: ``(F, N, 4)`` body world rotations, xyzw.
        kinetic, potential: ``(F,)`` J (MuJoCo's energies; potential relative to y = 0).
        contacts: ``(F,)`` number of body-ground contacts.
        first_contact: body index -> first time it touched the ground (s).
        rest_time: when the body came to rest (s), ``None`` if it did not.
        timestep: simulation step (s); substeps: steps per baked frame.
        model_xml: the MJCF text simulated.
    """

    times: FloatArray
    positions: FloatArray
    rotations: FloatArray
    kinetic: FloatArray
    potential: FloatArray
    contacts: NDArray[np.int64]
    first_contact: dict[int, float]
    rest_time: float | None
    timestep: float
    substeps: int
    model_xml: str


def _wxyz(q: FloatArray) -> FloatArray:
    return np.asarray([q[3], q[0], q[1], q[2]])


def _xyzw(q: FloatArray) -> FloatArray:
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


class _Layout:
    """Where each body's joint sits in MuJoCo's qpos / qvel."""

    def __init__(self, model: RagdollModel, mj: Any, mujoco: Any) -> None:
        self.body_ids = np.asarray([mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, b.name)
                                    for b in model.bodies], dtype=np.int64)
        joint = mj.body_jntadr[self.body_ids]
        self.qpos = mj.jnt_qposadr[joint]
        self.dof = mj.jnt_dofadr[joint]


def qpos_of(model: RagdollModel, layout: _Layout, nq: int, world: FloatArray) -> FloatArray:
    """``(nq,)`` MuJoCo positions of the pose with bone world matrices ``(B, 4, 4)``."""
    rot = _rotations(world)
    pos = world[:, :3, 3]
    out = np.zeros(nq)
    bones = model.bones
    for i, body in enumerate(model.bodies):
        a = int(layout.qpos[i])
        b = body.bone
        if body.joint == "free":
            out[a:a + 3] = pos[b]
            out[a + 3:a + 7] = _wxyz(quat.normalize(rot[b]))
            continue
        parent_rot = rot[bones[body.parent]]
        rel = quat.mul(quat.conj(body.reference), quat.mul(quat.conj(parent_rot), rot[b]))
        rel = quat.normalize(rel)
        if body.joint == "ball":
            out[a:a + 4] = _wxyz(rel if rel[3] >= 0 else -rel)
        else:
            out[a] = float(hinge_angle(rel, body.axis))
    return out


def simulate(model: RagdollModel, world_before: FloatArray, world_at: FloatArray, at: float,
             rate: float, duration: float | None = None,
             impulse: tuple[int, Sequence[float]] | None = None, seed: int | None = None
             ) -> Fall:
    """Simulate the fall from the pose ``world_at`` ``(B, 4, 4)`` at ``at`` seconds, moving as
    it did from ``world_before`` one baked frame (``1 / rate`` s) earlier.

    ``duration`` s (``None``: until rest, at most :data:`MAX_DURATION`); ``impulse``: (body
    index, ``(3,)`` N s in world axes); ``seed``: joint velocity noise (see module doc).
    """
    mujoco = require_mujoco()
    substeps = max(1, math.ceil(SIM_RATE / rate))
    dt = 1.0 / (rate * substeps)
    xml = model.mjcf(dt)
    mj = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(mj)
    layout = _Layout(model, mj, mujoco)
    q0 = qpos_of(model, layout, mj.nq, world_before)
    q1 = qpos_of(model, layout, mj.nq, world_at)
    qvel = np.zeros(mj.nv)
    mujoco.mj_differentiatePos(mj, qvel, 1.0 / rate, q0, q1)
    if seed is not None:
        rng = np.random.default_rng(seed)
        spin = np.ones(mj.nv, dtype=bool)
        for i, body in enumerate(model.bodies):
            if body.joint == "free":
                spin[int(layout.dof[i]):int(layout.dof[i]) + 3] = False
        qvel[spin] += rng.normal(0.0, SEED_SPIN, int(spin.sum()))
    data.qpos[:] = q1
    data.qvel[:] = qvel
    mujoco.mj_forward(mj, data)

    limit = MAX_DURATION if duration is None else min(float(duration), MAX_DURATION)
    frames = max(1, math.floor(limit * rate + 1e-9))
    ids = layout.body_ids
    floor = REST_FLOOR * model.total_mass * GRAVITY * model.rig_height
    pos = [data.xpos[ids].copy()]
    rot = [_xyzw(data.xquat[ids].copy())]
    kin, pot = [float(data.energy[1])], [float(data.energy[0])]
    contacts = [_ground_contacts(data)]
    first: dict[int, float] = {}
    _note_contacts(data, mj.geom_bodyid, ids, at, first)
    peak = kin[0]
    low_since: float | None = None
    rest: float | None = None
    for k in range(1, frames + 1):
        for s in range(substeps):
            if impulse is not None and k == 1 and s == 0:
                data.xfrc_applied[ids[impulse[0]], :3] = np.asarray(impulse[1], float) / dt
            mujoco.mj_step(mj, data)
            if impulse is not None and k == 1 and s == 0:
                data.xfrc_applied[:] = 0.0
        t = at + k / rate
        mujoco.mj_forward(mj, data)  # mj_step leaves the kinematics of the state before it
        pos.append(data.xpos[ids].copy())
        rot.append(_xyzw(data.xquat[ids].copy()))
        kin.append(float(data.energy[1]))
        pot.append(float(data.energy[0]))
        contacts.append(_ground_contacts(data))
        _note_contacts(data, mj.geom_bodyid, ids, t, first)
        peak = max(peak, kin[-1])
        if duration is None and k / rate >= MIN_FALL:
            low = kin[-1] <= max(REST_FRACTION * peak, floor)
            low_since = (low_since if low_since is not None else t) if low else None
            if low_since is not None and t - low_since >= REST_HOLD - 1e-9:
                rest = low_since
                break
    times = at + np.arange(len(pos)) / rate
    return Fall(times, np.asarray(pos), np.asarray(rot), np.asarray(kin), np.asarray(pot),
                np.asarray(contacts, dtype=np.int64), first, rest, dt, substeps, xml)


def _ground_contacts(data: Any) -> int:
    return int(data.ncon)


def _note_contacts(data: Any, geom_body: NDArray[np.int64], ids: NDArray[np.int64], t: float,
                   first: dict[int, float]) -> None:
    """Record in ``first`` the bodies touching the ground for the first time at ``t``."""
    if not data.ncon:
        return
    where = {int(b): i for i, b in enumerate(ids)}
    geoms = np.asarray(data.contact.geom[: int(data.ncon)]).reshape(-1)
    for g in geoms:
        i = where.get(int(geom_body[int(g)]))
        if i is not None and i not in first:
            first[i] = float(t)


# ---------------------------------------------------------------------------- bake
def fall_pose(model: RagdollModel, fall: Fall, handoff: Pose, world_at: FloatArray) -> Pose:
    """Dense local TRS ``(F, B, ...)`` of the skeleton over the fall.

    ``handoff``: the local pose at the hand-off (one frame); ``world_at`` ``(B, 4, 4)`` its
    world matrices. Frame 0 is the hand-off pose itself (exactly).
    """
    sk = model.skeleton
    f = len(fall.times)
    t = np.repeat(handoff.translation[:1], f, axis=0)
    r = np.repeat(handoff.rotation[:1], f, axis=0)
    s = np.repeat(handoff.scale[:1], f, axis=0)
    for i, body in enumerate(model.bodies):
        b = body.bone
        q = fall.rotations[:, i]
        if body.parent >= 0:
            r[1:, b] = quat.mul(quat.conj(fall.rotations[1:, body.parent]), q[1:])
            continue
        p = int(sk.parents[b])
        parent = world_at[p] if p >= 0 else np.eye(4)
        body_p = model.body_of_bone(p) if p >= 0 else None
        if body_p is None:  # under frozen bones: their hand-off frame
            inv = transform.invert_affine(parent)
            t[1:, b] = fall.positions[1:, i] @ inv[:3, :3].T + inv[:3, 3]
            r[1:, b] = quat.mul(quat.conj(_rotations(parent)), q[1:])
            continue
        # a free body under a simulated one (a sliding bone): in its parent's simulated frame,
        # with the parent's world scale of the hand-off
        scale = transform.matrix_to_trs(parent)[2]
        rot_p = fall.rotations[1:, body_p]
        d = fall.positions[1:, i] - fall.positions[1:, body_p]
        t[1:, b] = quat.rotate(quat.conj(rot_p), d) / scale
        r[1:, b] = quat.mul(quat.conj(rot_p), q[1:])
    r = quat.normalize(r)
    r[0] = handoff.rotation[0]
    return Pose(t, r, s)


def blend_back(skeleton: Skeleton, rested: Pose, roots: Sequence[int], getup: Clip,
               start: float, rate: float) -> tuple[FloatArray, Pose]:
    """Times ``(G,)`` after ``start`` and the pose blending from the ``rested`` pose (one frame)
    into the ``getup`` clip over :data:`BLEND_BACK` seconds, then playing it to its end.

    The get-up clip's free roots (``roots``) are moved on the ground plane (X, Z of their local
    translation) so it starts where the body came to rest.
    """
    local = uniform_times(getup.start, getup.end, rate)
    times = start + (local - getup.start)
    times, local = times[1:], local[1:]
    if not len(times):
        return times, Pose(np.zeros((0, skeleton.bone_count, 3)),
                           np.zeros((0, skeleton.bone_count, 4)),
                           np.zeros((0, skeleton.bone_count, 3)))
    g = getup.sample(skeleton, np.concatenate([[getup.start], local]))
    gt, gr, gs = g.translation.copy(), g.rotation, g.scale
    for b in roots:
        shift = rested.translation[0, b] - gt[0, b]
        shift[1] = 0.0
        gt[:, b] += shift
    gt, gr, gs = gt[1:], gr[1:], gs[1:]
    u = np.clip((times - start) / BLEND_BACK, 0.0, 1.0)
    w = u * u * (3.0 - 2.0 * u)
    t = (1 - w)[:, None, None] * rested.translation + w[:, None, None] * gt
    s = (1 - w)[:, None, None] * rested.scale + w[:, None, None] * gs
    r = quat.slerp(np.broadcast_to(rested.rotation, gr.shape), gr,
                   np.broadcast_to(w[:, None], gr.shape[:2]))
    return times, Pose(t, r, s)


def splice_clip(clip: Clip, skeleton: Skeleton, at: float, times: FloatArray, pose: Pose,
                name: str, rate: float) -> Clip:
    """The source ``clip`` up to ``at``, then ``pose`` at ``times`` ``(F,)`` (``times[0] ==
    at``), as a new clip called ``name``.

    Before ``at`` every track keeps its keys (LINEAR tracks exactly; STEP and CUBICSPLINE
    tracks are resampled at ``rate`` and become LINEAR) except those within :data:`MIN_GAP`
    of ``at`` (they would collide with it once stored as float32); at ``at`` the value is the
    source's.
    Channels constant after ``at`` end there (glTF holds the last key). Tracks on nodes
    outside ``skeleton`` (morph weights, props) stop at ``at``.
    """
    arrays = {"translation": pose.translation, "rotation": pose.rotation, "scale": pose.scale}
    rest = {"translation": skeleton.rest_translation, "rotation": skeleton.rest_rotation,
            "scale": skeleton.rest_scale}
    out: list[Track] = []
    done: set[tuple[int, str]] = set()
    for tr in clip.tracks:
        done.add((tr.node, tr.path))
        bone = skeleton.bone_of_node(tr.node) if tr.path != "weights" else None
        after = None if bone is None else arrays[tr.path][:, bone]
        out.append(_spliced(tr.node, tr.path, tr, clip, at, times, after, rate, None))
    for b in range(skeleton.bone_count):
        node = int(skeleton.nodes[b])
        if node < 0:
            continue
        for path, values in arrays.items():
            if (node, path) in done:
                continue
            after = values[:, b]
            if np.abs(after - rest[path][b]).max() <= 0.0:
                continue
            out.append(_spliced(node, path, None, clip, at, times, after, rate, rest[path][b]))
    return Clip(name, tuple(out), clip.extras)


def _spliced(node: int, path: str, source: Track | None, clip: Clip, at: float,
             times: FloatArray, after: FloatArray | None, rate: float,
             rest_value: FloatArray | None) -> Track:
    if source is not None:  # keys within MIN_GAP of the hand-off give way to it (float32)
        keys = source.times[source.times < at - MIN_GAP]
        if source.interpolation != "LINEAR" and len(keys):
            grid = uniform_times(source.start, at, rate)
            keys = np.unique(np.concatenate([keys, grid[grid < at - MIN_GAP]]))
        before = source.sample(np.append(keys, at))
    else:
        keys = np.array([clip.start]) if clip.start < at - MIN_GAP else np.zeros(0)
        before = np.repeat(np.asarray(rest_value, dtype=np.float64)[None], len(keys) + 1, axis=0)
    key_t = np.append(keys, at)
    values = before
    if after is not None:
        values[-1] = after[0]
        tail = after[1:]
        if len(tail) and np.abs(tail - after[0]).max() > 0.0:
            key_t = np.concatenate([key_t, times[1:]])
            values = np.concatenate([values, tail])
    if path == "rotation":
        values = quat.make_continuous(quat.normalize(values))
    return Track(node, path, key_t, values, "LINEAR")


__all__ = [
    "BLEND_BACK",
    "INSTALL_HINT",
    "MAX_DURATION",
    "Fall",
    "PhysicsUnavailable",
    "blend_back",
    "fall_pose",
    "mujoco_available",
    "qpos_of",
    "require_mujoco",
    "simulate",
    "splice_clip",
]
