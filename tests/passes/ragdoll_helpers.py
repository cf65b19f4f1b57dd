"""Independent measures of a baked ragdoll clip, from the clip alone.

Everything is sampled with ``Clip.sample`` and ``Skeleton.world_matrices`` (the spec sampler
and forward kinematics of the core, not the pass's simulation state). The pass's report is
used only for *inputs*: the capsule geometry (segment in the bone frame, radius), the masses,
the ground height and the limits the joints must keep (the specification being checked).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from animtool.core import quat, transform
from animtool.core.asset import Asset
from animtool.core.clip import Clip, uniform_times
from animtool.core.skeleton import Skeleton


def world(sk: Skeleton, clip: Clip, times: np.ndarray) -> np.ndarray:
    pose = clip.sample(sk, times)
    return sk.world_matrices(pose.translation, pose.rotation, pose.scale)


def skeleton_of(asset: Asset, clip: Clip) -> Skeleton:
    nodes = clip.nodes()
    return max(asset.skeletons, key=lambda s: sum(s.bone_of_node(n) is not None for n in nodes))


@dataclass
class Measures:
    handoff_error: float  # of rig height
    velocity_mismatch: float  # of the largest joint speed just before
    lowest: float  # lowest capsule point minus ground, of rig height (negative: below)
    worst_limit: float  # degrees over the limit (negative: inside)
    length_error: float  # of rig height, bones joined by a joint (not free bodies)
    final_kinetic: float  # J
    peak_kinetic: float  # J
    com_drop: float  # of rig height (positive: fell)

    def row(self) -> str:
        return (f"handoff {self.handoff_error:.2e} H, velocity {100 * self.velocity_mismatch:.1f}%,"
                f" lowest {100 * self.lowest:+.2f}% H, limit {self.worst_limit:+.2f} deg, "
                f"length {self.length_error:.1e} H, KE end/peak "
                f"{self.final_kinetic:.3g}/{self.peak_kinetic:.3g} "
                f"({100 * self.final_kinetic / max(self.peak_kinetic, 1e-300):.2f}%), "
                f"CoM drop {100 * self.com_drop:.1f}% H")


def measure(before: Asset, after: Asset, report: dict[str, Any]) -> Measures:
    """The physics checks of issue 18 on the clip ``report['name']`` of ``after``."""
    src = before.clip(report["clip"])
    new = after.clip(report["name"])
    sk = skeleton_of(after, new)
    height = sk.rig_height()
    at, rate = float(report["at"]), float(report["rate"])
    end = (report["rest_time"] + 0.3 if report.get("blend_back") else report["end"])
    end = min(end, new.end)
    dt = 1.0 / rate
    joints = sk.joint_bones()

    # hand-off: positions equal, velocities continue
    w_src = world(sk, src, np.array([at - dt, at]))
    w_new = world(sk, new, np.array([at, at + dt]))
    p_src, p_new = w_src[:, joints][..., :3, 3], w_new[:, joints][..., :3, 3]
    handoff = float(np.abs(p_new[0] - p_src[1]).max()) / height
    v_before = (p_src[1] - p_src[0]) / dt
    v_after = (p_new[1] - p_new[0]) / dt
    largest = float(np.linalg.norm(v_before, axis=1).max())
    mismatch = float(np.linalg.norm(v_after - v_before, axis=1).max()) / max(largest, 1e-12)

    # the fall, sampled at the bake rate (and between keys)
    t = uniform_times(at, end, rate)
    t = np.unique(np.concatenate([t, 0.5 * (t[1:] + t[:-1])]))
    w = world(sk, new, t)
    bodies = report["bodies"]
    bones = np.asarray([sk.find(b["bone"]) for b in bodies])
    rot = quat.to_matrix(transform.matrix_to_trs(w[:, bones])[1])  # (F, N, 3, 3)
    seg = np.asarray([b["segment"] for b in bodies])  # (N, 2, 3)
    pts = np.einsum("fnij,nkj->fnki", rot, seg) + w[:, bones][:, :, None, :3, 3]
    radius = np.asarray([b["radius"] for b in bodies])
    lowest = float((pts[..., 1] - radius[None, :, None]).min() - report["ground"]) / height

    # limits: each joint's rotation relative to its parent body, against the declared limit
    worst = -np.inf
    rq = transform.matrix_to_trs(w)[1]
    for b in bodies:
        if b["joint"] == "free":
            continue
        i, p = sk.find(b["bone"]), sk.find(b["parent"])
        rel = quat.mul(quat.conj(rq[:, p]), rq[:, i])
        off = quat.mul(quat.conj(np.asarray(b["reference"])), rel)
        ang = np.degrees(quat.angle(off))
        if b["joint"] == "ball":
            worst = max(worst, float(ang.max() - b["limit_deg"]))
        else:
            axis = np.asarray(b["axis"])
            off = np.where(off[:, 3:] < 0, -off, off)
            theta = np.degrees(2 * np.arctan2(off[:, :3] @ axis, off[:, 3]))
            lo, hi = b["range_deg"]
            worst = max(worst, float(np.max(np.maximum(lo - theta, theta - hi))))

    # bone lengths
    pos = w[..., :3, 3]
    par = sk.parents
    is_joint = np.zeros(sk.bone_count, dtype=bool)
    is_joint[joints] = True
    has = (par >= 0) & is_joint & is_joint[np.maximum(par, 0)]  # joint to joint: the bones
    # bones whose length the source clip keeps (IK controllers slide: not bones)
    ws = world(sk, src, uniform_times(src.start, src.end, rate))[..., :3, 3]
    src_len = np.linalg.norm(ws[:, has] - ws[:, par[has]], axis=-1)
    rigid = np.flatnonzero(has)[np.ptp(src_len, axis=0) <= 1e-6 * height]
    free = {sk.find(b["bone"]) for b in report["bodies"] if b["joint"] == "free"}
    rigid = np.asarray([i for i in rigid if int(i) not in free], dtype=np.int64)  # no joint
    lengths = np.linalg.norm(pos[:, rigid] - pos[:, par[rigid]], axis=-1)
    length_error = float(np.abs(lengths - lengths[:1]).max()) / height

    # kinetic energy of the capsule centres (finite differences at the bake rate)
    tk = uniform_times(at, end, rate)
    wk = world(sk, new, tk)
    rk = quat.to_matrix(transform.matrix_to_trs(wk[:, bones])[1])
    centre = np.einsum("fnij,nj->fni", rk, seg.mean(axis=1)) + wk[:, bones][:, :, :3, 3]
    mass = np.asarray([b["mass"] for b in bodies])
    v = np.diff(centre, axis=0) / np.diff(tk)[:, None, None]
    ke = 0.5 * (mass[None] * (v ** 2).sum(-1)).sum(-1)
    com = (centre * mass[None, :, None]).sum(1) / mass.sum()
    return Measures(handoff, mismatch, lowest, worst, length_error, float(ke[-1]),
                    float(ke.max()), float(com[0, 1] - com[-1, 1]) / height)
