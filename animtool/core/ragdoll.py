"""The ragdoll body model of a skeleton: capsules, masses, joints, limits and the MJCF text.

One rigid body per *physical* bone. Physical bones are the skeleton's bones from the first skin
joint down, except fingers, face bones, props, IK helpers and end sites (recognised by their
name tokens, :data:`NON_PHYSICAL_WORDS`) and everything below them: those follow their parent
(the bake keeps their local transform of the hand-off). Bones above the physical roots (the
armature, the scene root, and for a humanoid every bone above the one its legs hang from, such
as Blender's ``Root``) are not simulated either. A physical bone whose parent is not physical,
or whose local translation the clip moves (an IK foot controller), is a free body (a MuJoCo
``freejoint``); the others hang from their parent body.

Body frame: the bone's world frame at the hand-off without its scale: origin at the bone's
origin, axes of its world rotation. Offsets between bodies are the hand-off world offsets (world
units), so the simulation keeps every bone's length.

- **Capsule.** From the bone's origin toward the mean of its children's origins (a leaf points
  away from its parent, :data:`LEAF_LENGTH` of its offset), shortened by the radius at both ends
  so the capsule (segment + radius) spans the bone; when the bone is shorter than two radii the
  body is a sphere at its middle. Radius: the median distance to the bone of the skinned
  vertices weighted mostly to it (:class:`SkinMesh`, moved rigidly with the bone from the bind
  pose to the rest pose) when the asset's skinned meshes are given; otherwise
  :data:`FALLBACK_RADIUS` of the bone's length, within :data:`RADIUS_RANGE` of rig height.
- **Mass.** ``total_mass`` shared in proportion to the capsule volumes (every body at least
  :data:`MIN_MASS_SHARE` of it); MuJoCo derives the inertia from the capsule.
- **Joints.** Ball joints, hinges for knees and elbows recognised by name or as the parent of a
  humanoid foot (:mod:`animtool.core.humanoid`) when the clips bend them about one axis. Ball
  limit: a cone about the mean of the local rotations the rig's clips use, as wide as the
  largest rotation from that mean plus :data:`LIMIT_MARGIN`; a hinge turns about the main axis
  of its clip motion, from the hand-off pose, over the clip range plus the margin. A joint the
  clips do not move gets the humanoid default of its role (:data:`HUMANOID_LIMITS`) or
  :data:`DEFAULT_LIMIT`.
- **Ground.** A plane at the lowest point any capsule reaches in the source clip (for a standing
  clip, the bottom of the feet).

Units: scene units (glTF: metres), kilograms, seconds, radians; +Y up. Quaternions xyzw here;
the MJCF text writes MuJoCo's wxyz.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import NDArray

from animtool.core import quat, transform
from animtool.core.clip import Clip, uniform_times
from animtool.core.humanoid import find_humanoid, name_tokens
from animtool.core.skeleton import Skeleton

FloatArray = NDArray[np.float64]

HUMAN_MASS = 70.0  # kg, an adult
HUMAN_HEIGHT = 1.75  # m, the height that mass belongs to
GRAVITY = 9.81  # m/s^2, along -Y
LEAF_LENGTH = 0.5  # of the offset from its parent: a leaf bone's capsule length
FALLBACK_RADIUS = 0.22  # of the bone's length, without skinned vertices
RADIUS_RANGE = (0.012, 0.12)  # of rig height: radius bounds
MIN_MASS_SHARE = 0.008  # of the total mass: the lightest body (keeps the solver stable)
LIMIT_MARGIN = math.radians(15.0)  # rad, added to the range the clips use
MIN_LIMIT = math.radians(10.0)  # rad, the narrowest ball cone / hinge half range
ANIMATED = math.radians(1.0)  # rad: a joint the clips rotate less than this is not animated
DEFAULT_LIMIT = math.radians(45.0)  # rad, cone of an unrecognised joint the clips do not move
HINGE_PLANARITY = 0.99  # share of the clip motion about the main axis needed for a hinge
HINGE_CHECK_DT = 1.0 / 60.0  # s: the spin of a hinge at the hand-off is measured over this
LIMIT_RATE = 30.0  # Hz, sampling of the clips for the joint ranges
DOMINANT_WEIGHT = 0.5  # a vertex belongs to the bone holding at least this weight
SPHERE_EPS = 1e-9  # of rig height: a shorter segment is a sphere
DAMPING_TIME = 0.5  # s: a joint's damping slows its own body's spin by 1/e in this time
ARMATURE_SHARE = 0.2  # of the body's inertia about its joint: joint armature (stability)
ARMATURE_FLOOR = 2e-4  # of M H^2: the least armature (70 kg, 1.75 m: 0.043 kg m^2), so light
#   leaf bodies (toes, hands) do not whip through their limits
LIMIT_SOFT_MARGIN = math.radians(3.0)  # rad: limits act this early (no overshoot)
SLIDING = 0.05  # of rig height: a bone whose local translation moves more is a free body

# name words of bones that follow their parent instead of being simulated
NON_PHYSICAL_WORDS = frozenset({
    "finger", "fingers", "thumb", "index", "middle", "ring", "pinky", "little", "digit",
    "eye", "eyes", "eyelid", "jaw", "lip", "lips", "tongue", "teeth", "brow", "eyebrow",
    "cheek", "ear", "nose", "mouth", "hair", "end", "nub", "site", "tip", "top", "weapon",
    "prop", "pole", "target", "ik", "ctrl", "control", "controller",
})

# humanoid roles (by name tokens) and their default limits for joints the clips do not move
HUMANOID_LIMITS = {  # rad: ball cone (hinges use it as their half range)
    "spine": math.radians(30.0), "neck": math.radians(40.0), "head": math.radians(40.0),
    "shoulder": math.radians(20.0), "upper_arm": math.radians(90.0),
    "elbow": math.radians(70.0), "hand": math.radians(60.0), "upper_leg": math.radians(70.0),
    "knee": math.radians(70.0), "foot": math.radians(35.0), "toe": math.radians(30.0),
}
HINGE_ROLES = ("knee", "elbow")
HUMANOID_RADII = {  # of rig height: capsule radius of recognised bones without skin data
    "spine": 0.075, "neck": 0.03, "head": 0.055, "shoulder": 0.03, "upper_arm": 0.03,
    "elbow": 0.025, "hand": 0.025, "upper_leg": 0.045, "knee": 0.033, "foot": 0.028,
    "toe": 0.02,
}


@dataclass(frozen=True, eq=False)
class SkinMesh:
    """The skinned vertices of one mesh primitive, as the pipeline reads them from the file.

    Attributes:
        skin: the glTF skin index the mesh is bound to (a
            :class:`~animtool.core.skeleton.SkinBinding` ``index``).
        positions: ``(V, 3)`` bind-pose positions, scene units.
        joints: ``(V, K)`` indices into that skin's ``joints``.
        weights: ``(V, K)`` weights, rows summing to 1.
    """

    skin: int
    positions: FloatArray
    joints: NDArray[np.int64]
    weights: FloatArray


@dataclass(frozen=True)
class Body:
    """One rigid body of the ragdoll.

    Attributes:
        bone: its bone index in the skeleton.
        name: the bone's name.
        parent: index of the parent body in :attr:`RagdollModel.bodies`, ``-1`` for a free body.
        offset: ``(3,)`` its origin in the parent body's frame (world for a free body), scene
            units.
        reference: ``(4,)`` xyzw: the joint's reference rotation relative to the parent body
            (the MJCF body ``quat``; the identity for a free body).
        segment: ``(2, 3)`` capsule axis end points in the body frame, scene units (equal for
            a sphere).
        radius: capsule radius, scene units.
        mass: kg.
        joint: ``free``, ``ball`` or ``hinge``.
        axis: ``(3,)`` hinge axis in the body frame (zeros otherwise).
        limit: ball: the cone half angle (rad); hinge: ``(low, high)`` radians from the
            reference; free: ``()``.
        limit_source: ``clips``, ``humanoid``, ``default`` or ``""`` (free body).
        radius_source: ``skin`` or ``bone length``.
        role: humanoid role (``knee``, ``spine`` ...) or ``""``.
    """

    bone: int
    name: str
    parent: int
    offset: FloatArray
    reference: FloatArray
    segment: FloatArray
    radius: float
    mass: float
    joint: str
    axis: FloatArray
    limit: tuple[float, ...]
    limit_source: str
    radius_source: str
    role: str = ""
    damping: float = 0.0
    armature: float = 0.0

    @property
    def volume(self) -> float:
        return capsule_volume(self.radius, float(np.linalg.norm(self.segment[1] -
                                                                 self.segment[0])))

    def as_dict(self, parent_name: str | None) -> dict[str, Any]:
        out: dict[str, Any] = {
            "bone": self.name, "parent": parent_name, "joint": self.joint,
            "mass": self.mass, "radius": self.radius,
            "segment": [[float(v) for v in p] for p in self.segment],
            "offset": [float(v) for v in self.offset],
            "reference": [float(v) for v in self.reference],
            "limit_source": self.limit_source, "radius_source": self.radius_source,
            "role": self.role,
        }
        if self.joint == "ball":
            out["limit_deg"] = math.degrees(self.limit[0])
        elif self.joint == "hinge":
            out["axis"] = [float(v) for v in self.axis]
            out["range_deg"] = [math.degrees(v) for v in self.limit]
        return out


@dataclass(frozen=True, eq=False)
class RagdollModel:
    """A ragdoll for one skeleton.

    Attributes:
        skeleton: the skeleton it was built for.
        bodies: the bodies, parents before children (depth-first bone order).
        physical: ``(B,)`` True for simulated bones.
        ground: the ground plane's height (world Y), scene units.
        rig_height: scene units.
        total_mass: kg.
    """

    skeleton: Skeleton
    bodies: tuple[Body, ...]
    physical: NDArray[np.bool_]
    ground: float
    rig_height: float
    total_mass: float
    _by_bone: dict[int, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_bone", {b.bone: i for i, b in enumerate(self.bodies)})

    def body_of_bone(self, bone: int) -> int | None:
        return self._by_bone.get(int(bone))

    @property
    def bones(self) -> NDArray[np.int64]:
        """``(N,)`` bone index of each body."""
        return np.asarray([b.bone for b in self.bodies], dtype=np.int64)

    def mjcf(self, timestep: float) -> str:
        """The MuJoCo model as MJCF XML text (deterministic: same model, same text), stepped
        every ``timestep`` seconds."""
        lines = [
            '<mujoco model="animtool ragdoll">',
            '  <compiler angle="radian" autolimits="true" boundmass="1e-6" '
            'boundinertia="1e-9"/>',
            f'  <option timestep="{_f(timestep)}" gravity="0 {_f(-GRAVITY)} 0" '
            'integrator="implicitfast" cone="pyramidal">',
            '    <flag energy="enable"/>',
            "  </option>",
            "  <default>",
            '    <geom contype="1" conaffinity="0" condim="6" friction="0.9 0.01 0.002" '
            'solref="0.005 1" solimp="0.9 0.95 0.001"/>',
            f'    <joint solreflimit="0.004 1" solimplimit="0.99 0.9999 0.001" '
            f'margin="{_f(LIMIT_SOFT_MARGIN)}"/>',
            "  </default>",
            "  <worldbody>",
            f'    <geom type="plane" size="0 0 1" pos="0 {_f(self.ground)} 0" '
            'zaxis="0 1 0" contype="0" conaffinity="1"/>',
        ]
        children: dict[int, list[int]] = {}
        for i, b in enumerate(self.bodies):
            children.setdefault(b.parent, []).append(i)

        def emit(i: int, depth: int) -> None:
            b = self.bodies[i]
            pad = "  " * depth
            q = b.reference
            lines.append(f"{pad}<body name={quoteattr(b.name)} pos=\"{_v(b.offset)}\" "
                         f'quat="{_v([q[3], q[0], q[1], q[2]])}">')
            if b.joint == "free":
                lines.append(f"{pad}  <freejoint name={quoteattr(b.name)}/>")
            elif b.joint == "ball":
                lines.append(f"{pad}  <joint name={quoteattr(b.name)} type=\"ball\" "
                             f'range="0 {_f(b.limit[0])}" damping="{_f(b.damping)}" '
                             f'armature="{_f(b.armature)}"/>')
            else:
                lines.append(f"{pad}  <joint name={quoteattr(b.name)} type=\"hinge\" "
                             f'axis="{_v(b.axis)}" range="{_f(b.limit[0])} {_f(b.limit[1])}" '
                             f'damping="{_f(b.damping)}" armature="{_f(b.armature)}"/>')
            a, e = b.segment
            if np.linalg.norm(e - a) > SPHERE_EPS * self.rig_height:
                lines.append(f"{pad}  <geom name={quoteattr(b.name)} type=\"capsule\" "
                             f'fromto="{_v(a)} {_v(e)}" size="{_f(b.radius)}" '
                             f'mass="{_f(b.mass)}"/>')
            else:
                lines.append(f"{pad}  <geom name={quoteattr(b.name)} type=\"sphere\" "
                             f'pos="{_v(a)}" size="{_f(b.radius)}" mass="{_f(b.mass)}"/>')
            for c in children.get(i, []):
                emit(c, depth + 1)
            lines.append(f"{pad}</body>")

        for root in children.get(-1, []):
            emit(root, 2)
        lines += ["  </worldbody>", "</mujoco>", ""]
        return "\n".join(lines)


def _f(x: float) -> str:
    """A float as MJCF text: 12 significant digits (deterministic, round-trips well enough)."""
    v = float(x)
    return "0" if v == 0.0 else f"{v:.12g}"


def _v(values: Any) -> str:
    return " ".join(_f(v) for v in np.asarray(values, dtype=np.float64).reshape(-1))


def skin_meshes(parts: Sequence[Any]) -> tuple[SkinMesh, ...]:
    """:class:`SkinMesh` es of the skinned ones among mesh parts with ``skin``, ``positions``,
    ``joints`` and ``weights`` (``animtool.io.meshes.read_meshes(asset)``: the pipeline layer
    reads them, a pass cannot)."""
    return tuple(SkinMesh(int(p.skin), np.asarray(p.positions, dtype=np.float64),
                          np.asarray(p.joints, dtype=np.int64),
                          np.asarray(p.weights, dtype=np.float64))
                 for p in parts if p.skin is not None and p.joints is not None)


def source_skin_meshes(asset: Any) -> tuple[SkinMesh, ...]:
    """The skinned meshes of an asset read from a file (its source handle reads them: core does
    not import io); empty for an asset built in code or without skinned meshes."""
    parts = getattr(getattr(asset, "source", None), "mesh_parts", None)
    return skin_meshes(parts()) if callable(parts) else ()


def capsule_volume(radius: float, length: float) -> float:
    """Volume of a capsule: segment ``length`` plus two hemispheres of ``radius``."""
    return math.pi * radius * radius * length + 4.0 / 3.0 * math.pi * radius ** 3


def default_mass(rig_height: float) -> float:
    """kg: :data:`HUMAN_MASS` scaled by ``(rig_height / HUMAN_HEIGHT)^3``."""
    return HUMAN_MASS * (rig_height / HUMAN_HEIGHT) ** 3


# ---------------------------------------------------------------------------- bone roles
def is_non_physical_name(name: str) -> bool:
    """True for fingers, face bones, props, IK helpers and end sites (by name tokens)."""
    return bool(set(name_tokens(name)) & NON_PHYSICAL_WORDS)


def physical_bones(skeleton: Skeleton) -> NDArray[np.bool_]:
    """``(B,)`` True for simulated bones (see the module docstring)."""
    b = skeleton.bone_count
    joints = np.zeros(b, dtype=bool)
    joints[skeleton.joint_bones()] = True
    above: set[int] = set()  # the bones above a humanoid's legs root: the rig's carriers
    try:
        legs_root = find_humanoid(skeleton).legs_root
        above = {int(x) for x in skeleton.chain(legs_root)[1:]}
    except (LookupError, KeyError):
        pass
    out = np.zeros(b, dtype=bool)
    blocked = np.zeros(b, dtype=bool)  # below a non-physical bone (a finger's joints)
    for i in range(b):  # parents before children
        p = int(skeleton.parents[i])
        if (p >= 0 and blocked[p]) or is_non_physical_name(skeleton.names[i]):
            blocked[i] = True
            continue
        if i in above:
            continue
        out[i] = (p >= 0 and out[p]) or joints[i]
    return out


def bone_roles(skeleton: Skeleton) -> dict[int, str]:
    """Humanoid role of recognised bones (``knee``, ``elbow``, ``spine`` ...), by name tokens
    and, for knees, as the parent of a humanoid foot."""
    roles: dict[int, str] = {}
    for i, name in enumerate(skeleton.names):
        t = name_tokens(name)
        s = set(t)
        joined = "".join(t)
        if s & {"forearm", "elbow", "lowerarm"} or ("arm" in s and s & {"fore", "lower", "low"}):
            roles[i] = "elbow"
        elif s & {"knee", "shin", "calf", "lowerleg"} or ("leg" in s and s & {"lower", "low"}):
            roles[i] = "knee"
        elif s & {"upleg", "thigh", "upperleg"} or ("leg" in s and s & {"up", "upper"}):
            roles[i] = "upper_leg"
        elif "leg" in s and i > 0 and bone_roles_parent_is(skeleton, i, "upper_leg"):
            roles[i] = "knee"
        elif s & {"upperarm"} or ("arm" in s and s & {"up", "upper"}) or joined.endswith("arm"):
            roles[i] = "upper_arm"
        elif s & {"shoulder", "clavicle", "collar"}:
            roles[i] = "shoulder"
        elif s & {"hand", "wrist", "fist", "palm"}:
            roles[i] = "hand"
        elif s & {"foot", "ankle", "feet"}:
            roles[i] = "foot"
        elif s & {"toe", "toes", "ball"}:
            roles[i] = "toe"
        elif s & {"hips", "hip", "pelvis"} and (s & {"l", "left", "r", "right"}):
            continue  # a sided hip (CMU's LHipJoint): a leg's root, no role
        elif s & {"spine", "chest", "torso", "abdomen", "hips", "hip", "pelvis", "belly",
                  "waist"}:
            roles[i] = "spine"
        elif "neck" in s:
            roles[i] = "neck"
        elif "head" in s:
            roles[i] = "head"
    try:
        h = find_humanoid(skeleton)
    except (LookupError, KeyError):
        return roles
    for foot, in_leg in ((h.left_foot, h.foot_in_leg.get("left")),
                         (h.right_foot, h.foot_in_leg.get("right"))):
        if foot is None or not in_leg:
            continue
        roles.setdefault(foot, "foot")
        knee = int(skeleton.parents[foot])
        if knee >= 0 and knee != h.legs_root and roles.get(knee) in (None, "knee", "spine"):
            roles[knee] = "knee"
    return roles


def bone_roles_parent_is(skeleton: Skeleton, i: int, role: str) -> bool:
    p = int(skeleton.parents[i])
    if p < 0:
        return False
    s = set(name_tokens(skeleton.names[p]))
    return role == "upper_leg" and bool(s & {"upleg", "thigh", "upperleg"} or (
        "leg" in s and s & {"up", "upper"}))


# ---------------------------------------------------------------------------- geometry
def _rotations(world: FloatArray) -> FloatArray:
    """xyzw rotations of world matrices ``(..., 4, 4)`` without their scale."""
    return transform.matrix_to_trs(world)[1]


def _point_segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """``(V,)`` distances of points ``(V, 3)`` to the segment ``a``-``b``."""
    d = b - a
    dd = float(d @ d)
    u = np.zeros(len(p)) if dd <= 0 else np.clip((p - a) @ d / dd, 0.0, 1.0)
    return np.linalg.norm(p - (a + u[:, None] * d), axis=1)


def _skin_radii(skeleton: Skeleton, meshes: Sequence[SkinMesh], rest_world: FloatArray,
                segments_world: FloatArray) -> dict[int, float]:
    """Per bone: median distance to its rest segment ``(B, 2, 3)`` of the vertices weighted
    at least :data:`DOMINANT_WEIGHT` to it (moved rigidly with the bone to the rest pose)."""
    dists: dict[int, list[FloatArray]] = {}
    for mesh in meshes:
        binding = next((s for s in skeleton.skins if s.index == mesh.skin), None)
        if binding is None:  # a mesh of another skeleton's skin
            continue
        w = np.asarray(mesh.weights, dtype=np.float64)
        j = np.asarray(mesh.joints, dtype=np.int64)
        if len(w) == 0:
            continue
        k = np.argmax(w, axis=1)
        top = w[np.arange(len(w)), k]
        jt = j[np.arange(len(w)), k]
        keep = top >= DOMINANT_WEIGHT
        pos = np.asarray(mesh.positions, dtype=np.float64)
        for slot in np.unique(jt[keep]):
            if not 0 <= slot < len(binding.joints):
                continue
            bone = int(binding.joints[slot])
            sel = keep & (jt == slot)
            local = pos[sel] @ binding.inverse_bind[slot, :3, :3].T + \
                binding.inverse_bind[slot, :3, 3]
            world = local @ rest_world[bone, :3, :3].T + rest_world[bone, :3, 3]
            a, b = segments_world[bone]
            dists.setdefault(bone, []).append(_point_segment_distance(world, a, b))
    return {bone: float(np.median(np.concatenate(d))) for bone, d in dists.items()}


def _far_points(skeleton: Skeleton, world: FloatArray) -> FloatArray:
    """``(B, 3)`` world end of each bone: the mean of its children's origins, for a leaf
    :data:`LEAF_LENGTH` of its offset past it."""
    pos = world[:, :3, 3]
    b = skeleton.bone_count
    total = np.zeros((b, 3))
    count = np.zeros(b)
    has_parent = skeleton.parents >= 0
    np.add.at(total, skeleton.parents[has_parent], pos[has_parent])
    np.add.at(count, skeleton.parents[has_parent], 1.0)
    far = np.where(count[:, None] > 0, total / np.maximum(count, 1.0)[:, None], 0.0)
    leaf = count == 0
    parent_pos = np.where(has_parent[:, None], pos[np.maximum(skeleton.parents, 0)], pos)
    far[leaf] = pos[leaf] + LEAF_LENGTH * (pos[leaf] - parent_pos[leaf])
    return far


# ---------------------------------------------------------------------------- limits
def clip_local_rotations(skeleton: Skeleton, clips: Sequence[Clip], bones: NDArray[np.int64]
                         ) -> FloatArray:
    """``(F, n, 4)`` relative rotations (child body in parent body, from world rotations) of
    ``bones`` over every clip, sampled at :data:`LIMIT_RATE`."""
    out = []
    for clip in clips:
        t = uniform_times(clip.start, clip.end, LIMIT_RATE)
        pose = clip.sample(skeleton, t)
        rot = _rotations(skeleton.world_matrices(pose.translation, pose.rotation, pose.scale))
        parents = skeleton.parents[bones]
        out.append(quat.mul(quat.conj(rot[:, parents]), rot[:, bones]))
    return np.concatenate(out, axis=0) if out else np.zeros((0, len(bones), 4))


def mean_rotation(q: FloatArray) -> FloatArray:
    """``(4,)`` the average rotation of ``(F, 4)`` unit quaternions (the main eigenvector of
    their outer-product sum: double-cover aware), w made positive."""
    m = q.T @ q
    _, vec = np.linalg.eigh(m)
    mean = vec[:, -1]
    return mean if mean[3] >= 0 else -mean


def log_map(q: FloatArray) -> FloatArray:
    """``(..., 3)`` rotation vectors (axis x angle, rad) of ``(..., 4)`` quaternions."""
    q = quat.normalize(q)
    q = np.where(q[..., 3:] < 0, -q, q)
    v = q[..., :3]
    s = np.linalg.norm(v, axis=-1)
    ang = 2.0 * np.arctan2(s, q[..., 3])
    scale = np.where(s > 1e-12, ang / np.where(s > 1e-12, s, 1.0), 2.0)
    return v * scale[..., None]


def hinge_angle(q: FloatArray, axis: FloatArray) -> FloatArray:
    """Signed angle (rad) of ``(..., 4)`` rotations about unit ``axis`` ``(3,)`` (the twist)."""
    q = np.where(q[..., 3:] < 0, -q, q)
    return 2.0 * np.arctan2(q[..., :3] @ axis, q[..., 3])


# ---------------------------------------------------------------------------- the model
def build_model(skeleton: Skeleton, clip: Clip, at: float, clips: Sequence[Clip],
                total_mass: float | None = None, meshes: Sequence[SkinMesh] = ()
                ) -> RagdollModel:
    """The ragdoll of ``skeleton`` for a hand-off from ``clip`` at ``at`` seconds.

    ``clips``: the rig's clips whose ranges set the joint limits (``clip`` among them);
    ``total_mass`` kg (default :func:`default_mass`); ``meshes``: skinned vertices for the
    radii (none: radii from the bone lengths). See the module docstring.
    """
    height = float(skeleton.rig_height()) or 1.0
    mass = default_mass(height) if total_mass is None else float(total_mass)
    physical = physical_bones(skeleton)
    if not physical.any():  # no skin: every bone
        physical[:] = True
    bones = np.flatnonzero(physical)
    roles = bone_roles(skeleton)

    pose = clip.sample(skeleton, [at - HINGE_CHECK_DT, at])
    world_both = skeleton.world_matrices(pose.translation, pose.rotation, pose.scale)
    world = world_both[1]
    rot = _rotations(world)
    rot_before = _rotations(world_both[0])
    pos = world[:, :3, 3]
    rest_world = skeleton.rest_world_matrices()

    # capsules, in the rest pose for the skin radii, then in each body's frame
    far_rest = _far_points(skeleton, rest_world)
    seg_rest = np.stack([rest_world[:, :3, 3], far_rest], axis=1)
    skin_r = _skin_radii(skeleton, meshes, rest_world, seg_rest) if meshes else {}
    far = _far_points(skeleton, world)
    lo, hi = RADIUS_RANGE[0] * height, RADIUS_RANGE[1] * height

    # joint ranges from the rig's clips
    non_root = [int(b) for b in bones if skeleton.parents[b] >= 0 and physical[
        skeleton.parents[b]]]
    rel_all = clip_local_rotations(skeleton, clips, np.asarray(non_root, dtype=np.int64))
    parent_rot = rot[np.maximum(skeleton.parents, 0)]
    rel_at = quat.mul(quat.conj(parent_rot), rot)
    rel_before = quat.mul(quat.conj(rot_before[np.maximum(skeleton.parents, 0)]), rot_before)

    index = {int(b): i for i, b in enumerate(bones)}
    sliding = _sliding(skeleton, clip, height)
    raw: list[dict[str, Any]] = []
    for b in bones:
        b = int(b)
        p = int(skeleton.parents[b])
        parent_body = index.get(p, -1) if p >= 0 and physical[p] else -1
        r_inv = quat.to_matrix(rot[b]).T
        a_local = np.zeros(3)
        e_local = r_inv @ (far[b] - pos[b])
        length = float(np.linalg.norm(e_local))
        rest_len = float(np.linalg.norm(seg_rest[b, 1] - seg_rest[b, 0]))
        if b in skin_r:
            radius, source = float(np.clip(skin_r[b], lo, hi)), "skin"
        elif roles.get(b) in HUMANOID_RADII:
            radius, source = HUMANOID_RADII[roles[b]] * height, "humanoid"
        else:  # the bone's length, or half the spread of its children about its axis (hips)
            kids = skeleton.children(b)
            spread = 0.0
            if len(kids) > 1:
                spread = 0.5 * float(_point_segment_distance(pos[kids], pos[b], far[b]).max())
            radius = float(np.clip(max(FALLBACK_RADIUS * max(length, rest_len), spread), lo, hi))
            source = "bone length"
        if length > 2.0 * radius:
            d = e_local / length
            seg = np.stack([a_local + radius * d, e_local - radius * d])
        else:
            mid = 0.5 * (a_local + e_local)
            seg = np.stack([mid, mid])
        role = roles.get(b, "")
        if parent_body < 0:
            raw.append({"bone": b, "parent": -1, "offset": pos[b].copy(),
                        "reference": np.array([0.0, 0.0, 0.0, 1.0]), "segment": seg,
                        "radius": radius, "joint": "free", "axis": np.zeros(3), "limit": (),
                        "limit_source": "", "radius_source": source, "role": role})
            continue
        offset = quat.to_matrix(rot[p]).T @ (pos[b] - pos[p])
        if sliding[b]:  # an IK controller or a translated bone: it cannot hang from a joint
            raw.append({"bone": b, "parent": -1, "offset": pos[b].copy(),
                        "reference": np.array([0.0, 0.0, 0.0, 1.0]), "segment": seg,
                        "radius": radius, "joint": "free", "axis": np.zeros(3), "limit": (),
                        "limit_source": "", "radius_source": source, "role": role})
            continue
        samples = rel_all[:, non_root.index(b)] if len(rel_all) else np.zeros((0, 4))
        joint, reference, axis, limit, limit_source = _joint(samples, rel_at[b], role,
                                                             rel_before[b])
        raw.append({"bone": b, "parent": parent_body, "offset": offset, "reference": reference,
                    "segment": seg, "radius": radius, "joint": joint, "axis": axis,
                    "limit": limit, "limit_source": limit_source, "radius_source": source,
                    "role": role})

    vol = np.asarray([capsule_volume(r["radius"], float(np.linalg.norm(
        r["segment"][1] - r["segment"][0]))) for r in raw])
    share = vol / vol.sum()
    share = np.maximum(share, MIN_MASS_SHARE)
    share = share / share.sum()
    bodies = []
    for r, s in zip(raw, share, strict=True):
        m = float(mass * s)
        reach = float(np.linalg.norm(r["segment"][1])) + r["radius"]
        inertia = m * (reach * reach / 3.0 + r["radius"] ** 2 / 2.0)  # about the joint
        armature = max(ARMATURE_SHARE * inertia, ARMATURE_FLOOR * mass * height * height)
        bodies.append(Body(name=skeleton.names[r["bone"]], mass=m,
                           damping=(inertia + armature) / DAMPING_TIME, armature=armature,
                           **r))
    ground = _ground(skeleton, clip, bodies)
    return RagdollModel(skeleton, tuple(bodies), physical, ground, height, mass)


def _sliding(skeleton: Skeleton, clip: Clip, height: float) -> NDArray[np.bool_]:
    """``(B,)`` True for bones whose local translation the clip moves by more than
    :data:`SLIDING` of rig height."""
    out = np.zeros(skeleton.bone_count, dtype=bool)
    for tr in clip.tracks:
        bone = skeleton.bone_of_node(tr.node)
        if tr.path == "translation" and bone is not None:
            v = tr.key_values
            out[bone] = float(np.linalg.norm(v - v[:1], axis=1).max()) > SLIDING * height
    return out


def _joint(samples: FloatArray, at_rel: FloatArray, role: str, before_rel: FloatArray
           ) -> tuple[str, FloatArray, FloatArray, tuple[float, ...], str]:
    """Joint type, reference rotation, hinge axis, limit and its source for one body.

    A recognised knee or elbow is a hinge when the clips turn it about one axis (at least
    :data:`HINGE_PLANARITY` of the motion) and it turns about that axis at the hand-off (the
    same share of its spin over :data:`HINGE_CHECK_DT` before it), so the hinge keeps the
    motion the clip had."""
    at_rel = quat.normalize(at_rel)
    samples = np.concatenate([samples, at_rel[None]], axis=0)
    centre = mean_rotation(samples)
    spread = float(quat.angle(samples, centre).max())
    if spread >= ANIMATED:
        if role in HINGE_ROLES:
            v = log_map(quat.mul(quat.conj(at_rel), samples))
            _, sv, vt = np.linalg.svd(v, full_matrices=False)
            total = float((sv ** 2).sum())
            axis = vt[0] / np.linalg.norm(vt[0])
            spin = log_map(quat.mul(quat.conj(quat.normalize(before_rel)), at_rel))
            spin_n = float(np.linalg.norm(spin))
            on_axis = spin_n <= 1e-9 or abs(float(spin @ axis)) >= HINGE_PLANARITY * spin_n
            if total > 0 and sv[0] ** 2 / total >= HINGE_PLANARITY and on_axis:
                theta = hinge_angle(quat.mul(quat.conj(at_rel), samples), axis)
                low = min(float(theta.min()) - LIMIT_MARGIN, -MIN_LIMIT)
                high = max(float(theta.max()) + LIMIT_MARGIN, MIN_LIMIT)
                return "hinge", at_rel, axis, (max(low, -math.pi), min(high, math.pi)), "clips"
        limit = min(max(spread + LIMIT_MARGIN, MIN_LIMIT), math.pi)
        return "ball", centre, np.zeros(3), (limit,), "clips"
    if role in HUMANOID_LIMITS:
        return "ball", at_rel, np.zeros(3), (HUMANOID_LIMITS[role],), "humanoid"
    return "ball", at_rel, np.zeros(3), (DEFAULT_LIMIT,), "default"


def capsule_points(world: FloatArray, bodies: Sequence[Body], bones: NDArray[np.int64]
                   ) -> FloatArray:
    """``(F, N, 2, 3)`` world capsule end points of ``bodies`` under bone world matrices
    ``(F, B, 4, 4)`` (rotation without scale; ``bones`` their bone indices)."""
    rot = quat.to_matrix(_rotations(world[:, bones]))  # (F, N, 3, 3)
    seg = np.stack([b.segment for b in bodies])  # (N, 2, 3)
    return np.einsum("fnij,nkj->fnki", rot, seg) + world[:, bones][:, :, None, :3, 3]


def _ground(skeleton: Skeleton, clip: Clip, bodies: Sequence[Body]) -> float:
    """World Y of the lowest capsule point over ``clip`` (sampled at its keys and 60 Hz)."""
    t = np.unique(np.concatenate([uniform_times(clip.start, clip.end, 60.0), clip.key_times()]))
    pose = clip.sample(skeleton, t)
    world = skeleton.world_matrices(pose.translation, pose.rotation, pose.scale)
    bones = np.asarray([b.bone for b in bodies], dtype=np.int64)
    pts = capsule_points(world, bodies, bones)
    radius = np.asarray([b.radius for b in bodies])
    return float((pts[..., 1] - radius[None, :, None]).min())


__all__ = [
    "DEFAULT_LIMIT",
    "GRAVITY",
    "HUMAN_HEIGHT",
    "HUMAN_MASS",
    "LIMIT_MARGIN",
    "Body",
    "RagdollModel",
    "SkinMesh",
    "bone_roles",
    "build_model",
    "capsule_points",
    "capsule_volume",
    "clip_local_rotations",
    "default_mass",
    "hinge_angle",
    "is_non_physical_name",
    "log_map",
    "mean_rotation",
    "physical_bones",
    "skin_meshes",
]
