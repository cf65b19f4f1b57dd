"""validate.stages: the stages of one validation, in order, and the loop that runs them.

Each stage is a function ``stage(state) -> None`` over :class:`~animtool.validate.state.State`:
it reads what earlier stages learnt and records issues and its own findings. A stage that finds
the file unusable sets ``state.stop`` and no later stage runs.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from animtool.validate import (
    accessors,
    animations,
    buffers,
    container,
    document,
    meshes,
    nodes,
    outputs,
    poses,
    skins,
)
from animtool.validate.state import State

Stage = Callable[[State], None]

STAGES: tuple[Stage, ...] = (
    # 1. container: a regular file, GLB framing, JSON syntax, size and depth
    container.read,
    container.parse,
    # 2. structure: everything the loader depends on
    document.check,  # asset version, top-level arrays, extension lists
    buffers.check,  # buffers and URIs, images, buffer views
    accessors.check,  # accessor headers, bounds, sparse storage
    meshes.check,  # primitives, morph targets, skinning attributes
    nodes.check_hierarchy,  # one parent per node, no loops
    nodes.check_transforms,  # TRS and matrices
    nodes.check_references,  # meshes, skins, weights of nodes
    nodes.check_scenes,  # scene roots
    skins.check,  # joints, skeleton, inverse bind matrices, joint indices
    animations.check,  # samplers (key times decoded) and channels
    accessors.check_unused,  # accessors nothing references (info)
    # 3. data and animation semantics, on what decoded
    outputs.check,  # output formats and counts, rotations, constant tracks
    poses.check,  # zero-length clips, bind poses and clip poses that explode
)


def run(state: State) -> None:
    """Run :data:`STAGES` in order on ``state`` until one sets ``state.stop``."""
    with np.errstate(all="ignore"):  # overflow to inf is checked, not warned about
        for stage in STAGES:
            stage(state)
            if state.stop:
                return
