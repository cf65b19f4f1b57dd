"""Rigs foot-lock's detector has never seen by name, built by the tests: a quadruped and an
IK-controller biped whose feet hang under the root, both with bone names that mean nothing,
walking over the ground with planted feet that slide (so there is skate to remove).

The gait is written here in world space (each foot's path: down and sliding slowly forward for
60% of a 1 s cycle, an arc forward otherwise) and the legs are posed onto it by a 2-D law of
cosines in the leg's plane, checked by forward kinematics. Nothing here imports a pass.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import animtool
from animtool.core.clip import Clip, Track
from animtool.core.skeleton import Skeleton
from animtool.io.build import new_asset

RATE = 60.0  # Hz, the clips' keys
DURATION = 3.0  # s
SPEED = 0.8  # m/s, the body's travel
CYCLE = 1.0  # s
DUTY = 0.6  # of the cycle a foot is down
SLIDE = 0.1  # of the body speed: how fast a planted foot slides forward
LIFT = 0.15  # m, the swing's height
BONE = 0.5  # m, thigh and shin
BODY = 0.92  # m, the hips' height while walking (the legs reach 1.0 m)

# quadruped: body "Vrm", legs hang from it at (x, z); names of thigh, shin, paw per leg
QUAD_LEGS = (("Qa", "Qb", "Qc", 0.25, 0.5, 0.0), ("Qd", "Qe", "Qf", -0.25, 0.5, 0.5),
             ("Qg", "Qh", "Qi", 0.25, -0.5, 0.75), ("Qj", "Qk", "Ql", -0.25, -0.5, 0.25))
QUAD_FEET = tuple((paw, None) for _, _, paw, *_ in QUAD_LEGS)  # stance_measure's table
# controller biped: hips "Blip", legs (thigh, shin) and foot controllers under the root
CTRL_LEGS = (("Zig", "Zag", "Fiz", 0.12, 0.0, 0.0), ("Zog", "Zug", "Fuz", -0.12, 0.0, 0.5))
CTRL_FEET = (("Fiz", None), ("Fuz", None))


def _foot_path(times: np.ndarray, x: float, z0: float, phase: float) -> np.ndarray:
    """``(F, 3)`` a foot's world path: planted (sliding at SLIDE x SPEED) then swinging."""
    u = times / CYCLE + phase
    n = np.floor(u)
    land = (n - phase) * CYCLE  # when this cycle's stance began
    z_land = SPEED * land + SPEED * DUTY * CYCLE / 2 + z0
    frac = u - n
    down = frac < DUTY
    slide = SLIDE * SPEED
    z_down = z_land + slide * (times - land)
    s = np.clip((frac - DUTY) / (1.0 - DUTY), 0.0, 1.0)
    ease = s * s * (3.0 - 2.0 * s)
    z_lift = z_land + slide * DUTY * CYCLE
    z_swing = z_lift + (z_land + SPEED * CYCLE - z_lift) * ease
    y = np.where(down, 0.0, LIFT * np.sin(np.pi * s))
    return np.stack([np.full_like(times, x), y, np.where(down, z_down, z_swing)], axis=1)


def _about_x(theta: np.ndarray) -> np.ndarray:
    return np.stack([np.sin(theta / 2), np.zeros_like(theta), np.zeros_like(theta),
                     np.cos(theta / 2)], axis=1)


def _leg_angles(hip: np.ndarray, foot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thigh and shin angles about +X putting a straight-down leg's end on ``foot``."""
    dy, dz = foot[:, 1] - hip[:, 1], foot[:, 2] - hip[:, 2]
    d = np.clip(np.hypot(dy, dz) / (2 * BONE), 0.05, 0.999)
    line = np.arctan2(-dz, -dy)
    bend = np.arccos(d)
    return line + bend, -2.0 * bend


def _build(names: list[str], parents: list[int], rest: list[tuple[float, float, float]],
           tracks: list[tuple[int, str, np.ndarray]], times: np.ndarray) -> tuple[Skeleton,
                                                                                    Clip]:
    b = len(names)
    sk = Skeleton(names=tuple(names), parents=np.asarray(parents, dtype=np.int64),
                  nodes=np.arange(b), rest_translation=np.asarray(rest, dtype=np.float64),
                  rest_rotation=np.tile([0.0, 0.0, 0.0, 1.0], (b, 1)),
                  rest_scale=np.ones((b, 3)))
    clip = Clip("Walk", [Track(node, path, times, values, "LINEAR")
                         for node, path, values in tracks])
    return sk, clip


def quadruped(path: Path) -> Path:
    """A four-legged walker (body, neck, head, tail, four thigh-shin-paw legs) to ``path``."""
    times = np.arange(round(DURATION * RATE) + 1) / RATE
    names = ["Mx", "Vrm", "Nk", "Hd", "Tl"]
    parents = [-1, 0, 1, 2, 1]
    rest = [(0, 0, 0), (0, 1.0, 0), (0, 0.3, 0.6), (0, 0.15, 0.2), (0, 0.1, -0.7)]
    body = np.stack([np.zeros_like(times), np.full_like(times, BODY), SPEED * times], axis=1)
    tracks: list[tuple[int, str, np.ndarray]] = [(1, "translation", body)]
    for thigh, shin, paw, x, z, phase in QUAD_LEGS:
        top = len(names)
        names += [thigh, shin, paw]
        parents += [1, top, top + 1]
        rest += [(x, 0.0, z), (0, -BONE, 0), (0, -BONE, 0)]
        hip = body + np.array([x, 0.0, z])
        a, k = _leg_angles(hip, _foot_path(times, x, z, phase))
        tracks += [(top, "rotation", _about_x(a)), (top + 1, "rotation", _about_x(k))]
    sk, clip = _build(names, parents, rest, tracks, times)
    animtool.save(new_asset(sk, [clip]), path)
    return path


def controller_biped(path: Path) -> Path:
    """A biped whose deform legs (thigh, shin; no foot bone) follow foot controllers hanging
    under the root (as Blender IK rigs export them), to ``path``."""
    times = np.arange(round(DURATION * RATE) + 1) / RATE
    names = ["Kx", "Rt", "Blip", "Blop", "Bzz"]
    parents = [-1, 0, 1, 2, 3]
    rest = [(0, 0, 0), (0, 0, 0), (0, 1.0, 0), (0, 0.3, 0), (0, 0.3, 0)]
    hips = np.stack([np.zeros_like(times), np.full_like(times, BODY), SPEED * times], axis=1)
    tracks: list[tuple[int, str, np.ndarray]] = [(2, "translation", hips)]
    for thigh, shin, _ctrl, x, z, phase in CTRL_LEGS:
        top = len(names)
        names += [thigh, shin]
        parents += [2, top]
        rest += [(x, 0.0, z), (0, -BONE, 0)]
        foot = _foot_path(times, x, z, phase)
        a, k = _leg_angles(hips + np.array([x, 0.0, z]), foot)
        tracks += [(top, "rotation", _about_x(a)), (top + 1, "rotation", _about_x(k))]
    for _, _, ctrl, x, z, phase in CTRL_LEGS:
        names.append(ctrl)
        parents.append(1)
        rest.append((x, 0.0, z))
        tracks.append((len(names) - 1, "translation", _foot_path(times, x, z, phase)))
    sk, clip = _build(names, parents, rest, tracks, times)
    animtool.save(new_asset(sk, [clip]), path)
    return path
