"""``animtool transition`` and ``animtool blend``: bake a transition or a mix as a new clip."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from animtool import before_after
from animtool.cli.options import (
    check_output_path,
    format_option,
    in_place_option,
    input_argument,
    report_option,
)
from animtool.cli.plotting import check_png_path, plot_option, run_pass
from animtool.passes import blend as bl
from animtool.passes import transition as tx


class _SecondsOrAuto(click.ParamType):
    """A time in seconds (>= 0, finite) or ``auto``."""

    name = "SECONDS|auto"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> float | str:
        if isinstance(value, float | int) and not isinstance(value, bool):
            number = float(value)
        elif str(value).strip().lower() == tx.AUTO:
            return tx.AUTO
        else:
            try:
                number = float(str(value))
            except ValueError:
                self.fail(f"expected a time in seconds or 'auto', got {value!r}", param, ctx)
        if not (number >= 0 and number < float("inf")):
            self.fail(f"expected a time >= 0 s or 'auto', got {value!r}", param, ctx)
        return number


class _Seconds(click.ParamType):
    """A positive, finite time in seconds."""

    name = "SECONDS"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> float:
        try:
            number = float(value)
        except (TypeError, ValueError):
            self.fail(f"expected a number of seconds, got {value!r}", param, ctx)
        if not (0 < number < float("inf")):
            self.fail(f"expected a positive number of seconds, got {value!r}", param, ctx)
        return number


class _Names(click.ParamType):
    """A comma-separated list of names."""

    name = "A,B,..."

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> tuple[str, ...]:
        if isinstance(value, tuple):
            return value
        names = tuple(v.strip() for v in str(value).split(","))
        if not names or any(not n for n in names):
            self.fail(f"expected comma-separated names, got {value!r}", param, ctx)
        return names


class _Numbers(click.ParamType):
    """A comma-separated list of finite numbers."""

    name = "W1,W2,..."

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> tuple[float, ...]:
        if isinstance(value, tuple):
            return value
        try:
            out = tuple(float(v) for v in str(value).split(","))
        except ValueError:
            self.fail(f"expected comma-separated numbers, got {value!r}", param, ctx)
        if any(not (abs(v) < float("inf")) for v in out):
            self.fail(f"expected finite numbers, got {value!r}", param, ctx)
        return out


_output_option = click.option(
    "-o", "--out", "output_path", required=True,
    type=click.Path(dir_okay=False, path_type=Path), help="Output .glb or .gltf.")
_rate_option = click.option(
    "--rate", type=click.FloatRange(tx.RATE_RANGE[0], tx.RATE_RANGE[1]), default=None,
    metavar="HZ",
    help=f"Bake rate, Hz ({tx.RATE_RANGE[0]:g}-{tx.RATE_RANGE[1]:g}) [default: the clips' key "
         f"rate, {tx.DEFAULT_RATE:g} Hz when they have none].")


@click.command("transition")
@input_argument
@_output_option
@click.option("--from", "from_clip", required=True, metavar="CLIP",
              help="The clip to transition from (A).")
@click.option("--to", "to_clip", required=True, metavar="CLIP",
              help="The clip to transition to (B).")
@click.option("--at", type=_SecondsOrAuto(), default=None, metavar="SECONDS|auto",
              help="Time in A where the window starts, s (>= 0), or 'auto' to choose A's and "
                   "B's frames by motion matching [default: the latest start: A's end minus "
                   "the duration for crossfade, A's end otherwise].")
@click.option("--duration", type=_Seconds(), default=tx.DEFAULT_DURATION, show_default=True,
              help="Window length, s (> 0, at most the clips' lengths).")
@click.option("--method", type=click.Choice(tx.METHODS), default="crossfade",
              show_default=True,
              help="crossfade: slerp/lerp A to B; inertialize: B plus A's offset and velocity "
                   "decaying to zero (Bollo); dead-blend: A extrapolated with decaying "
                   "velocity, faded to B (Holden).")
@click.option("--curve", type=click.Choice(tx.CURVES), default="smootherstep", show_default=True,
              help="Blend weight curve of crossfade and dead-blend.")
@click.option("--decay", type=click.Choice(tx.DECAYS), default="quintic", show_default=True,
              help="Inertialization offset decay: Bollo's quintic, or a critically damped "
                   "spring with --half-life.")
@click.option("--half-life", "half_life", type=_Seconds(), default=None,
              help="Half-life, s (> 0), of inertialize's damped spring or dead-blend's "
                   "extrapolated velocity [default: duration / 2].")
@click.option("--sync", type=click.Choice(tx.SYNCS), default="none", show_default=True,
              help="phase: choose B's time so its locomotion phase (left foot touchdown = 0) "
                   "matches A's at --at.")
@click.option("--target-start", "target_start", type=_SecondsOrAuto(), default=None,
              metavar="SECONDS|auto",
              help="B's time at the window's start, s (>= 0), or 'auto' [default: auto with "
                   "--at auto, else B's start].")
@click.option("--root", type=click.Choice(tx.ROOT_MODES), default="align", show_default=True,
              help="align: B continues from A's position and facing, the root's velocity is "
                   "blended (when the clips travel or turn); none: local transforms only.")
@click.option("--hips", metavar="BONE", default=None,
              help="The hips bone [default: found by name and shape].")
@click.option("--velocity-time", "velocity_time", type=click.FloatRange(min=0.0),
              default=tx.DEFAULT_VELOCITY_TIME, show_default=True, metavar="S",
              help="Weight of velocities in the motion-matching cost of 'auto' times: a "
                   "velocity difference of 1 scene unit/s costs like this many scene units of "
                   "pose. Range: >= 0.")
@_rate_option
@click.option("--as", "--name", "name", metavar="NAME", default=None,
              help="Name of the new clip [default: <from>_to_<to>]; --name is the same.")
@report_option
@in_place_option
@plot_option
@format_option
def transition(input_path: Path, output_path: Path, from_clip: str, to_clip: str,
               at: float | str | None, duration: float, method: str, curve: str, decay: str,
               half_life: float | None, sync: str, target_start: float | str | None,
               root: str, hips: str | None, velocity_time: float, rate: float | None,
               name: str | None, report_path: Path | None, in_place: bool,
               plot_path: Path | None, output_format: str) -> None:
    """Bake a smooth transition from clip A to clip B as a new clip.

    The new clip plays A up to --at, blends into B over --duration seconds, then plays B
    (from --target-start) to its end, continuing from A's position and facing. The report
    gives the chosen frames and the quality: the world-space joint velocity jump at the
    window's edges against a hard cut's, peak acceleration, overshoot and foot skate. Exit 2
    for an unknown clip, a window that does not fit, or a bad option; exit 1 when the clips
    animate different skeletons. Nothing is written on error.
    """
    check_output_path(input_path, output_path, in_place)
    check_png_path(plot_path, "'--plot'")
    options = tx.TransitionOptions(
        from_clip=from_clip, to_clip=to_clip, at=at, duration=duration, method=method,
        curve=curve, sync=sync, target_start=target_start, name=name, half_life=half_life,
        decay=decay, rate=rate, root=root, hips=hips, velocity_time=velocity_time,
    )
    run_pass(input_path, output_path, lambda asset: tx.run(asset, options), in_place=in_place,
             report_path=report_path, output_format=output_format, text=_transition_text,
             plot_path=plot_path, draw=before_after.transition_png)


@click.command("blend")
@input_argument
@_output_option
@click.option("--clips", required=True, type=_Names(), metavar="A,B,...",
              help="Clips to mix, comma-separated (the first is the base outside --mask).")
@click.option("--weights", required=True, type=_Numbers(), metavar="W1,W2,...",
              help="One weight per clip (>= 0), normalised to sum to 1.")
@click.option("--mask", type=_Names(), default=None, metavar="BONES",
              help="Mix only the subtrees of these bones (comma-separated); the rest plays the "
                   "first clip [default: every bone].")
@click.option("--sync", type=click.Choice(bl.SYNCS), default="none", show_default=True,
              help="none: every clip at the same normalised time (the leader, the largest "
                   "weight, sets the length); phase: follow the leader's locomotion phase.")
@_rate_option
@click.option("--as", "--name", "name", metavar="NAME", default=None,
              help="Name of the new clip [default: the clip names joined by _ plus _blend]; "
                   "--name is the same.")
@report_option
@in_place_option
@format_option
def blend(input_path: Path, output_path: Path, clips: tuple[str, ...],
          weights: tuple[float, ...], mask: tuple[str, ...] | None, sync: str,
          rate: float | None, name: str | None, report_path: Path | None, in_place: bool,
          output_format: str) -> None:
    """Mix clips with weights (slerp/lerp per bone) into a new clip, optionally on a mask.

    Clips are time-warped to the leader's length (the clip with the largest weight). Exit 2 for
    an unknown clip or bone or bad weights; exit 1 when the clips animate different skeletons.
    Nothing is written on error.
    """
    check_output_path(input_path, output_path, in_place)
    options = bl.BlendOptions(clips=clips, weights=weights, mask=mask or (), name=name,
                              rate=rate, sync=sync)
    run_pass(input_path, output_path, lambda asset: bl.run(asset, options), in_place=in_place,
             report_path=report_path, output_format=output_format, text=_blend_text)


def _num(value: float | None, fmt: str = ".3g") -> str:
    return "-" if value is None else format(value, fmt)


def _transition_text(data: dict[str, Any]) -> list[str]:
    q = data["quality"]
    auto = []
    if data["at_auto"]:
        auto.append("at")
    if data["target_start_auto"]:
        auto.append("target start")
    chosen = f" (chosen: {', '.join(auto)}; cost {data['cost']:.4g})" if auto else \
        f" (cost {data['cost']:.4g})"
    method = data["method"] + (f" {data['decay']}" if data["method"] == "inertialize" else
                               f" {data['curve']}")
    align = data["alignment"]
    lines = [
        f"{data['input']} -> {data['output']}",
        f"{data['name']}: {data['from_clip']} -> {data['to_clip']}, {method}, "
        f"{data['duration']:g} s at {data['rate']:g} Hz",
        f"  window: {data['from_clip']} {data['at']:.4g} s (frame {data['at_frame']:.1f}) -> "
        f"{data['to_clip']} {data['target_start']:.4g} s (frame {data['target_frame']:.1f})"
        f"{chosen}",
        f"  phase: {_num(data['phase_from'], '.2f')} -> {_num(data['phase_to'], '.2f')} "
        f"(sync {data['sync']})",
        f"  root: {data['root']}" + (
            f" ({data['carrier']}; B moved by {[round(v, 4) for v in align['translation']]}, "
            f"yaw {align['yaw']:.2f} deg)" if data["carrier"] else ""),
        f"  clip: {data['start']:.4g}-{data['end']:.4g} s, {data['tracks']} tracks, "
        f"{data['keys']} keys",
        f"  velocity jump (scene units/s): start {_num(q['start_jump'])}, end "
        f"{_num(q['end_jump'])}; hard cut {_num(q['cut_jump'])} "
        f"({_num(None if q['reduction'] is None else 100 * q['reduction'], '.1f')}% less)",
        f"  peak acceleration {_num(q['peak_acceleration'])} (sources "
        f"{_num(q['source_peak_acceleration'])}); overshoot {_num(q['overshoot'])}"
        + ("" if q.get("offset_overshoot_rotation") is None else
           f" (offsets past B's pose: {q['offset_overshoot_rotation']:.3g}"
           f" deg, {q['offset_overshoot_translation']:.3g}; "
           f"{len(q['crossing_channels'])} channels where A was heading through B's pose "
           "settle on it)")
        + "; "
        f"foot skate {_num(q['foot_skate'])} (A {_num(q['foot_skate_from'])}, B "
        f"{_num(q['foot_skate_to'])})",
        f"  outside the window: {_num(q['max_deviation_before'])} from A, "
        f"{_num(q['max_deviation_after'])} from B (rig height {data['rig_height']:.4g})",
    ]
    lines += [f"  note: {n}" for n in data["notes"]]
    return lines


def _blend_text(data: dict[str, Any]) -> list[str]:
    mix = ", ".join(f"{c} {w:.3g}" for c, w in zip(data["clips"], data["weights"], strict=True))
    mask = ", ".join(data["mask"]) if data["mask"] else "every bone"
    lines = [
        f"{data['input']} -> {data['output']}",
        f"{data['name']}: {mix} (leader {data['leader']}, sync {data['sync']}), "
        f"{data['duration']:.4g} s at {data['rate']:g} Hz",
        f"  mask: {mask} ({data['masked_bones']} bones); {data['tracks']} tracks, "
        f"{data['keys']} keys",
        f"  largest velocity change {_num(data['max_jump'])} (sources "
        f"{_num(data['source_max_jump'])}); foot skate {_num(data['foot_skate'])} (sources "
        f"{', '.join(_num(v) for v in data['foot_skate_sources'] or [])})",
    ]
    lines += [f"  note: {n}" for n in data["notes"]]
    return lines
