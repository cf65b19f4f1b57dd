"""One file of a batch, in a worker: load, run the pipeline, write; every error is the result."""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from animtool.batch.plan import Job, location_key, written_files
from animtool.errors import AnimtoolError, OutputError
from animtool.io import fsspec_paths as fsp
from animtool.pipeline import (
    FileRun,
    Pipeline,
    StageFailed,
    StepFailed,
    StepReport,
    check_output,
    from_worker_data,
    run_file,
    run_pipeline,
)
from animtool.reports import FAILED, OK


@dataclass
class FileResult:
    """What happened to one file. ``error``: ``{"stage", "pass", "index", "message"}``."""

    index: int
    input: str
    output: str
    status: str
    seconds: float = 0.0
    bytes_in: int = 0
    bytes_out: int | None = None
    passes: list[dict[str, Any]] = field(default_factory=list)
    error: dict[str, Any] | None = None
    worker: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "index"}


_PIPELINES: dict[str, Pipeline] = {}


def _pipeline(data: dict[str, Any]) -> Pipeline:
    """The pipeline for ``data``, parsed once per worker."""
    key = json.dumps(data, sort_keys=True, default=str)
    if key not in _PIPELINES:
        _PIPELINES[key] = from_worker_data(data, "<batch pipeline>")
    return _PIPELINES[key]


def file_size(path: str) -> int:
    if fsp.is_url(path):
        return fsp.size(path)
    try:
        return os.path.getsize(path)
    except OSError:
        return 0


def process_job(pipeline_data: dict[str, Any], job: Job) -> FileResult:
    """Run the pipeline on one job's file (in a worker); every error becomes the result."""
    start = time.perf_counter()
    result = FileResult(job.index, job.input, job.output, FAILED, bytes_in=file_size(job.src),
                        worker=f"pid {os.getpid()}")
    try:
        if fsp.is_url(job.src) or fsp.is_url(job.dst):
            run: FileRun | UrlRun = run_url_file(_pipeline(pipeline_data), job.src, job.dst)
        else:
            run = run_file(_pipeline(pipeline_data), job.src, job.dst, make_dirs=True)
    except StepFailed as exc:
        result.error = {"stage": "pass", "pass": exc.pass_name, "index": exc.index,
                        "message": exc.detail}
    except StageFailed as exc:
        result.error = {"stage": exc.stage, "pass": None, "index": None, "message": str(exc)}
    except AnimtoolError as exc:
        result.error = {"stage": "pipeline", "pass": None, "index": None, "message": str(exc)}
    except Exception as exc:  # isolate the file whatever happened; the rest go on
        result.error = {"stage": "internal", "pass": None, "index": None,
                        "message": f"internal error: {type(exc).__name__}: {exc}"}
    else:
        result.status = OK
        result.bytes_in = run.bytes_in
        result.bytes_out = run.bytes_out
        result.passes = [s.as_dict(full=False) for s in run.steps]
    result.seconds = time.perf_counter() - start
    return result


@dataclass
class UrlRun:
    """One file through a pipeline when its input or output is a URL (as :class:`FileRun`)."""

    steps: list[StepReport]
    written: list[str]
    bytes_in: int
    bytes_out: int


def run_url_file(pipeline: Pipeline, src: str, dst: str) -> UrlRun:
    """:func:`animtool.pipeline.run_file` for a URL input or output (the other may be local).

    The asset is read as :func:`animtool.io.fsspec_paths.load_url` says, and saved by the usual
    writer into a private temporary folder, whose files are then written to ``dst`` whole
    (:func:`animtool.io.fsspec_paths.write_url`): the bytes are those of a local run. Errors as
    ``run_file``'s: :class:`StageFailed` (load, save), :class:`StepFailed` (a pass).
    """
    from animtool.io import save
    from animtool.io.anyformat import load_any

    check_output(Path(dst.rpartition("/")[2]))
    with tempfile.TemporaryDirectory(prefix="animtool-batch-") as tmp:
        try:
            if fsp.is_url(src):
                read = fsp.load_url(src, Path(tmp) / "in")
                asset, sources, bytes_in = read.asset, read.sources, read.bytes_in
            else:
                asset = load_any(src)
                files = [Path(src), *(getattr(asset.source, "buffer_files", None) or [])]
                sources = [str(p) for p in files]
                bytes_in = sum(p.stat().st_size for p in files if p.is_file())
        except AnimtoolError as exc:
            raise StageFailed("load", exc) from exc
        taken = {location_key(s) for s in sources}
        clash = [f for f in written_files(dst) if location_key(f) in taken]
        if clash:
            raise StageFailed("save", OutputError(
                f"Refusing to overwrite the input {clash[0]}: name another output"))
        result, steps = run_pipeline(asset, pipeline)
        try:
            if fsp.is_url(dst):
                out = Path(tmp) / "out"
                out.mkdir()
                local = save(result, out / dst.rpartition("/")[2], meshopt=pipeline.write_mode)
                blobs = {dst.rpartition("/")[0] + "/" + p.name: p.read_bytes() for p in local}
                fsp.write_url(blobs)
                written = list(blobs)
                bytes_out = sum(map(len, blobs.values()))
            else:
                Path(dst).parent.mkdir(parents=True, exist_ok=True)
                local = save(result, Path(dst), meshopt=pipeline.write_mode)
                written = [str(p) for p in local]
                bytes_out = sum(p.stat().st_size for p in local)
        except AnimtoolError as exc:
            raise StageFailed("save", exc) from exc
        except OSError as exc:
            raise StageFailed("save", OutputError(f"Cannot write {dst}: {exc}")) from exc
    return UrlRun(steps, written, bytes_in, bytes_out)


def failed_result(job: Job, stage: str, message: str) -> FileResult:
    return FileResult(job.index, job.input, job.output, FAILED, bytes_in=file_size(job.src),
                      error={"stage": stage, "pass": None, "index": None, "message": message})
