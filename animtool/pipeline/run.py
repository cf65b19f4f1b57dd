"""pipeline.run: a pipeline run on one asset (:func:`run_pipeline`) or file (:func:`run_file`).

Between passes the asset goes through the writer and back (in memory), so each pass sees
exactly what a file written by the previous one would hold: ``animtool run`` on a pipeline
gives the bytes that running the same passes one by one through the CLI gives. A pass's
``finish`` hook (compress's post-write check: the written data is decoded and measured
against the pass's input; a clip over the bound is kept as it came) runs after its pass, as
in its command, with :func:`roundtrip`. The file is written in the writer mode of the last
pass (compress with ``meshopt`` writes EXT_meshopt_compression); a pass asking for a writer
mode must therefore be the last one.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from animtool.errors import AnimtoolError, OutputError, UsageError
from animtool.pipeline.forms import default_describe, default_summary
from animtool.pipeline.parse import Pipeline, Step
from animtool.pipeline.registry import PassSpec, registry

if TYPE_CHECKING:
    from animtool.core.asset import Asset

__all__ = ["FileRun", "StageFailed", "StepFailed", "StepReport", "check_output",
           "output_files", "roundtrip", "run_file", "run_pipeline", "run_step", "with_inputs"]


class StepFailed(AnimtoolError):
    """A pass of a pipeline failed on an asset; ``index`` and ``pass_name`` say which."""

    def __init__(self, index: int, pass_name: str, cause: BaseException) -> None:
        if isinstance(cause, AnimtoolError):
            detail = str(cause)
            self.exit_code = cause.exit_code
        else:
            detail = f"internal error: {type(cause).__name__}: {cause}"
            self.exit_code = 1
        super().__init__(f"pass[{index}] {pass_name}: {detail}")
        self.index = index
        self.pass_name = pass_name
        self.detail = detail


class StageFailed(AnimtoolError):
    """Loading or saving failed (``stage`` is ``load`` or ``save``)."""

    def __init__(self, stage: str, cause: AnimtoolError) -> None:
        super().__init__(str(cause))
        self.stage = stage
        self.exit_code = cause.exit_code


@dataclass
class StepReport:
    """What one pass of a pipeline did: its report, its figures, and how long it took."""

    index: int
    name: str
    seconds: float
    report: Any
    spec: PassSpec | None = field(default=None, repr=False)

    def report_dict(self) -> dict[str, Any]:
        as_dict = getattr(self.report, "as_dict", None)
        return as_dict() if callable(as_dict) else dict(self.report or {})

    def summary(self, spec: PassSpec | None = None) -> dict[str, Any]:
        spec = spec or self.spec or registry().get(self.name)
        d = self.report_dict()
        return (spec.summarize if spec and spec.summarize else default_summary)(d)

    def describe(self, spec: PassSpec | None = None) -> str:
        spec = spec or self.spec or registry().get(self.name)
        describe = spec.describe if spec and spec.describe else default_describe
        return describe(self.summary(spec))

    def as_dict(self, full: bool = True) -> dict[str, Any]:
        out = {"pass": self.name, "index": self.index, "seconds": self.seconds,
               "summary": self.summary()}
        if full:
            out["report"] = self.report_dict()
        return out


def roundtrip(mode: str | None, name: str = "<written>") -> Callable[[Asset], Asset]:
    """``asset -> asset`` written in the writer ``mode`` and read back, in memory."""
    from animtool.io import load_bytes, to_bytes

    def through_the_writer(asset: Asset) -> Asset:
        return load_bytes(to_bytes(asset, meshopt=mode), source_name=name)

    return through_the_writer


def run_step(spec: PassSpec, asset: Asset, options: Any,
             mode: str | None) -> tuple[Asset, Any, Asset | None]:
    """One pass and its ``finish`` hook: ``(result, report, written)``; ``written`` is the
    result as read back when the hook checked it (else ``None``)."""
    result, report = spec.run(asset, options)
    written = None
    if spec.finish is not None:
        result, report, written = spec.finish(
            asset, result, report, roundtrip(mode, f"<{spec.name} output>"))
    result = _follow_up(spec, result, report)
    return result, report, written


def _follow_up(spec: PassSpec, result: Asset, report: Any) -> Asset:
    """The passes a report asks to run next (``report.then``: pass names, e.g. retarget's
    ``--foot-lock``), each with its default options on the result, their reports kept in
    ``report.then_reports``: a pass never imports another, the pipeline chains them."""
    names = list(getattr(report, "then", None) or ())
    if not names:
        return result
    from animtool.pipeline.registry import registry

    for name in names:
        follow = registry().get(name)
        if follow is None:
            raise UsageError(f"{spec.name}: asks for pass {name!r} after it, which is not "
                             "registered")
        result, sub = follow.run(result, follow.options_class())
        if isinstance(getattr(report, "then_reports", None), dict):
            report.then_reports[follow.name] = sub.as_dict()
    return result


def with_inputs(step: Step) -> Any:
    """The step's options with its ``file``/``files`` options' paths loaded as Assets (the
    pass never reads files); the options again checked with ``problems()``."""
    files = [o for o in step.spec.options if o.kind in ("file", "files") and o.key in step.given]
    if not files:
        return step.options
    from animtool.io.anyformat import load_any

    loaded = {}
    for o in files:
        value = step.settings[o.key]
        paths = [value] if o.kind == "file" else list(value)
        assets = tuple(load_any(Path(p)) for p in paths)
        loaded[o.field] = assets[0] if o.kind == "file" else assets
    options = dataclasses.replace(step.options, **loaded)
    problems = options.problems() if callable(getattr(options, "problems", None)) else []
    if problems:
        raise UsageError(f"{step.spec.module.rsplit('.', 1)[-1]}: " + "; ".join(problems))
    return options


def run_pipeline(asset: Asset, pipeline: Pipeline) -> tuple[Asset, list[StepReport]]:
    """Run every pass of ``pipeline`` on ``asset``; returns the result and a report per pass.

    Between passes the asset goes through the writer and back, as a file would (see the module
    docstring). A failing pass raises :class:`StepFailed` (its ``exit_code`` is the cause's).
    """
    reports: list[StepReport] = []
    current = asset
    last = len(pipeline.steps) - 1
    for step in pipeline.steps:
        start = time.perf_counter()
        try:
            mode = step.write_mode
            result, report, written = run_step(step.spec, current, with_inputs(step), mode)
            if step.index < last:
                result = written if written is not None else roundtrip(
                    mode, f"<after pass[{step.index}] {step.name}>")(result)
        except Exception as exc:
            raise StepFailed(step.index, step.name, exc) from exc
        reports.append(StepReport(step.index, step.name, time.perf_counter() - start, report,
                                  step.spec))
        current = result
    return current, reports


@dataclass
class FileRun:
    """One file through a pipeline: the step reports, files written, sizes and time."""

    input: Path
    output: Path
    steps: list[StepReport]
    written: list[Path]
    bytes_in: int
    bytes_out: int
    seconds: float


def output_files(output: Path) -> list[Path]:
    """The files saving to ``output`` writes (``.gltf`` also writes a ``.bin`` beside it)."""
    output = Path(output)
    return [output, output.with_suffix(".bin")] if output.suffix.lower() == ".gltf" else [output]


def check_output(output: Path) -> None:
    if Path(output).suffix.lower() not in (".glb", ".gltf"):
        raise OutputError(f"Expected an output path ending in .glb or .gltf, got "
                          f"{Path(output).name!r}")


def run_file(pipeline: Pipeline, input_path: str | Path, output_path: str | Path, *,
             overwrite_input: bool = False, make_dirs: bool = False) -> FileRun:
    """Load ``input_path`` (.glb, .gltf, .bvh), run ``pipeline``, save to ``output_path``.

    Nothing is written unless every pass succeeds; the output never replaces the input or one
    of its buffer files unless ``overwrite_input``. Errors: :class:`StageFailed` (load, save)
    and :class:`StepFailed` (a pass).
    """
    from animtool.io import save
    from animtool.io.anyformat import load_any

    start = time.perf_counter()
    input_path, output_path = Path(input_path), Path(output_path)
    check_output(output_path)
    try:
        asset = load_any(input_path)
    except AnimtoolError as exc:
        raise StageFailed("load", exc) from exc
    src = asset.source
    inputs = [input_path, *(getattr(src, "buffer_files", None) or [])]
    bytes_in = sum(p.stat().st_size for p in inputs if p.is_file())
    if not overwrite_input:
        taken = {p.resolve() for p in inputs}
        clash = [p for p in output_files(output_path) if p.resolve() in taken]
        if clash:
            raise StageFailed("save", OutputError(
                f"Refusing to overwrite the input {clash[0]}: name another output"))
    result, steps = run_pipeline(asset, pipeline)
    try:
        if make_dirs:
            output_path.parent.mkdir(parents=True, exist_ok=True)
        written = save(result, output_path, overwrite_input=overwrite_input,
                       meshopt=pipeline.write_mode)
    except AnimtoolError as exc:
        raise StageFailed("save", exc) from exc
    except OSError as exc:
        raise StageFailed("save", OutputError(f"Cannot write {output_path}: {exc}")) from exc
    bytes_out = sum(p.stat().st_size for p in written)
    return FileRun(input_path, output_path, steps, written, bytes_in, bytes_out,
                   time.perf_counter() - start)
