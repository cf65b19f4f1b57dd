"""The three target options of a pass that aims at a point (ik reaches, look_at looks), declared
once: a fixed world point, a node's world position, or a track of points over time.

Each function returns the field default of one option (:func:`animtool.options.option`); the
pass names its own verb and example. The track option reads the same forms everywhere: a table
``{ times = [s, ...], points = [[x, y, z], ...] }`` inline in a pipeline, and on the command line
a JSON file of that object or a ``.csv`` of ``t,x,y,z`` rows.
"""

from __future__ import annotations

from typing import Any

from animtool.core.target import TargetTrack, target_track_from_json
from animtool.errors import UsageError
from animtool.options import INLINE, option

TRACK_TYPE = "table { times = [s, ...], points = [[x, y, z], ...] }"
TRACK_EXAMPLE = {"times": [0.0, 1.0], "points": [[0.0, 1.6, 2.0], [1.0, 1.6, 2.0]]}
HELD = "linearly interpolated and held before the first and after the last time"


def parse_target_track(value: Any) -> TargetTrack:
    """A table ``{ times = [s, ...], points = [[x, y, z], ...] }`` (the command line's JSON
    object, or a .csv's rows read into one) as a target track; ValueError says what is wrong."""
    try:
        return target_track_from_json(value, "")
    except UsageError as exc:
        raise ValueError(str(exc).removeprefix(": ").removeprefix("target track: ")) from None


def point(verb: str, example: list[float]) -> Any:
    """The ``target`` field: a fixed world point ``[x, y, z]`` (scene units)."""
    return option(
        None, unit="scene units", exclusive="target", exclusive_required=True,
        default_text="one of the three targets is required", example=example,
        help=f"A fixed world point to {verb}, [x, y, z] in scene units (glTF: +Y up, +Z "
        "forward); one of target, target_node, target_track.")


def node(verb: str) -> Any:
    """The ``target_node`` field: a node whose world position is the target on every frame."""
    return option(
        None, metavar="NODE", exclusive="target", default_text="see target", example="Target",
        help=f"{verb.capitalize()} this node's world position on every frame (animated by the "
        "clip, so a moving node is followed). It must not move with the chain.")


def track(verb: str) -> Any:
    """The ``target_track`` field: points over time (:class:`TargetTrack`)."""
    return option(
        None, parse=parse_target_track, metavar="FILE", exclusive="target",
        cli_parse="animtool.cli.readers:track_file", type_note=TRACK_TYPE,
        default_text="see target", example=TRACK_EXAMPLE,
        help=f"{verb.capitalize()} points over time, {HELD}. " + INLINE,
        cli_help=f"{verb.capitalize()} points over time: a JSON file {{\"times\": [s, ...], "
        "\"points\": [[x, y, z], ...]} or a .csv of t,x,y,z rows; " + HELD + ".")
