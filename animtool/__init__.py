"""animtool: rigged glTF animation toolkit.

Load glTF skins and animations into a bone tree (:class:`Skeleton`) and clips (:class:`Clip`),
sample them exactly as the glTF 2.0 spec defines, run passes, and write glTF back losslessly.

Conventions (used everywhere in the package):

- Quaternions are ``xyzw`` (glTF order, scalar last), unit length.
- Units are glTF's: metres (scene units), seconds, radians. +Y up, +Z forward, right-handed.
- Arrays are frames first, then bones, then components: translations ``(F, B, 3)``, rotations
  ``(F, B, 4)``, scales ``(F, B, 3)``; world matrices ``(F, B, 4, 4)``, column vectors.
- Bones are depth-first with ``parents[i] < i`` and ``-1`` for roots.
- Tolerances carry their unit where declared (``1e-4  # m, 0.1 mm``).

Quick start::

    import animtool
    asset = animtool.load("sample_assets/humanoid.glb")
    skel = asset.skeletons[0]
    walk = asset.clip("Walk")
    pose = walk.sample(skel, animtool.uniform_times(walk.start, walk.end, 30.0))
    world = skel.world_matrices(pose.translation, pose.rotation, pose.scale)  # (F, B, 4, 4)
    animtool.save(asset, "out.glb")
"""

from typing import TYPE_CHECKING, Any

from animtool.errors import AnimtoolError, InputError, OutputError, PassError, UsageError

if TYPE_CHECKING:
    from animtool.core.asset import Asset
    from animtool.core.clip import Clip, OutputFormat, Pose, Track, bake_tracks, uniform_times
    from animtool.core.skeleton import Skeleton, SkinBinding
    from animtool.io import load, load_bytes, save, to_bytes

# The names below numpy are imported on first use, so that ``import animtool`` (and the CLI's
# start-up, which imports the package) does not pay for numpy and the loaders.
_LAZY = {
    "Asset": "animtool.core.asset", "Clip": "animtool.core.clip",
    "OutputFormat": "animtool.core.clip", "Pose": "animtool.core.clip",
    "Track": "animtool.core.clip", "bake_tracks": "animtool.core.clip",
    "uniform_times": "animtool.core.clip", "Skeleton": "animtool.core.skeleton",
    "SkinBinding": "animtool.core.skeleton", "load": "animtool.io", "load_bytes": "animtool.io",
    "save": "animtool.io", "to_bytes": "animtool.io",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'animtool' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


__version__ = "0.1.0"

__all__ = [
    "AnimtoolError",
    "Asset",
    "Clip",
    "InputError",
    "OutputError",
    "OutputFormat",
    "PassError",
    "Pose",
    "Skeleton",
    "SkinBinding",
    "Track",
    "UsageError",
    "__version__",
    "bake_tracks",
    "load",
    "load_bytes",
    "save",
    "to_bytes",
    "uniform_times",
]
